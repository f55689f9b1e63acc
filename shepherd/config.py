"""Structured config schemas of ``train.py`` and ``evaluate.py`` and their validation.

Hydra checks types and unknown keys against these dataclasses when it composes a config
(:func:`shepherd.experiment.hydra_setup.register_configs` stores them, with every algorithm's
and controller's schema); :func:`validate_scenario` then checks ranges and raises
:class:`ConfigError` naming the key, the value and the allowed range, before anything is built.

Defaults have one home each: the physics constants are :class:`PhysicsParams`' and the episode
rules :class:`ScenarioParams`', from which :class:`PhysicsConfig`, :class:`LevelConfig` and
:class:`EnvConfig` are derived; each algorithm's and controller's are its own dataclass's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, make_dataclass
from typing import Any, Optional

import torch
from omegaconf import DictConfig, OmegaConf

from shepherd.physics.dynamics import CONTACT_LAWS, PERTURBABLE, Cohesion, PhysicsParams
from shepherd.physics.perturbation import Perturbation
from shepherd.physics.goal import GOAL_TRAJECTORIES, LinearGoal, SigmoidGoal, StaticGoal, TrackingGoal
from shepherd.physics.simulator import ScenarioParams


class ConfigError(ValueError):
    """A configuration value is out of range; the message names the key and the allowed range."""


_TYPES = {"int": int, "float": float, "bool": bool, "str": str}


def _derived(name: str, source: type, keep: tuple[str, ...] | None = None, extra: list | None = None,
             doc: str = "") -> type:
    """A mutable dataclass whose fields (name, type, default) are ``source``'s (those in ``keep``)."""
    spec = [(f.name, _TYPES.get(f.type, f.type), field(default=f.default)) for f in fields(source)
            if keep is None or f.name in keep]
    cls = make_dataclass(name, spec + (extra or []))
    cls.__doc__, cls.__module__ = doc, __name__
    return cls


PhysicsConfig = _derived("PhysicsConfig", PhysicsParams, tuple(f.name for f in fields(PhysicsParams) if f.name != "cohesion"),
                         doc="Model constants (paper Table A1), the fields of :class:`PhysicsParams` (the flock "
                             "term's are ``env.targets``'). Units: m, s.")
_SCENARIO = ScenarioParams()
TARGET_MODELS = ("langevin", "cohesive")  # env.targets.model: the paper's targets, or with Vaughan et al.'s flock term
TargetsConfig = _derived(
    "TargetsConfig", Cohesion,
    extra=[("model", str, field(default="langevin")),
           ("group_radius", float, field(default=_SCENARIO.group_radius))],
    doc="The target model: ``model`` langevin (the paper's, eq. 1) or cohesive (Vaughan et al.'s flock term "
        "added, constants of :class:`shepherd.physics.dynamics.Cohesion`; cohesive targets start within "
        "``group_radius`` of their centre of mass). docs/cohesive.md.")
LevelConfig = _derived(
    "LevelConfig", ScenarioParams,
    ("n_herders", "n_targets", "horizon", "containment_time", "chi_star", "terminate_on_containment",
     "sensed_targets"),
    extra=[("name", str, field(default="selection")),
           ("target_success", float, field(default=0.99)),  # training: the validation success bar
           ("stop_on_target", bool, field(default=True))],  # training: stop once the full validation meets the bar
    doc="Which task: a level ``name`` (``shepherd.envs.LEVELS``), number of agents and episode rules "
        "(:class:`ScenarioParams`), and the training success bar.")


@dataclass
class GoalConfig:
    """Goal disk: radius rho_G (m) and the trajectory of its centre."""

    radius: float = _SCENARIO.goal_radius
    trajectory: str = "static"  # static | linear | sigmoid | tracking
    center: list[float] = field(default_factory=lambda: [0.0, 0.0])
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])  # linear (m/s)
    start: list[float] = field(default_factory=lambda: [-15.0, -15.0])  # sigmoid (m)
    end: list[float] = field(default_factory=lambda: [15.0, 15.0])  # sigmoid (m)
    duration: float = 150.0  # sigmoid (s)
    steepness: float = 10.0  # sigmoid, tracking
    corner: float = 14.0  # tracking: the path runs from (-corner, -corner) to (corner, corner) (m)
    speed: float = 0.24  # tracking: along the path (m/s); the paper's 1:50 of v_H = 12 m/s


