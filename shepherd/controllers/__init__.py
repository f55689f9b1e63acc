"""Controllers usable in the env and in ``evaluate.py``, and their registry.

Every controller is registered once, with :func:`register_controller`: a name, a constructor
``(scenario, params) -> Controller`` and a frozen parameter dataclass, its schema (the keys,
their types and the checks). Its values are its preset, ``conf/controller/<name>.yaml``, which
names the schema in its defaults list (``/controller_schema/<schema>@_here_``) and comments every
key with its unit, range and reason; :func:`make_controller` reads the same file for a bare name
(``compare=[...]``, the Robotarium runner), so a preset has one home. ``evaluate.py
controller=<name>`` and ``baseline=<name>`` compose it, ``controller.<key>=...`` /
``baseline.<key>=...`` override it, and unknown keys are rejected by Hydra. A controller
registered in code without a preset file gets its dataclass's defaults, stored as ``controller/<name>``.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any, Callable

from omegaconf import MISSING, DictConfig, OmegaConf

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
from shepherd.tasks.commitment import COMMIT_SENSING


@dataclasses.dataclass(frozen=True)
class LearnedParams:
    """A trained driving policy. ``checkpoint``: a policy ``.pt`` written by ``train.py`` or a
    shipped name; None = the policy shipped in ``shepherd/pretrained`` for this controller."""

    checkpoint: str | None = None


@dataclasses.dataclass(frozen=True)
class HierarchyParams:
    """A trained selection policy over the driver stored with it (one ``.pt`` from ``train.py
    level=selection``). Each preset's values, and why, are in ``conf/controller/<name>.yaml``."""

    # a selection policy .pt written by train.py, or a shipped name; None = the preset's shipped file
    checkpoint: str | None = None
    decision_interval: float = 0.0  # seconds between selections; 0 = every step, as the paper's validation
    # a driving policy (shipped name or .pt) to run under the selector instead of the one stored
    # with it, at the scaling levels too unless ``scaling_driver`` is set
    driver: str | None = None
    # the driver at the scaling levels (level=scaling, level=scaling_10x100: those that set
    # level.sensed_targets), where it replaces ``driver``; None = as ``driver``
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
    # a set-based selector's sensing (models/set_selection.py, Sensing), not in its weights; None =
    # as it trained (its policy.json). An MLP selector takes none: it reads what the level observes
    sensed_targets: int | None = None  # the k nearest targets (0: all)
    sensed_herders: int | None = None  # the k nearest other herders (0: all)
    sensing_radius: float | None = None  # only entities within this many metres (0: no limit)


SENSING_KEYS = {"sensed_targets": "targets", "sensed_herders": "herders", "sensing_radius": "radius"}


def sensing_override(net: Any, params: HierarchyParams) -> None:
    """Give a set-based selector ``net`` the sensing that ``params`` (``controller.sensed_*``) asks for."""
    asked = {field: getattr(params, key) for key, field in SENSING_KEYS.items() if getattr(params, key) is not None}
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

    build.shipped = f"driving_{kind}"  # the policy file it loads by default (the generated zoo reads it)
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
        if scenario.sensed_targets and params.scaling_driver:
            driver = _other_driver(params.scaling_driver, key="controller.scaling_driver")
        elif params.driver:
            driver = _other_driver(params.driver)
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
                              f"controller=mappo (a set-based selector), or controller.lookahead=0")
        common = dict(decision_steps=steps, name=name or shipped.removeprefix("selection_"), driver_goal_radius=told,
                      separation=float(params.herder_separation), lookahead=lookahead)
        # a preset's sensing is for the set-based selector it ships; an MLP file evaluated under that
        # preset (a user's train.py level=selection run) reads what the level observes instead, and
        # only a sensing value other than the preset's is a request it cannot honour
        own = preset(common["name"])
        asked = [key for key in SENSING_KEYS if getattr(params, key) is not None and getattr(params, key) != own.get(key)]
        if asked and not set_based:
            raise ConfigError(f"controller.{asked[0]}={getattr(params, asked[0])!r} sets a set-based selector's sensing, "
                              f"but controller.checkpoint={str(path)!r} holds an MLP selector, which reads what the "
                              f"level observes (level.sensed_targets): allowed null or the preset's "
                              f"{own.get(asked[0])!r}")
        if set_based:  # a set-based selector: any N, M, its own sensing
            sensing_override(selector.net, params)
            k = selector.net.sensing.targets
            if selector.commit and 0 < k < scenario.n_targets:
                value = k if params.sensed_targets is not None else f"null (the policy's trained {k})"
                raise ConfigError(f"controller.sensed_targets={value} is out of range for controller.checkpoint="
                                  f"{str(path)!r}, a selector trained with commitment, at M={scenario.n_targets}: "
                                  f"allowed 0 (every target) or >= {scenario.n_targets}; {COMMIT_SENSING}")
            return SetHierarchicalController(scenario, selector, driver, **common)
        try:
            return HierarchicalController(scenario, selector, driver, sensed_targets=scenario.sensed_targets or None,
                                          **common)
        except ValueError as err:
            raise ConfigError(f"controller.checkpoint: {err} (use level=selection)") from None

    build.shipped = shipped  # the policy file it loads by default (the generated zoo reads it)
    return build


