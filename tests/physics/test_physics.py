"""Tests of the batched shepherding physics against the paper's model (eqs. 1-5, Table A1).

Everything here drives :func:`shepherd.physics.dynamics.dynamics_step` (or the force helpers)
directly, with the target noise passed in explicitly so every check is deterministic.
"""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.physics.dynamics import (
    PhysicsParams,
    clip_control,
    dynamics_step,
    herder_target_repulsion,
    short_range_repulsion,
)
from shepherd.physics.goal import LinearGoal, SigmoidGoal, StaticGoal, fraction_inside
from shepherd.physics.initial import episode_initial_conditions, uniform_disk

FAR = 1.0e4  # m: herders this far away exert a negligible beta/r^2 ~ 4e-7 m/s^2


# --------------------------------------------------------------------------- helpers
@pytest.fixture
def gen() -> torch.Generator:
    g = torch.Generator()
    g.manual_seed(1234)
    return g


def zeros_like_noise(targets: torch.Tensor) -> torch.Tensor:
    return torch.zeros_like(targets)


def far_herders(b: int, n: int, radius: float = FAR) -> torch.Tensor:
    """Herders spread on a circle of ``radius``, far from each other and from targets near the origin."""
    ang = torch.arange(n, dtype=torch.float32) * (2 * math.pi / max(n, 1))
    pos = torch.stack([torch.cos(ang), torch.sin(ang)], dim=-1) * radius
    return pos.expand(b, n, 2).clone()


def one_step(herders, targets, vel=None, u=None, noise=None, p=PhysicsParams()):
    vel = torch.zeros_like(targets) if vel is None else vel
    u = torch.zeros_like(herders) if u is None else u
    noise = torch.zeros_like(targets) if noise is None else noise
    return dynamics_step(herders, targets, vel, u, noise, p)


def t(*xy) -> torch.Tensor:
    """A single-env tensor ``[1, K, 2]`` from ``(x, y)`` pairs."""
    return torch.tensor([list(xy)], dtype=torch.float32).reshape(1, -1, 2)


# --------------------------------------------------------------------------- parameters
def test_default_parameters_match_table_a1():
    p = PhysicsParams()
    assert (p.sigma, p.beta, p.alpha, p.zeta, p.r_c, p.v_h, p.dt) == (3.0, 40.0, 40.0, 4.0, 0.1, 12.0, 0.01)


# --------------------------------------------------------------------------- noise statistics
@pytest.mark.parametrize(
    "p, burn_in, cont_rtol",
    [
        # validation physics, herders far away (alpha > 0 code path); Euler bias is ~2 %
        (PhysicsParams(dt=0.01), 100, 0.05),
        # training step, no interactions at all; Euler bias is ~11 %
        (PhysicsParams(dt=0.05, beta=0.0, alpha=0.0), 40, 0.15),
    ],
    ids=["dt0.01-far-herders", "dt0.05-beta0-alpha0"],
)
def test_stationary_velocity_variance(p: PhysicsParams, burn_in: int, cont_rtol: float, gen: torch.Generator):
    # burn-in: the variance relaxes as (1 - zeta dt)^(2k), < 1e-3 after it
    b, m, n_samples = 20000, 1, 200
    herders = far_herders(b, 1)
    targets = uniform_disk((b, m), 25.0, generator=gen)
    vel = torch.zeros(b, m, 2)
    u = torch.zeros(b, 1, 2)
    sum_v = torch.zeros(2, dtype=torch.float64)
    sum_v2 = torch.zeros(2, dtype=torch.float64)
    for k in range(burn_in + n_samples):
        noise = torch.randn(b, m, 2, generator=gen)
        herders, targets, vel = dynamics_step(herders, targets, vel, u, noise, p)
        if k >= burn_in:
            v = vel.double().reshape(-1, 2)
            sum_v += v.sum(0)
            sum_v2 += v.square().sum(0)
    count = b * m * n_samples
    mean = sum_v / count
    var = sum_v2 / count - mean.square()  # per axis

    phi = 1.0 - p.zeta * p.dt
    discrete = p.sigma**2 * p.dt / (1.0 - phi**2)
    continuous = p.sigma**2 / (2.0 * p.zeta)
    # zero mean (no drift), standard error of the pooled mean is ~1e-3
    assert mean.abs().max().item() < 0.02
    # each axis separately, tightly against the exact discrete-time stationary variance
    for axis in range(2):
        assert var[axis].item() == pytest.approx(discrete, rel=0.012), (var, discrete)
        assert var[axis].item() == pytest.approx(continuous, rel=cont_rtol), (var, continuous)
    # herders were never moved by anything (far from everyone, u = 0)
    assert torch.allclose(herders, far_herders(b, 1))


