"""Controllers usable in the env and in ``evaluate.py``, and their registry.

Every controller is registered once, with :func:`register_controller`: a name, a constructor
``(scenario, params) -> Controller`` and a frozen parameter dataclass whose defaults are the
only home of its values. Registration also stores a Hydra schema ``controller/<name>`` (the
dataclass plus a ``name`` field), so ``evaluate.py controller=<name>`` and ``baseline=<name>``
compose it, ``controller.<key>=...`` / ``baseline.<key>=...`` override it, and unknown keys are
rejected by Hydra.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError
from shepherd.controllers.aim import driver_goal_radius
from shepherd.controllers.base import Controller
from shepherd.controllers.heuristics import (LamaController, LamaParams, P2PController, P2PParams, chased_or_centroid,
                                             p2p_targets, polar_driving)
from shepherd.controllers.learned import DrivingController, HierarchicalController, SetHierarchicalController
from shepherd.controllers.lookahead import check_lookahead
from shepherd.controllers.pierson_schwager import PiersonSchwagerController, PiersonSchwagerParams
from shepherd.physics.simulator import ScenarioParams
from shepherd.policy_io import PolicyFileError, load_driving_policy, load_hierarchy, resolve_policy


@dataclasses.dataclass(frozen=True)
class LearnedParams:
    """A trained driving policy. ``checkpoint``: a policy ``.pt`` written by ``train.py`` or a
    shipped name; None = the policy shipped in ``shepherd/pretrained`` for this controller."""

    checkpoint: str | None = None


@dataclasses.dataclass(frozen=True)
class HierarchyParams:
    """A trained selection policy over the driver stored with it (one ``.pt`` from ``train.py
    level=selection``). ``checkpoint``: None = the shipped ``selection_<name>.pt``.
    ``decision_interval``: seconds between selections; 0 = every step, as the paper's validation."""

    checkpoint: str | None = None
    decision_interval: float = 0.0
    # a driving policy (shipped name or .pt) to run under the selector instead of the one stored
    # with it: the same choices over another driver (which layer limits a result?)
    driver: str | None = None
    # the driver at the scaling levels only (those that set level.sensed_targets), unless ``driver``
    # is set; None = the stored one there too
    scaling_driver: str | None = None
    # the fraction of rho_G in (0, 1] a goal-aware driver that records its distilled aim
    # (driving_herd_goal) parks at; None = by the goal's crowding (controllers/aim.py). Other
    # drivers are told rho_G as it is.
    driver_aim: float | None = None
    # no herder moves towards another herder nearer than this many metres (tasks/separation.py);
    # 0 = off, as the paper
    herder_separation: float = 0.0
    # seconds, in [0, 2]: once the herd has been gathered the selector sees every target shifted by
    # this much of its velocity (controllers/lookahead.py); 0 = off, as the paper
    lookahead: float = 0.0


@dataclasses.dataclass(frozen=True)
class TopologicalHierarchyParams(HierarchyParams):
    """The shipped 2x5 hierarchy (``controller=mappo``). At the scaling levels (``level=scaling``,
    ``level=scaling_10x100``: those that set topological sensing, ``level.sensed_targets``) it
    runs over ``scaling_driver`` unless ``driver`` is set; None = the driver stored with the
    selector there too. The default is the distilled driver without its
    APG tuning at 2x5: that tuning pushes from close behind the target, which makes the 2x5
    hierarchy fast and, among 50 or 100 targets, makes its herders collide (docs/notes/measurements.md,
    "Scaling by topological sensing": success 98.0% against 20.5% at 5x50 and 98.5% against 9.5%
    at 10x100, same selector, nothing retrained). At N=2, M=5 nothing changes."""

    scaling_driver: str | None = "driving_herd_bc"


@dataclasses.dataclass(frozen=True)
class RobustHierarchyParams(HierarchyParams):
    """The shipped 2x5 selector (``selection_mappo``) over the goal-aware distilled driver, its herders
    kept 2 m apart (``controller=mappo_robust``): slower than ``controller=mappo`` on nominal physics
    (t* median 21.2 s against 14.2 s at N=2, M=5, seed 0) and it holds more of the low-damping,
    high-noise tail of ``env=robust`` (99.8% and 99.6% success at seeds 0 and 1, against
    ``mappo``'s 99.0% and 99.1%; docs/notes/measurements.md, "Robustness"). The APG-tuned driver of
    ``mappo`` pushes from close behind; under two herders at once a fast, weakly damped target
    slips away and both follow it out (the never-gathered failures); P2P-style driving that parks
    inside the goal, and separation, which stops the two herders' fight over one push point, keep
    the herd. Nothing retrained."""

    driver: str | None = "driving_herd_goal"
    herder_separation: float = 2.0


