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


def test_perturbed_damping_is_capped_below_euler_instability():
    """env.perturbation.scale=20 used to draw zeta * dt >= 2 for about 1% of episodes (found by the
    soak), where the Euler step diverges. Draws are now capped at zeta = 1 / dt (counted as floored),
    and a batch of such draws stays finite."""
    import torch

    from shepherd.physics.perturbation import Perturbation
    from shepherd.physics.simulator import ScenarioParams, ShepherdSim

    scenario = ScenarioParams(perturbation=Perturbation(scale=20.0))
    sim = ShepherdSim(scenario, 4096, seed=0)
    sim.reset()
    zeta = sim.env_physics.zeta
    assert float(zeta.max()) == pytest.approx(1.0 / scenario.physics.dt)  # some draws hit the cap
    for _ in range(400):
        sim.step(torch.zeros(4096, scenario.n_herders, 2))
    for state in (sim.herders, sim.targets, sim.velocities):
        assert torch.isfinite(state).all()
