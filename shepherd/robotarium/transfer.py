"""One Robotarium transfer run: the shipped hierarchy herding GRITSBot targets in the
Robotarium's own simulator (paper, "Experimental validation").

Every simulator step (``time_step`` = 0.033 s):

1. the simulator's poses are read (``get_poses``);
2. the targets' velocity state integrates the scaled Langevin model (:class:`TargetDynamics`),
   and that velocity is what each target robot is commanded;
3. the positions are scaled into the policy's frame (:class:`~shepherd.robotarium.setup.FrameScaling`)
   and the controller picks a target and a velocity per herder (:class:`PolicyFrameController`);
   the velocities are scaled back;
4. every robot's single-integrator velocity goes through the simulator's barrier certificate and
   unicycle map (:func:`~shepherd.robotarium.simulator.safety_pipeline`) and is applied
   (``set_velocities``, ``step``).

The run lasts ``horizon`` seconds; t* is the project's settling time
(:func:`shepherd.metrics.episode_metrics`: chi >= chi* over ``[t*, min(t* + Delta t_c, t_h)]``).
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from shepherd.controllers import Controller, make_controller
from shepherd.envs.levels import get_level
from shepherd.metrics import cooperation_series, episode_metrics
from shepherd.physics.dynamics import PhysicsParams, herder_target_repulsion
from shepherd.physics.goal import fraction_inside
from shepherd.physics.simulator import ShepherdSim
from shepherd.robotarium.setup import ARENA, ROBOT_DIAMETER, TransferParams, check_layout, start_layout
from shepherd.robotarium.simulator import (Limits, count_violations, load_rps, make_robotarium, safety_pipeline,
                                           simulator_errors)


# m/s, 5% of the top speed (the QP is solved to about 1e-3 m/s): a certified velocity this far from
# the one asked for counts as the barrier acting
BARRIER_TOLERANCE = 0.01


class TargetDynamics:
    """The targets' velocity state ``[M, 2]`` (m/s, robot frame) under eq. target_dyn with the
    herder repulsion of eq. 3 (:func:`shepherd.physics.dynamics.herder_target_repulsion`).

    Each step integrates ``dv = (-zeta v + F) dt + sigma dW`` exactly for the force ``F`` held over
    the step: ``v' = a v + (1 - a) F / zeta + sigma sqrt((1 - a^2) / (2 zeta)) xi``, ``a = exp(-zeta dt)``.
    At the paper's zeta = 60 and the simulator's dt = 0.033 s, ``zeta dt`` = 1.98: the project's
    explicit Euler step multiplies the velocity by ``1 - zeta dt`` = -0.98 each step, an
    oscillation that barely decays, where the model relaxes within one step.
    """

    def __init__(self, zeta: float, sigma: float, beta: float, n_targets: int, seed: int = 0):
        self.zeta, self.sigma = float(zeta), float(sigma)
        self.physics = PhysicsParams(beta=float(beta), zeta=float(zeta), sigma=float(sigma), alpha=0.0,
                                     force_cap=math.inf)
        self.velocity = np.zeros((n_targets, 2))
        self.generator = torch.Generator().manual_seed(int(seed))

    def force(self, targets: np.ndarray, herders: np.ndarray) -> np.ndarray:
        """Eq. 3 on robot positions ``[M, 2]``, ``[N, 2]`` (m): ``[M, 2]`` (m/s^2)."""
        t = torch.as_tensor(targets, dtype=torch.float64)[None]
        h = torch.as_tensor(herders, dtype=torch.float64)[None]
        return herder_target_repulsion(t, h, self.physics)[0].numpy()

    def step(self, targets: np.ndarray, herders: np.ndarray, dt: float) -> np.ndarray:
        """Advance the velocity state by ``dt`` (s) and return it ``[M, 2]`` (m/s)."""
        a = math.exp(-self.zeta * dt)
        v = a * self.velocity + (1.0 - a) / self.zeta * self.force(targets, herders)
        if self.sigma > 0:
            xi = torch.randn(self.velocity.shape, generator=self.generator, dtype=torch.float64).numpy()
            v = v + self.sigma * math.sqrt((1.0 - a * a) / (2.0 * self.zeta)) * xi
        self.velocity = v
        return v.copy()


class PolicyFrameController:
    """A registered controller (default ``mappo``, the shipped hierarchy) acting on robot positions.

    The level's evaluation task (``level=selection``, what ``evaluate.py`` runs the hierarchy on)
    builds the observations from a one-environment :class:`ShepherdSim` in the policy frame whose
    state is set to the scaled robot positions at every step (it is never stepped); the
    controller's :meth:`~shepherd.controllers.Controller.act` then gets them in the dict the
    evaluator passes, so the hierarchy runs exactly as in ``evaluate.py``.
    """

    def __init__(self, p: TransferParams, level: str = "selection"):
        self.params, self.scaling = p, p.scaling
        self.scenario = p.scenario()
        cfg: dict[str, Any] = {"name": p.controller}
        if p.checkpoint is not None:
            cfg["checkpoint"] = p.checkpoint
        self.controller: Controller = make_controller(cfg, self.scenario)
        self.task = get_level(level).eval_task(self.scenario)
        self.sim = ShepherdSim(self.scenario, 1)
        self.controller.reset(None)

    @torch.no_grad()
    def __call__(self, herders: np.ndarray, targets: np.ndarray, target_velocities: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Robot positions ``[N, 2]``, ``[M, 2]`` (m, goal at the origin) and the targets' velocity state
        ``[M, 2]`` (m/s, robot frame; read by controllers that see velocities, as the default's driver)
        -> (velocities ``[N, 2]`` (m/s, robot frame), selected target ``[N]``)."""
        s = self.scaling
        h = torch.as_tensor(s.to_policy(herders), dtype=torch.float32)[None]
        t = torch.as_tensor(s.to_policy(targets), dtype=torch.float32)[None]
        self.sim.reset(None, herders=h, targets=t)
        center = self.sim.center
        obs = {("herders", k): v for k, v in self.task.observations(self.sim).items()}
        obs["target_vel"] = torch.as_tensor(s.velocity_to_policy(target_velocities), dtype=torch.float32)[None]
        u, selected = self.controller.act(self.sim.herders - center.unsqueeze(-2),
                                          self.sim.targets - center.unsqueeze(-2), center, obs)
        return s.velocity_to_robot(u[0].double().numpy()), selected[0].numpy().copy()


