"""Where a goal-aware driver parks (controllers/aim.py): the crowding rule, the radius a driver is
told, the refusals, and that telling the shipped goal driver a wider goal really moves its aim
(its velocities follow P2P's driving at the smaller goal the labels aimed at)."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from shepherd.config import ConfigError
from shepherd.controllers import make_controller
from shepherd.controllers.aim import PACKED, SPARSE, crowded_aim, crowding, driver_goal_radius
from shepherd.experiment.imitation import driving_pairs, polar_driving_labels
from shepherd.physics.simulator import ScenarioParams
from shepherd.policy_io import load_driving_policy, shipped_policy_path


@pytest.fixture(scope="module")
def goal_driver():
    return load_driving_policy(shipped_policy_path("driving_herd_goal"))


def test_crowding_is_targets_per_square_metre_of_goal() -> None:
    assert crowding(50, 5.0) == pytest.approx(50 / (math.pi * 25.0))
    assert crowding(100, 10.0 * math.sqrt(0.5)) == pytest.approx(crowding(50, 5.0))  # the 10x100 preset's sqrt(2)


def test_crowded_aim_keeps_the_base_when_sparse_parks_at_the_rim_when_packed_and_is_linear_between() -> None:
    radius = lambda c, m=50: math.sqrt(m / (math.pi * c))  # the goal radius of crowding c  # noqa: E731
    assert crowded_aim(50, radius(SPARSE * 0.5), 0.7) == 0.7
    assert crowded_aim(50, radius(SPARSE), 0.7) == pytest.approx(0.7)
    assert crowded_aim(50, radius(PACKED), 0.7) == pytest.approx(1.0)
    assert crowded_aim(50, radius(PACKED * 3), 0.7) == 1.0
    mid = 0.5 * (SPARSE + PACKED)
    assert crowded_aim(50, radius(mid), 0.7) == pytest.approx(0.85)
    # the presets: the scaling defaults are sparse, the smallest radii packed
    assert crowded_aim(50, 10.0, 0.7) == 0.7 and crowded_aim(100, 10.0 * math.sqrt(2), 0.7) == 0.7
    assert crowded_aim(50, 5.0, 0.7) == 1.0 and crowded_aim(100, 5.0 * math.sqrt(2), 0.7) == 1.0


def test_the_rule_tells_a_sparse_goal_its_own_radius_exactly(goal_driver) -> None:
    """Where the rule is idle the driver hears the scenario's radius itself (byte-identical runs)."""
    assert goal_driver.aim_fraction == 0.7 and goal_driver.goal_radii == (3.0, 16.0)
    assert driver_goal_radius(goal_driver, 5, 5.0) == 5.0
    assert driver_goal_radius(goal_driver, 50, 10.0) == 10.0
    assert driver_goal_radius(goal_driver, 50, 5.0) == pytest.approx(5.0 / 0.7)  # packed: aim 1
    assert driver_goal_radius(goal_driver, 50, 5.0, aim=0.7) == 5.0
    assert driver_goal_radius(goal_driver, 50, 10.0, aim=0.9) == pytest.approx(10.0 * 0.9 / 0.7)


def test_a_driver_without_a_recorded_aim_is_told_the_goal_and_refuses_an_explicit_aim() -> None:
    bc = load_driving_policy(shipped_policy_path("driving_herd_bc"))
    assert bc.aim_fraction is None
    assert driver_goal_radius(bc, 50, 5.0) == 5.0
    with pytest.raises(ValueError, match="controller.driver_aim=0.9 needs a goal-aware driver"):
        driver_goal_radius(bc, 50, 5.0, aim=0.9)


@pytest.mark.parametrize("aim", [0.0, -0.5, 1.2])
def test_an_aim_out_of_range_is_refused(goal_driver, aim: float) -> None:
    with pytest.raises(ValueError, match=rf"controller.driver_aim={aim} is out of range: allowed \(0, 1\]"):
        driver_goal_radius(goal_driver, 50, 10.0, aim=aim)


def test_an_aim_beyond_the_distilled_radii_is_refused_and_the_rule_clamps(goal_driver) -> None:
    with pytest.raises(ValueError, match="outside the 3-16 m it was distilled at: allowed"):
        driver_goal_radius(goal_driver, 100, 14.0, aim=1.0)  # would say 20 m
    assert driver_goal_radius(goal_driver, 2000, 14.0) == 16.0  # packed and wide: the rule stays within 3-16 m


def test_a_wider_radius_moves_the_shipped_drivers_aim(goal_driver) -> None:
    """Told ``rho_G * a / 0.7``, the driver follows P2P's driving for a goal of ``a rho_G``: closer to
    those labels than to the labels of its own aim at rho_G (aim 0.7)."""
    scenario = dataclasses.replace(ScenarioParams(), goal_radius=6.0)
    h, t = driving_pairs(20000, scenario, torch.Generator().manual_seed(3))
    with torch.no_grad():
        told = goal_driver(h, t, 6.0 / 0.7)
    at_rim = polar_driving_labels(h, t, scenario)  # P2P's own driving at rho_G: aim 1
    deep = polar_driving_labels(h, t, dataclasses.replace(scenario, goal_radius=0.7 * 6.0))
    err_rim = (told - at_rim).pow(2).sum(-1).mean()
    err_deep = (told - deep).pow(2).sum(-1).mean()
    assert err_rim < 0.5 * err_deep, (float(err_rim), float(err_deep))


def test_the_set_hierarchy_aims_by_crowding_at_the_scaling_levels() -> None:
    """controller=mappo (the set selector) drives with driving_herd_goal at the scaling levels."""
    packed = ScenarioParams(n_herders=5, n_targets=50, goal_radius=5.0, sensed_targets=5)
    sparse = dataclasses.replace(packed, goal_radius=10.0)
    assert make_controller("mappo", packed).driver_goal_radius == pytest.approx(5.0 / 0.7)
    assert make_controller("mappo", sparse).driver_goal_radius == 10.0
    fixed = make_controller({"name": "mappo", "driver_aim": 0.9}, sparse)
    assert fixed.driver_goal_radius == pytest.approx(10.0 * 0.9 / 0.7)
    # at 2x5 the set hierarchy drives with its stored driver (driving_herd_velocity), which records
    # no aim: told rho_G
    assert make_controller("mappo", ScenarioParams()).driver_goal_radius == 5.0
    with pytest.raises(ConfigError, match="controller.driver_aim=0.9 needs a goal-aware driver"):
        make_controller({"name": "mappo", "driver_aim": 0.9}, ScenarioParams())
