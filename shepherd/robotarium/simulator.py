"""The Robotarium's own Python simulator (``rps``, PyPI ``robotarium_python_simulator``, needs
``cvxopt``): loading it, the path from single-integrator velocities to certified unicycle
commands, and its safety checks counted per run.

Velocity path of every step (all robots, herders and targets; ``barrier``). First each robot's
single-integrator velocity is cut to the top speed 0.2 m/s, keeping its direction (the policy's
velocities scaled back reach 1.2 m/s per component; the single-integrator certificate does the
same cut itself, but the unicycle map caps the angular speed of whatever it is given, so an uncut
velocity would come out nearly along the robot's heading). Then:

- ``si`` (default): the simulator's single-integrator barrier certificate with the arena boundary
  (``create_single_integrator_barrier_certificate_with_boundary``, safety radius 0.17 m, speed
  limit 0.2 m/s) on the robots' look-ahead points (``uni_to_si_states``, 0.05 m ahead), then its
  single-integrator-to-unicycle map (``create_si_to_uni_mapping``). This is the order of the
  simulator's examples: the certificate is a QP in the space the velocities are given in.
- ``unicycle``: the map first, then ``create_unicycle_barrier_certificate_with_boundary`` (the
  unicycle commands certified). That certificate maps the command back to the look-ahead point, runs the same
  QP and maps forward again; it differs from ``si`` only where the first map capped the angular
  speed at pi rad/s, so it certifies a slightly different velocity.
- ``robust``: the map, then ``create_unicycle_differential_drive_barrier_certificate_with_boundary``
  (wheel limits and a wheel-speed disturbance of 5 rad/s inside the QP).

After any of them the command is scaled (``v`` and ``w`` together, so the path's curvature is
kept) into the GRITSBot's wheel, linear and angular limits. The simulator means to do this in
``RobotariumABC._threshold`` but discards the result, and ``set_velocities`` clips ``v`` and
``w`` separately, which leaves a fast turning robot's wheels above their limit (the simulator
then counts an "actuator" error).
"""

from __future__ import annotations

import importlib
from types import SimpleNamespace
from collections.abc import Callable

import numpy as np

from shepherd.config import ConfigError

EXTRA = 'pip install -e ".[robotarium]"'


class MissingDependency(ConfigError):
    """The optional simulator (or its QP solver) is not installed; the message names the extra."""


def load_rps() -> SimpleNamespace:
    """The simulator's modules, or :class:`MissingDependency` naming the extra to install."""
    modules = {}
    for name, module in (("cvxopt", "cvxopt"), ("robotarium", "rps.robotarium"),
                         ("transformations", "rps.utilities.transformations"),
                         ("barriers", "rps.utilities.barrier_certificates")):
        try:
            modules[name] = importlib.import_module(module)
        except ImportError as err:
            what = "cvxopt (the QP solver of the Robotarium's barrier certificates)" if name == "cvxopt" else \
                "the Robotarium simulator (module rps, package robotarium_python_simulator)"
            raise MissingDependency(f"{what} is not installed ({err}): allowed after {EXTRA}") from None
    return SimpleNamespace(**modules)


def make_robotarium(rps: SimpleNamespace, poses: np.ndarray):
    """A headless simulator at ``poses`` ``[3, K]`` whose boundary/collision/actuator counts are this
    run's own. (``RobotariumABC._validate(self, errors={})`` keeps its counts in its default
    argument, one dict shared by every simulator of the process, so a second run would report
    the first one's errors too; the checks themselves are the simulator's.)"""

    class PerRunRobotarium(rps.robotarium.Robotarium):
        def _validate(self, errors=None):
            return super()._validate(self._errors if errors is None else errors)

    return PerRunRobotarium(number_of_robots=int(poses.shape[1]), show_figure=False,
                            initial_conditions=np.array(poses, dtype=np.float64), sim_in_real_time=False)


