"""Stateful batched simulator: the physics plus episode bookkeeping, no TorchRL.

Holds the state of ``B`` environments, steps them all at once, and tracks the paper's
episode rules: an episode *terminates* once every target (chi >= chi*) has stayed in the
goal for ``containment_time`` (s), and is *truncated* at ``horizon`` (s). Time is counted in
integer steps so that 10 s at dt = 0.01 is exactly 1000 steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import torch
from torch import Tensor

from shepherd.physics.dynamics import (PERTURBABLE, EnvPhysics, PhysicsParams, clip_control, compiled_dynamics_step,
                                      dynamics_step)
from shepherd.physics.goal import StaticGoal, fraction_inside
from shepherd.physics.initial import gather_targets, uniform_disk
from shepherd.physics.noise import counter_normal
from shepherd.physics.perturbation import Perturbation, draw_physics
from shepherd.physics.vectors import scalar


@dataclass(frozen=True)
class ScenarioParams:
    """Everything about an episode that is not a physical constant."""

    n_herders: int = 2  # N
    n_targets: int = 5  # M
    start_radius: float = 25.0  # rho_0, radius of the disk agents start in (m)
    goal_radius: float = 5.0  # rho_G (m)
    horizon: float = 150.0  # t_h, episode time limit (s)
    containment_time: float = 10.0  # Delta t_c, time all targets must stay inside to terminate (s)
    chi_star: float = 0.99  # fraction of targets that counts as "all inside"
    terminate_on_containment: bool = True  # False: run to the horizon (tracking a moving goal)
    sensed_targets: int = 0  # > 0: topological sensing of that many nearest targets (level=scaling); 0 = all
    physics: PhysicsParams = field(default_factory=PhysicsParams)
    perturbation: Perturbation = field(default_factory=Perturbation)  # per-episode sigma, zeta, beta (off by default)
    group_radius: float = 2.0  # cohesive targets (physics.cohesion) start within this radius of their centre of mass (m)

    @property
    def cohesive(self) -> bool:
        """Targets follow Vaughan et al.'s flock model (``env.targets.model=cohesive``) and start as a group."""
        return self.physics.cohesion is not None

    @property
    def horizon_steps(self) -> int:
        return int(round(self.horizon / self.physics.dt))

    @property
    def containment_steps(self) -> int:
        return int(round(self.containment_time / self.physics.dt))