@dataclass
class PerturbationConfig:
    """Per-episode draws of sigma, zeta, beta (:class:`shepherd.physics.Perturbation`; ``env=robust``)."""

    scale: float = Perturbation.scale  # standard deviation / nominal; 0 = nominal physics (paper: 0.2)
    floor: float = Perturbation.floor  # draws below floor * nominal are raised to it
    params: list[str] = field(default_factory=lambda: list(PERTURBABLE))


@dataclass
class EnvConfig:
    """Physics, goal and start geometry shared by all levels."""

    start_radius: float = _SCENARIO.start_radius
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    goal: GoalConfig = field(default_factory=GoalConfig)
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    compile: bool = False


@dataclass
class EvaluateConfig:
    """Top-level schema of ``evaluate.py``."""

    level: LevelConfig = field(default_factory=LevelConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    controller: Any = None  # a controller schema node (controller=<name>), see shepherd.controllers
    episodes: int = 1000
    seed: int = 0
    batch_size: Optional[int] = None  # environments per batch; None = all episodes at once (split over the workers)
    workers: Optional[int] = None  # processes the batches run in, one thread each; None = one per CPU core
    baseline: Any = None  # composed like controller (default p2p); a name; or null for no comparison
    compare: Optional[list[str]] = None
    save_trajectories: bool = False
    diagnostics: bool = False  # also count jumps by contact kind and the targets' exits from the goal (episodes.csv)
    video: bool = True
    plots: bool = True
    progress: bool = True
    device: str = "cpu"


@dataclass
class ValidationConfig:
    """Validation during training on the paper's protocol (validation physics)."""

    episodes: int = 200
    final_episodes: int = 1000
    every_frames: Optional[int] = None  # None: the algorithm's validate_every_frames (PPO 262,144, others 1e6)
    target_success: float = 0.99
    stop_on_target: bool = True
    seed: int = 1000  # not 0: keep the episodes used to pick the policy apart from evaluate.py's default seed
    batch_size: Optional[int] = None
    workers: Optional[int] = None  # forked single-thread processes the validation runs in; None = one per CPU core
    at_start: bool = False  # also validate the starting policy (a warm start's baseline row)


@dataclass
class TrainConfig:
    """Top-level schema of ``train.py``; ``algo`` is an algorithm's schema node (algo=<name>)."""

    level: LevelConfig = field(default_factory=LevelConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    eval_env: EnvConfig = field(default_factory=EnvConfig)
    algo: Any = None  # shepherd.algorithms: the config dataclass of the chosen algorithm
    logger: Any = None
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    seed: int = 0
    device: str = "cpu"
    resume: Optional[str] = None
    progress: bool = True
    checkpoint_every_s: float = 60.0
    time_budget_s: Optional[float] = None  # stop after this much training time (s); None = total_frames only


def _opt(node: Any, key: str, default: Any) -> Any:
    """``node.key`` for a dataclass or a (struct or plain) DictConfig; ``default`` where it is absent."""
    value = getattr(node, key, default)
    return default if value is None else value


def _check(ok: bool, key: str, value: Any, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"{key}={value!r} is out of range: allowed {allowed}")


def validate_scenario(level: LevelConfig | DictConfig, env: EnvConfig | DictConfig, env_key: str = "env") -> None:
    """Raise :class:`ConfigError` for any out-of-range value in ``level`` and ``env``; ``env_key`` is
    the config key of ``env`` in the messages (``eval_env``: ``train.py``'s validation physics)."""
    p, g, e = env.physics, env.goal, env_key
    _check(level.n_herders >= 1, "level.n_herders", level.n_herders, "an integer >= 1")
    _check(level.n_targets >= 1, "level.n_targets", level.n_targets, "an integer >= 1")
    _check(level.horizon > 0, "level.horizon", level.horizon, "> 0 (s)")
    _check(level.containment_time >= 0, "level.containment_time", level.containment_time, ">= 0 (s)")
    _check(0 < level.chi_star <= 1, "level.chi_star", level.chi_star, "in (0, 1]")
    sensed = int(_opt(level, "sensed_targets", 0))
    _check(sensed >= 0, "level.sensed_targets", sensed, "an integer >= 0 (0: every target is observed)")
    if sensed:
        _check(level.n_targets >= sensed, "level.n_targets", level.n_targets,
               f">= level.sensed_targets = {sensed} (topological sensing of the {sensed} nearest targets)")
        _check(level.n_herders >= 2, "level.n_herders", level.n_herders,
               "an integer >= 2 (topological sensing: each herder sees its nearest other herder)")
    _check(p.dt > 0 and math.isfinite(p.dt), f"{e}.physics.dt", p.dt, "a finite value > 0 (s)")
    _check(p.dt <= level.horizon, f"{e}.physics.dt", p.dt, f"<= level.horizon = {level.horizon} (s)")
    for key in ("sigma", "beta", "alpha"):
        _check(getattr(p, key) >= 0, f"{e}.physics.{key}", getattr(p, key), ">= 0")
    _check(p.zeta >= 0, f"{e}.physics.zeta", p.zeta, ">= 0 (1/s)")
    _check(p.zeta * p.dt < 2, f"{e}.physics.zeta", p.zeta, f"< 2/dt = {2 / p.dt:g} (Euler stability)")
    _check(p.r_c >= 0, f"{e}.physics.r_c", p.r_c, ">= 0 (m)")
    _check(p.v_h > 0, f"{e}.physics.v_h", p.v_h, "> 0 (m/s)")
    _check(p.force_cap > 0, f"{e}.physics.force_cap", p.force_cap, "> 0 (m/s^2; use .inf to disable the cap)")
    contact = _opt(p, "contact", "force_cap")
    _check(contact in CONTACT_LAWS, f"{e}.physics.contact", contact, f"one of {list(CONTACT_LAWS)}")
    kernel_cap = _opt(p, "kernel_cap", 1000.0)
    _check(kernel_cap > 0, f"{e}.physics.kernel_cap", kernel_cap, "> 0 (1/m^3; use .inf to disable the cap)")
    _check(0 < p.min_distance < 1, f"{e}.physics.min_distance", p.min_distance, "in (0, 1) (m)")
    _check(env.start_radius > 0, f"{e}.start_radius", env.start_radius, "> 0 (m)")
    _check(0 < g.radius < env.start_radius, f"{e}.goal.radius", g.radius,
           f"in (0, {e}.start_radius = {env.start_radius}) (m)")
    _check(g.trajectory in GOAL_TRAJECTORIES, f"{e}.goal.trajectory", g.trajectory,
           f"one of {sorted(GOAL_TRAJECTORIES)}")
    for key in ("center", "velocity", "start", "end"):
        _check(len(getattr(g, key)) == 2, f"{e}.goal.{key}", list(getattr(g, key)), "a list of 2 numbers (x, y)")
    _check(g.duration > 0, f"{e}.goal.duration", g.duration, "> 0 (s)")
    if g.trajectory == "tracking":
        _check(g.corner > 0, f"{e}.goal.corner", g.corner, "> 0 (m)")
        _check(g.speed > 0 and math.isfinite(g.speed), f"{e}.goal.speed", g.speed, "a finite value > 0 (m/s)")
        path = TrackingGoal(g.corner, g.speed, g.steepness)
        _check(path.max_radius + g.radius <= env.start_radius, f"{e}.goal.corner", g.corner,
               f"a path with |c(t)| + rho_G <= rho_0 = {env.start_radius} m (this one reaches "
               f"{path.max_radius:.2f} + {g.radius} m; corner <= {(env.start_radius - g.radius) / math.sqrt(2):.2f} m)")
        _check(level.horizon >= path.duration, "level.horizon", level.horizon,
               f">= {path.duration:.1f} s, the time the goal takes along its {path.length:.1f} m path at "
               f"{e}.goal.speed={g.speed} m/s")
    q = _opt(env, "perturbation", None)
    if q is not None:
        _check(q.scale >= 0 and math.isfinite(q.scale), f"{e}.perturbation.scale", q.scale,
               ">= 0 (standard deviation as a fraction of the nominal value; 0 = off)")
        _check(0 < q.floor < 1, f"{e}.perturbation.floor", q.floor, "in (0, 1) (fraction of the nominal value)")
        for name in q.params:
            _check(name in PERTURBABLE, f"{e}.perturbation.params", list(q.params), f"a subset of {list(PERTURBABLE)}")
    c = _opt(env, "targets", None)
    if c is not None:
        _check(c.model in TARGET_MODELS, f"{e}.targets.model", c.model, f"one of {list(TARGET_MODELS)}")
        _check(c.repulsion >= 0 and math.isfinite(c.repulsion), f"{e}.targets.repulsion", c.repulsion,
               "a finite value >= 0 (m^3/s^2)")
        _check(c.attraction > c.repulsion and math.isfinite(c.attraction), f"{e}.targets.attraction", c.attraction,
               f"a finite value > {e}.targets.repulsion = {c.repulsion} (m^3/s^2; else no distance attracts)")
        _check(c.offset > 0 and math.isfinite(c.offset), f"{e}.targets.offset", c.offset,
               "a finite value > 0 (m; the attraction's softening length)")
        _check(0 < c.group_radius < env.start_radius, f"{e}.targets.group_radius", c.group_radius,
               f"in (0, {e}.start_radius = {env.start_radius}) (m)")


SEED_MAX = 2**32 - 1  # evaluation seeds env generators with seed * 7919 + batch: far from torch's 64-bit limit


def validate_seed(seed: Any, key: str = "seed") -> None:
    """``seed`` must be an integer in ``[0, SEED_MAX]`` (torch refuses seeds past 64 bits with a traceback)."""
    _check(isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed <= SEED_MAX, key, seed,
           f"an integer in [0, {SEED_MAX}]")


def available_devices() -> list[str]:
    """The device names this machine can run on: ``cpu``, then ``cuda``, ``cuda:<i>``, ``mps`` where present."""
    names = ["cpu"]
    if torch.cuda.is_available():
        names += ["cuda"] + [f"cuda:{i}" for i in range(torch.cuda.device_count())]
    if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
        names.append("mps")
    return names


def validate_device(device: Any, key: str = "device") -> torch.device:
    """The ``torch.device`` named by ``device``; a name torch does not know, or a device this machine
    lacks (``cuda`` without CUDA, ``cuda:3`` with two GPUs), is a :class:`ConfigError` listing the
    available ones, instead of torch's assertion deep inside the first tensor op."""
    allowed = f"one of {available_devices()} on this machine"
    try:
        dev = torch.device(str(device))
    except (RuntimeError, ValueError, TypeError):  # torch's own parse error for a name it does not know
        raise ConfigError(f"{key}={device!r} is not a device name: allowed {allowed}") from None
    if dev.type == "cpu":
        return dev
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"{key}={device!r} is not available: this machine has no CUDA device "
                              f"(torch {torch.__version__}): allowed {allowed}")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ConfigError(f"{key}={device!r} is not available: this machine has "
                              f"{torch.cuda.device_count()} CUDA device(s): allowed {allowed}")
        return dev
    if dev.type == "mps" and "mps" in available_devices():
        return dev
    raise ConfigError(f"{key}={device!r} is not available: allowed {allowed}")


def validate_evaluation(cfg: DictConfig) -> None:
    """The run-wide keys of ``evaluate.py`` (the scenario: :func:`validate_scenario`, the controllers:
    :func:`shepherd.controllers.make_controller`)."""
    _check(cfg.episodes >= 1, "episodes", cfg.episodes, "an integer >= 1")
    _check(cfg.batch_size is None or cfg.batch_size >= 1, "batch_size", cfg.batch_size, "an integer >= 1 or null")
    workers = cfg.get("workers")
    _check(workers is None or workers >= 1, "workers", workers, "an integer >= 1 or null (one per CPU core)")
    names = list(cfg.compare or [])
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"compare={names} lists {', '.join(twice)} twice: allowed distinct controller names")
    validate_seed(cfg.seed)
    validate_device(cfg.device)