def test_single_step_noise_increment_has_variance_sigma2_dt(gen: torch.Generator):
    """Euler-Maruyama: from rest, one step adds sigma*sqrt(dt)*xi to the velocity (and nothing to position)."""
    p = PhysicsParams(sigma=3.0, dt=0.04, beta=0.0, alpha=0.0)
    b = 50000
    herders = far_herders(b, 1)
    targets = torch.zeros(b, 1, 2)
    noise = torch.randn(b, 1, 2, generator=gen)
    _, new_t, new_v = one_step(herders, targets, noise=noise, p=p)
    assert torch.allclose(new_v, p.sigma * math.sqrt(p.dt) * noise, atol=1e-6)
    assert torch.equal(new_t, targets)  # positions move with the *old* velocity (zero)
    assert new_v.var().item() == pytest.approx(p.sigma**2 * p.dt, rel=0.03)


# --------------------------------------------------------------------------- deterministic damping
@pytest.mark.parametrize("dt", [0.01, 0.005])
def test_velocity_decays_exponentially_and_position_integrates_velocity(dt: float):
    p = PhysicsParams(dt=dt)
    t_end = 1.0
    steps = int(round(t_end / dt))
    v0 = torch.tensor([[[1.5, -2.0], [-0.5, 0.25]]])  # two targets, far from each other
    x0 = torch.tensor([[[0.0, 0.0], [10.0, 10.0]]])
    herders = far_herders(1, 2, radius=1e6)
    h, x, v = herders, x0.clone(), v0.clone()
    for _ in range(steps):
        h, x, v = one_step(h, x, vel=v, p=p)

    phi = 1.0 - p.zeta * dt
    # exact Euler product
    assert torch.allclose(v, v0 * phi**steps, rtol=1e-4, atol=1e-7)
    # continuous solution exp(-zeta t): relative error is ~ zeta^2 t dt / 2
    cont = v0 * math.exp(-p.zeta * t_end)
    rel_err = ((v - cont).abs() / cont.abs()).max().item()
    assert rel_err < p.zeta**2 * t_end * dt  # twice the leading-order error
    assert rel_err > 0.25 * p.zeta**2 * t_end * dt  # and it is a genuine O(dt) effect
    # position: explicit Euler sum dt * sum_{i<k} v_i = v0 (1 - phi^k) / zeta ...
    disc_disp = v0 * (1.0 - phi**steps) / p.zeta
    assert torch.allclose(x - x0, disc_disp, rtol=1e-4, atol=1e-6)
    # ... which is the integral of the velocity, v0 (1 - exp(-zeta t)) / zeta, up to O(dt)
    cont_disp = v0 * (1.0 - math.exp(-p.zeta * t_end)) / p.zeta
    assert torch.allclose(x - x0, cont_disp, rtol=p.zeta * dt, atol=1e-6)
    # the herders never move
    assert torch.allclose(h, herders)


def test_euler_error_is_first_order_in_dt():
    def final_velocity(dt):
        p = PhysicsParams(dt=dt)
        h, x, v = far_herders(1, 1, radius=1e6), torch.zeros(1, 1, 2), torch.tensor([[[1.0, 1.0]]])
        for _ in range(int(round(1.0 / dt))):
            h, x, v = one_step(h, x, vel=v, p=p)
        return v[0, 0, 0].item()

    exact = math.exp(-4.0)
    e1 = abs(final_velocity(0.02) - exact)
    e2 = abs(final_velocity(0.01) - exact)
    assert e1 / e2 == pytest.approx(2.0, rel=0.1)


