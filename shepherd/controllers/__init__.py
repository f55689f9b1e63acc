"""Controllers usable in the env and in ``evaluate.py``; :func:`make_controller` builds one from config."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError
from shepherd.controllers.base import Controller
from shepherd.controllers.heuristics import LamaController, LamaParams, P2PController, P2PParams
from shepherd.controllers.learned import DrivingController, load_driving_policy, shipped_policy_path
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


# name -> (constructor, parameter dataclass)
CONTROLLERS: dict[str, tuple[Callable[..., Controller], type]] = {
    "p2p": (P2PController, P2PParams),
    "lama": (LamaController, LamaParams),
    "ppo": (_learned("ppo"), LearnedParams),
    "dqn": (_learned("dqn"), LearnedParams),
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


__all__ = ["CONTROLLERS", "Controller", "make_controller", "P2PController", "P2PParams", "LamaController", "LamaParams"]
