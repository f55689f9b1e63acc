"""Topological sensing (paper, "Scalability to large-scale settings"): each herder observes its
own position, its nearest other herder and its ``k`` nearest targets (nearest first), all
goal-centred (m), which is exactly the per-herder layout ``[H_j, H_other, T_1..T_k]`` of a
selector trained at N = 2, M = k. A choice among those ``k`` maps back to the global target
through ``("herders", "target_index")`` ``[B, N, k]``, so the N = 2, M = 5 policies run on any
N >= 2, M >= k herd without retraining.
"""

from __future__ import annotations

import torch
from torch import Tensor

from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.tasks.base import HerdingTask, goal_frame
from shepherd.tasks.rewards import RewardParams


def nearest_neighbours(herders: Tensor, targets: Tensor, k: int) -> tuple[Tensor, Tensor]:
    """``(nearest other herder [B, N], k nearest targets [B, N, k], nearest first)`` by Euclidean
    distance; batched over environments and herders (ties resolve to the lower index)."""
    n = herders.shape[-2]
    hh = (herders.unsqueeze(-2) - herders.unsqueeze(-3)).norm(dim=-1)  # [B, N, N]
    hh = hh + torch.diag(torch.full((n,), float("inf"), device=herders.device))
    ht = (targets.unsqueeze(-3) - herders.unsqueeze(-2)).norm(dim=-1)  # [B, N, M]
    return hh.argmin(dim=-1), ht.topk(k, dim=-1, largest=False, sorted=True).indices


class TopologicalTask(HerdingTask):
    """Velocity actions; herder j observes ``[H_j, H_nearest, T_(1)..T_(k)]`` ``[B, N, 2(2 + k)]``."""

    name = "scaling"

    def __init__(self, scenario: ScenarioParams, reward: RewardParams | None = None, k: int = 5):
        if scenario.n_herders < 2:
            raise ValueError(f"level.n_herders={scenario.n_herders} is out of range for topological sensing: "
                             f"allowed >= 2 (each herder sees its nearest other herder)")
        if scenario.n_targets < k:
            raise ValueError(f"level.n_targets={scenario.n_targets} is out of range for topological sensing of "
                             f"the {k} nearest targets: allowed >= {k}")
        super().__init__(scenario, reward)
        self.k = int(k)
        self.observation_dim = 2 * (2 + self.k)

    def extra_keys(self) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
        return {"target_index": ((self.k,), torch.long)}

    def observations(self, sim: ShepherdSim) -> dict[str, Tensor]:
        """The observation and ``target_index`` ``[B, N, k]``, from one neighbour search."""
        herders, targets = goal_frame(sim)
        other, seen = nearest_neighbours(herders, targets, self.k)
        b, n, _ = herders.shape
        near = herders.gather(1, other.unsqueeze(-1).expand(b, n, 2))
        visible = targets.gather(1, seen.reshape(b, n * self.k, 1).expand(-1, -1, 2)).reshape(b, n, 2 * self.k)
        return {"observation": torch.cat([herders, near, visible], dim=-1), "target_index": seen}

    def observe(self, sim: ShepherdSim) -> Tensor:
        return self.observations(sim)["observation"]
