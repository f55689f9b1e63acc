"""Cohesive targets (``env.targets.model=cohesive``): Vaughan et al.'s flock term among targets, and
the group start positions (docs/cohesive.md)."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.physics.dynamics import Cohesion, PhysicsParams, dynamics_step, interaction_forces, target_cohesion
from shepherd.physics.initial import episode_initial_conditions, gather_targets, uniform_disk
from shepherd.physics.simulator import ScenarioParams, ShepherdSim

FAR = 1.0e4  # m: herders this far away exert beta/r^2 ~ 4e-7 m/s^2
# only the flock term: no herder repulsion, no short-range term, no cap
BARE = dict(beta=0.0, alpha=0.0, force_cap=math.inf)


def t(*xy: float) -> torch.Tensor:
    return torch.tensor([list(xy)], dtype=torch.float64).reshape(1, -1, 2)


def far_herders(b: int) -> torch.Tensor:
    return torch.tensor([[FAR, 0.0], [-FAR, 0.0]]).expand(b, 2, 2).clone()


def test_flock_force_against_a_hand_computation() -> None:
    """Three targets at (0, 0), (2, 0), (0, 1), k_a = 40, k_r = 10, R = 1: from each other target,
    ``k_a / (R + d)^2 - k_r / d^2`` towards it (negative: away)."""
    p = PhysicsParams(cohesion=Cohesion(attraction=40.0, repulsion=10.0, offset=1.0), **BARE)
    targets = t(0, 0, 2, 0, 0, 1)
    net = lambda d: 40 / (1 + d) ** 2 - 10 / d**2  # noqa: E731  attraction minus repulsion, towards the other
    s5 = math.sqrt(5)
    u12 = (-2 / s5, 1 / s5)  # from target 1 towards target 2
    expected = torch.tensor([[
        [net(2.0) * 1 + net(1.0) * 0, net(1.0) * 1],  # net(1) = 40/4 - 10 = 0: balanced at d* = 1 m
        [-net(2.0) + net(s5) * u12[0], net(s5) * u12[1]],
        [net(s5) * -u12[0], -net(1.0) + net(s5) * -u12[1]],
    ]], dtype=torch.float64)
    assert net(2.0) == pytest.approx(40 / 9 - 2.5) and net(1.0) == 0.0
    torch.testing.assert_close(target_cohesion(targets, p), expected)
    # the fused pass (with the herders in it, far away and beta = 0) gives the same force
    force_t, force_h = interaction_forces(targets, t(FAR, 0), p)
    torch.testing.assert_close(force_t, expected)
    assert force_h.abs().max() == 0.0  # herders feel no flock term
    # internal forces: the group's centre of mass feels nothing
    assert expected.sum(dim=-2).abs().max() < 1e-12


def test_flock_force_is_repulsive_close_and_capped() -> None:
    p = PhysicsParams(cohesion=Cohesion(), beta=0.0, alpha=0.0, force_cap=1000.0)
    f = target_cohesion(t(0, 0, 0.5, 0), p)[0, 0]
    assert f[0] == pytest.approx(-(10 / 0.25 - 40 / 1.5**2), rel=1e-6)  # pushed away from the other (-x)
    f = target_cohesion(t(0, 0, 0.05, 0), p)[0, 0]  # repulsion 10 / 0.05^2 = 4000 capped at 1000
    assert f[0] == pytest.approx(-(1000 - 40 / 1.05**2), rel=1e-6)
    f = target_cohesion(t(0, 0, 10, 0), p)[0, 0]
    assert f[0] == pytest.approx(40 / 121 - 0.1, rel=1e-6)  # attracted at long range (+x)


def test_the_flock_term_only_adds_to_the_langevin_step() -> None:
    """With a zero flock term the step is the Langevin one bit for bit; with the default one it
    differs by exactly ``F_coh dt`` in the velocities (positions move with the old velocity)."""
    g = torch.Generator().manual_seed(3)
    herders, targets = uniform_disk((8, 2), 6.0, generator=g), uniform_disk((8, 5), 3.0, generator=g)
    vel, u, noise = torch.randn(8, 5, 2, generator=g), torch.randn(8, 2, 2, generator=g), torch.randn(8, 5, 2, generator=g)
    base = dynamics_step(herders, targets, vel, u, noise, PhysicsParams())
    zero = dynamics_step(herders, targets, vel, u, noise, PhysicsParams(cohesion=Cohesion(attraction=0.0, repulsion=0.0)))
    for a, b in zip(base, zero):
        assert torch.equal(a, b)
    p = PhysicsParams(cohesion=Cohesion())
    h, tg, v = dynamics_step(herders, targets, vel, u, noise, p)
    assert torch.equal(h, base[0]) and torch.equal(tg, base[1])
    torch.testing.assert_close(v - base[2], target_cohesion(targets, p) * p.dt, atol=1e-5, rtol=1e-4)


def _free_group_radius(cohesion: Cohesion | None, seconds: float, batch: int = 16) -> torch.Tensor:
    """Largest target distance from the group's centre of mass ``[B, steps]`` (m), no herder near."""
    scenario = ScenarioParams(n_herders=2, n_targets=5, horizon=seconds, physics=PhysicsParams(cohesion=cohesion))
    sim = ShepherdSim(scenario, batch, seed=11)
    start = gather_targets(uniform_disk((batch, 5), 25.0, generator=torch.Generator().manual_seed(5)), 25.0, 2.0)
    sim.reset(herders=far_herders(batch), targets=start)
    u = torch.zeros(batch, 2, 2)
    radius = []
    for _ in range(scenario.horizon_steps):
        sim.step(u)
        radius.append((sim.targets - sim.targets.mean(dim=-2, keepdim=True)).norm(dim=-1).amax(dim=-1))
    return torch.stack(radius, dim=-1)


