"""Reward functions of the paper, batched.

``RewardParams.objective`` picks the equation:

- ``driving`` (eq. reward_1H1T), one value per herder, w.r.t. the target it drives:
  ``-k_a |T - H| - k_s (|T - c| - rho_G) 1[T outside] - k_c |u| - k_h 1[H inside]``, and, when
  ``k_d > 0`` (not in the paper), ``- k_d |T - c|``: a containment term that keeps paying for
  pushing the target deeper once it is inside.
  ``level=herd_driving`` adds, when ``k_p > 0`` (not in the paper), ``k_p`` times the step's
  progress on the target chosen before the step: the decrease of ``|T - H| + (|T - c| - rho_G)^+``
  (:func:`driving_progress`). It pays for the change, not the level, so a target switch (a
  committed target delivered, a new one drawn) costs nothing, where the level terms k_a and k_s
  would charge every delivery with the next target's distance.
- ``selection`` (eq. reward_L2), one global value shared by all herders:
  ``-k_t sum_i (|T_i - c| - rho_G) 1[T_i outside]``, minus, for herder j only, ``k_u |u_j|`` when
  ``k_u > 0`` (an extension for per-herder credit on effort; the paper has ``k_u = 0``), and, when
  ``k_dup > 0`` (not in the paper), ``k_dup`` per other herder pursuing the same target
  (:func:`duplicate_choices`): a cost of duplicated chases, which in validation physics end in the
  capped herder-herder push (docs/notes/measurements.md, "Why the herders jump") but cost nothing in training
  physics (alpha = 0). It reads the choices of the team, which only training sees; execution stays
  decentralised.

Gains default to the paper's PPO column (Table A3); the DQN column is 0.5, 1, 0.1, 5 and k_t = 1.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass(frozen=True)
class RewardParams:
    objective: str = "selection"  # "driving" (eq. reward_1H1T) | "selection" (eq. reward_L2)
    k_a: float = 0.05
    k_s: float = 0.1
    k_c: float = 0.001
    k_h: float = 5.0
    k_t: float = 0.01
    k_d: float = 0.0  # driving only, not in the paper: per m of the driven target's distance from the centre
    k_u: float = 0.0  # selection only, not in the paper: per-herder speed penalty (per m/s), off by default
    k_p: float = 0.0  # herd driving only, not in the paper: per m of progress on the chosen target per step
    k_dup: float = 0.0  # selection only, not in the paper: per step and per other herder chasing the same target

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"reward objective={self.objective!r} is unknown: allowed one of {OBJECTIVES}")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name != "objective" and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise ValueError(f"reward.{f.name}={v!r} is out of range: allowed a finite number")
        if self.k_dup < 0:
            raise ValueError(f"reward.k_dup={self.k_dup!r} is out of range: allowed a number >= 0")


OBJECTIVES = ("driving", "selection")


def driving_reward(herders: Tensor, driven: Tensor, u: Tensor, center: Tensor, goal_radius: float,
                   r: RewardParams) -> Tensor:
    """Per-herder driving reward ``[B, N]`` for herders ``[B, N, 2]`` driving targets ``driven [B, N, 2]``."""
    c = center.unsqueeze(-2)
    target_excess = (driven - c).norm(dim=-1) - goal_radius
    herder_inside = ((herders - c).norm(dim=-1) <= goal_radius).float()
    depth = -r.k_d * (driven - c).norm(dim=-1) if r.k_d else 0.0
    return (depth - r.k_a * (driven - herders).norm(dim=-1)
            - r.k_s * target_excess.clamp_min(0.0)
            - r.k_c * u.norm(dim=-1)
            - r.k_h * herder_inside)


def driving_progress(herders0: Tensor, targets0: Tensor, herders1: Tensor, targets1: Tensor, selected: Tensor,
                     goal_radius: float) -> Tensor:
    """Per-herder progress ``[B, N]`` (m) over one step on the target each herder drove, ``selected
    [B, N]``: the decrease of ``|T - H| + max(|T| - rho_G, 0)`` from goal-centred positions before
    (``herders0 [B, N, 2]``, ``targets0 [B, M, 2]``) to after (``herders1``, ``targets1``)."""
    def gap(h: Tensor, t: Tensor) -> Tensor:
        driven = t.gather(1, selected.long().unsqueeze(-1).expand(-1, -1, 2))
        return (driven - h).norm(dim=-1) + (driven.norm(dim=-1) - goal_radius).clamp_min(0.0)

    return gap(herders0, targets0) - gap(herders1, targets1)


def selection_reward(targets: Tensor, center: Tensor, goal_radius: float, r: RewardParams) -> Tensor:
    """Global target-selection reward ``[B]``: distances outside the goal, summed over targets."""
    excess = (targets - center.unsqueeze(-2)).norm(dim=-1) - goal_radius
    return -r.k_t * excess.clamp_min(0.0).sum(dim=-1)


def same_target_pairs(selected: Tensor) -> Tensor:
    """``[B, N, N]`` bool: herders j != k chose the same target (``selected [B, N]``; an index < 0
    means no choice and pairs with nobody)."""
    n = selected.shape[-1]
    eye = torch.eye(n, dtype=torch.bool, device=selected.device)
    return (selected.unsqueeze(-1) == selected.unsqueeze(-2)) & (selected >= 0).unsqueeze(-1) & ~eye


def duplicate_choices(selected: Tensor) -> Tensor:
    """Per herder, how many *other* herders chose the same target: ``selected [B, N]`` -> ``[B, N]`` (float)."""
    return same_target_pairs(selected).sum(dim=-1).to(torch.get_default_dtype())


def herder_rewards(sim, r: RewardParams, selected: Tensor | None) -> Tensor:
    """Per-herder reward ``[B, N]`` for the current state of ``sim`` (a :class:`ShepherdSim`).

    ``driving``: each herder is scored against the target in ``selected [B, N]``; without it (no
    selection layer, e.g. random rollouts) against its nearest target, which for M = 1 is the target.
    ``selection``: the shared global reward, repeated for every herder, less the per-herder terms
    ``k_u`` and ``k_dup`` (the latter needs ``selected``).
    """
    center = sim.goal_center()
    n, m = sim.herders.shape[1], sim.targets.shape[1]
    goal_radius = sim.scenario.goal_radius
    if r.objective == "driving":
        if selected is None:
            idx = (sim.targets.unsqueeze(-3) - sim.herders.unsqueeze(-2)).norm(dim=-1).argmin(dim=-1)  # [B, N]
        else:
            idx = selected.long().clamp(0, m - 1)
        driven = sim.targets.gather(1, idx.unsqueeze(-1).expand(-1, -1, 2))
        return driving_reward(sim.herders, driven, sim.last_u, center, goal_radius, r)
    shared = selection_reward(sim.targets, center, goal_radius, r).unsqueeze(-1).expand(-1, n)
    if r.k_u:
        shared = shared - r.k_u * sim.last_u.norm(dim=-1)
    if r.k_dup:
        if selected is None:
            raise ValueError("reward.k_dup > 0 needs the herders' choices (selected), which this caller did not pass")
        shared = shared - r.k_dup * duplicate_choices(selected)
    return shared
