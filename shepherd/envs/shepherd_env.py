"""TorchRL environment over :class:`~shepherd.physics.simulator.ShepherdSim` running one
:class:`~shepherd.tasks.Task` (the level's rules).

Keys (``B`` = batch, ``N`` herders, ``M`` targets):

- ``("herders", "observation")`` ``[B, N, D]``: the task's observation; for the plain task herder j
  sees ``[H_j, H_others..., T_1..T_M]``, positions relative to the goal centre (m), so a moving
  goal is handled by a frame shift.
- ``("herders", "action")``: ``[B, N, 2]`` requested velocity (m/s), bounded to ``[-v_H, v_H]``, or
  ``[B, N]`` target indices for a ``"target"`` task (``level=selection``).
- ``("herders", "selected")`` (optional input) ``[B, N]``: the target each herder drives, used by the
  driving reward and recorded by the evaluator; ``-1`` for none.
- ``("herders", "reward")`` ``[B, N, 1]``.
- ``"state"`` ``[B, 2(N+M)]``: all positions relative to the goal, for centralised critics.
- raw state for heuristics and metrics: ``herder_pos``, ``target_pos``, ``target_vel``,
  ``goal_center``, ``time`` (s), ``chi``.
- ``done`` / ``terminated`` / ``truncated`` ``[B, 1]``.

Reset: ``"_reset"`` ``[B, 1]`` resets only the flagged environments; ``init_herder_pos`` ``[B, N, 2]``
and ``init_target_pos`` ``[B, M, 2]`` in the reset input give explicit start positions, and
``init_sigma``, ``init_zeta``, ``init_beta`` ``[B]`` explicit per-episode constants (a robustness
analysis; without them a perturbed scenario draws its own); ``init_noise_key`` ``[B]`` (int32,
:func:`shepherd.physics.noise.episode_keys`) makes the noise counter-based, as in the evaluation
protocol.
"""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from shepherd.models.driving import DrivingPolicy
from shepherd.physics.dynamics import PERTURBABLE, EnvPhysics
from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.tasks import HerdDrivingTask, HerdingTask, RewardParams, SelectionTask, Task
from shepherd.tasks.herd_driving import Chooser


