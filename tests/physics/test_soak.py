"""A cheap run of the soak test (benchmarks/soak.py): about 2e4 env-steps of random and adversarial
actions, eager physics, both sets of constants. No non-finite value may appear; a NaN action (a
caller bug) must be seen, so the check itself can fail."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

SOAK_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "soak.py"


@pytest.fixture(scope="module")
def soak_module():
    spec = importlib.util.spec_from_file_location("benchmarks_soak", SOAK_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the file runs
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def test_soak_sees_no_nonfinite_value_and_stays_inside_the_bounds(soak_module):
    result = soak_module.soak(steps=2e4, batch=256, compile_physics=False, seed=0)
    assert result["env_steps"] >= 2e4
    assert [r["physics"] for r in result["runs"]] == ["nominal", "perturbed"]
    assert result["nonfinite"] == 0, result["runs"]
    for run in result["runs"]:
        names = set(run["scenarios"])
        assert {s.name for s in soak_module.SCENARIOS if not s.perturbed_only} <= names
        assert ("extreme_constants" in names) == (run["physics"] == "perturbed")
        assert run["first_nonfinite"] is None
        assert 0 < run["max_speed"] and run["max_speed_over_bound"] < 1
        assert run["max_herder_speed"] <= run["herder_speed_bound"] * (1 + 1e-5)
        assert math.isfinite(run["max_abs_position"])
        assert run["scenarios"]["partial_resets"]["resets"] > 0


def test_soak_reports_a_nan_action(soak_module):
    scenarios = soak_module.SCENARIOS + (soak_module.NAN_ACTION,)
    result = soak_module.soak(steps=2e3, batch=256, physics=("nominal",), compile_physics=False,
                              scenarios=scenarios)
    run = result["runs"][0]
    assert result["nonfinite"] > 0
    assert run["first_nonfinite"]["scenario"] == "nan_action" and run["first_nonfinite"]["iteration"] == 0
    assert {name for name, s in run["scenarios"].items() if s["nonfinite"]} == {"nan_action"}


@pytest.mark.xfail(strict=True, reason="draw_physics puts no ceiling on zeta: zeta * dt >= 2 diverges (known failure)")
def test_known_failure_unstable_zeta(soak_module):
    """zeta * dt = 2.3, which env.perturbation.scale=20 draws for about 1% of episodes. When the
    physics keeps zeta below 2 / dt this passes, strict xfail fails, and the scenario moves into
    SCENARIOS."""
    result = soak_module.soak(steps=400 * 64, batch=64, physics=("perturbed",), compile_physics=False,
                              scenarios=(soak_module.SCENARIOS[0], soak_module.UNSTABLE_ZETA))
    assert result["nonfinite"] == 0