def validate_training(cfg: DictConfig) -> None:
    """The run-wide keys of ``train.py`` (the scenarios: :func:`validate_scenario`, ``algo``:
    :func:`shepherd.experiment.builders.algo_config`)."""
    validate_seed(cfg.seed)
    validate_device(cfg.device)
    v = cfg.validation
    for key in ("episodes", "final_episodes"):
        _check(v[key] >= 1, f"validation.{key}", v[key], "an integer >= 1")
    _check(v.every_frames is None or v.every_frames >= 1, "validation.every_frames", v.every_frames,
           "an integer >= 1, or null (the algorithm's algo.validate_every_frames)")
    _check(v.batch_size is None or v.batch_size >= 1, "validation.batch_size", v.batch_size, "an integer >= 1 or null")
    _check(v.get("workers") is None or v.workers >= 1, "validation.workers", v.get("workers"),
           "an integer >= 1 or null (one per CPU core)")
    _check(0 <= v.target_success <= 1, "validation.target_success", v.target_success, "in [0, 1] (a success rate)")
    validate_seed(v.seed, "validation.seed")
    _check(cfg.checkpoint_every_s >= 0, "checkpoint_every_s", cfg.checkpoint_every_s,
           ">= 0 (s; 0 = after every iteration)")
    budget = cfg.get("time_budget_s")
    _check(budget is None or (budget > 0 and not math.isnan(budget)), "time_budget_s", budget,
           "> 0 (s) or null (no budget)")