@dataclasses.dataclass(frozen=True)
class SetHierarchyParams(HierarchyParams):
    """A size-agnostic (set-based) selector over its driver, at any N, M. It decides every
    0.05 s by default (five 0.01 s steps): at N=10, M=100, 40 episodes, t* median 38.3 s against
    48.2 s at P2P's 0.3 s and 37.8 s at every step, which costs 1.7 times the wall time of 0.05 s
    (docs/scaling.md, "Over a goal-aware driver").

    At the scaling levels it drives with ``scaling_driver``, the goal-aware distilled driver: the
    stored ``driving_herd_scratch`` was trained at rho_G = 5 m and pushes targets that are already
    inside a 10 or 14 m goal (success at 10x100, 200 episodes: 78.0% over it, 100% over this one).
    That driver parks by the goal's crowding (``driver_aim`` unset, controllers/aim.py) and the
    herders keep 1 m apart (``herder_separation``): with both, the mean chi after the first
    minute is above P2P's at every radius measured, 0.746 against 0.730 at 5x50 rho_G 5 m and
    0.885 against 0.859 at 10x100 rho_G 7.07 m (docs/scaling.md, "Where the driver parks").

    Sensing overrides the policy's own (None: as trained, its policy.json's arch); it is not in the
    weights (models/set_selection.py, Sensing). The default, the 10 nearest targets and 3 nearest
    herders, is what docs/scaling.md measured best at 10x100 (78% success against 54.5% with every
    entity sensed, as the shipped policy trained); at N=2, M=5 it senses everything, so results
    there are those of the policy as trained (byte-identical episodes.csv)."""

    decision_interval: float = 0.05
    scaling_driver: str | None = "driving_herd_goal"
    herder_separation: float = 1.0
    sensed_targets: int | None = 10  # the k nearest targets (0: all)
    sensed_herders: int | None = 3  # the k nearest other herders (0: all)
    sensing_radius: float | None = None  # only entities within this many metres (0: no limit)


@dataclasses.dataclass(frozen=True)
class SetRobustHierarchyParams(SetHierarchyParams):
    """The size-agnostic selector (``selection_mappo_set``) over the goal-aware distilled driver at every
    size, its herders kept 2 m apart, its selector looking 0.25 s ahead once the herd is gathered
    (``controller=mappo_set_robust``): the most robust hierarchy measured in ``env=robust``. The
    lookahead (controllers/lookahead.py) lets the selector turn to a target that is leaving the
    goal before it has left, which is what fails in the low-damping tail. Over seeds 0 to 5 (6000
    perturbed episodes) it fails 6 times (99.90%; 99.8% to 100% per seed, 99.9% at seed 0;
    without the lookahead 15), against P2P's 49, with t* and d_f medians below P2P's at every
    seed (p < 1e-20; docs/notes/measurements.md, "Robustness"). On nominal physics at N=2, M=5 it is slower
    than ``mappo_set`` (t* median 18.5 s against 12.7 s): a preset, not the default. Nothing
    retrained."""

    driver: str | None = "driving_herd_goal"
    herder_separation: float = 2.0
    lookahead: float = 0.25


SENSING_KEYS = {"sensed_targets": "targets", "sensed_herders": "herders", "sensing_radius": "radius"}


def sensing_override(net: Any, params: HierarchyParams) -> None:
    """Give a set-based selector ``net`` the sensing that ``params`` (``controller.sensed_*``) asks for."""
    asked = {field: getattr(params, key) for key, field in SENSING_KEYS.items() if getattr(params, key, None) is not None}
    try:
        net.sensing = dataclasses.replace(net.sensing, **asked)  # Sensing checks every value
    except ValueError as err:
        raise ConfigError(f"controller.{err}") from None


@dataclasses.dataclass(frozen=True)
class RandomCommitParams:
    """Uniformly random target choices, each held until that target is inside the goal
    (tasks/commitment.py), over a trained driver: what a selector that learned nothing does under
    commitment. ``checkpoint``: the driver (shipped name or ``.pt``); ``seed``: of the draws."""

    checkpoint: str | None = "driving_herd"
    seed: int = 0


