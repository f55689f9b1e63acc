"""TorchRL environment over :class:`~shepherd.physics.simulator.ShepherdSim`.

Keys (``B`` = batch, ``N`` herders, ``M`` targets):

- ``("herders", "observation")`` ``[B, N, 2(N+M)]``: herder j sees ``[H_j, H_others..., T_1..T_M]``,
  positions relative to the goal centre (m), so a moving goal is handled by a frame shift.
- ``("herders", "action")`` ``[B, N, 2]``: requested velocity (m/s), bounded to ``[-v_H, v_H]``.
- ``("herders", "selected")`` (optional input) ``[B, N]``: the target each herder drives, used by the
  driving reward and recorded by the evaluator; ``-1`` for none.
- ``("herders", "reward")`` ``[B, N, 1]``.
- ``"state"`` ``[B, 2(N+M)]``: all positions relative to the goal, for centralised critics.
- raw state for heuristics and metrics: ``herder_pos``, ``target_pos``, ``target_vel``,
  ``goal_center``, ``time`` (s), ``chi``.
- ``done`` / ``terminated`` / ``truncated`` ``[B, 1]``.

Reset: ``"_reset"`` ``[B, 1]`` resets only the flagged environments; ``init_herder_pos`` ``[B, N, 2]``
and ``init_target_pos`` ``[B, M, 2]`` in the reset input give explicit start positions.
"""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.data import Bounded, Composite, Unbounded, Categorical
from torchrl.envs import EnvBase

from shepherd.envs.rewards import RewardParams, herder_rewards
from shepherd.physics.simulator import ScenarioParams, ShepherdSim


def observation_permutation(n: int, device: torch.device | str = "cpu") -> Tensor:
    """``[N, N]`` index rows: row j lists herder j first, then the others in increasing order."""
    return torch.tensor([[j] + [i for i in range(n) if i != j] for j in range(n)], device=device)


def herder_observations(herders_rel: Tensor, targets_rel: Tensor, perm: Tensor) -> Tensor:
    """Per-herder observation ``[B, N, 2(N+M)]`` from goal-relative positions ``[B, N, 2]``, ``[B, M, 2]``."""
    b, n, _ = herders_rel.shape
    own_first = herders_rel[:, perm].reshape(b, n, -1)
    return torch.cat([own_first, targets_rel.reshape(b, 1, -1).expand(b, n, -1)], dim=-1)


class ShepherdEnv(EnvBase):
    """``B`` batched shepherding environments with a multi-agent ``"herders"`` group."""

    batch_locked = True

    def __init__(self, scenario: ScenarioParams | None = None, batch_size: int = 1, *,
                 reward: RewardParams | None = None, goal: Callable[[Tensor], Tensor] | None = None,
                 device: torch.device | str = "cpu", seed: int | None = None, compile_physics: bool = False):
        super().__init__(device=device, batch_size=torch.Size([batch_size]))
        self.scenario = scenario if scenario is not None else ScenarioParams()
        self.reward_params = reward if reward is not None else RewardParams()
        self.sim = ShepherdSim(self.scenario, batch_size, goal=goal, device=self.device, seed=seed, compile_physics=compile_physics)
        n, m = self.scenario.n_herders, self.scenario.n_targets
        self._perm = observation_permutation(n, self.device)
        self._make_specs(batch_size, n, m)

    def _make_specs(self, b: int, n: int, m: int) -> None:
        v = self.scenario.physics.v_h
        dev = self.device
        obs_dim = 2 * (n + m)
        self.observation_spec = Composite(
            herders=Composite(observation=Unbounded(shape=(b, n, obs_dim), device=dev), shape=(b, n)),
            state=Unbounded(shape=(b, obs_dim), device=dev),
            herder_pos=Unbounded(shape=(b, n, 2), device=dev),
            target_pos=Unbounded(shape=(b, m, 2), device=dev),
            target_vel=Unbounded(shape=(b, m, 2), device=dev),
            goal_center=Unbounded(shape=(b, 2), device=dev),
            time=Unbounded(shape=(b, 1), device=dev),
            chi=Unbounded(shape=(b, 1), device=dev),
            shape=(b,),
        )
        self.action_spec = Composite(
            herders=Composite(action=Bounded(-v, v, shape=(b, n, 2), device=dev), shape=(b, n)), shape=(b,))
        self.reward_spec = Composite(
            herders=Composite(reward=Unbounded(shape=(b, n, 1), device=dev), shape=(b, n)), shape=(b,))
        self.done_spec = Composite(
            done=Categorical(2, shape=(b, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(b, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(b, 1), dtype=torch.bool, device=dev),
            shape=(b,),
        )

    # ------------------------------------------------------------------ TorchRL hooks
    def _set_seed(self, seed: int | None) -> None:
        self.sim.seed(0 if seed is None else seed)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = None
        herders = targets = None
        if tensordict is not None:
            if "_reset" in tensordict.keys():
                mask = tensordict.get("_reset").reshape(self.batch_size).to(torch.bool)
            herders = tensordict.get("init_herder_pos", None)
            targets = tensordict.get("init_target_pos", None)
        if mask is not None:
            herders = herders[mask] if herders is not None else None
            targets = targets[mask] if targets is not None else None
        self.sim.reset(mask, herders=herders, targets=targets)
        return self._observe(reward=None)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        u = tensordict.get(("herders", "action"))
        selected = tensordict.get(("herders", "selected"), None)
        sim = self.sim
        sim.step(u)
        reward = self._reward(sim, selected)
        return self._observe(reward=reward)

    # ------------------------------------------------------------------ helpers
    def _reward(self, sim: ShepherdSim, selected: Tensor | None) -> Tensor:
        return herder_rewards(sim, self.reward_params, selected)

    def _observe(self, reward: Tensor | None) -> TensorDictBase:
        sim = self.sim
        b = self.batch_size[0]
        n = self.scenario.n_herders
        center = sim.goal_center()
        h_rel = sim.herders - center.unsqueeze(-2)
        t_rel = sim.targets - center.unsqueeze(-2)
        obs = herder_observations(h_rel, t_rel, self._perm)
        terminated = sim.terminated.unsqueeze(-1)
        truncated = sim.truncated.unsqueeze(-1)
        herders = {"observation": obs}
        if reward is not None:
            herders["reward"] = reward.unsqueeze(-1)
        out = {
            "herders": TensorDict(herders, batch_size=(b, n), device=self.device),
            "state": torch.cat([h_rel.reshape(b, -1), t_rel.reshape(b, -1)], dim=-1),
            "herder_pos": sim.herders.clone(),
            "target_pos": sim.targets.clone(),
            "target_vel": sim.velocities.clone(),
            "goal_center": center.clone(),
            "time": sim.time.unsqueeze(-1),
            "chi": sim.chi().unsqueeze(-1),
            "terminated": terminated,
            "truncated": truncated,
            "done": terminated | truncated,
        }
        return TensorDict(out, batch_size=self.batch_size, device=self.device)
