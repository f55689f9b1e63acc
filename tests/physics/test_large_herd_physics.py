"""The large-herd form of the pairwise forces (``M >= SPLIT_MIN_TARGETS``): pairs split by kind,
target pairs within r_c found by sort-and-sweep. It must give eqs. (3) + (4) as the reference
forms and the fused pass do, in every regime: pairs within r_c, coincident agents, crowds that
overflow the sweep window, no short range (training physics), no cap, per-env beta, gradients
and a compiled step."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.physics import dynamics
from shepherd.physics.dynamics import (SPLIT_MIN_TARGETS, SWEEP_WINDOW, EnvPhysics, PhysicsParams,
                                       compiled_dynamics_step, dynamics_step, herder_target_repulsion,
                                       interaction_forces, short_range_repulsion)


def reference(targets: torch.Tensor, herders: torch.Tensor, p: PhysicsParams) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. (3) on targets plus eq. (4) among all agents, from the reference forms."""
    m = targets.shape[1]
    short = (short_range_repulsion(torch.cat([targets, herders], dim=1), p) if p.alpha > 0
             else torch.zeros(targets.shape[0], m + herders.shape[1], 2, dtype=targets.dtype))
    return herder_target_repulsion(targets, herders, p) + short[:, :m], short[:, m:]


def herd(b: int, n: int, m: int, box: float, gen: torch.Generator, dtype=torch.float64):
    """Agents uniform in a ``box`` m square, with planted pairs: two targets 3 cm apart, two
    coincident targets, a target 2 cm from a herder and two herders 5 cm apart."""
    t = (torch.rand(b, m, 2, generator=gen, dtype=dtype) - 0.5) * box
    h = (torch.rand(b, n, 2, generator=gen, dtype=dtype) - 0.5) * box
    t[:, 1] = t[:, 0] + torch.tensor([0.03, 0.0], dtype=dtype)
    t[:, 3] = t[:, 2]
    t[:, 4] = h[:, 0] + torch.tensor([0.0, 0.02], dtype=dtype)
    h[:, 1] = h[:, 0] + torch.tensor([0.05, 0.0], dtype=dtype)
    return t, h


@pytest.fixture
def gen() -> torch.Generator:
    return torch.Generator().manual_seed(7)


@pytest.mark.parametrize("alpha, cap", [(40.0, 1000.0), (40.0, math.inf), (0.0, 1000.0)])
@pytest.mark.parametrize("m, box", [(SPLIT_MIN_TARGETS, 4.0), (50, 30.0), (40, 0.3)])
def test_large_herd_forces_equal_eq3_plus_eq4(alpha: float, cap: float, m: int, box: float, gen) -> None:
    """4 m and 30 m boxes take the sweep; 40 targets in 0.3 m overflow its window and go dense."""
    p = PhysicsParams(alpha=alpha, force_cap=cap)
    targets, herders = herd(32, 5, m, box, gen)
    got_t, got_h = interaction_forces(targets, herders, p)
    exp_t, exp_h = reference(targets, herders, p)
    torch.testing.assert_close(got_t, exp_t, rtol=1e-10, atol=1e-9)
    torch.testing.assert_close(got_h, exp_h, rtol=1e-10, atol=1e-9)
    if alpha > 0:  # the planted pairs are felt: the short range is not silently dropped
        assert got_h.abs().max() > 100.0


def test_sweep_finds_every_pair_within_r_c(gen) -> None:
    """Target pairs of the sweep against the dense M^2 form, on a spread where many pairs are
    within r_c (and the window does not overflow), and the planted coincident pair gives 0."""
    p = PhysicsParams()
    targets, _ = herd(64, 2, 60, 8.0, gen)
    xs = targets[..., 0].sort(dim=-1).values
    assert not bool((xs[:, SWEEP_WINDOW:] - xs[:, :-SWEEP_WINDOW] <= p.r_c).any()), "this spread must take the sweep"
    dense = dynamics._short_range_terms(targets.unsqueeze(-2) - targets.unsqueeze(-3), p).sum(dim=-2)
    near = (targets.unsqueeze(-2) - targets.unsqueeze(-3)).norm(dim=-1) <= p.r_c
    assert near.sum() - near.shape[0] * near.shape[1] > 100  # off-diagonal pairs within r_c
    torch.testing.assert_close(dynamics._near_target_repulsion(targets, p), dense, rtol=1e-12, atol=1e-9)


def test_float32_large_herd_matches_the_fused_pass_to_rounding(gen, monkeypatch: pytest.MonkeyPatch) -> None:
    p = PhysicsParams()
    targets, herders = herd(50, 10, 100, 40.0, gen, dtype=torch.float32)
    split = interaction_forces(targets, herders, p)
    monkeypatch.setattr(dynamics, "SPLIT_MIN_TARGETS", 10**9)
    fused = interaction_forces(targets, herders, p)
    for a, b in zip(split, fused):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-3)  # forces reach the 1000 cap


def test_per_env_beta_on_the_large_herd_path(gen) -> None:
    targets, herders = herd(6, 5, 30, 20.0, gen)
    beta = torch.tensor([20.0, 30.0, 40.0, 50.0, 60.0, 70.0], dtype=torch.float64)
    got = interaction_forces(targets, herders, PhysicsParams(), beta)[0]
    for k in range(6):
        exp = reference(targets[k:k + 1], herders[k:k + 1], PhysicsParams(beta=float(beta[k])))[0]
        torch.testing.assert_close(got[k:k + 1], exp, rtol=1e-10, atol=1e-9)


def test_large_herd_step_has_gradients(gen) -> None:
    """APG differentiates through the step; per-env nominal physics reproduces the scalar path."""
    p = PhysicsParams(dt=0.05)
    targets, herders = herd(4, 5, 30, 10.0, gen)
    u = torch.zeros_like(herders, requires_grad=True)
    v, noise = torch.zeros_like(targets), torch.zeros_like(targets)
    h1, t1, v1 = dynamics_step(herders, targets, v, u, noise, p)  # u moves the herders,
    _, _, v2 = dynamics_step(h1, t1, v1, u, noise, p)  # whose repulsion then moves the targets
    (grad,) = torch.autograd.grad(v2.square().sum(), u)
    assert torch.isfinite(grad).all() and grad.abs().sum() > 0
    f32 = [x.float() for x in (herders, targets, v, torch.ones_like(herders), noise)]
    eager = dynamics_step(*f32, p)
    env = EnvPhysics.nominal(p, 4)
    for a, b in zip(dynamics_step(*f32, p, env), eager):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-5)


@pytest.mark.slow  # a cold torch.compile takes about 45 s
def test_large_herd_step_compiles(gen) -> None:
    """The simulator may compile the step (the sweep runs eagerly)."""
    p = PhysicsParams(dt=0.05)
    targets, herders = herd(4, 5, 30, 10.0, gen)
    v, noise = torch.zeros_like(targets), torch.zeros_like(targets)
    f32 = [x.float() for x in (herders, targets, v, torch.ones_like(herders), noise)]
    eager = dynamics_step(*f32, p)
    compiled = compiled_dynamics_step(dynamic=False)(*f32, p)
    for a, b in zip(compiled, eager):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-4)
