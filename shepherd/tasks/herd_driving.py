"""Driving inside a herd: N herders and M targets, each herder's target chosen by a scripted
selector (P2P in ``level=herd_driving``, re-decided every ``decision_steps``; or, with
``algo.chooser=random``, uniform draws held until the target is inside the goal); the action is
each herder's velocity.

This is where a driver trained on one target meets what the hierarchy asks of it: other
targets and herders nearby, short-range repulsion (alpha > 0) and targets that must stay in
the goal. Herder j observes ``[H_j, T_sel(j)]`` (goal-centred, m), exactly the driver's input,
so a driving policy trained here drops into the hierarchy unchanged.

Reward of herder j: the paper's driving reward (eq. reward_1H1T) w.r.t. its selected target plus,
when ``k_t > 0``, the shared selection reward (eq. reward_L2) so that a target leaving the goal
costs every herder, plus, when ``k_p > 0``, its progress on that target over the step
(:func:`~shepherd.tasks.rewards.driving_progress`; the random chooser's preset uses it in place of
k_a and k_s, whose levels jump at every delivery).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import torch
from torch import Tensor

from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.tasks.base import Task, goal_frame
from shepherd.tasks.decisions import DecisionSchedule
from shepherd.tasks.rewards import RewardParams, driving_progress, herder_rewards

Chooser = Callable[[Tensor, Tensor], Tensor]  # goal-centred herders [B, N, 2], targets [B, M, 2] -> [B, N]


class HerdDrivingTask(Task):
    """Velocity actions; each herder sees ``[H_j, T_sel(j)]`` and is scored on it.

    ``chooser`` picks each herder's target (e.g. :func:`shepherd.controllers.p2p_targets` bound to
    a P2P controller); it is given, not imported, so tasks stay below the controllers. A stateful
    chooser (one with ``reset``/``keep``, e.g. :class:`~shepherd.tasks.commitment.RandomCommitChooser`)
    is told which environments reset or stay, and at a reset decides for the reset ones only.
    """

    name = "herd_driving"
    action_kind = "velocity"

    def __init__(self, scenario: ScenarioParams, chooser: Chooser, decision_steps: int,
                 reward: RewardParams | None = None):
        reward = reward if reward is not None else RewardParams(objective="driving")
        if reward.objective != "driving":
            raise ValueError(f"reward.objective={reward.objective!r}: the herd driving task uses the 'driving' reward")
        super().__init__(scenario, reward)
        self.observation_dim = 4
        self.chooser = chooser
        self.schedule = DecisionSchedule(decision_steps)
        self.selected: Tensor | None = None

    def reset(self, sim: ShepherdSim, mask: Tensor) -> None:
        herders, targets = goal_frame(sim)  # a reset decides afresh for the reset envs only
        if hasattr(self.chooser, "reset"):
            self.chooser.reset(mask)
            choice = self.chooser(herders, targets, mask)
        else:
            choice = self.chooser(herders, targets)
        self.selected = self.schedule.decide(mask, choice)

    def keep(self, index: Tensor) -> None:
        self.schedule.keep(index)
        self.selected = self.selected[index]
        if hasattr(self.chooser, "keep"):
            self.chooser.keep(index)

    def observe(self, sim: ShepherdSim) -> Tensor:
        herders, targets = goal_frame(sim)
        b, n = herders.shape[:2]
        chosen = targets.gather(1, self.selected.unsqueeze(-1).expand(b, n, 2))
        return torch.cat([herders, chosen], dim=-1)

    def reward(self, sim: ShepherdSim) -> Tensor:
        r = self.reward_params
        out = herder_rewards(sim, r, self.selected)
        if r.k_t:
            out = out + herder_rewards(sim, dataclasses.replace(r, objective="selection", k_u=0.0), None)
        return out

    def step(self, sim: ShepherdSim, action: Tensor, selected: Tensor | None = None
             ) -> tuple[Tensor, Tensor, Tensor]:
        before = goal_frame(sim) if self.reward_params.k_p else None
        sim.step(action)
        reward = self.reward(sim)  # scored on the targets chosen before the step
        herders, targets = goal_frame(sim)
        if before is not None:
            reward = reward + self.reward_params.k_p * driving_progress(*before, herders, targets, self.selected,
                                                                        sim.scenario.goal_radius)
        b, n = herders.shape[:2]
        self.selected = self.schedule.update(self.schedule.due(b, n, herders.device), self.chooser(herders, targets))
        return reward, sim.terminated, sim.truncated
