"""What a task is: one level's rules over a :class:`~shepherd.physics.simulator.ShepherdSim`,
in the manner of a VMAS scenario. A task says what each herder observes, what its action
means, what it is rewarded and what one environment step does; it holds no batch of its own
(the simulator does) and imports no RL library, so the TorchRL env, the PettingZoo adapter and
the deployed hierarchy all run the same definition.

:class:`HerdingTask` is the plain problem of the paper: every herder observes all positions and
acts with a velocity. It is the ``driving`` level at N = M = 1 and the task every controller is
evaluated on.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor

from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.tasks.rewards import RewardParams, herder_rewards


def observation_permutation(n: int, device: torch.device | str = "cpu") -> Tensor:
    """``[N, N]`` index rows: row j lists herder j first, then the others in increasing order."""
    return torch.tensor([[j] + [i for i in range(n) if i != j] for j in range(n)], device=device)


def herder_observations(herders_rel: Tensor, targets_rel: Tensor, perm: Tensor) -> Tensor:
    """Per-herder observation ``[B, N, 2(N+M)]`` from goal-relative positions ``[B, N, 2]``, ``[B, M, 2]``:
    herder j sees ``[H_j, H_others..., T_1..T_M]`` (m)."""
    b, n, _ = herders_rel.shape
    own_first = herders_rel[:, perm].reshape(b, n, -1)
    return torch.cat([own_first, targets_rel.reshape(b, 1, -1).expand(b, n, -1)], dim=-1)


def goal_frame(sim: ShepherdSim) -> tuple[Tensor, Tensor]:
    """Herder and target positions relative to the goal centre, ``[B, N, 2]`` and ``[B, M, 2]`` (m)."""
    center = sim.goal_center().unsqueeze(-2)
    return sim.herders - center, sim.targets - center


class Task:
    """Base class and contract of a task.

    Attributes:
        name: the level's name in ``conf/level`` (``driving``, ``herd_driving``, ``selection``).
        action_kind: ``"velocity"``: ``[B, N, 2]`` float (m/s, bounded to ``[-v_H, v_H]``), or
            ``"target"``: ``[B, N]`` long, the index of the target each herder pursues.
        observation_dim: ``D`` of :meth:`observe`'s ``[B, N, D]``.
    """

    name: ClassVar[str] = "task"
    action_kind: ClassVar[str] = "velocity"

    def __init__(self, scenario: ScenarioParams, reward: RewardParams | None = None):
        self.scenario = scenario
        self.reward_params = reward if reward is not None else RewardParams()
        self.observation_dim = 2 * (scenario.n_herders + scenario.n_targets)

    @property
    def n_actions(self) -> int:
        """Number of discrete choices of a ``"target"`` action (M); 2 velocity components otherwise."""
        return self.scenario.n_targets if self.action_kind == "target" else 2

    def to(self, device: torch.device | str) -> "Task":
        """Move whatever tensors or networks the task holds."""
        return self

    def reset(self, sim: ShepherdSim, mask: Tensor) -> None:
        """Called after ``sim.reset(mask)``: reset the task's own per-environment state there."""

    def keep(self, index: Tensor) -> None:
        """Called with ``sim.keep(index)``: keep the task's per-environment state only for ``index``."""

    def observe(self, sim: ShepherdSim) -> Tensor:
        """``[B, N, D]`` per-herder observation of the current state."""
        raise NotImplementedError

    def extra_keys(self) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
        """The keys :meth:`observations` returns beside ``observation``: per-herder shape and dtype."""
        return {}

    def observations(self, sim: ShepherdSim) -> dict[str, Tensor]:
        """Every per-herder key ``[B, N, ...]`` of the ``herders`` group: ``observation`` and, for a
        task that has them, more (which global target each sensed slot is, under topological
        sensing). Override it to compute them in one pass."""
        return {"observation": self.observe(sim)}

    def step(self, sim: ShepherdSim, action: Tensor, selected: Tensor | None = None
             ) -> tuple[Tensor, Tensor, Tensor]:
        """Advance ``sim`` by one environment step. Returns ``(reward [B, N], terminated [B],
        truncated [B])``. ``selected [B, N]`` (optional): the target each herder drives, for a
        driving reward."""
        raise NotImplementedError

    def advance(self, sim: ShepherdSim, action: Tensor, selected: Tensor | None = None) -> None:
        """:meth:`step` without the reward: what the evaluator calls (no reward is read there)."""
        self.step(sim, action, selected)


class HerdingTask(Task):
    """Every herder observes all positions and acts with a velocity; one step is one ``dt``."""

    name = "driving"
    action_kind = "velocity"

    def __init__(self, scenario: ScenarioParams, reward: RewardParams | None = None):
        super().__init__(scenario, reward)
        self._perm = observation_permutation(scenario.n_herders)

    def to(self, device: torch.device | str) -> "HerdingTask":
        self._perm = self._perm.to(device)
        return self

    def observe(self, sim: ShepherdSim) -> Tensor:
        h_rel, t_rel = goal_frame(sim)
        return herder_observations(h_rel, t_rel, self._perm)

    def step(self, sim: ShepherdSim, action: Tensor, selected: Tensor | None = None
             ) -> tuple[Tensor, Tensor, Tensor]:
        sim.step(action)
        return herder_rewards(sim, self.reward_params, selected), sim.terminated, sim.truncated

    def advance(self, sim: ShepherdSim, action: Tensor, selected: Tensor | None = None) -> None:
        if type(self).step is HerdingTask.step:  # a subclass that redefines a step keeps its own
            sim.step(action)
        else:
            self.step(sim, action, selected)