# --------------------------------------------------------------------------- herder control bound
def test_herder_displacement_per_step_is_bounded_by_vh_dt(gen: torch.Generator):
    p = PhysicsParams()
    b, n = 256, 3
    herders = far_herders(b, n, radius=100.0)
    targets = torch.zeros(b, 2, 2)
    targets[:, 1] = 50.0
    u = (torch.rand(b, n, 2, generator=gen) - 0.5) * 2e6  # mostly huge requests
    u[:, 0, 1] = 3.0  # one unsaturated component
    u[:, 1, 0] = -7.5
    new_h, _, _ = one_step(herders, targets, u=u, p=p)
    disp = new_h - herders
    vdt = p.v_h * p.dt
    assert (disp.abs() <= vdt * (1 + 1e-4)).all()  # float32 rounding at |x| ~ 100
    saturated = u.abs() > p.v_h
    assert torch.allclose(disp[saturated].abs(), torch.full_like(disp[saturated], vdt), rtol=1e-4)
    assert torch.equal(torch.sign(disp[saturated]), torch.sign(u[saturated]))
    # unsaturated components move by exactly u * dt
    assert torch.allclose(disp[:, 0, 1], torch.full((b,), 3.0 * p.dt), rtol=1e-3)
    assert torch.allclose(disp[:, 1, 0], torch.full((b,), -7.5 * p.dt), rtol=1e-3)


def test_herder_displacement_exact_near_origin():
    """Away from float32 rounding: displacement equals clip(u) * dt to 1e-7."""
    p = PhysicsParams()
    herders = t((0.0, 0.0), (3.0, 0.0))
    targets = t((20.0, 20.0))
    u = t((1e9, -1e9), (2.0, -13.0))
    new_h, _, _ = one_step(herders, targets, u=u, p=p)
    expected = torch.tensor([[[0.12, -0.12], [3.02, -0.12]]])
    assert torch.allclose(new_h, expected, atol=1e-6)


def test_clip_control_is_componentwise():
    u = torch.tensor([[[30.0, -0.5], [-100.0, 12.0]]])
    assert torch.equal(clip_control(u, 12.0), torch.tensor([[[12.0, -0.5], [-12.0, 12.0]]]))


# --------------------------------------------------------------------------- repulsion directions
def test_long_range_pushes_target_away_from_herder_with_beta_over_r2(gen: torch.Generator):
    """Eq. (3) (repulsive reading): dv = dt * beta * (T - H)/|T - H|^3, magnitude beta/r^2 below the cap."""
    p = PhysicsParams()
    b = 500
    herders = uniform_disk((b, 1), 10.0, generator=gen)
    # distances in [0.3, 5]: above r_c (no short-range) and below the cap (beta/r^2 <= 444 < 1000)
    r = 0.3 + 4.7 * torch.rand(b, 1, generator=gen)
    ang = 2 * math.pi * torch.rand(b, 1, generator=gen)
    d = torch.stack([r * torch.cos(ang), r * torch.sin(ang)], dim=-1)
    targets = herders + d
    _, new_t, new_v = one_step(herders, targets, p=p)
    accel = new_v / p.dt
    expected = p.beta * d / r.unsqueeze(-1) ** 3
    assert torch.allclose(accel, expected, rtol=1e-3, atol=1e-3)
    # direction: along +(T - H), i.e. away from the herder
    cos = (accel * d).sum(-1) / (accel.norm(dim=-1) * d.norm(dim=-1))
    assert (cos > 0.9999).all()
    assert torch.allclose(accel.norm(dim=-1), p.beta / r.square(), rtol=1e-3)
    assert torch.equal(new_t, targets)  # old velocity was zero


def test_long_range_force_superposes_over_herders():
    p = PhysicsParams(force_cap=math.inf)
    herders = t((0.0, 0.0), (4.0, 0.0))
    targets = t((1.0, 1.0))
    f = herder_target_repulsion(targets, herders, p)
    d1, d2 = torch.tensor([1.0, 1.0]), torch.tensor([-3.0, 1.0])
    expected = p.beta * (d1 / d1.norm() ** 3 + d2 / d2.norm() ** 3)
    assert torch.allclose(f[0, 0], expected, rtol=1e-5)


def test_herders_are_not_pushed_by_targets_beyond_rc():
    """Herders are single integrators: dH/dt = short-range + u, the long-range term acts on targets only."""
    p = PhysicsParams()
    herders = t((0.0, 0.0), (5.0, 5.0))
    targets = t((0.3, 0.0), (5.0, 5.5))  # within the long-range zone, beyond r_c
    u = t((1.0, 2.0), (0.0, 0.0))
    new_h, _, new_v = one_step(herders, targets, u=u, p=p)
    assert torch.allclose(new_h, herders + u * p.dt, atol=1e-7)
    assert (new_v.norm(dim=-1) > 1.0).all()  # the targets, meanwhile, were pushed hard


