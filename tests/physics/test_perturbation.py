"""Per-environment constants (the robustness analysis): exact agreement with the scalar physics,
draws that depend only on (seed, episode index), and the floor."""

from __future__ import annotations

import pytest
import torch

from shepherd.physics import (PERTURBABLE, EnvPhysics, Perturbation, PhysicsParams, ScenarioParams, ShepherdSim,
                              draw_physics, episode_physics)
from shepherd.physics.dynamics import dynamics_step


def _state(b: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(b, 2, 2, generator=g) * 10, torch.randn(b, 5, 2, generator=g) * 10,
            torch.randn(b, 5, 2, generator=g), torch.randn(b, 2, 2, generator=g) * 12, torch.randn(b, 5, 2, generator=g))


@pytest.mark.parametrize("p", [PhysicsParams(), PhysicsParams(alpha=0.0, dt=0.05),
                               PhysicsParams(sigma=3.3, zeta=4.7, beta=37.1, dt=0.013)])
def test_equal_per_env_values_reproduce_the_scalar_physics_exactly(p):
    h, t, v, u, noise = _state(64)
    scalar = dynamics_step(h, t, v, u, noise, p)
    per_env = dynamics_step(h, t, v, u, noise, p, EnvPhysics.nominal(p, 64))
    for a, b in zip(scalar, per_env):
        assert torch.equal(a, b)


def test_each_env_runs_its_own_constants():
    """Env i with per-env values behaves as a scalar run with env i's values."""
    p = PhysicsParams()
    h, t, v, u, noise = _state(3)
    env = EnvPhysics(torch.tensor([1.0, 3.0, 5.0]), torch.tensor([2.0, 4.0, 6.0]), torch.tensor([20.0, 40.0, 60.0]))
    out = dynamics_step(h, t, v, u, noise, p, env)
    for i in range(3):
        q = PhysicsParams(sigma=float(env.sigma[i]), zeta=float(env.zeta[i]), beta=float(env.beta[i]))
        ref = dynamics_step(h[i:i + 1], t[i:i + 1], v[i:i + 1], u[i:i + 1], noise[i:i + 1], q)
        for a, b in zip(out, ref):
            torch.testing.assert_close(a[i:i + 1], b, rtol=1e-6, atol=1e-6)


def test_episode_draws_depend_only_on_seed_and_episode_index():
    p, pert = PhysicsParams(), Perturbation(scale=0.2)
    whole, _ = episode_physics(7, torch.arange(10), p, pert)
    parts = [episode_physics(7, ids, p, pert)[0] for ids in (torch.arange(0, 3), torch.arange(3, 10))]
    for k in PERTURBABLE:
        assert torch.equal(getattr(whole, k), torch.cat([getattr(q, k) for q in parts]))
    other, _ = episode_physics(8, torch.arange(10), p, pert)
    assert not torch.equal(whole.sigma, other.sigma)


def test_draws_have_the_requested_spread_and_only_the_named_constants_move():
    p = PhysicsParams()
    values, floored = draw_physics(p, Perturbation(scale=0.2, params=("sigma", "beta")), 20000,
                                   torch.Generator().manual_seed(0))
    for k in ("sigma", "beta"):
        x = getattr(values, k)
        assert abs(float(x.mean()) / getattr(p, k) - 1) < 0.01
        assert abs(float(x.std()) / getattr(p, k) - 0.2) < 0.01
    assert torch.equal(values.zeta, torch.full((20000,), p.zeta))
    assert not floored.any()


def test_the_floor_raises_low_draws_and_counts_them():
    values, floored = draw_physics(PhysicsParams(), Perturbation(scale=2.0, floor=0.05), 4000,
                                   torch.Generator().manual_seed(0))
    assert float(values.sigma.min()) == pytest.approx(0.05 * 3.0)
    assert bool(floored[:, 0].any()) and torch.equal(floored[:, 0], values.sigma == 0.05 * 3.0)


def test_a_perturbed_sim_draws_at_reset_and_keeps_explicit_values():
    sc = ScenarioParams(perturbation=Perturbation(scale=0.2))
    sim = ShepherdSim(sc, 4, seed=0)
    sim.reset()
    assert sim.env_physics is not None and len(set(sim.env_physics.sigma.tolist())) == 4
    given = EnvPhysics(torch.tensor([1.0, 2.0]), torch.tensor([3.0, 4.0]), torch.tensor([5.0, 6.0]))
    mask = torch.tensor([True, False, True, False])
    kept = sim.env_physics.sigma[1].item()
    sim.reset(mask, physics=given)
    assert sim.env_physics.sigma.tolist()[::2] == [1.0, 2.0] and sim.env_physics.sigma[1].item() == kept
    nominal = ShepherdSim(ScenarioParams(), 4, seed=0)
    nominal.reset()
    assert nominal.env_physics is None  # the nominal path never builds per-env tensors
