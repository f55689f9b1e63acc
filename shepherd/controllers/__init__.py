"""Controllers usable in the env and in ``evaluate.py``; :func:`make_controller` builds one from config."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError
from shepherd.controllers.base import Controller
from shepherd.controllers.heuristics import LamaController, LamaParams, P2PController, P2PParams
from shepherd.physics.simulator import ScenarioParams

# name -> (constructor, parameter dataclass)
CONTROLLERS: dict[str, tuple[Callable[..., Controller], type]] = {
    "p2p": (P2PController, P2PParams),
    "lama": (LamaController, LamaParams),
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
    params = params_cls(**{k: float(v) for k, v in cfg.items()})
    for field in dataclasses.fields(params_cls):
        value = getattr(params, field.name)
        if value < 0:
            raise ConfigError(f"controller.{field.name}={value!r} is out of range: allowed >= 0")
    return ctor(scenario, params)


__all__ = ["CONTROLLERS", "Controller", "make_controller", "P2PController", "P2PParams", "LamaController", "LamaParams"]