def build_scenario(level: LevelConfig | DictConfig, env: EnvConfig | DictConfig, env_key: str = "env"
                   ) -> ScenarioParams:
    """Validated :class:`ScenarioParams` from the ``level`` and ``env`` config nodes (``env_key``: see
    :func:`validate_scenario`)."""
    validate_scenario(level, env, env_key)
    c = _opt(env, "targets", None)
    cohesive = c is not None and c.model == "cohesive"
    cohesion = Cohesion(float(c.attraction), float(c.repulsion), float(c.offset)) if cohesive else None
    physics = PhysicsParams(**{k: v if k == "contact" else float(v) for k, v in _plain(env.physics).items()},
                            cohesion=cohesion)
    q = _opt(env, "perturbation", None)
    perturbation = (Perturbation(float(q.scale), float(q.floor), tuple(q.params)) if q is not None
                    else Perturbation())
    return ScenarioParams(
        n_herders=int(level.n_herders), n_targets=int(level.n_targets), start_radius=float(env.start_radius),
        goal_radius=float(env.goal.radius), horizon=float(level.horizon),
        containment_time=float(level.containment_time), chi_star=float(level.chi_star),
        terminate_on_containment=bool(_opt(level, "terminate_on_containment", True)),
        sensed_targets=int(_opt(level, "sensed_targets", 0)),
        group_radius=float(c.group_radius) if c is not None else _SCENARIO.group_radius,
        physics=physics,
        perturbation=perturbation)


def build_goal(env: EnvConfig | DictConfig):
    """The goal-centre trajectory ``c_G(t)`` named by ``env.goal.trajectory``."""
    g = env.goal
    if g.trajectory == "static":
        return StaticGoal(tuple(g.center))
    if g.trajectory == "linear":
        return LinearGoal(tuple(g.center), tuple(g.velocity))
    if g.trajectory == "sigmoid":
        return SigmoidGoal(tuple(g.start), tuple(g.end), float(g.duration), float(g.steepness))
    if g.trajectory == "tracking":
        return TrackingGoal(float(g.corner), float(g.speed), float(g.steepness))
    raise ConfigError(f"env.goal.trajectory={g.trajectory!r} is unknown: allowed one of {sorted(GOAL_TRAJECTORIES)}")


def _plain(node: Any) -> dict:
    if isinstance(node, DictConfig):
        return OmegaConf.to_container(node, resolve=True)
    return dict(vars(node))
