"""Heuristic baselines: Auletta et al. 2022 dynamic peer-to-peer (P2P) selection and the
Lama & di Bernardo 2024 nearest-herder rule. Constants and their sources: docs/baselines.md.

All positions are goal-centred (m); all maths is batched over environments and agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from shepherd.controllers.base import Controller, ScheduledController, polar, saturate, unit
from shepherd.controllers.lookahead import Lookahead
from shepherd.physics.angles import atan2, wrap_angle
from shepherd.physics.simulator import ScenarioParams
from shepherd.physics.vectors import perpendicular, scalar
from shepherd.tasks.decisions import DecisionSchedule

if TYPE_CHECKING:  # the TorchRL env passes a TensorDict; evaluate.py a dict of the same keys
    from tensordict import TensorDictBase


@dataclass(frozen=True)
class P2PParams:
    """Dynamic peer-to-peer selection with polar driving (Auletta et al. 2022).

    With its target already inside the goal, the herder parks at radius ``rho_G + park_margin`` on
    the target's ray, pushing it inwards without entering. While the herder is more than
    ``align_angle`` from its aim point it keeps outside ``rho_G + park_margin``, so it goes round
    the goal instead of through it.
    """

    behind_distance: float = 1.5  # the herder aims this far behind its target on the goal->target ray (m)
    park_margin: float = 2.0  # park this far outside the goal when the target is inside (m)
    decision_interval: float = 0.3  # time between target re-selections (s); Auletta et al. use 0.3 s
    k_radial: float = 8.0  # radial tracking gain (1/s)
    k_angular: float = 8.0  # angular tracking gain (1/s): tangential speed k_angular * r * dtheta
    align_angle: float = 0.5  # angle to the aim point below which the herder may cut inside (rad)
    # s, in [0, 2]: once the herd has been gathered, select on every target shifted by this much of
    # its velocity, as controller.lookahead does for the learned selectors (controllers/lookahead.py);
    # the herder still drives the target where it is. 0 = Auletta et al.
    lookahead: float = 0.0


def polar_drive(herders: Tensor, aim: Tensor, v_max: float, min_transit_radius: float, k_r: float, k_t: float,
                align_angle: float) -> Tensor:
    """Velocity that tracks ``aim`` in polar coordinates around the goal, bounded by ``v_max``.

    Radius and angle are controlled separately, so the herder travels around the goal rather
    than across it; until it is within ``align_angle`` of the aim it stays at least
    ``min_transit_radius`` from the centre.
    """
    both = torch.stack([herders, aim])  # [2, ..., 2]: one norm and one atan2 call for the two
    r = torch.linalg.vector_norm(both, dim=-1, keepdim=True)
    r_h, r_a = r[0, ..., 0], r[1, ..., 0]
    th = atan2(both[..., 1], both[..., 0])
    dth = wrap_angle(th[1] - th[0])
    aligned = dth.abs() < scalar(align_angle, dth)
    r_cmd = torch.where(aligned, r_a, r_a.clamp_min(min_transit_radius))
    e_r = unit(herders, norm=r[0])
    e_t = perpendicular(e_r)
    k_r, k_t = scalar(k_r, r_h), scalar(k_t, r_h)
    v = (k_r * (r_cmd - r_h)).unsqueeze(-1) * e_r + (k_t * r_h.clamp_min(1.0) * dth).unsqueeze(-1) * e_t
    return saturate(v, v_max)


class P2PController(ScheduledController):
    """Each herder owns the angular sector around the goal bounded by the bisectors to its
    angular neighbours (equivalently: the targets angularly closest to it), chases the target of
    its sector farthest from the goal, and, with an empty sector, goes behind the herd's centre
    of mass."""

    name = "p2p"

    def __init__(self, scenario: ScenarioParams, params: P2PParams | None = None):
        self.scenario = scenario
        self.params = params if params is not None else P2PParams()
        self.schedule = DecisionSchedule(round(self.params.decision_interval / scenario.physics.dt))
        # Lookahead refuses a value out of range (a ValueError naming the key)
        lookahead = self.params.lookahead
        self.lookahead = Lookahead(lookahead, scenario.physics.dt, scenario.goal_radius) if lookahead else None
        self.chase = HeldChase()

    def per_env_states(self) -> tuple:
        return (self.lookahead,)

    def select(self, herders: Tensor, targets: Tensor) -> Tensor:
        """Farthest target in each herder's sector, ``-1`` for an empty sector; ``[B, N]``."""
        _, th_h = polar(herders)
        r_t, th_t = polar(targets)
        # angular distance of every target to every herder: [B, M, N]
        gap = wrap_angle(th_t.unsqueeze(-1) - th_h.unsqueeze(-2)).abs()
        owner = gap.argmin(dim=-1)  # [B, M]
        n = herders.shape[-2]
        mine = owner.unsqueeze(-2) == torch.arange(n, device=herders.device).view(1, n, 1)  # [B, N, M]
        score = torch.where(mine, r_t.unsqueeze(-2), torch.full_like(mine, -1.0, dtype=r_t.dtype))
        best, idx = score.max(dim=-1)
        return torch.where(best >= 0, idx, torch.full_like(idx, -1))

    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        b, n, _ = herders.shape
        due = self.schedule.due(b, n, herders.device)
        seen = targets if self.lookahead is None else self.lookahead(targets)  # every step: one step's velocity
        selected = self.schedule.update_lazily(due, lambda: self.select(herders, seen))
        chased = self.chase(targets, selected)
        return polar_driving(herders, chased, self.scenario, self.params), selected


