"""PettingZoo ``ParallelEnv`` adapter over one shepherding environment.

Wraps a :class:`~shepherd.physics.simulator.ShepherdSim` with ``batch_size=1`` so that libraries
speaking the PettingZoo parallel API can drive the same physics, observations and rewards as the
TorchRL :class:`~shepherd.envs.shepherd_env.ShepherdEnv`.

Agents are ``"herder_0" .. "herder_{N-1}"``. Per agent:

- observation ``float32 [2(N+M)]``: ``[H_j, H_others..., T_1..T_M]`` relative to the goal centre (m),
  the same layout as ``("herders", "observation")`` of the TorchRL env;
- action ``float32 [2]``: requested velocity (m/s), bounded to ``[-v_h, v_h]`` per component;
- reward: the TorchRL env's reward for that herder (``selection``: shared; ``driving``: per herder);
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

from shepherd.envs.rewards import RewardParams, herder_rewards
from shepherd.envs.shepherd_env import herder_observations, observation_permutation
from shepherd.physics.simulator import ScenarioParams, ShepherdSim

AgentID = str


class ShepherdParallelEnv(ParallelEnv[AgentID, np.ndarray, np.ndarray]):
    """One shepherding environment with N herder agents acting simultaneously.

    Args:
        scenario: N, M, radii (m), horizon and containment time (s), physics. Defaults to the paper's.
        reward: reward kind and gains; defaults to the shared ``selection`` reward.
        goal: goal-centre trajectory ``t [B] (s) -> [B, 2] (m)``; static at the origin if None.
        seed: seed of the simulator's generator; ``None`` means 0, as in ``ShepherdSim``, so
            that an unseeded env is still reproducible.
        render_mode: ``None`` or ``"rgb_array"``.

    ``reset(options=...)`` accepts ``"init_herder_pos"`` ``[N, 2]`` and ``"init_target_pos"`` ``[M, 2]``
    (m), the same keys as the TorchRL env's reset input; other keys are ignored. For the ``driving``
    reward, set :attr:`selected` (``[N]`` target index per herder, ``-1`` for none) before ``step``; as in
    the TorchRL env, ``None`` or ``-1`` means target 0.
    """

    metadata = {"name": "shepherd_v0", "render_modes": ["rgb_array"]}

    def __init__(self, scenario: ScenarioParams | None = None, reward: RewardParams | None = None,
                 goal: Callable[[Tensor], Tensor] | None = None, seed: int | None = None,
                 render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.scenario = scenario if scenario is not None else ScenarioParams()
        self.reward_params = reward if reward is not None else RewardParams()
        if self.reward_params.kind not in ("driving", "selection"):
            raise ValueError(f"unknown reward kind {self.reward_params.kind!r}")
        self.render_mode = render_mode
        self.sim = ShepherdSim(self.scenario, 1, goal=goal, device="cpu", seed=seed)
        n, m = self.scenario.n_herders, self.scenario.n_targets
        self._perm = observation_permutation(n)
        self.possible_agents: list[AgentID] = [f"herder_{j}" for j in range(n)]
        self._index = {a: j for j, a in enumerate(self.possible_agents)}
        # Empty until reset(): stepping an env that was never reset is an error, not an episode.
        self.agents: list[AgentID] = []
        obs_dim = 2 * (n + m)
        v_h = float(self.scenario.physics.v_h)
        # One space object per agent, built once: the API requires observation_space(a) to return
        # the same object every call so that seeding a space sticks.
        self.observation_spaces = {a: spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
                                   for a in self.possible_agents}
        self.action_spaces = {a: spaces.Box(-v_h, v_h, (2,), np.float32) for a in self.possible_agents}
        self.state_space = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.selected: np.ndarray | None = None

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
        self.agents = list(self.possible_agents)
        return self._observations(self.agents), self._infos(self.agents)

    def step(self, actions: dict[AgentID, np.ndarray]) -> tuple[
            dict[AgentID, np.ndarray], dict[AgentID, float], dict[AgentID, bool], dict[AgentID, bool],
            dict[AgentID, dict[str, Any]]]:
        """Advance by one ``dt`` (s) with each herder's requested velocity (m/s, clipped to ``v_h``).

        A live agent missing from ``actions`` stands still (zero velocity).
        """
        if not self.agents:
            raise RuntimeError("step() called with no live agents: call reset() first "
                               "(the episode has not started or has already ended)")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions given for agents that are not live: {sorted(unknown)}")
        u = np.zeros((self.scenario.n_herders, 2), dtype=np.float32)
        for j, agent in enumerate(self.possible_agents):
            if agent in actions:
                a = np.asarray(actions[agent], dtype=np.float32)
                if a.shape != (2,):
                    raise ValueError(f"action of {agent} must have shape (2,), got {a.shape}")
                u[j] = a
        self.sim.step(torch.from_numpy(u).unsqueeze(0))

        live = self.agents
        reward = self._reward()
        terminated = bool(self.sim.terminated[0])
        truncated = bool(self.sim.truncated[0])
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
            from shepherd.envs.render import render_frame
        except ImportError as err:
            raise ImportError("ShepherdParallelEnv.render() needs shepherd.envs.render.render_frame, "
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

    def _relative(self) -> tuple[Tensor, Tensor]:
        center = self.sim.goal_center().unsqueeze(-2)
        return self.sim.herders - center, self.sim.targets - center

    def _observations(self, agents: list[AgentID]) -> dict[AgentID, np.ndarray]:
        h_rel, t_rel = self._relative()
        obs = herder_observations(h_rel, t_rel, self._perm)[0].numpy()
        # Copies, so that a caller keeping an observation does not see later steps change it.
        return {a: obs[self._index[a]].astype(np.float32, copy=True) for a in agents}

    def _infos(self, agents: list[AgentID]) -> dict[AgentID, dict[str, Any]]:
        chi = float(self.sim.chi()[0])
        time = float(self.sim.time[0])
        return {a: {"chi": chi, "time": time} for a in agents}

    def _reward(self) -> np.ndarray:
        """Per-herder reward ``[N]``, computed exactly as the TorchRL env does."""
        selected = None
        if self.selected is not None:
            selected = torch.as_tensor(np.asarray(self.selected), dtype=torch.long).reshape(1, -1)
        return herder_rewards(self.sim, self.reward_params, selected)[0].numpy()
