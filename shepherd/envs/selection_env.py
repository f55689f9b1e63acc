"""The hierarchical target-selection environment (paper section "Multiple Herders - Multiple
Targets"): the action of each herder is the index of the target it pursues; a frozen driving
policy turns (own position, chosen target) into velocities for every herder of every
environment in one batched call.

One env step is ``n_w`` physics steps with the selection held (the paper queries the selection
policy every ``n_w`` steps during training; ``n_w = 1`` is the validation setting). The reward is
the selection reward (eq. reward_L2) summed over those physics steps while the episode runs.
Termination and truncation are latched within the window: an episode that ended on an inner
step stays ended even if a target leaves the goal on a later inner step.
"""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.data import Categorical, Composite

from shepherd.envs.rewards import RewardParams
from shepherd.envs.shepherd_env import ShepherdEnv
from shepherd.models.driving import DrivingPolicy
from shepherd.physics.simulator import ScenarioParams


def drive_selected(driver: DrivingPolicy, herders: Tensor, targets: Tensor, selected: Tensor) -> Tensor:
    """Velocities ``[B, N, 2]`` (m/s) for goal-centred herders ``[B, N, 2]`` chasing ``targets[selected]``.

    One call of ``driver`` for all herders and environments (the driver is batched over leading dims).
    """
    b, n, _ = herders.shape
    chosen = targets.gather(1, selected.long().unsqueeze(-1).expand(b, n, 2))
    return driver(herders, chosen)


class SelectionEnv(ShepherdEnv):
    """``ShepherdEnv`` whose ``("herders", "action")`` is a target index per herder ``[B, N]``."""

    def __init__(self, scenario: ScenarioParams, batch_size: int, driver: DrivingPolicy, *, n_w: int = 1,
                 reward: RewardParams | None = None, goal: Callable[[Tensor], Tensor] | None = None,
                 device: torch.device | str = "cpu", seed: int | None = None, compile_physics: bool = False):
        if n_w < 1:
            raise ValueError(f"n_w={n_w} is out of range: allowed an integer >= 1 (physics steps per decision)")
        reward = reward if reward is not None else RewardParams(kind="selection")
        if reward.kind != "selection":
            raise ValueError(f"reward.kind={reward.kind!r}: the selection env uses the 'selection' reward")
        super().__init__(scenario, batch_size, reward=reward, goal=goal, device=device, seed=seed,
                         compile_physics=compile_physics)
        self.driver = driver.to(self.device).eval()
        for p in self.driver.parameters():
            p.requires_grad_(False)
        self.n_w = int(n_w)
        b, n, m = batch_size, scenario.n_herders, scenario.n_targets
        self.action_spec = Composite(
            herders=Composite(action=Categorical(m, shape=(b, n), device=self.device), shape=(b, n)), shape=(b,))

    @torch.no_grad()
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        sim = self.sim
        selected = tensordict.get(("herders", "action")).long()
        total = torch.zeros(self.batch_size[0], self.scenario.n_herders, device=self.device)
        terminated = torch.zeros(self.batch_size[0], dtype=torch.bool, device=self.device)
        truncated = torch.zeros_like(terminated)
        for _ in range(self.n_w):  # time steps of one decision; environments and herders stay batched
            running = ~(terminated | truncated)
            center = sim.goal_center().unsqueeze(-2)
            u = drive_selected(self.driver, sim.herders - center, sim.targets - center, selected)
            sim.step(u)
            total += torch.where(running.unsqueeze(-1), self._reward(sim, None), torch.zeros_like(total))
            terminated |= running & sim.terminated
            truncated |= running & sim.truncated
        out = self._observe(reward=total)
        out.set("terminated", terminated.unsqueeze(-1))
        out.set("truncated", truncated.unsqueeze(-1) & ~terminated.unsqueeze(-1))
        out.set("done", (terminated | truncated).unsqueeze(-1))
        return out