def test_a_free_cohesive_group_stays_together_and_a_langevin_one_spreads() -> None:
    seconds = 40.0
    coh = _free_group_radius(Cohesion(), seconds)
    lan = _free_group_radius(None, seconds)
    late = slice(int(10 / 0.01), None)  # after the first 10 s (a start with two targets close kicks them apart)
    assert coh[:, late].median() < 1.6, coh[:, late].median()
    assert coh[:, late].amax(dim=-1).median() < 2.5  # the typical group's widest moment
    assert (coh[:, late].amax(dim=-1) < 5.0).all(), coh[:, late].amax(dim=-1)  # no target ever left
    assert lan[:, -1].median() > 6.0, lan[:, -1].median()  # diffusion: sqrt(4 D t), D = sigma^2 / (2 zeta^2)
    assert (coh[:, -1] < lan[:, -1]).float().mean() >= 0.9


def test_gathered_start_is_a_group_in_the_start_disk() -> None:
    rho0, r = 25.0, 2.0
    h, pts = episode_initial_conditions(7, torch.arange(4000), 2, 5, rho0)
    g = gather_targets(pts, rho0, r)
    com = g.mean(dim=-2)
    assert ((g - com.unsqueeze(-2)).norm(dim=-1) <= r * (1 + 1e-5)).all()
    assert (com.norm(dim=-1) <= rho0 - r + 1e-4).all() and (g.norm(dim=-1) <= rho0 + 1e-4).all()
    # the centre is area-uniform in the disk of radius rho0 - R: half of them inside (rho0 - R)/sqrt(2),
    # and the angle uniform
    inner = (com.norm(dim=-1) < (rho0 - r) / math.sqrt(2)).float().mean()
    assert abs(float(inner) - 0.5) < 0.03, inner
    assert abs(float((com[:, 0] > 0).float().mean()) - 0.5) < 0.03
    # a group is kept as it is, and gathering twice changes nothing
    assert torch.equal(gather_targets(g, rho0, r), g)
    one = pts[:, :1]
    assert torch.equal(gather_targets(one, rho0, r), one)  # M = 1 (level=driving): a target is its own group


def test_gathered_start_does_not_depend_on_the_batch() -> None:
    """An episode's gathered start is the same whichever batch gathers it (the evaluator's
    batches follow the worker count): each layout alone gives what the whole batch gives, to the bit."""
    _, pts = episode_initial_conditions(3, torch.arange(200), 2, 5, 25.0)
    whole = gather_targets(pts, 25.0, 2.0)
    alone = torch.cat([gather_targets(pts[i:i + 1], 25.0, 2.0) for i in range(len(pts))])
    assert torch.equal(whole, alone), (whole != alone).any(-1).any(-1).nonzero().flatten().tolist()


def test_cohesive_reset_gathers_drawn_and_given_starts_and_langevin_does_not() -> None:
    cohesive = ScenarioParams(physics=PhysicsParams(cohesion=Cohesion()))
    h, tg = episode_initial_conditions(0, torch.arange(6), 2, 5, 25.0)
    sim = ShepherdSim(cohesive, 6)
    sim.reset(herders=h, targets=tg)
    assert torch.equal(sim.targets, gather_targets(tg, 25.0, 2.0)) and torch.equal(sim.herders, h)
    sim.reset()  # drawn from the generator
    assert ((sim.targets - sim.targets.mean(dim=-2, keepdim=True)).norm(dim=-1) <= 2.0 + 1e-4).all()
    plain = ShepherdSim(ScenarioParams(), 6)
    plain.reset(herders=h, targets=tg)
    assert torch.equal(plain.targets, tg)