@dataclass
class RunResult:
    """One run: its metrics (JSON-ready) and its recorded series (numpy)."""

    seed: int
    metrics: dict[str, Any]
    series: dict[str, np.ndarray] = field(repr=False)
    simulator_report: str = ""


def run_transfer(p: TransferParams, seed: int, *, progress: bool = False) -> RunResult:
    """Run the transfer from start layout ``seed`` for ``p.horizon`` seconds (module docstring)."""
    rps = load_rps()
    n, m = p.n_herders, p.n_targets
    poses0 = start_layout(p, seed)
    check_layout(poses0, n)
    policy = PolicyFrameController(p)
    targets = TargetDynamics(p.targets.zeta, p.targets.sigma, p.targets.beta, m, seed)
    robotarium = make_robotarium(rps, poses0)
    certify = safety_pipeline(rps, robotarium, p.barrier)
    limits = Limits.of(robotarium)
    dt = float(robotarium.time_step)
    steps = round(p.horizon / dt)
    ids = np.arange(n + m)

    poses = np.zeros((steps + 1, 3, n + m))
    selected = np.zeros((steps, n), dtype=np.int64)
    nominal = np.zeros((steps, 2, n + m))  # single-integrator velocities asked for (m/s)
    commands = np.zeros((steps, 2, n + m))  # certified unicycle commands (v m/s, w rad/s)
    limited = np.zeros(steps, dtype=bool)
    barrier_active = np.zeros(steps, dtype=bool)
    own = {"boundary": 0, "collision": 0, "actuator": 0}
    start = time.perf_counter()
    for k in tqdm(range(steps), desc=f"seed {seed}", unit="step", disable=not progress, leave=False,
                  mininterval=0.5):
        x = np.array(robotarium.get_poses(), dtype=np.float64)
        poses[k] = x
        # the velocity state that moved the targets over the last step (zeta = 60 relaxes it within a step)
        u, selected[k] = policy(x[:2, :n].T, x[:2, n:].T, targets.velocity)
        v = targets.step(x[:2, n:].T, x[:2, :n].T, dt)
        nominal[k] = np.concatenate([u, v]).T
        dxu, safe, limited[k] = certify(nominal[k], x)
        asked = limits.saturate(nominal[k])
        barrier_active[k] = bool((np.abs(safe - asked) > BARRIER_TOLERANCE).any())
        commands[k] = dxu
        for key, count in count_violations(x, dxu, limits, ARENA, ROBOT_DIAMETER).items():
            own[key] += count
        robotarium.set_velocities(ids, dxu.copy())
        robotarium.step()
    poses[steps] = robotarium.get_poses()
    wall = time.perf_counter() - start
    report = io.StringIO()
    with contextlib.redirect_stdout(report):
        robotarium.call_at_scripts_end()
    metrics = run_metrics(p, poses, selected, commands, limits, dt)
    metrics.update(seed=int(seed), wall_time_s=wall, steps=steps, dt=dt,
                   real_time_factor=steps * dt / wall if wall > 0 else None,
                   violations=own, simulator_violations=simulator_errors(robotarium),
                   wheel_scaled_steps=int(limited.sum()), barrier_active_steps=int(barrier_active.sum()))
    series = {"poses": poses.astype(np.float32), "selected": selected, "nominal": nominal.astype(np.float32),
              "commands": commands.astype(np.float32), "dt": np.asarray(dt), "goal_radius": np.asarray(p.goal_radius),
              "n_herders": np.asarray(n)}
    return RunResult(int(seed), metrics, series, report.getvalue())