@pytest.mark.parametrize("pair", ["target-target", "herder-target", "herder-herder"])
def test_short_range_pushes_apart_within_rc_and_vanishes_beyond(pair: str):
    p = PhysicsParams(force_cap=math.inf)
    r_in, r_out = 0.06, 0.14
    d_dir = torch.tensor([0.6, 0.8])
    far_t = t((FAR, 0.0))  # passive far-away agents so that every group is non-empty
    far_h = t((-FAR, 0.0))
    for r, inside in ((r_in, True), (r_out, False)):
        a = torch.tensor([0.0, 0.0])  # at the origin, so that b - a is exact in float32
        bpos = a + r * d_dir  # second agent, along +d from the first
        if pair == "target-target":
            herders, targets = far_h, torch.cat([t(tuple(a.tolist()), tuple(bpos.tolist())), far_t], dim=1)
            new_h, _, new_v = one_step(herders, targets, p=p)
            f_a, f_b = new_v[0, 0] / p.dt, new_v[0, 1] / p.dt
        elif pair == "herder-target":  # first agent is the herder, second the target
            herders = torch.cat([t(tuple(a.tolist())), far_h], dim=1)
            targets = torch.cat([t(tuple(bpos.tolist())), far_t], dim=1)
            new_h, _, new_v = one_step(herders, targets, p=p)
            f_a = (new_h[0, 0] - herders[0, 0]) / p.dt
            # the target also feels the long-range beta/r^2; the short-range adds alpha/r^2
            f_b = new_v[0, 0] / p.dt - p.beta * (r * d_dir) / r**3
        else:
            herders = torch.cat([t(tuple(a.tolist()), tuple(bpos.tolist())), far_h], dim=1)
            targets = far_t
            new_h, _, new_v = one_step(herders, targets, p=p)
            f_a = (new_h[0, 0] - herders[0, 0]) / p.dt
            f_b = (new_h[0, 1] - herders[0, 1]) / p.dt
            # herder-herder proximity does not disturb the far target
            assert torch.allclose(new_v, torch.zeros_like(new_v), atol=1e-6)
        if inside:
            mag = p.alpha / r**2
            assert torch.allclose(f_b, mag * d_dir, rtol=2e-3), (pair, f_b)  # b pushed along +d
            assert torch.allclose(f_a, -mag * d_dir, rtol=2e-3), (pair, f_a)  # a pushed along -d
        else:
            # alpha / r_out^2 would be ~2000 here
            assert torch.allclose(f_a, torch.zeros(2), atol=1e-2), (pair, f_a)
            assert torch.allclose(f_b, torch.zeros(2), atol=1e-2), (pair, f_b)


def test_short_range_function_matches_eq4():
    p = PhysicsParams(force_cap=math.inf)
    agents = t((0.0, 0.0), (0.05, 0.0), (0.0, 0.08), (1.0, 1.0))
    f = short_range_repulsion(agents, p)[0]
    x = agents[0]
    expected = torch.zeros(4, 2)
    for i in range(4):
        for j in range(4):
            if i == j:
                continue
            d = x[i] - x[j]
            if d.norm() <= p.r_c:
                expected[i] += p.alpha * d / d.norm() ** 3
    assert torch.allclose(f, expected, rtol=1e-5, atol=1e-3)
    assert torch.equal(f[3], torch.zeros(2))  # isolated agent feels nothing