class ShepherdSim:
    """``B`` shepherding environments advanced in lock-step.

    State tensors (all batched first): ``herders [B, N, 2]``, ``targets [B, M, 2]``,
    ``velocities [B, M, 2]``, ``step_count [B]`` (steps after the last reset), ``streak [B]`` (consecutive
    states with chi >= chi*, including the current one), and ``env_physics`` (per-environment
    sigma, zeta, beta ``[B]``; None while every environment runs the scalar constants).

    Target noise comes from :attr:`generator` (one stream for the batch: training), or, in the
    environments given a key at :meth:`reset` (``noise_keys [B]`` int32, the evaluation protocol), from
    :func:`~shepherd.physics.noise.counter_normal` of ``(key, step_count)``, so that an episode's
    noise does not depend on the batch it runs in.
    """

    def __init__(self, scenario: ScenarioParams, batch_size: int, *, goal: Callable[[Tensor], Tensor] | None = None,
                 device: torch.device | str = "cpu", seed: int | None = None, compile_physics: bool = False):
        self.scenario = scenario
        self.physics = scenario.physics
        self.batch_size = int(batch_size)
        self.device = torch.device(device)
        self.goal = goal if goal is not None else StaticGoal()
        self.generator = torch.Generator(device=self.device)
        self.seed(0 if seed is None else seed)
        b, n, m = self.batch_size, scenario.n_herders, scenario.n_targets
        z = lambda *s: torch.zeros(*s, device=self.device)  # noqa: E731
        self.herders, self.targets, self.velocities = z(b, n, 2), z(b, m, 2), z(b, m, 2)
        self.step_count = torch.zeros(b, dtype=torch.long, device=self.device)
        self.streak = torch.zeros(b, dtype=torch.long, device=self.device)
        self.last_u = z(b, n, 2)
        self.env_physics: EnvPhysics | None = None
        self.noise_keys: Tensor | None = None  # [B] int32 once any environment is reset with a key
        self._noise_block: Tensor | None = None  # counter noise of the next steps, [B, S, M, 2]
        self._noise_used = 0  # steps of the block already consumed
        if scenario.perturbation.active:
            self.env_physics = EnvPhysics.nominal(self.physics, b, self.device)
        self._refresh()
        self._step_fn = dynamics_step
        if compile_physics:
            # dynamic=None: static at first, one dynamic recompile once the evaluator shrinks the batch
            self._step_fn = compiled_dynamics_step(dynamic=None)

    def seed(self, seed: int) -> None:
        self.generator.manual_seed(int(seed))

    # ----------------------------------------------------------------- derived quantities
    @property
    def time(self) -> Tensor:
        """Episode time of each environment (s), ``[B]``."""
        return self.step_count.to(torch.float32) * self.physics.dt

    def goal_center(self) -> Tensor:
        """Goal centre ``[B, 2]`` (m) at the current time (cached per step)."""
        return self.center

    def chi(self) -> Tensor:
        """Fraction of targets inside the goal now, ``[B]`` (cached per step)."""
        return self.chi_now

    def _refresh(self) -> None:
        # a static goal's centre never changes: computed once (keep() indexes it with the rest)
        if not (isinstance(self.goal, StaticGoal) and getattr(self, "_center_of", None) is self.goal
                and self.center.shape[0] == self.batch_size):
            self.center, self._center_of = self.goal(self.time), self.goal
        self.chi_now = fraction_inside(self.targets, self.center, self.scenario.goal_radius)

    @property
    def terminated(self) -> Tensor:
        """All targets have been inside for ``containment_time``, ``[B]`` bool (never, if the
        scenario runs to its horizon)."""
        if not self.scenario.terminate_on_containment:
            return torch.zeros_like(self.streak, dtype=torch.bool)
        return self.streak > self.scenario.containment_steps

    @property
    def truncated(self) -> Tensor:
        return (self.step_count >= self.scenario.horizon_steps) & ~self.terminated

    @property
    def ended(self) -> Tensor:
        """``terminated | truncated``, ``[B]`` bool, without working out ``terminated`` twice."""
        out = self.step_count >= self.scenario.horizon_steps
        return out | (self.streak > self.scenario.containment_steps) if self.scenario.terminate_on_containment else out

    # ----------------------------------------------------------------- transitions
    def reset(self, mask: Tensor | None = None, herders: Tensor | None = None, targets: Tensor | None = None,
              physics: EnvPhysics | None = None, noise_keys: Tensor | None = None) -> None:
        """Reset the environments where ``mask`` ``[B]`` is true (all if None).

        Start positions are drawn area-uniform in the start disk (targets at rest) unless
        ``herders [k, N, 2]`` / ``targets [k, M, 2]`` are given for the ``k`` reset environments.
        Cohesive targets (``scenario.cohesive``) always start as a group: a layout, drawn or given,
        with a target farther than ``group_radius`` from their centre of mass is gathered by
        :func:`~shepherd.physics.initial.gather_targets` (a layout that is already a group is kept).
        ``physics`` (``[k]`` each) sets their sigma, zeta, beta; without it a perturbed scenario
        draws them (after the positions, from the same generator). ``noise_keys`` ``[k]`` (int32):
        these environments' noise is counter-based from now on (:func:`counter_normal`); once
        one environment has a key, every reset must give one.
        """
        if mask is None:
            mask = torch.ones(self.batch_size, dtype=torch.bool, device=self.device)
        k = int(mask.sum())
        if k == 0:
            return
        n, m = self.scenario.n_herders, self.scenario.n_targets
        if herders is None or targets is None:
            pts = uniform_disk((k, n + m), self.scenario.start_radius, generator=self.generator, device=self.device)
            herders = pts[:, :n] if herders is None else herders
            targets = pts[:, n:] if targets is None else targets
        for name, value, count in (("herders", herders, n), ("targets", targets, m)):
            if tuple(value.shape) != (k, count, 2):
                raise ValueError(f"initial {name} must have shape ({k}, {count}, 2), got {tuple(value.shape)}")
        if self.scenario.cohesive:
            targets = gather_targets(targets.to(self.targets), self.scenario.start_radius, self.scenario.group_radius)
        if physics is None and self.scenario.perturbation.active:
            physics, _ = draw_physics(self.physics, self.scenario.perturbation, k, self.generator, self.device)
        if physics is not None:
            if self.env_physics is None:
                self.env_physics = EnvPhysics.nominal(self.physics, self.batch_size, self.device)
            for name in PERTURBABLE:
                value = getattr(physics, name)
                if tuple(value.shape) != (k,):
                    raise ValueError(f"initial {name} must have shape ({k},), got {tuple(value.shape)}")
                getattr(self.env_physics, name)[mask] = value.to(self.herders)
        if noise_keys is not None:
            if tuple(noise_keys.shape) != (k,):
                raise ValueError(f"noise_keys must have shape ({k},), got {tuple(noise_keys.shape)}")
            if self.noise_keys is None:
                self.noise_keys = torch.zeros(self.batch_size, dtype=torch.int32, device=self.device)
            self.noise_keys[mask] = noise_keys.to(self.noise_keys)
            self._noise_block = None  # the reset environments' step counts restart
        elif self.noise_keys is not None:
            raise ValueError("this simulator's noise is counter-based: reset needs noise_keys for the reset environments")
        self.herders[mask] = herders.to(self.herders)
        self.targets[mask] = targets.to(self.targets)
        self.velocities[mask] = 0.0
        self.last_u[mask] = 0.0
        self.step_count[mask] = 0
        self._refresh()
        self.streak[mask] = self._inside_all()[mask].long()

    def step(self, u: Tensor) -> None:
        """Apply herder velocities ``u [B, N, 2]`` (m/s, clipped to v_h) for one step of ``dt``."""
        noise = self._counter_noise() if self.noise_keys is not None else torch.randn(
            self.targets.shape, generator=self.generator, device=self.device)
        self.herders, self.targets, self.velocities = self._step_fn(
            self.herders, self.targets, self.velocities, u, noise, self.physics, self.env_physics)
        self.last_u = clip_control(u, self.physics.v_h)  # what the dynamics applied
        self.step_count += 1
        self._refresh()
        self.streak = (self.streak + 1) * self._inside_all()  # consecutive steps inside; 0 once out

    NOISE_BLOCK = 16  # steps of counter noise drawn in one call: one hash is ~40 small tensor ops

    def _counter_noise(self) -> Tensor:
        """This step's counter-based noise ``[B, M, 2]``, drawn :attr:`NOISE_BLOCK` steps ahead at
        once (every environment advances one step per :meth:`step`, so the block stays aligned
        until a reset, which discards it)."""
        if self._noise_block is None or self._noise_used == self._noise_block.shape[1]:
            ahead = torch.arange(self.NOISE_BLOCK, device=self.device)
            steps = (self.step_count.unsqueeze(-1) + ahead).reshape(-1)
            keys = self.noise_keys.unsqueeze(-1).expand(-1, self.NOISE_BLOCK).reshape(-1)
            m = self.scenario.n_targets
            self._noise_block = counter_normal(keys, steps, (m, 2)).reshape(self.batch_size, self.NOISE_BLOCK, m, 2)
            self._noise_used = 0
        noise = self._noise_block[:, self._noise_used]
        self._noise_used += 1
        return noise

    def keep(self, index: Tensor) -> None:
        """Keep only the environments ``index`` ``[B']`` (long), in that order: the batch shrinks to
        ``B'``. The evaluator drops finished episodes this way."""
        for name in ("herders", "targets", "velocities", "step_count", "streak", "last_u", "center", "chi_now",
                     "noise_keys"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, value[index])
        if self.env_physics is not None:
            self.env_physics = EnvPhysics(*(v[index] for v in self.env_physics))
        if self._noise_block is not None:
            self._noise_block = self._noise_block[index]
        self.batch_size = int(index.shape[0])

    def _inside_all(self) -> Tensor:
        chi = self.chi()
        return chi >= scalar(self.scenario.chi_star, chi)
