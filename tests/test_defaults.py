"""Defaults written in two places must agree: config schemas vs physics dataclasses, and the
algorithm dataclasses vs their fast presets in conf/algo."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from shepherd.algorithms import ALGORITHMS
from shepherd.config import LevelConfig, PhysicsConfig
from shepherd.physics import PhysicsParams, ScenarioParams

CONF = Path(__file__).resolve().parents[1] / "conf"


def test_physics_config_defaults_match_physics_params() -> None:
    assert dataclasses.asdict(PhysicsConfig()) == dataclasses.asdict(PhysicsParams())


def test_level_config_defaults_match_scenario_params() -> None:
    level, scenario = LevelConfig(), ScenarioParams()
    for key in ("n_herders", "n_targets", "horizon", "containment_time", "chi_star"):
        assert getattr(level, key) == getattr(scenario, key), key


PRESETS = [(level, name) for level, algos in ALGORITHMS.items() for name in algos
           if not (level == "selection" and name == "dqn")]  # selection DQN: conf/level_algo overlays the driving one


@pytest.mark.parametrize(("level", "name"), PRESETS)
def test_algorithm_dataclass_defaults_are_the_fast_preset(level: str, name: str) -> None:
    _, cfg_cls = ALGORITHMS[level][name]
    preset = OmegaConf.to_container(OmegaConf.load(CONF / "algo" / f"{name}.yaml"), resolve=True)
    defaults = dataclasses.asdict(cfg_cls())
    assert set(preset) <= set(defaults), f"unknown keys in conf/algo/{name}.yaml: {set(preset) - set(defaults)}"
    for key, value in preset.items():
        assert defaults[key] == pytest.approx(value) if isinstance(value, float) else defaults[key] == value, key


@pytest.mark.parametrize("overlay", sorted((CONF / "level_algo").glob("*.yaml")))
def test_level_specific_overlays_only_set_known_keys(overlay: Path) -> None:
    level, name = overlay.stem.split("_", 1)
    _, cfg_cls = ALGORITHMS[level][name.replace("_paper", "")]
    keys = set(OmegaConf.load(overlay))
    assert keys <= {f.name for f in dataclasses.fields(cfg_cls)}, overlay.name
