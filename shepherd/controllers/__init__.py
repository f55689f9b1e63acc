"""Controllers usable in the env and in ``evaluate.py``; :func:`make_controller` builds one from config."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError
from shepherd.controllers.base import Controller
from shepherd.controllers.heuristics import LamaController, LamaParams, P2PController, P2PParams
from shepherd.controllers.learned import (DrivingController, HierarchicalController, load_driving_policy,
                                          load_hierarchy, shipped_policy_path)
from shepherd.physics.simulator import ScenarioParams


@dataclasses.dataclass(frozen=True)
class LearnedParams:
    """A trained driving policy. ``checkpoint``: a policy ``.pt`` written by ``train.py``; None =
    the policy shipped in ``shepherd/pretrained`` for this controller name."""

    checkpoint: str | None = None


def _learned(kind: str) -> Callable[..., Controller]:
    def build(scenario: ScenarioParams, params: LearnedParams) -> Controller:
        path = params.checkpoint or shipped_policy_path(f"driving_{kind}")
        policy = load_driving_policy(path)
        if policy.kind != kind:
            raise ConfigError(f"controller.checkpoint={str(path)!r} holds a {policy.kind} policy, not {kind}")
        return DrivingController(scenario, policy, name=kind)

    return build


@dataclasses.dataclass(frozen=True)
class HierarchyParams:
    """A trained selection policy over the driver stored with it (one ``.pt`` from ``train.py
    level=selection``). ``checkpoint``: None = the shipped ``selection_<name>.pt``.
    ``decision_interval``: seconds between selections; 0 = every step, as the paper's validation."""

    checkpoint: str | None = None
    decision_interval: float = 0.0


def _hierarchy(shipped: str, kind: str) -> Callable[..., Controller]:
    def build(scenario: ScenarioParams, params: HierarchyParams) -> Controller:
        path = params.checkpoint or shipped_policy_path(shipped)
        try:
            selector, driver = load_hierarchy(path)
        except ValueError as err:
            raise ConfigError(f"controller.checkpoint: {err}") from None
        if selector.kind != kind:
            raise ConfigError(f"controller.checkpoint={str(path)!r} holds a {selector.kind} selection policy, not {kind}")
        steps = max(1, round(params.decision_interval / scenario.physics.dt))
        try:
            return HierarchicalController(scenario, selector, driver, decision_steps=steps, name=shipped)
        except ValueError as err:
            raise ConfigError(f"controller.checkpoint: {err} (use level=selection)") from None

    return build


# name -> (constructor, parameter dataclass)
CONTROLLERS: dict[str, tuple[Callable[..., Controller], type]] = {
    "p2p": (P2PController, P2PParams),
    "lama": (LamaController, LamaParams),
    "ppo": (_learned("ppo"), LearnedParams),
    "dqn": (_learned("dqn"), LearnedParams),
    "mappo": (_hierarchy("selection_mappo", "mappo"), HierarchyParams),
    "dqn_ps": (_hierarchy("selection_dqn", "dqn"), HierarchyParams),
    "mappo_paper": (_hierarchy("selection_mappo_paper", "mappo"), HierarchyParams),
    "dqn_ps_paper": (_hierarchy("selection_dqn_paper", "dqn"), HierarchyParams),
}


def make_controller(cfg: DictConfig | dict[str, Any] | str, scenario: ScenarioParams) -> Controller:
    """Build the controller described by ``cfg`` (``{"name": ..., <params>}`` or just a name)."""
    if isinstance(cfg, str):
        cfg = {"name": cfg}
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    if not isinstance(cfg, dict) or "name" not in cfg:
        raise ConfigError(f"controller must be a mapping with a 'name' key, got {cfg!r}")
    cfg = dict(cfg)
    name = cfg.pop("name")
    if name not in CONTROLLERS:
        raise ConfigError(f"controller.name={name!r} is unknown: allowed one of {sorted(CONTROLLERS)}")
    ctor, params_cls = CONTROLLERS[name]
    allowed = {f.name for f in dataclasses.fields(params_cls)}
    unknown = sorted(set(cfg) - allowed)
    if unknown:
        raise ConfigError(f"controller.{unknown[0]} is not a parameter of {name!r}: allowed {sorted(allowed)}")
    numeric = {f.name for f in dataclasses.fields(params_cls) if f.type in ("float", float)}
    values = {k: (float(v) if k in numeric else v) for k, v in cfg.items()}
    params = params_cls(**values)
    for key in numeric:
        value = getattr(params, key)
        if value < 0:
            raise ConfigError(f"controller.{key}={value!r} is out of range: allowed >= 0")
    try:
        return ctor(scenario, params)
    except FileNotFoundError as err:
        raise ConfigError(f"controller.checkpoint: {err}") from None


__all__ = ["CONTROLLERS", "Controller", "HierarchyParams", "make_controller", "P2PController", "P2PParams", "LamaController", "LamaParams"]
