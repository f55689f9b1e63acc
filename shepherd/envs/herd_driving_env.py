"""Driving inside a herd: N herders and M targets, each herder's target chosen by P2P selection
(Auletta et al. 2022, re-decided every ``reselect_interval``), the action each herder's velocity.

This is where a driver trained on one target meets what the hierarchy asks of it: other
targets and herders nearby, short-range repulsion (alpha > 0) and targets that must stay in
the goal. Herder j observes ``[H_j, T_sel(j)]`` (goal-centred, m), exactly the driver's input,
so a driving policy trained here drops into the hierarchy unchanged.

Reward of herder j: the paper's driving reward (eq. reward_1H1T) w.r.t. its selected target plus,
when ``k_t > 0``, the shared selection reward (eq. reward_L2) so that a target leaving the goal
costs every herder.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import torch
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.data import Unbounded

from shepherd.controllers.heuristics import P2PController, _PeriodicSelection
from shepherd.envs.rewards import RewardParams, herder_rewards
from shepherd.envs.shepherd_env import ShepherdEnv
from shepherd.physics.simulator import ScenarioParams, ShepherdSim


def p2p_targets(p2p: P2PController, herders: Tensor, targets: Tensor) -> Tensor:
    """P2P's choice per herder ``[B, N]``; an empty sector falls back to the farthest target overall."""
    sel = p2p.select(herders, targets)
    far = targets.norm(dim=-1).argmax(dim=-1, keepdim=True).expand_as(sel)
    return torch.where(sel >= 0, sel, far)


class HerdDrivingEnv(ShepherdEnv):
    """``ShepherdEnv`` whose herders each see only ``[H_j, T_sel(j)]`` and are scored on it."""

    def __init__(self, scenario: ScenarioParams, batch_size: int, *, reward: RewardParams | None = None,
                 reselect_interval: float = 0.3, goal: Callable[[Tensor], Tensor] | None = None,
                 device: torch.device | str = "cpu", seed: int | None = None, compile_physics: bool = False):
        reward = reward if reward is not None else RewardParams(kind="driving")
        if reward.kind != "driving":
            raise ValueError(f"reward.kind={reward.kind!r}: the herd driving env uses the 'driving' reward")
        self.p2p = P2PController(scenario)
        self.reselect = _PeriodicSelection(round(reselect_interval / scenario.physics.dt))
        self._selected: Tensor | None = None
        self._resetting: Tensor | None = None
        super().__init__(scenario, batch_size, reward=reward, goal=goal, device=device, seed=seed,
                         compile_physics=compile_physics)
        b, n = batch_size, scenario.n_herders
        self.observation_spec["herders", "observation"] = Unbounded(shape=(b, n, 4), device=self.device)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None or "_reset" not in tensordict.keys() else tensordict["_reset"].reshape(-1)
        self._resetting = mask if mask is not None else torch.ones(self.batch_size, dtype=torch.bool, device=self.device)
        try:
            return super()._reset(tensordict, **kwargs)
        finally:
            self._resetting = None

    def _reward(self, sim: ShepherdSim, selected: Tensor | None) -> Tensor:
        r = self.reward_params
        out = herder_rewards(sim, r, self._selected)
        if r.k_t:
            out = out + herder_rewards(sim, dataclasses.replace(r, kind="selection", k_u=0.0), None)
        return out

    def _observe(self, reward: Tensor | None) -> TensorDictBase:
        out = super()._observe(reward)
        sim = self.sim
        center = sim.goal_center().unsqueeze(-2)
        h, t = sim.herders - center, sim.targets - center
        b, n = h.shape[:2]
        fresh = p2p_targets(self.p2p, h, t)
        if self._resetting is not None:  # a reset decides afresh for the reset envs only
            self._selected = self.reselect.decide(self._resetting, fresh)
        else:
            self._selected = self.reselect.update(self.reselect.due(b, n, h.device), fresh)
        chosen = t.gather(1, self._selected.unsqueeze(-1).expand(b, n, 2))
        out.set(("herders", "observation"), torch.cat([h, chosen], dim=-1))
        return out
