"""Pierson & Schwager's formation controller: herders on an arc behind the herd steer it like a
unicycle (A. Pierson, M. Schwager, "Controlling noncooperative herds with robotic herders", IEEE
T-RO 34(2), 2018). Constants, their sources and our readings: docs/baselines.md.

The herd is one body: its centroid ``x`` (goal-centred) and its spread ``s = max_i |T_i - x|``.
The N herders stand on a circle of radius ``r = standoff + s`` around the centroid, at the angles
``psi + pi + Delta_j``, ``Delta_j = Delta (2j - N - 1) / (2N - 2)`` (j = 1..N): an arc of total
angle ``Delta`` centred behind the herd, ``psi`` being the direction from the centroid to the goal.
A target at the centroid then feels ``beta / r^2`` from each herder, and with the damping ``zeta``
moves along ``psi`` at the speed

    v(Delta) = (beta / zeta) / r^2 * sum_j cos(Delta_j) = (beta / zeta) / r^2 * sin(N Delta / (2N - 2)) / sin(Delta / (2N - 2))

(the lateral components cancel): the herd is a unicycle whose speed is set by the arc's spread
``Delta``, largest (``N beta / (zeta r^2)``) with the herders together behind the herd, zero at
``Delta = (2N - 2) pi / N`` (two herders on either side, three or more evenly round it). The speed
asked for is the point-offset unicycle law: the point ``p = x + l b(psi)`` is driven by
``p' = -k p``, so ``v = -k b(psi) . p = k (|x| - l)``, clipped to ``[0, v_max]``; ``Delta`` then
inverts ``v(Delta)``. With one herder there is no arc: it stays straight behind the herd and sets
the speed by its distance instead, ``r = sqrt(beta / (zeta v))``, never nearer than the arc radius
nor farther than the start radius (our extension; the paper's formation needs two or more).

All maths is batched over environments and herders; the inversion of ``v(Delta)`` is a table
lookup (``searchsorted``), no iteration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from shepherd.controllers.base import Controller
from shepherd.controllers.heuristics import polar_drive
from shepherd.physics.angles import atan2, wrap_angle
from shepherd.physics.simulator import ScenarioParams

if TYPE_CHECKING:  # the TorchRL env passes a TensorDict; evaluate.py a dict of the same keys
    from tensordict import TensorDictBase

TABLE_POINTS = 4097  # samples of v(Delta) on [0, Delta_max]; linear interpolation between them


@dataclass(frozen=True)
class PiersonSchwagerParams:
    """Pierson & Schwager's arc formation. Lengths in m, gains in 1/s, angles in rad.

    ``standoff``: the arc's radius beyond the herd's spread, ``r = standoff + spread_weight max_i |T_i - x|``.
    ``gain`` and ``offset``: ``k`` and ``l`` of the point-offset unicycle law ``v = k (|x| - l)``.
    ``min_separation``: the arc never closes below this chord between neighbouring herders, so that
    ``Delta >= 2 (N - 1) asin(min_separation / (2 r))``; at full speed (``Delta = 0``) the herders
    would otherwise stand on one point, where their short-range repulsion (eq. 4, capped at 1000 m/s)
    throws them metres apart every step.
    ``k_radial``, ``k_angular``: how a herder tracks its place on the arc, in polar coordinates
    around the centroid (so it goes round the herd instead of through it), with P2P's polar
    tracking law and gains.
    """

    standoff: float = 3.0  # (m) beta / (zeta standoff^2) = 1.1 m/s: the push outruns the noise's speed spread
    spread_weight: float = 1.0  # how much of the herd's spread the radius adds (0: a fixed radius, standoff)
    min_separation: float = 1.0  # (m) neighbours on the arc stay this far apart (herders repel within r_c)
    gain: float = 0.5  # k (1/s)
    offset: float = 0.5  # l (m)
    k_radial: float = 8.0  # (1/s)
    k_angular: float = 8.0  # (1/s)


def arc_speed_factor(delta: Tensor, n: int) -> Tensor:
    """``sum_j cos(Delta_j)``, ``Delta_j = Delta (2j - N - 1) / (2N - 2)``: the herd's speed in units of
    ``beta / (zeta r^2)`` under an arc of spread ``delta`` (rad). ``N`` at ``delta = 0``; 1 for N = 1."""
    if n == 1:
        return torch.ones_like(delta)
    c = (2 * torch.arange(1, n + 1, dtype=delta.dtype, device=delta.device) - n - 1) / (2 * n - 2)
    return torch.cos(delta.unsqueeze(-1) * c).sum(dim=-1)


def arc_offsets(delta: Tensor, n: int) -> Tensor:
    """``Delta_j`` ``[..., N]`` (rad) of herders j = 1..N on an arc of spread ``delta`` ``[...]``."""
    if n == 1:
        return torch.zeros_like(delta).unsqueeze(-1)
    c = (2 * torch.arange(1, n + 1, dtype=delta.dtype, device=delta.device) - n - 1) / (2 * n - 2)
    return delta.unsqueeze(-1) * c


class PiersonSchwagerController(Controller):
    """Herders on an arc behind the herd's centroid, relative to the goal; the arc's spread sets the
    herd's speed so that the point ahead of the centroid goes to the goal (module docstring).

    Stateless: each step reads positions only. It pursues the herd, not a target: ``selected`` is -1.
    """

    name = "pierson_schwager"

    def __init__(self, scenario: ScenarioParams, params: PiersonSchwagerParams | None = None):
        self.scenario = scenario
        self.params = params if params is not None else PiersonSchwagerParams()
        phys = scenario.physics
        self.push = phys.beta / phys.zeta  # terminal speed times r^2 of one herder's push (m^3/s): the model it assumes
        n = scenario.n_herders
        self.delta_max = (2 * n - 2) * math.pi / n if n > 1 else 0.0  # v(Delta_max) = 0
        grid = torch.linspace(0.0, self.delta_max, TABLE_POINTS, dtype=torch.float64)
        factor = arc_speed_factor(grid, n)  # decreasing from N to 0
        # ascending in the speed factor, for searchsorted
        self._factor = factor.flip(0).float().contiguous()
        self._delta = grid.flip(0).float().contiguous()

    def spread_for(self, factor: Tensor) -> Tensor:
        """The arc's spread ``Delta`` (rad) at which ``sum_j cos(Delta_j) = factor`` (clipped to ``[0, N]``)."""
        if self.scenario.n_herders == 1:
            return torch.zeros_like(factor)
        x, y = self._factor.to(factor.device), self._delta.to(factor.device)
        f = factor.clamp(0.0, float(self.scenario.n_herders))
        hi = torch.searchsorted(x, f.contiguous()).clamp(1, len(x) - 1)
        lo = hi - 1
        x0, x1, y0, y1 = x[lo], x[hi], y[lo], y[hi]
        w = ((f - x0) / (x1 - x0).clamp_min(1e-12)).clamp(0.0, 1.0)
        return y0 + w * (y1 - y0)

    def formation(self, targets: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """``(centroid [B, 2], psi [B], radius [B], delta [B])`` for goal-centred targets ``[B, M, 2]``."""
        p = self.params
        x = targets.mean(dim=-2)
        spread = (targets - x.unsqueeze(-2)).norm(dim=-1).amax(dim=-1)
        to_goal = -x
        psi = atan2(to_goal[..., 1], to_goal[..., 0])
        radius = p.standoff + p.spread_weight * spread
        n = self.scenario.n_herders
        v_des = (p.gain * (x.norm(dim=-1) - p.offset)).clamp_min(0.0)
        if n == 1:  # no arc: the distance sets the speed
            far = torch.sqrt(self.push / v_des.clamp_min(1e-12))
            radius = torch.minimum(torch.maximum(radius, far), torch.full_like(radius, self.scenario.start_radius))
            return x, psi, radius, torch.zeros_like(radius)
        delta = self.spread_for(v_des * radius.square() / self.push)
        closest = 2 * (n - 1) * torch.asin((p.min_separation / (2 * radius)).clamp_max(1.0))
        return x, psi, radius, torch.maximum(delta, closest.clamp_max(self.delta_max))

    def places(self, herders: Tensor, targets: Tensor) -> tuple[Tensor, Tensor]:
        """Each herder's place on the arc ``[B, N, 2]`` (goal-centred) and the centroid ``[B, 2]``.

        Herders take the arc's places in the order of their angles around the centroid, measured
        from the direction behind it, so that no two cross each other's path to their places."""
        x, psi, radius, delta = self.formation(targets)
        behind = psi + math.pi
        n = herders.shape[-2]
        rel = herders - x.unsqueeze(-2)
        order = wrap_angle(atan2(rel[..., 1], rel[..., 0]) - behind.unsqueeze(-1))  # [B, N]
        rank = order.argsort(dim=-1).argsort(dim=-1)  # 0 = the most clockwise herder
        angle = behind.unsqueeze(-1) + arc_offsets(delta, n).gather(-1, rank)
        aim = x.unsqueeze(-2) + radius.reshape(-1, 1, 1) * torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1)
        return aim, x

    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        p = self.params
        aim, x = self.places(herders, targets)
        rel_h, rel_a = herders - x.unsqueeze(-2), aim - x.unsqueeze(-2)
        # radius and angle about the centroid are tracked separately, so a herder goes round the herd at
        # the arc's radius instead of through it (the aim is on that radius: no transit floor is needed)
        u = polar_drive(rel_h, rel_a, self.scenario.physics.v_h, 0.0, p.k_radial, p.k_angular, math.pi)
        selected = torch.full(herders.shape[:-1], -1, dtype=torch.long, device=herders.device)
        return u, selected


__all__ = ["PiersonSchwagerController", "PiersonSchwagerParams", "arc_offsets", "arc_speed_factor"]