# name -> (constructor, parameter dataclass)
CONTROLLERS: dict[str, tuple[Callable[..., Controller], type]] = {}
# schema name -> the parameter class stored under controller_schema/<name>
SCHEMAS: dict[str, type] = {}
# conf/controller/<name>.yaml: a controller's preset, every key with its unit, range and reason
PRESETS = Path(__file__).resolve().parents[2] / "conf" / "controller"


def schema_name(params_cls: type) -> str:
    """``controller_schema/<this>``: the Hydra schema a preset's defaults list names (``HierarchyParams`` -> ``hierarchy``)."""
    return re.sub(r"(?<!^)(?=[A-Z][a-z])", "_", params_cls.__name__.removesuffix("Params")).lower()


def controller_schema(name: str | None, params_cls: type) -> type:
    """The Hydra schema of a controller: ``name`` (None: set by the preset) plus the (mutable) fields
    of ``params_cls``."""
    fields = [("name", str, dataclasses.field(default=MISSING if name is None else name))]
    fields += [(f.name, f.type, dataclasses.field(default=f.default)) for f in dataclasses.fields(params_cls)]
    return dataclasses.make_dataclass(f"{params_cls.__name__}Config", fields)


def register_controller(name: str, ctor: Callable[..., Controller], params_cls: type) -> None:
    """Make ``name`` a controller of ``evaluate.py`` (``controller=<name>``, ``compare=[...,<name>]``).

    Its values are ``conf/controller/<name>.yaml`` where that preset exists (over the schema
    ``controller_schema/<schema_name(params_cls)>``), else ``params_cls``'s defaults."""
    from hydra.core.config_store import ConfigStore

    schema = schema_name(params_cls)
    taken = SCHEMAS.setdefault(schema, params_cls)
    if taken is not params_cls:
        raise ValueError(f"controller {name!r}: its parameter class {params_cls.__module__}.{params_cls.__qualname__} "
                         f"has the schema name {schema!r} of {taken.__module__}.{taken.__qualname__}: allowed a class "
                         f"name of its own")
    CONTROLLERS[name] = (ctor, params_cls)
    store = ConfigStore.instance()
    store.store(group="controller_schema", name=schema, node=controller_schema(None, params_cls))
    if not (PRESETS / f"{name}.yaml").is_file():  # a controller registered in code alone
        store.store(group="controller", name=name, node=controller_schema(name, params_cls))


def preset(name: str) -> dict[str, Any]:
    """The values of ``conf/controller/<name>.yaml`` (``{}`` for a controller without a preset file)."""
    path = PRESETS / f"{name}.yaml"
    if not path.is_file():
        return {}
    values = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    values.pop("defaults", None)
    return values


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
        ("mappo", learned_hierarchy("selection_mappo", "mappo"), HierarchyParams),
        ("dqn_ps", learned_hierarchy("selection_dqn_ps", "dqn"), HierarchyParams),
        ("mappo_paper", learned_hierarchy("selection_mappo_paper", "mappo"), HierarchyParams),
        ("dqn_ps_paper", learned_hierarchy("selection_dqn_ps_paper", "dqn"), HierarchyParams),
        ("mappo_scratch", learned_hierarchy("selection_mappo_scratch", "mappo"), HierarchyParams),
        ("random_commit", random_commit, RandomCommitParams)):
    if not (PRESETS / f"{_name}.yaml").is_file():  # a package installed without its conf/: every preset would be lost
        raise ImportError(f"{PRESETS / f'{_name}.yaml'} is missing: shepherd runs from its repository (pip install -e .), "
                          f"whose conf/controller/ holds every controller's preset")
    register_controller(_name, _ctor, _params)


def controller_config(cfg: DictConfig | dict[str, Any] | str | None, key: str = "controller") -> dict[str, Any]:
    """A controller's whole config as a plain dict: its preset (``conf/controller/<name>.yaml``) under
    what ``cfg`` gives, a composed node, a mapping of some keys, or just a name."""
    if isinstance(cfg, str):
        if cfg not in CONTROLLERS:
            raise ConfigError(f"{key}={cfg!r} is unknown: allowed one of {sorted(CONTROLLERS)}")
        cfg = {"name": cfg}
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    if not isinstance(cfg, dict) or "name" not in cfg:
        raise ConfigError(f"{key} must be a controller name or a mapping with a 'name' key, got {cfg!r}")
    return {**preset(cfg["name"]), **cfg}


def make_controller(cfg: DictConfig | dict[str, Any] | str, scenario: ScenarioParams, key: str = "controller"
                    ) -> Controller:
    """Build the controller described by ``cfg`` (``{"name": ..., <params>}`` or just a name): the
    preset ``conf/controller/<name>.yaml`` under the keys ``cfg`` gives (:func:`controller_config`)."""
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