def safety_pipeline(rps: SimpleNamespace, robotarium, barrier: str = "si"
                    ) -> Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, bool]]:
    """``certify(dxi [2, K], poses [3, K]) -> (dxu [2, K], safe [2, K], limited)``: single-integrator
    velocities (m/s) to unicycle commands ``(v, w)`` through the simulator's barrier certificate and
    map (module docstring). ``safe``: the certificate's single-integrator velocities of the
    look-ahead points (m/s); ``limited``: the wheel/speed scaling changed some robot's command."""
    t, b = rps.transformations, rps.barriers
    si_to_uni, uni_to_si_states = t.create_si_to_uni_mapping()
    uni_to_si = t.create_uni_to_si_dynamics()
    if barrier == "si":
        cert = b.create_single_integrator_barrier_certificate_with_boundary()
    elif barrier == "unicycle":
        cert = b.create_unicycle_barrier_certificate_with_boundary()
    elif barrier == "robust":
        cert = b.create_unicycle_differential_drive_barrier_certificate_with_boundary()
    else:
        raise ConfigError(f"--barrier={barrier!r} is unknown: allowed 'si', 'unicycle' or 'robust'")
    limits = Limits.of(robotarium)

    def certify(dxi: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        dxi = limits.saturate(np.array(dxi, dtype=np.float64))  # a copy: the certificates write into their input
        if barrier == "si":
            safe = np.asarray(cert(dxi, uni_to_si_states(poses)), dtype=np.float64)
            dxu = si_to_uni(safe, poses)
        else:
            dxu = np.asarray(cert(si_to_uni(dxi, poses), poses), dtype=np.float64)
            safe = uni_to_si(dxu, poses)
        dxu, limited = limits.apply(dxu)
        return dxu, safe, limited

    return certify


class Limits:
    """The GRITSBot's limits as the simulator states them: ``max_linear_velocity`` (m/s),
    ``max_angular_velocity`` (rad/s), ``max_wheel_velocity`` (rad/s), ``wheel_radius`` and
    ``base_length`` (m)."""

    SLACK = 1e-9  # commands are scaled to the limits less this fraction, so rounding never crosses them

    def __init__(self, v: float, w: float, wheel: float, radius: float, base: float):
        self.v, self.w, self.wheel, self.radius, self.base = v, w, wheel, radius, base

    @classmethod
    def of(cls, robotarium) -> Limits:
        r = robotarium
        return cls(r.max_linear_velocity, r.max_angular_velocity, r.max_wheel_velocity, r.wheel_radius, r.base_length)

    def saturate(self, dxi: np.ndarray) -> np.ndarray:
        """Single-integrator velocities ``[2, K]`` (m/s) with each robot's speed cut to ``v``, direction kept."""
        speed = np.linalg.norm(dxi, axis=0)
        return dxi * np.minimum(1.0, self.v / np.maximum(speed, 1e-12))

    def wheels(self, dxu: np.ndarray) -> np.ndarray:
        """Wheel speeds ``[2, K]`` (rad/s) of unicycle commands ``[2, K]`` (the simulator's ``_uni_to_diff``)."""
        v, w = dxu[0], dxu[1]
        return np.vstack([(2 * v - self.base * w) / (2 * self.radius), (2 * v + self.base * w) / (2 * self.radius)])

    def apply(self, dxu: np.ndarray) -> tuple[np.ndarray, bool]:
        """Scale each robot's ``(v, w)`` by one factor into every limit; returns it and whether any changed."""
        tight = 1.0 - self.SLACK
        peak = np.maximum.reduce([np.abs(dxu[0]) / (self.v * tight), np.abs(dxu[1]) / (self.w * tight),
                                  np.abs(self.wheels(dxu)).max(axis=0) / (self.wheel * tight)])
        factor = 1.0 / np.maximum(peak, 1.0)
        return dxu * factor, bool((factor < 1.0).any())


def count_violations(poses: np.ndarray, dxu: np.ndarray, limits: Limits, arena: tuple[float, float, float, float],
                     diameter: float) -> dict[str, int]:
    """The simulator's three checks (``RobotariumABC._validate``), counted the same way, for one
    step's ``poses`` ``[3, K]`` and commands ``dxu`` ``[2, K]``: ``boundary`` (robots outside the
    arena), ``collision`` (pairs with centres at most ``diameter`` apart), ``actuator`` (1 if a wheel
    speed exceeds the limit)."""
    x_min, x_max, y_min, y_max = arena
    x, y = poses[0], poses[1]
    boundary = int(((x < x_min) | (x > x_max) | (y < y_min) | (y > y_max)).sum())
    d = np.linalg.norm(poses[:2, :, None] - poses[:2, None, :], axis=0)
    iu = np.triu_indices(poses.shape[1], k=1)
    collision = int((d[iu] <= diameter).sum())
    actuator = int(np.any(np.abs(limits.wheels(dxu)) > limits.wheel))
    return {"boundary": boundary, "collision": collision, "actuator": actuator}


def simulator_errors(robotarium) -> dict[str, int]:
    """The counts the simulator collected (``boundary``, ``collision``, ``actuator``; 0 where none)."""
    e = robotarium._errors
    return {k: int(e.get(k, 0)) for k in ("boundary", "collision", "actuator")}