def random_commit(scenario: ScenarioParams, params: RandomCommitParams) -> Controller:
    path = _policy_path(params, "driving_herd")
    try:
        policy = load_driving_policy(path)
    except PolicyFileError as err:
        raise ConfigError(f"controller.checkpoint: {err}") from None
    return DrivingController(scenario, policy, name="random_commit", chooser="random", seed=int(params.seed))


def _policy_path(params, shipped: str):
    try:
        return resolve_policy(params.checkpoint or shipped, key="controller.checkpoint")
    except FileNotFoundError as err:
        raise ConfigError(str(err)) from None


def _other_driver(name: str, key: str = "controller.driver"):
    try:
        return load_driving_policy(resolve_policy(name, key=key, prefix="driving_"))
    except FileNotFoundError as err:
        raise ConfigError(str(err)) from None
    except PolicyFileError as err:
        raise ConfigError(f"{err}; {key} takes a driving policy") from None


def learned_driver(kind: str) -> Callable[..., Controller]:
    """Constructor of a trained driving controller whose policy is of ``kind`` (``ppo`` or ``dqn``)."""
    def build(scenario: ScenarioParams, params: LearnedParams) -> Controller:
        path = _policy_path(params, f"driving_{kind}")
        try:
            policy = load_driving_policy(path)
        except PolicyFileError as err:
            raise ConfigError(f"{err}; a selection policy is evaluated with controller=mappo or dqn_ps") from None
        if policy.kind != kind:
            raise ConfigError(f"controller.checkpoint={str(path)!r} holds a {policy.kind} policy, not {kind}")
        return DrivingController(scenario, policy, name=kind)

    return build


def learned_hierarchy(shipped: str, kind: str, name: str | None = None) -> Callable[..., Controller]:
    """Constructor of a trained hierarchy (selector of ``kind`` over its driver), shipped as ``shipped``;
    ``name`` (default: ``shipped`` without ``selection_``) labels its results."""
    def build(scenario: ScenarioParams, params: HierarchyParams) -> Controller:
        path = _policy_path(params, shipped)
        try:
            selector, driver = load_hierarchy(path)
        except PolicyFileError as err:
            raise ConfigError(f"controller.checkpoint: {err}") from None
        if selector.kind != kind:
            raise ConfigError(f"controller.checkpoint={str(path)!r} holds a {selector.kind} selection policy, not {kind}")
        if params.driver:
            driver = _other_driver(params.driver)
        elif scenario.sensed_targets and params.scaling_driver:
            driver = _other_driver(params.scaling_driver, key="controller.scaling_driver")
        steps = max(1, round(params.decision_interval / scenario.physics.dt))
        try:
            told = driver_goal_radius(driver, scenario.n_targets, scenario.goal_radius, params.driver_aim)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        try:
            lookahead = check_lookahead(params.lookahead, "controller.lookahead")
        except ValueError as err:
            raise ConfigError(str(err)) from None
        set_based = getattr(selector.net, "size_agnostic", False)
        if lookahead and scenario.sensed_targets and not set_based:
            raise ConfigError(f"controller.lookahead={lookahead} needs a selector that reads the targets itself; under "
                              f"topological sensing (level.sensed_targets) this one reads the env's view: use "
                              f"controller=mappo_set, or controller.lookahead=0")
        common = dict(decision_steps=steps, name=name or shipped.removeprefix("selection_"), driver_goal_radius=told,
                      separation=float(params.herder_separation), lookahead=lookahead)
        if set_based:  # a set-based selector: any N, M, its own sensing
            sensing_override(selector.net, params)
            return SetHierarchicalController(scenario, selector, driver, **common)
        try:
            return HierarchicalController(scenario, selector, driver, sensed_targets=scenario.sensed_targets or None,
                                          **common)
        except ValueError as err:
            raise ConfigError(f"controller.checkpoint: {err} (use level=selection)") from None

    return build


# name -> (constructor, parameter dataclass)
CONTROLLERS: dict[str, tuple[Callable[..., Controller], type]] = {}


def controller_schema(name: str, params_cls: type) -> type:
    """The Hydra schema of a controller: ``name`` plus the (mutable) fields of ``params_cls``."""
    fields = [("name", str, dataclasses.field(default=name))]
    fields += [(f.name, f.type, dataclasses.field(default=f.default)) for f in dataclasses.fields(params_cls)]
    return dataclasses.make_dataclass(f"{params_cls.__name__}Config", fields)