def p2p_targets(p2p: P2PController, herders: Tensor, targets: Tensor) -> Tensor:
    """P2P's choice per herder ``[B, N]`` with no empty sector: an empty sector falls back to the
    farthest target overall, which is where P2P's own fallback (the herd's centre of mass) leads."""
    sel = p2p.select(herders, targets)
    far = targets.norm(dim=-1).argmax(dim=-1, keepdim=True).expand_as(sel)
    return torch.where(sel >= 0, sel, far)


def chased_or_centroid(targets: Tensor, selected: Tensor) -> Tensor:
    """``targets[selected]`` ``[B, N, 2]``, and the herd's centre of mass where ``selected`` is -1."""
    b, n = selected.shape
    chosen = targets.gather(1, selected.clamp_min(0).unsqueeze(-1).expand(b, n, 2))
    com = targets.mean(dim=-2, keepdim=True).expand(b, n, 2)
    return torch.where((selected >= 0).unsqueeze(-1), chosen, com)


class HeldChase:
    """:func:`chased_or_centroid` for choices held between decisions (a ``DecisionSchedule``
    returns the same tensor until the next one): the gather index, and whether any herder has no
    target, are worked out once per choice tensor instead of at every step. The same values."""

    def __init__(self) -> None:
        self._for: Tensor | None = None  # the choices the index below was built from
        self._index: Tensor | None = None
        self._any_none = True

    def __call__(self, targets: Tensor, selected: Tensor) -> Tensor:
        if selected is not self._for:
            b, n = selected.shape
            self._for, self._index = selected, selected.clamp_min(0).unsqueeze(-1).expand(b, n, 2)
            self._any_none = bool((selected < 0).any())
        chosen = targets.gather(1, self._index)
        if not self._any_none:  # every herder has a target: the centre of mass is never taken
            return chosen
        com = targets.mean(dim=-2, keepdim=True).expand_as(chosen)
        return torch.where((selected >= 0).unsqueeze(-1), chosen, com)


def polar_driving(herders: Tensor, chased: Tensor, scenario: ScenarioParams, params: P2PParams | None = None) -> Tensor:
    """P2P's velocity (m/s) for herders ``[..., 2]`` pushing ``chased [..., 2]`` (goal-centred)."""
    p = params or P2PParams()
    aim = aim_points(chased, scenario.goal_radius, p.behind_distance, p.park_margin)
    return polar_drive(herders, aim, scenario.physics.v_h, scenario.goal_radius + p.park_margin,
                       p.k_radial, p.k_angular, p.align_angle)


def aim_points(chased: Tensor, goal_radius: float, behind: float, park_margin: float) -> Tensor:
    """Where a herder goes to push ``chased`` (goal-centred, ``[..., 2]``) towards the goal.

    Outside the goal: ``behind`` metres behind the point on the goal->point ray. Inside: the park
    point at radius ``goal_radius + park_margin`` on the same ray.
    """
    r = torch.linalg.vector_norm(chased, dim=-1, keepdim=True)  # the angle is not needed: polar() would compute it
    direction = unit(chased, norm=r)
    behind_pt = chased + scalar(behind, direction) * direction
    park_pt = scalar(goal_radius + park_margin, direction) * direction
    return torch.where(r > scalar(goal_radius, r), behind_pt, park_pt)


@dataclass(frozen=True)
class LamaParams:
    """Lama & di Bernardo 2024 rule: ``u = -k (H - (T + delta * unit(T - c_G)))``; with no target
    in view the herder returns towards the goal, stopping at radius ``rho_G + rest_margin`` so that
    it does not walk through contained targets."""

    gain: float = 8.0  # proportional gain k (1/s)
    delta: float = 1.5  # offset behind the target (m)
    sensing_radius: float = math.inf  # a herder only sees targets within this distance (m); inf = all
    rest_margin: float = 2.0  # wait this far outside the goal with no target in view (m)


class LamaController(Controller):
    """Each target belongs to its nearest herder; a herder chases, among its own targets within
    its sensing radius and outside the goal, the one farthest from the goal, in a straight line."""

    name = "lama"

    def __init__(self, scenario: ScenarioParams, params: LamaParams | None = None):
        self.scenario = scenario
        self.params = params if params is not None else LamaParams()

    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        b, n, _ = herders.shape
        dist = (targets.unsqueeze(-2) - herders.unsqueeze(-3)).norm(dim=-1)  # [B, M, N]
        owner = dist.argmin(dim=-1)  # [B, M]
        r_t = targets.norm(dim=-1)
        mine = owner.unsqueeze(-2) == torch.arange(n, device=herders.device).view(1, n, 1)  # [B, N, M]
        visible = mine & (dist.transpose(-1, -2) <= self.params.sensing_radius) & (r_t > self.scenario.goal_radius).unsqueeze(-2)
        score = torch.where(visible, r_t.unsqueeze(-2), torch.full_like(r_t.unsqueeze(-2).expand_as(dist.transpose(-1, -2)), -1.0))
        best, idx = score.max(dim=-1)
        selected = torch.where(best >= 0, idx, torch.full_like(idx, -1))
        chased = targets.gather(1, selected.clamp_min(0).unsqueeze(-1).expand(b, n, 2))
        aim = chased + self.params.delta * unit(chased)
        rest = (self.scenario.goal_radius + self.params.rest_margin) * unit(herders)
        aim = torch.where((selected >= 0).unsqueeze(-1), aim, rest)
        return saturate(-self.params.gain * (herders - aim), self.scenario.physics.v_h), selected