# --------------------------------------------------------------------------- force cap
def test_pairwise_force_never_exceeds_cap(gen: torch.Generator):
    p = PhysicsParams(force_cap=1000.0)
    b = 2000
    # distances from 1e-8 to 1 m, log-uniform: covers the floor, the cap and the uncapped zone
    r = 10 ** (-8 + 8 * torch.rand(b, generator=gen))
    ang = 2 * math.pi * torch.rand(b, generator=gen)
    d = torch.stack([r * torch.cos(ang), r * torch.sin(ang)], dim=-1)
    base = torch.randn(b, 2, generator=gen)
    herders = base.unsqueeze(1)
    targets = (base + d).unsqueeze(1)
    lr = herder_target_repulsion(targets, herders, p)[:, 0]  # one pair per env
    sr = short_range_repulsion(torch.cat([targets, herders], dim=1), p)  # two agents per env
    assert (lr.norm(dim=-1) <= p.force_cap * (1 + 1e-5)).all()
    assert (sr.norm(dim=-1) <= p.force_cap * (1 + 1e-5)).all()
    # the cap is reached where beta/r^2 exceeds it (r < 0.2), and not applied elsewhere
    rr = (targets - herders)[:, 0].norm(dim=-1)  # the distance float32 actually represents
    capped = (rr > 1e-5) & (rr < 0.15)
    assert torch.allclose(lr.norm(dim=-1)[capped], torch.full((int(capped.sum()),), p.force_cap), rtol=1e-3)
    free = rr > 0.25
    assert torch.allclose(lr.norm(dim=-1)[free], p.beta / rr[free].square(), rtol=1e-3)
    # through the full step: a herder and a target 1 cm apart -> both terms at the cap, nothing more
    herders, targets = t((0.0, 0.0)), t((0.01, 0.0))
    new_h, _, new_v = one_step(herders, targets, p=p)
    assert torch.allclose(new_v[0, 0] / p.dt, torch.tensor([2 * p.force_cap, 0.0]), rtol=1e-4)
    assert torch.allclose((new_h - herders)[0, 0] / p.dt, torch.tensor([-p.force_cap, 0.0]), rtol=1e-4)


def test_uncapped_force_is_exactly_beta_over_r2(gen: torch.Generator):
    p = PhysicsParams(force_cap=math.inf)
    b = 1000
    r = 10 ** (-3 + 3 * torch.rand(b, 1, generator=gen))  # 1 mm .. 1 m
    ang = 2 * math.pi * torch.rand(b, 1, generator=gen)
    d = torch.stack([r * torch.cos(ang), r * torch.sin(ang)], dim=-1)
    herders = torch.zeros(b, 1, 2)
    f = herder_target_repulsion(d, herders, p)
    assert torch.allclose(f.norm(dim=-1), p.beta / r.square(), rtol=1e-4)
    assert torch.allclose(f, p.beta * d / r.unsqueeze(-1) ** 3, rtol=1e-4)


def test_uncapped_step_uses_exact_inverse_square():
    """Through dynamics_step: at r = 0.15 (beyond r_c) beta/r^2 = 1778 is cut to 1000 only by the cap."""
    herders, targets = t((0.0, 0.0)), t((0.0, 0.15))
    _, _, v_inf = one_step(herders, targets, p=PhysicsParams(force_cap=math.inf))
    _, _, v_cap = one_step(herders, targets, p=PhysicsParams(force_cap=1000.0))
    assert torch.allclose(v_inf[0, 0] / 0.01, torch.tensor([0.0, 40.0 / 0.15**2]), rtol=1e-4)
    assert torch.allclose(v_cap[0, 0] / 0.01, torch.tensor([0.0, 1000.0]), rtol=1e-4)


@pytest.mark.parametrize("alpha, cap", [(40.0, 1000.0), (40.0, math.inf), (0.0, 1000.0)])
def test_step_forces_equal_eq3_plus_eq4(alpha: float, cap: float, gen: torch.Generator):
    """The velocity / herder updates of a step are exactly eq. (3) + eq. (4) (+ u for herders)."""
    p = PhysicsParams(alpha=alpha, force_cap=cap)
    b, n, m = 64, 3, 6
    # a crowded box so that many pairs are within r_c and some beyond
    herders = torch.rand(b, n, 2, generator=gen) * 0.3
    targets = torch.rand(b, m, 2, generator=gen) * 0.3
    vel = torch.randn(b, m, 2, generator=gen)
    u = torch.randn(b, n, 2, generator=gen) * 20
    noise = torch.randn(b, m, 2, generator=gen)
    new_h, new_t, new_v = dynamics_step(herders, targets, vel, u, noise, p)
    short = short_range_repulsion(torch.cat([targets, herders], dim=1), p) if alpha > 0 else torch.zeros(b, n + m, 2)
    f_t = herder_target_repulsion(targets, herders, p) + short[:, :m]
    exp_v = vel + (-p.zeta * vel + f_t) * p.dt + p.sigma * math.sqrt(p.dt) * noise
    exp_h = herders + (short[:, m:] + u.clamp(-p.v_h, p.v_h)) * p.dt
    scale = 1.0 if math.isfinite(cap) else 1e3  # uncapped forces reach ~1e5; compare relatively
    assert torch.allclose(new_v, exp_v, rtol=1e-4, atol=1e-3 * scale)
    assert torch.allclose(new_h, exp_h, rtol=1e-4, atol=1e-5 * scale)
    assert torch.equal(new_t, targets + vel * p.dt)