def register_controller(name: str, ctor: Callable[..., Controller], params_cls: type) -> None:
    """Make ``name`` a controller of ``evaluate.py`` (``controller=<name>``, ``compare=[...,<name>]``)."""
    from hydra.core.config_store import ConfigStore

    CONTROLLERS[name] = (ctor, params_cls)
    ConfigStore.instance().store(group="controller", name=name, node=controller_schema(name, params_cls))


def p2p(scenario: ScenarioParams, params: P2PParams) -> Controller:
    """P2P (Auletta et al. 2022); a ``lookahead`` out of range is a one-line error naming the key."""
    try:
        check_lookahead(params.lookahead, "controller.lookahead")
    except ValueError as err:
        raise ConfigError(str(err)) from None
    return P2PController(scenario, params)


for _name, _ctor, _params in (
        ("p2p", p2p, P2PParams),
        ("lama", LamaController, LamaParams),
        ("pierson_schwager", PiersonSchwagerController, PiersonSchwagerParams),
        ("ppo", learned_driver("ppo"), LearnedParams),
        ("dqn", learned_driver("dqn"), LearnedParams),
        ("mappo", learned_hierarchy("selection_mappo", "mappo"), TopologicalHierarchyParams),
        ("dqn_ps", learned_hierarchy("selection_dqn_ps", "dqn"), HierarchyParams),
        ("mappo_paper", learned_hierarchy("selection_mappo_paper", "mappo"), HierarchyParams),
        ("dqn_ps_paper", learned_hierarchy("selection_dqn_ps_paper", "dqn"), HierarchyParams),
        ("mappo_commit", learned_hierarchy("selection_mappo_commit", "mappo"), HierarchyParams),
        ("mappo_scratch", learned_hierarchy("selection_mappo_scratch", "mappo"), HierarchyParams),
        ("mappo_set", learned_hierarchy("selection_mappo_set", "mappo"), SetHierarchyParams),
        ("mappo_robust", learned_hierarchy("selection_mappo", "mappo", name="mappo_robust"), RobustHierarchyParams),
        ("mappo_set_robust", learned_hierarchy("selection_mappo_set", "mappo", name="mappo_set_robust"),
         SetRobustHierarchyParams),
        ("random_commit", random_commit, RandomCommitParams)):
    register_controller(_name, _ctor, _params)


def controller_config(cfg: DictConfig | dict[str, Any] | str | None, key: str = "controller") -> dict[str, Any]:
    """A controller's config as a plain dict: a composed node, a mapping, or just a name (its defaults)."""
    if isinstance(cfg, str):
        if cfg not in CONTROLLERS:
            raise ConfigError(f"{key}={cfg!r} is unknown: allowed one of {sorted(CONTROLLERS)}")
        cfg = {"name": cfg}
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    if not isinstance(cfg, dict) or "name" not in cfg:
        raise ConfigError(f"{key} must be a controller name or a mapping with a 'name' key, got {cfg!r}")
    return dict(cfg)


def make_controller(cfg: DictConfig | dict[str, Any] | str, scenario: ScenarioParams, key: str = "controller"
                    ) -> Controller:
    """Build the controller described by ``cfg`` (``{"name": ..., <params>}`` or just a name)."""
    values = controller_config(cfg, key)
    name = values.pop("name")
    if name not in CONTROLLERS:
        raise ConfigError(f"{key}.name={name!r} is unknown: allowed one of {sorted(CONTROLLERS)}")
    ctor, params_cls = CONTROLLERS[name]
    fields = {f.name: f for f in dataclasses.fields(params_cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(f"{key}.{unknown[0]} is not a parameter of {name!r}: allowed {sorted(fields)}")
    numeric = {k for k, f in fields.items() if f.type in ("float", float)}
    values = {k: (float(v) if k in numeric else v) for k, v in values.items()}
    for k in numeric & set(values):
        if values[k] < 0:
            raise ConfigError(f"{key}.{k}={values[k]!r} is out of range: allowed >= 0")
    return ctor(scenario, params_cls(**values))


__all__ = ["CONTROLLERS", "Controller", "DrivingController", "HierarchicalController", "HierarchyParams",
           "SetHierarchicalController",
           "LamaController", "LamaParams", "LearnedParams", "P2PController", "P2PParams", "PiersonSchwagerController",
           "PiersonSchwagerParams", "chased_or_centroid",
           "controller_config", "make_controller", "p2p_targets", "polar_driving", "register_controller"]
