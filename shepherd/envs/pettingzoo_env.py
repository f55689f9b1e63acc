"""PettingZoo ``ParallelEnv`` adapter over one shepherding environment of any level.

Wraps a :class:`~shepherd.physics.simulator.ShepherdSim` with ``batch_size=1`` and runs the same
:class:`~shepherd.tasks.Task` as the TorchRL :class:`~shepherd.envs.shepherd_env.ShepherdEnv`, so
libraries speaking the PettingZoo parallel API get the same physics, observations and rewards.
``ShepherdParallelEnv.from_level("selection", scenario, driver=...)`` builds any registered level.

Agents are ``"herder_0" .. "herder_{N-1}"``. Per agent:

- observation ``float32 [D]``: the task's observation of that herder; for the plain task
  ``[H_j, H_others..., T_1..T_M]`` relative to the goal centre (m), the layout of
  ``("herders", "observation")`` in the TorchRL env;
- action: ``float32 [2]``, the requested velocity (m/s) bounded to ``[-v_h, v_h]`` per component, or,
  for a ``"target"`` task (``level=selection``), ``Discrete(M)``: the index of the target to pursue;
- reward: the task's reward for that herder (``selection``: shared; ``driving``: per herder);
- info: ``{"chi": fraction of targets inside the goal, "time": episode time (s)}``.

All herders share one episode, so they terminate (every target held in the goal for
``containment_time`` s) or truncate (``horizon`` s) together and leave ``self.agents`` at once.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo.utils.env import ParallelEnv
from torch import Tensor

from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.tasks import HerdingTask, RewardParams, Task

AgentID = str


class ShepherdParallelEnv(ParallelEnv[AgentID, np.ndarray, np.ndarray]):
    """One shepherding environment with N herder agents acting simultaneously.

    Args:
        scenario: N, M, radii (m), horizon and containment time (s), physics. Defaults to the paper's.
        reward: reward objective and gains of the default task; the shared ``selection`` reward if None.
        goal: goal-centre trajectory ``t [B] (s) -> [B, 2] (m)``; static at the origin if None.
        seed: seed of the simulator's generator; ``None`` means 0, as in ``ShepherdSim``, so
            that an unseeded env is still reproducible.
        render_mode: ``None`` or ``"rgb_array"``.
        task: the level's task; :class:`~shepherd.tasks.HerdingTask` with ``reward`` if None.

    ``reset(options=...)`` accepts ``"init_herder_pos"`` ``[N, 2]`` and ``"init_target_pos"`` ``[M, 2]``
    (m), the same keys as the TorchRL env's reset input; other keys are ignored. For the ``driving``
    reward of the plain task, set :attr:`selected` (``[N]`` target index per herder) before ``step``;
    as in the TorchRL env, ``None`` means each herder's nearest target.
    """

    metadata = {"name": "shepherd_v0", "render_modes": ["rgb_array"]}

    def __init__(self, scenario: ScenarioParams | None = None, reward: RewardParams | None = None,
                 goal: Callable[[Tensor], Tensor] | None = None, seed: int | None = None,
                 render_mode: str | None = None, task: Task | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.scenario = scenario if scenario is not None else ScenarioParams()
        self.task = task if task is not None else HerdingTask(self.scenario, reward)
        self.reward_params = self.task.reward_params
        self.render_mode = render_mode
        self.sim = ShepherdSim(self.scenario, 1, goal=goal, device="cpu", seed=seed)
        n, m = self.scenario.n_herders, self.scenario.n_targets
        self.possible_agents: list[AgentID] = [f"herder_{j}" for j in range(n)]
        self._index = {a: j for j, a in enumerate(self.possible_agents)}
        # Empty until reset(): stepping an env that was never reset is an error, not an episode.
        self.agents: list[AgentID] = []
        v_h = float(self.scenario.physics.v_h)
        # One space object per agent, built once: the API requires observation_space(a) to return
        # the same object every call so that seeding a space sticks.
        self.observation_spaces = {a: spaces.Box(-np.inf, np.inf, (self.task.observation_dim,), np.float32)
                                   for a in self.possible_agents}
        self._discrete = self.task.action_kind == "target"
        self.action_spaces = {a: (spaces.Discrete(m) if self._discrete else spaces.Box(-v_h, v_h, (2,), np.float32))
                              for a in self.possible_agents}
        self.state_space = spaces.Box(-np.inf, np.inf, (2 * (n + m),), np.float32)
        self.selected: np.ndarray | None = None
        self._last_choice = np.zeros(n, dtype=np.int64)

    @classmethod
    def from_level(cls, level: str, scenario: ScenarioParams | None = None, reward: RewardParams | None = None,
                   **kwargs) -> "ShepherdParallelEnv":
        """The env of a registered level (``driving``, ``herd_driving``, ``selection``...). ``kwargs``
        go to the constructor, except ``driver`` and ``decision_steps`` (a selection level's options)."""
        from shepherd.envs.levels import get_level

        scenario = scenario if scenario is not None else ScenarioParams()
        options = {k: kwargs.pop(k) for k in ("driver", "decision_steps") if k in kwargs}
        lv = get_level(level)
        if reward is None:
            reward = RewardParams(objective="selection" if lv.family == "selection" else "driving")
        return cls(scenario, task=lv.train_task(scenario, reward, options), **kwargs)

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: AgentID) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: AgentID) -> spaces.Box:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[AgentID, np.ndarray], dict[AgentID, dict[str, Any]]]:
        """Start a new episode; ``seed`` reseeds the simulator's generator (start positions, noise)."""
        if seed is not None:
            self.sim.seed(seed)
        options = options or {}
        herders = self._initial(options.get("init_herder_pos"), self.scenario.n_herders, "init_herder_pos")
        targets = self._initial(options.get("init_target_pos"), self.scenario.n_targets, "init_target_pos")
        self.sim.reset(herders=herders, targets=targets)
        self.task.reset(self.sim, torch.ones(1, dtype=torch.bool))
        self._last_choice[:] = 0
        self.agents = list(self.possible_agents)
        return self._observations(self.agents), self._infos(self.agents)

    def step(self, actions: dict[AgentID, np.ndarray]) -> tuple[
            dict[AgentID, np.ndarray], dict[AgentID, float], dict[AgentID, bool], dict[AgentID, bool],
            dict[AgentID, dict[str, Any]]]:
        """Advance by one task step: one ``dt`` (s) with each herder's requested velocity (m/s,
        clipped to ``v_h``), or, for a selection task, its decision period with each herder's target.

        A live agent missing from ``actions`` stands still (zero velocity) or keeps its last target.
        """
        if not self.agents:
            raise RuntimeError("step() called with no live agents: call reset() first "
                               "(the episode has not started or has already ended)")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions given for agents that are not live: {sorted(unknown)}")
        action = self._action(actions)
        selected = None
        if self.selected is not None:
            selected = torch.as_tensor(np.asarray(self.selected), dtype=torch.long).reshape(1, -1)
        reward_t, terminated_t, truncated_t = self.task.step(self.sim, action, selected)

        live = self.agents
        reward = reward_t[0].numpy()
        terminated = bool(terminated_t[0])
        truncated = bool(truncated_t[0])
        obs = self._observations(live)
        rewards = {a: float(reward[self._index[a]]) for a in live}
        terminations = dict.fromkeys(live, terminated)
        truncations = dict.fromkeys(live, truncated)
        infos = self._infos(live)
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state ``[2(N+M)]``: herders then targets relative to the goal (m), as TorchRL's ``"state"``."""
        h_rel, t_rel = self._relative()
        return torch.cat([h_rel.reshape(-1), t_rel.reshape(-1)]).numpy().astype(np.float32, copy=True)

    def render(self) -> np.ndarray | None:
        """An RGB ``uint8 [H, W, 3]`` frame if ``render_mode == "rgb_array"``, else None."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'.")
            return None
        try:  # imported lazily: rendering pulls in plotting libraries that stepping never needs
            from shepherd.viz.render import render_frame
        except ImportError as err:
            raise ImportError("ShepherdParallelEnv.render() needs shepherd.viz.render.render_frame, "
                              f"which could not be imported: {err}") from err
        sim = self.sim
        return render_frame(sim.herders[0].numpy().copy(), sim.targets[0].numpy().copy(),
                            sim.goal_center()[0].numpy().copy(), float(self.scenario.goal_radius))

    def close(self) -> None:
        pass

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _initial(value: Any, count: int, name: str) -> Tensor | None:
        """Explicit start positions ``[count, 2]`` (m) as the ``[1, count, 2]`` the sim expects."""
        if value is None:
            return None
        t = torch.as_tensor(np.asarray(value, dtype=np.float32))
        if t.shape == (1, count, 2):  # also accept the TorchRL env's batched layout
            t = t[0]
        if tuple(t.shape) != (count, 2):
            raise ValueError(f"options[{name!r}] must have shape ({count}, 2), got {tuple(t.shape)}")
        return t.unsqueeze(0)

    def _action(self, actions: dict[AgentID, np.ndarray]) -> Tensor:
        """The task's batched action ``[1, N, 2]`` (velocity) or ``[1, N]`` (target index)."""
        if self._discrete:
            for j, agent in enumerate(self.possible_agents):
                if agent in actions:
                    a = int(np.asarray(actions[agent]).reshape(()))
                    if not 0 <= a < self.scenario.n_targets:
                        raise ValueError(f"action of {agent} must be a target index in [0, {self.scenario.n_targets}), "
                                         f"got {a}")
                    self._last_choice[j] = a
            return torch.from_numpy(self._last_choice.copy()).unsqueeze(0)
        u = np.zeros((self.scenario.n_herders, 2), dtype=np.float32)
        for j, agent in enumerate(self.possible_agents):
            if agent in actions:
                a = np.asarray(actions[agent], dtype=np.float32)
                if a.shape != (2,):
                    raise ValueError(f"action of {agent} must have shape (2,), got {a.shape}")
                u[j] = a
        return torch.from_numpy(u).unsqueeze(0)

    def _relative(self) -> tuple[Tensor, Tensor]:
        center = self.sim.goal_center().unsqueeze(-2)
        return self.sim.herders - center, self.sim.targets - center

    def _observations(self, agents: list[AgentID]) -> dict[AgentID, np.ndarray]:
        obs = self.task.observe(self.sim)[0].numpy()
        # Copies, so that a caller keeping an observation does not see later steps change it.
        return {a: obs[self._index[a]].astype(np.float32, copy=True) for a in agents}

    def _infos(self, agents: list[AgentID]) -> dict[AgentID, dict[str, Any]]:
        chi = float(self.sim.chi()[0])
        time = float(self.sim.time[0])
        return {a: {"chi": chi, "time": time} for a in agents}
