"""The tracking path: inside the start disk, at the requested constant speed, corner to corner."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.physics import TrackingGoal


@pytest.mark.parametrize("corner, speed, steepness", [(14.0, 0.24, 6.0), (10.0, 1.0, 10.0), (14.14, 0.5, 2.0)])
def test_path_runs_corner_to_corner_at_constant_speed(corner, speed, steepness):
    goal = TrackingGoal(corner, speed, steepness)
    dt = 0.01
    t = torch.arange(0, int(goal.duration / dt) + 200) * dt
    c = goal(t.double())
    assert c[0].tolist() == pytest.approx([-corner, -corner])
    assert c[-1].tolist() == pytest.approx([corner, corner])  # held at the end
    moving = t[1:] <= goal.duration - dt
    v = (c[1:] - c[:-1]).norm(dim=-1) / dt
    assert float(v[moving].min()) == pytest.approx(speed, rel=5e-3)
    assert float(v[moving].max()) == pytest.approx(speed, rel=5e-3)
    assert float(v[~moving][5:].max()) == 0.0


def test_default_goal_disk_stays_inside_the_start_disk():
    goal, rho_0, rho_g = TrackingGoal(), 25.0, 5.0
    c = goal(torch.linspace(0, goal.duration, 5000, dtype=torch.float64))
    assert float(c.norm(dim=-1).max()) + rho_g <= rho_0
    assert goal.max_radius == pytest.approx(14.0 * math.sqrt(2))
    assert goal.length > 2 * 14.0 * math.sqrt(2)  # longer than the straight diagonal: an S curve