def run_metrics(p: TransferParams, poses: np.ndarray, selected: np.ndarray, commands: np.ndarray, limits: Limits,
                dt: float) -> dict[str, Any]:
    """The paper's metrics of one run (robot frame: m, s) and the safety margins it kept."""
    n = p.n_herders
    steps = selected.shape[0]
    xy = torch.as_tensor(poses[:, :2].transpose(0, 2, 1))  # [K+1, R, 2]
    herders, targets = xy[:, :n], xy[:, n:]
    chi = fraction_inside(targets, torch.zeros(xy.shape[0], 2, dtype=xy.dtype), p.goal_radius)
    inside = (chi >= p.scenario().chi_star)[None]
    increments = (herders[1:] - herders[:-1]).norm(dim=-1).mean(dim=-1)[None]
    sel = torch.as_tensor(selected)[None]
    horizon_steps, containment_steps = steps, round(p.containment_time / dt)
    em = episode_metrics(inside, torch.tensor([steps]), dt, containment_steps, horizon_steps, increments.float(),
                         cooperation_series(sel))
    k_star = None if not bool(em["success"][0]) else round(float(em["settling_time"][0]) / dt)
    same = (selected[:, :, None] == selected[:, None, :]) & ~np.eye(n, dtype=bool)
    same_steps = int(same.any(axis=(1, 2)).sum())
    d = np.linalg.norm(poses[:, :2, :, None] - poses[:, :2, None, :], axis=1)  # [K+1, R, R]
    iu = np.triu_indices(poses.shape[2], k=1)
    x_min, x_max, y_min, y_max = ARENA
    clearance = np.minimum.reduce([poses[:, 0] - x_min, x_max - poses[:, 0], poses[:, 1] - y_min,
                                   y_max - poses[:, 1]])
    wheels = np.abs(limits.wheels(commands.transpose(1, 0, 2).reshape(2, -1)))

    def num(key: str) -> float | None:
        v = float(em[key][0])
        return None if math.isnan(v) else v

    return {
        "success": bool(em["success"][0]),
        "settling_time": num("settling_time"),
        "gathering_time": num("gathering_time"),
        "contained_to_end": bool(k_star is not None and bool(inside[0, k_star:].all())),
        "chi_final": float(chi[-1]),
        "final_radii": np.linalg.norm(poses[-1, :2, n:], axis=0).round(4).tolist(),
        "simultaneous_selection_steps": same_steps,
        "simultaneous_selection_time_s": same_steps * dt,
        "cooperation_final": num("cooperation_final"),
        "path_length_final": num("path_length_final"),
        "min_robot_distance": float(d[:, iu[0], iu[1]].min()),
        "min_herder_target_distance": float(d[:, :n, n:].min()),
        "min_boundary_clearance": float(clearance.min()),
        "max_linear_velocity": float(np.abs(commands[:, 0]).max()),
        "max_angular_velocity": float(np.abs(commands[:, 1]).max()),
        "max_wheel_velocity": float(wheels.max()),
        "limits": {"linear": limits.v, "angular": limits.w, "wheel": limits.wheel},
    }
