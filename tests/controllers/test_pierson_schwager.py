"""Pierson & Schwager's arc formation (``controller=pierson_schwager``) against hand-worked placements."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.controllers import make_controller
from shepherd.controllers.pierson_schwager import (PiersonSchwagerController, PiersonSchwagerParams, arc_offsets,
                                                   arc_speed_factor)
from shepherd.physics.dynamics import Cohesion, PhysicsParams
from shepherd.physics.simulator import ScenarioParams, ShepherdSim

# beta / zeta = 40 / 4 = 10 m^3/s; standoff 3 m, k = 0.5 1/s, l = 0.5 m, min separation 1 m


def controller(n: int, m: int = 1, **kw) -> PiersonSchwagerController:
    return PiersonSchwagerController(ScenarioParams(n_herders=n, n_targets=m), PiersonSchwagerParams(**kw))


def t(*xy: float) -> torch.Tensor:
    return torch.tensor([list(xy)], dtype=torch.float32).reshape(1, -1, 2)


def test_far_herd_full_speed_arc_closes_to_the_minimum_separation() -> None:
    """One target 10 m east of the goal: r = 3 m; k (|x| - l) = 4.75 m/s exceeds the arc's top speed
    2 beta/(zeta r^2) = 2.22 m/s, so Delta = 0, opened to the 1 m chord: sin(Delta/2) = 1/6, the two
    herders at (10 + 3 sqrt(35/36), +-0.5), the counter-clockwise one (north) on the +Delta side."""
    ps = controller(2)
    aim, x = ps.places(t(20, 5, 20, -5), t(10, 0))
    expected = t(10 + 3 * math.sqrt(35 / 36), 0.5, 10 + 3 * math.sqrt(35 / 36), -0.5)
    torch.testing.assert_close(aim, expected, atol=1e-4, rtol=0)
    torch.testing.assert_close(x, torch.tensor([[10.0, 0.0]]))
    # the herders' order decides who goes where: swapped herders, swapped places
    aim2, _ = ps.places(t(20, -5, 20, 5), t(10, 0))
    torch.testing.assert_close(aim2, expected.flip(1), atol=1e-4, rtol=0)


def test_near_the_goal_the_arc_opens_to_slow_the_herd() -> None:
    """Target at (2.5, 0): v = 0.5 (2.5 - 0.5) = 1 m/s = (beta/zeta) 2 cos(Delta/2) / r^2 with r = 3:
    cos(Delta/2) = 0.45; herders at (2.5 + 3 * 0.45, +-3 sqrt(1 - 0.45^2))."""
    ps = controller(2)
    aim, _ = ps.places(t(9, 1, 9, -1), t(2.5, 0))
    s = math.sqrt(1 - 0.45**2)
    torch.testing.assert_close(aim, t(2.5 + 1.35, 3 * s, 2.5 + 1.35, -3 * s), atol=1e-3, rtol=0)
    _, _, radius, delta = ps.formation(t(2.5, 0))
    assert float(delta) == pytest.approx(2 * math.acos(0.45), abs=1e-4) and float(radius) == pytest.approx(3.0)


def test_herd_spread_widens_the_arc_radius_and_herd_on_goal_is_flanked() -> None:
    """Two targets at (0, 0.5) and (0, 1.5) (centroid (0, 1), spread 0.5 m): r = 3.5 m, |x| = 1, so
    v = 0.25 m/s: 2 cos(Delta/2) = 0.25 * 3.5^2 / 10. Behind the herd, seen from the goal, is +y."""
    ps = controller(2, 2)
    x, psi, radius, delta = ps.formation(t(0, 0.5, 0, 1.5))
    assert float(radius) == pytest.approx(3.5) and float(psi) == pytest.approx(-math.pi / 2)
    assert float(delta) == pytest.approx(2 * math.acos(0.25 * 3.5**2 / 20), abs=1e-4)
    # centroid within l of the goal: no speed, Delta = pi: the two herders on either side
    _, _, _, delta0 = ps.formation(t(0.1, 0.0))
    assert float(delta0) == pytest.approx(math.pi, abs=1e-4)


def test_three_or_more_herders_surround_a_herd_that_must_stop() -> None:
    for n in (3, 4, 6):
        ps = controller(n)
        assert ps.delta_max == pytest.approx((2 * n - 2) * math.pi / n)
        _, _, _, delta = ps.formation(t(0.2, 0.0))
        offsets = arc_offsets(delta, n)[0]
        gaps = offsets.diff()
        torch.testing.assert_close(gaps, torch.full_like(gaps, 2 * math.pi / n), atol=1e-3, rtol=0)  # evenly round


@pytest.mark.parametrize("n", [2, 3, 5])
def test_speed_factor_is_the_closed_form_and_its_inverse(n: int) -> None:
    delta = torch.linspace(0.01, (2 * n - 2) * math.pi / n - 0.01, 50, dtype=torch.float64)
    closed = torch.sin(n * delta / (2 * n - 2)) / torch.sin(delta / (2 * n - 2))
    torch.testing.assert_close(arc_speed_factor(delta, n), closed)
    ps = controller(n)
    torch.testing.assert_close(ps.spread_for(closed.float()), delta.float(), atol=2e-3, rtol=0)


def test_one_herder_sets_the_speed_by_its_distance() -> None:
    """N = 1: straight behind; r = sqrt((beta/zeta) / v) with v = 0.5 (|x| - 0.5), between 3 m and rho_0."""
    ps = controller(1)
    aim, _ = ps.places(t(0, 9), t(0, 4.5))  # v = 2 m/s: sqrt(10/2) = 2.24 < 3, so 3 m
    torch.testing.assert_close(aim, t(0, 7.5), atol=1e-4, rtol=0)
    aim, _ = ps.places(t(0, 9), t(0, 0.9))  # v = 0.2 m/s: sqrt(50) = 7.07 m behind
    torch.testing.assert_close(aim, t(0, 0.9 + math.sqrt(50)), atol=1e-3, rtol=0)
    aim, _ = ps.places(t(0, 9), t(0, 0.1))  # v = 0: as far as the start radius
    torch.testing.assert_close(aim, t(0, 25.1), atol=1e-3, rtol=0)


def test_batched_over_environments_as_one_by_one() -> None:
    ps = controller(3, 4)
    g = torch.Generator().manual_seed(0)
    herders, targets = torch.randn(7, 3, 2, generator=g) * 10, torch.randn(7, 4, 2, generator=g) * 5
    u, sel = ps.act(herders, targets, torch.zeros(7, 2), {})
    assert u.shape == (7, 3, 2) and (sel == -1).all() and u.abs().max() <= 12.0 + 1e-4
    for b in range(7):
        ub, _ = ps.act(herders[b:b + 1], targets[b:b + 1], torch.zeros(1, 2), {})
        torch.testing.assert_close(ub, u[b:b + 1])


def test_registered_and_its_parameters_reach_it() -> None:
    ps = make_controller({"name": "pierson_schwager", "standoff": 4.0}, ScenarioParams())
    assert isinstance(ps, PiersonSchwagerController) and ps.params.standoff == 4.0


def test_drives_a_cohesive_herd_into_the_goal() -> None:
    """Two herders bring a cohesive group from 15 m out into the goal and hold it there (all four
    groups are inside by 12.8 s; the last 7 s check that they stay)."""
    scenario = ScenarioParams(physics=PhysicsParams(cohesion=Cohesion()), horizon=20.0)
    b = 4
    sim = ShepherdSim(scenario, b, seed=2)
    ang = torch.arange(b) * (math.pi / 2)
    centre = 15.0 * torch.stack([torch.cos(ang), torch.sin(ang)], dim=-1)
    offsets = torch.tensor([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    herders = torch.tensor([[0.0, 20.0], [0.0, -20.0]]).expand(b, 2, 2).clone()
    sim.reset(herders=herders, targets=centre.unsqueeze(1) + offsets)
    ps = PiersonSchwagerController(scenario)
    inside = torch.zeros(b, dtype=torch.bool)
    for _ in range(scenario.horizon_steps):
        u, _ = ps.act(sim.herders, sim.targets, sim.center, {})
        sim.step(u)
        inside |= sim.chi() >= 1.0
    assert inside.all()
    assert (sim.chi() >= 1.0).all(), sim.chi()  # still all inside at the end