class ShepherdEnv(EnvBase):
    """``B`` batched shepherding environments with a multi-agent ``"herders"`` group.

    ``task`` defaults to :class:`~shepherd.tasks.HerdingTask` with ``reward``.
    """

    batch_locked = True

    def __init__(self, scenario: ScenarioParams | None = None, batch_size: int = 1, *,
                 reward: RewardParams | None = None, goal: Callable[[Tensor], Tensor] | None = None,
                 device: torch.device | str = "cpu", seed: int | None = None, compile_physics: bool = False,
                 task: Task | None = None):
        super().__init__(device=device, batch_size=torch.Size([batch_size]))
        self.scenario = scenario if scenario is not None else ScenarioParams()
        self.task = (task if task is not None else HerdingTask(self.scenario, reward)).to(self.device)
        self.reward_params = self.task.reward_params
        self.sim = ShepherdSim(self.scenario, batch_size, goal=goal, device=self.device, seed=seed,
                               compile_physics=compile_physics)
        self._make_specs(batch_size, self.scenario.n_herders, self.scenario.n_targets)

    def _make_specs(self, b: int, n: int, m: int) -> None:
        v = self.scenario.physics.v_h
        dev = self.device
        obs_dim = 2 * (n + m)
        herder_keys = {"observation": Unbounded(shape=(b, n, self.task.observation_dim), device=dev)}
        herder_keys.update({key: Unbounded(shape=(b, n, *shape), dtype=dtype, device=dev)
                            for key, (shape, dtype) in self.task.extra_keys().items()})
        self.observation_spec = Composite(
            herders=Composite(**herder_keys, shape=(b, n)),
            state=Unbounded(shape=(b, obs_dim), device=dev),
            herder_pos=Unbounded(shape=(b, n, 2), device=dev),
            target_pos=Unbounded(shape=(b, m, 2), device=dev),
            target_vel=Unbounded(shape=(b, m, 2), device=dev),
            goal_center=Unbounded(shape=(b, 2), device=dev),
            time=Unbounded(shape=(b, 1), device=dev),
            chi=Unbounded(shape=(b, 1), device=dev),
            shape=(b,),
        )
        action = (Categorical(m, shape=(b, n), device=dev) if self.task.action_kind == "target"
                  else Bounded(-v, v, shape=(b, n, 2), device=dev))
        self.action_spec = Composite(herders=Composite(action=action, shape=(b, n)), shape=(b,))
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
        herders = targets = physics = keys = None
        if tensordict is not None:
            keys = tensordict.get("init_noise_key", None)
            if "_reset" in tensordict.keys():
                mask = tensordict.get("_reset").reshape(self.batch_size).to(torch.bool)
            herders = tensordict.get("init_herder_pos", None)
            targets = tensordict.get("init_target_pos", None)
            if f"init_{PERTURBABLE[0]}" in tensordict.keys():
                physics = EnvPhysics(*(tensordict.get(f"init_{k}").reshape(-1) for k in PERTURBABLE))
        if mask is not None:
            herders = herders[mask] if herders is not None else None
            targets = targets[mask] if targets is not None else None
            physics = EnvPhysics(*(v[mask] for v in physics)) if physics is not None else None
            keys = keys[mask] if keys is not None else None
        self.sim.reset(mask, herders=herders, targets=targets, physics=physics,
                       noise_keys=keys.reshape(-1) if keys is not None else None)
        everywhere = torch.ones(self.batch_size, dtype=torch.bool, device=self.device)
        self.task.reset(self.sim, mask if mask is not None else everywhere)
        return self._observe(None, self.sim.terminated, self.sim.truncated)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(("herders", "action"))
        selected = tensordict.get(("herders", "selected"), None)
        reward, terminated, truncated = self.task.step(self.sim, action, selected)
        return self._observe(reward, terminated, truncated)

    # ------------------------------------------------------------------ helpers
    def _observe(self, reward: Tensor | None, terminated: Tensor, truncated: Tensor) -> TensorDictBase:
        sim = self.sim
        b = self.batch_size[0]
        n = self.scenario.n_herders
        center = sim.goal_center()
        h_rel = sim.herders - center.unsqueeze(-2)
        t_rel = sim.targets - center.unsqueeze(-2)
        herders = self.task.observations(sim)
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
            "terminated": terminated.unsqueeze(-1),
            "truncated": truncated.unsqueeze(-1),
            "done": (terminated | truncated).unsqueeze(-1),
        }
        return TensorDict(out, batch_size=self.batch_size, device=self.device)


class SelectionEnv(ShepherdEnv):
    """``ShepherdEnv`` over :class:`~shepherd.tasks.SelectionTask`: ``("herders", "action")`` is a
    target index per herder ``[B, N]``, ``decision_steps`` physics steps per env step."""

    def __init__(self, scenario: ScenarioParams, batch_size: int, driver: DrivingPolicy, *, decision_steps: int = 1,
                 reward: RewardParams | None = None, commit: bool = False, **kwargs):
        task = SelectionTask(scenario, driver, decision_steps, reward, commit=commit)
        super().__init__(scenario, batch_size, task=task, **kwargs)


class HerdDrivingEnv(ShepherdEnv):
    """``ShepherdEnv`` over :class:`~shepherd.tasks.HerdDrivingTask`: herders see ``[H_j, T_sel(j)]``."""

    def __init__(self, scenario: ScenarioParams, batch_size: int, chooser: Chooser, *, decision_steps: int,
                 reward: RewardParams | None = None, **kwargs):
        task = HerdDrivingTask(scenario, chooser, decision_steps, reward)
        super().__init__(scenario, batch_size, task=task, **kwargs)