# --------------------------------------------------------------------------- gradients
def test_physics_gradient_matches_finite_differences() -> None:
    """APG relies on exact gradients through the dynamics: d(cost)/d(u) against central differences."""
    p = PhysicsParams(dt=0.05, alpha=40.0)
    g = torch.Generator().manual_seed(0)
    h0 = torch.tensor([[[3.0, 9.0], [-6.0, 2.0]]], dtype=torch.float64)
    t0 = torch.tensor([[[2.0, 7.5], [-4.0, 1.0], [0.5, -8.0]]], dtype=torch.float64)
    v0 = torch.zeros_like(t0)
    noise = [torch.randn(1, 3, 2, generator=g, dtype=torch.float64) for _ in range(3)]

    def cost(u: torch.Tensor) -> torch.Tensor:
        h, t, v = h0, t0, v0
        for k in range(3):
            h, t, v = dynamics_step(h, t, v, u, noise[k], p)
        return t.norm(dim=-1).sum()

    u = torch.tensor([[[-2.0, -5.0], [4.0, 1.0]]], dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(cost(u), u)
    eps = 1e-6
    fd = torch.zeros_like(u)
    for idx in [(0, 0, 0), (0, 0, 1), (0, 1, 0), (0, 1, 1)]:
        e = torch.zeros_like(u)
        e[idx] = eps
        fd[idx] = (cost(u.detach() + e) - cost(u.detach() - e)) / (2 * eps)
    torch.testing.assert_close(grad, fd, rtol=1e-5, atol=1e-8)
    assert grad.abs().sum() > 0, "the herders' velocities must reach the targets through the repulsion"


def _forces_as_pairs_of_vectors(targets: torch.Tensor, herders: torch.Tensor, p: PhysicsParams,
                                beta: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Eqs. (3)-(4) under the force cap, with every pair's X_i - X_j as one [B, K, K, 2] tensor: the
    form every shipped APG driver was trained through (its backward fixes the gradients' last bits)."""
    assert beta is None and p.cohesion is None and p.contact == "force_cap"
    m = targets.shape[-2]
    x = torch.cat([targets, herders], dim=-2)
    diff = x.unsqueeze(-2) - x.unsqueeze(-3)
    r2 = diff.square().sum(dim=-1).clamp_min(p.min_distance**2)
    inv_r2 = r2.reciprocal()
    rows = torch.arange(x.shape[-2]) < m
    long_mask = (rows.unsqueeze(-1) & ~rows.unsqueeze(-2)).to(x.dtype)
    mag = (p.beta * inv_r2).clamp_max(p.force_cap) * long_mask
    if p.alpha > 0.0:
        mag = mag + (p.alpha * inv_r2).clamp_max(p.force_cap) * (r2 <= p.r_c**2).to(x.dtype)
    force = (diff * (mag * inv_r2.sqrt()).unsqueeze(-1)).sum(dim=-2)
    return force[..., :m, :], force[..., m:, :]


# 0: the training physics APG runs in, where the per-coordinate backward differs (this case fails on
# it); 40: the evaluation physics, where the two backwards happen to agree on these inputs
@pytest.mark.parametrize("alpha", [0.0, 40.0])
def test_physics_gradients_are_those_of_the_pairwise_vector_form_to_the_bit(alpha: float,
                                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Without autograd the forces are computed per coordinate (faster, the same values to the bit
    at N=2, M=5); where autograd records (APG), a rollout must also have the gradients of the
    [B, K, K, 2] form, bit for bit, or APG from a shipped recipe trains a different driver."""
    from shepherd.physics import dynamics

    p = PhysicsParams(alpha=alpha)
    g = torch.Generator().manual_seed(3)
    t0 = torch.randn(256, 5, 2, generator=g) * 3
    h0 = t0[:, :2] + torch.randn(256, 2, 2, generator=g)  # many pairs within r_c and the cap
    v0 = torch.randn(256, 5, 2, generator=g)
    xi = [torch.randn(256, 5, 2, generator=g) for _ in range(4)]
    u0 = torch.randn(256, 2, 2, generator=g) * 5

    def rollout() -> tuple[torch.Tensor, torch.Tensor]:
        u = u0.clone().requires_grad_()
        h, t, v = h0, t0, v0
        for k in range(4):
            h, t, v = dynamics.dynamics_step(h, t, v, u * (k + 1), xi[k], p)
        (t.square().sum() + h.square().sum()).backward()
        return torch.cat([h, t], dim=-2).detach(), u.grad

    ours = rollout()
    monkeypatch.setattr(dynamics, "interaction_forces", _forces_as_pairs_of_vectors)
    theirs = rollout()
    assert torch.equal(ours[0], theirs[0]) and torch.equal(ours[1], theirs[1])
    monkeypatch.undo()
    with torch.no_grad():  # the per-coordinate pass gives the same forces
        forces = dynamics.interaction_forces(t0, h0, p)
        assert all(torch.equal(a, b) for a, b in zip(forces, _forces_as_pairs_of_vectors(t0, h0, p)))


# --------------------------------------------------------------------------- long-run stability
def test_long_random_run_stays_finite_even_from_coincident_agents(gen: torch.Generator):
    p = PhysicsParams(dt=0.01, alpha=40.0)
    b, n, m = 64, 2, 5
    pts = uniform_disk((b, n + m), 5.0, generator=gen)
    herders, targets = pts[:, :n].clone(), pts[:, n:].clone()
    targets[:, 0] = herders[:, 0]  # target exactly on a herder
    targets[:, 2] = targets[:, 1]  # two coincident targets
    herders[:, 1] = targets[:, 3]  # second herder on another target
    targets[:8] = 0.0  # a few envs with *all* targets coincident
    herders[:8] = 0.0  # ... and all herders on them
    vel = torch.zeros(b, m, 2)
    for k in range(3000):
        u = (torch.rand(b, n, 2, generator=gen) - 0.5) * 40.0
        noise = torch.randn(b, m, 2, generator=gen)
        herders, targets, vel = dynamics_step(herders, targets, vel, u, noise, p)
        if k % 250 == 0 or k == 2999:
            assert torch.isfinite(herders).all() and torch.isfinite(targets).all() and torch.isfinite(vel).all(), k
    # the state is not only finite but physically sane: velocities are bounded by a few hundred m/s
    assert vel.abs().max().item() < 1e3


def test_coincident_agents_give_finite_forces():
    p = PhysicsParams()
    herders = t((1.0, 1.0))
    targets = t((1.0, 1.0), (1.0, 1.0))
    new_h, new_t, new_v = one_step(herders, targets, p=p)
    for x in (new_h, new_t, new_v):
        assert torch.isfinite(x).all()


# --------------------------------------------------------------------------- initial conditions
def test_uniform_disk_is_area_uniform_and_inside(gen: torch.Generator):
    radius = 25.0
    pts = uniform_disk((200000,), radius, generator=gen)
    assert pts.shape == (200000, 2)
    r = pts.norm(dim=-1)
    assert (r <= radius * (1 + 1e-6)).all()
    assert (r < radius / 2).float().mean().item() == pytest.approx(0.25, abs=0.005)
    assert (r < radius * 0.9).float().mean().item() == pytest.approx(0.81, abs=0.005)
    assert r.mean().item() == pytest.approx(2 * radius / 3, rel=0.01)  # E|r| = 2R/3 for a uniform disk
    assert pts.mean(0).abs().max().item() < 0.1  # isotropic
    # per-quadrant mass is 1/4
    q = ((pts[:, 0] > 0).long() * 2 + (pts[:, 1] > 0).long())
    counts = torch.bincount(q, minlength=4).float() / len(q)
    assert torch.allclose(counts, torch.full((4,), 0.25), atol=0.005)


def test_uniform_disk_shape_and_generator_reproducibility():
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    a = uniform_disk((3, 7), 2.0, generator=g1)
    bb = uniform_disk((3, 7), 2.0, generator=g2)
    assert a.shape == (3, 7, 2)
    assert torch.equal(a, bb)


def test_episode_initial_conditions_depend_only_on_seed_and_episode():
    h_all, t_all = episode_initial_conditions(7, torch.arange(10), 2, 5, 25.0)
    assert h_all.shape == (10, 2, 2) and t_all.shape == (10, 5, 2)
    h_sub, t_sub = episode_initial_conditions(7, torch.tensor([3, 4]), 2, 5, 25.0)
    assert torch.equal(h_sub, h_all[3:5]) and torch.equal(t_sub, t_all[3:5])
    h_rev, t_rev = episode_initial_conditions(7, torch.tensor([9, 0]), 2, 5, 25.0)
    assert torch.equal(h_rev[0], h_all[9]) and torch.equal(t_rev[1], t_all[0])
    # global RNG state does not matter
    torch.manual_seed(999)
    torch.rand(100)
    h_again, _ = episode_initial_conditions(7, torch.arange(10), 2, 5, 25.0)
    assert torch.equal(h_again, h_all)
    # different episodes and different seeds differ
    assert not torch.equal(h_all[0], h_all[1])
    h_other, t_other = episode_initial_conditions(8, torch.arange(10), 2, 5, 25.0)
    assert not torch.equal(h_other, h_all) and not torch.equal(t_other, t_all)
    # all inside the start disk
    assert (torch.cat([h_all, t_all], 1).norm(dim=-1) <= 25.0 * (1 + 1e-6)).all()


# --------------------------------------------------------------------------- goal trajectories
def test_static_goal_is_constant():
    g = StaticGoal(center=(1.5, -2.0))
    times = torch.tensor([0.0, 1.0, 37.5, 150.0, 1e4])
    c = g(times)
    assert c.shape == (5, 2)
    assert torch.equal(c, torch.tensor([[1.5, -2.0]]).expand(5, 2))
    assert torch.equal(StaticGoal()(times), torch.zeros(5, 2))


def test_linear_goal_moves_at_its_velocity():
    g = LinearGoal(start=(-3.0, 1.0), velocity=(0.2, -0.1))
    times = torch.tensor([0.0, 1.0, 10.0, 55.5])
    c = g(times)
    expected = torch.tensor([-3.0, 1.0]) + times.unsqueeze(-1) * torch.tensor([0.2, -0.1])
    assert torch.allclose(c, expected, atol=1e-6)
    # finite-difference velocity
    dc = (g(torch.tensor([20.0])) - g(torch.tensor([10.0]))) / 10.0
    assert torch.allclose(dc, torch.tensor([[0.2, -0.1]]), atol=1e-6)


def test_sigmoid_goal_goes_from_start_to_end():
    g = SigmoidGoal(start=(-15.0, -15.0), end=(15.0, 15.0), duration=150.0)
    c = g(torch.tensor([0.0, 150.0, 300.0]))
    assert torch.allclose(c[0], torch.tensor([-15.0, -15.0]), atol=1e-5)
    assert torch.allclose(c[1], torch.tensor([15.0, 15.0]), atol=1e-5)
    assert torch.allclose(c[2], torch.tensor([15.0, 15.0]), atol=1e-5)  # stays at the end
    times = torch.linspace(0.0, 150.0, 301)
    path = g(times)
    assert (path.diff(dim=0) >= -1e-6).all()  # monotone in both coordinates
    # midpoint is the centre of symmetry of the logistic
    assert torch.allclose(g(torch.tensor([75.0]))[0], torch.tensor([0.0, 0.0]), atol=1e-5)
    # inside the start disk (rho_0 = 25) all along, as the tracking experiment requires
    assert (path.norm(dim=-1) <= 25.0).all()
    # slow goal: its peak speed is a small fraction of the herders' v_h = 12 m/s
    speed = path.diff(dim=0).norm(dim=-1) / (150.0 / 300)
    assert speed.max().item() < 12.0 / 10


def test_fraction_inside_counts_boundary_and_batches():
    targets = torch.tensor([[[0.0, 0.0], [5.0, 0.0], [5.01, 0.0], [3.0, 4.0]],
                            [[10.0, 10.0], [11.0, 10.0], [0.0, 0.0], [20.0, 20.0]]])
    center = torch.tensor([[0.0, 0.0], [10.0, 10.0]])
    chi = fraction_inside(targets, center, 5.0)
    assert torch.allclose(chi, torch.tensor([0.75, 0.5]))
