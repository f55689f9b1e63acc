"""The velocity-aware driver (``features="relative_velocity"``): its inputs, that a ``relative``
driver widens into it as the same function, that every caller hands it the chased target's own
velocity (and that a caller without velocities is refused), its file round trip, and that APG
widens a shipped driver and trains the new weights through the velocity."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor, widen_to_velocity
from shepherd.models.mlp import hidden_sizes
from shepherd.physics.simulator import ScenarioParams
from shepherd.policy_io import load_driving_policy, save_driving_policy, shipped_policy_path
from shepherd.tasks import drive_selected


def _velocity_policy(seed: int = 0) -> DrivingPolicy:
    """A velocity driver whose velocity weights are not zero (an untrained one), so V matters."""
    torch.manual_seed(seed)
    return DrivingPolicy("ppo", GaussianDrivingActor([16, 16], 8.0, DrivingFeatures("relative_velocity", 25.0)).eval())


def test_velocity_features_are_the_relative_ones_plus_the_velocity() -> None:
    h, t, v = torch.tensor([[3.0, -4.0]]), torch.tensor([[6.0, 8.0]]), torch.tensor([[1.5, -0.5]])
    feats = DrivingFeatures("relative_velocity", 25.0)
    assert feats.obs_dim == 6 and feats.dim == 6 and feats.reads_velocity and not feats.goal_aware
    out = feats(torch.cat([h, t, v], dim=-1))
    torch.testing.assert_close(out, torch.tensor([[6.0 / 25, 8.0 / 25, 3.0 / 25, 12.0 / 25, 1.5, -0.5]]))


def test_widening_a_shipped_driver_keeps_its_velocities_for_every_target_velocity() -> None:
    shipped = load_driving_policy(shipped_policy_path("driving_herd_robust"))
    wide = DrivingPolicy("ppo", widen_to_velocity(shipped.net)).eval()
    assert wide.reads_velocity and not shipped.reads_velocity
    g = torch.Generator().manual_seed(0)
    h, t = torch.randn(64, 2, 2, generator=g) * 10, torch.randn(64, 2, 2, generator=g) * 10
    with torch.no_grad():
        base = shipped(h, t)
        for scale in (0.0, 1.0, 30.0):
            v = torch.randn(64, 2, 2, generator=g) * scale
            torch.testing.assert_close(wide(h, t, velocity=v), base, rtol=0, atol=1e-6)
    first = wide.net.net[0]
    assert first.in_features == 6 and torch.equal(first.weight[:, 4:], torch.zeros(first.out_features, 2))


def test_only_a_relative_driver_widens() -> None:
    goal = GaussianDrivingActor([8], 8.0, DrivingFeatures("relative_goal", 25.0))
    with pytest.raises(ValueError, match=r"features='relative_goal'.*allowed a relative driver"):
        widen_to_velocity(goal)
    relative = GaussianDrivingActor([8, 4], 8.0, DrivingFeatures("relative", 25.0))
    assert hidden_sizes(widen_to_velocity(relative).net) == [8, 4]


def test_a_velocity_driver_without_a_velocity_is_refused() -> None:
    pol = _velocity_policy()
    with pytest.raises(ValueError, match=r"reads the chased target's velocity.*pass velocity \(m/s"):
        pol(torch.zeros(3, 2), torch.ones(3, 2))
    with pytest.raises(ValueError, match=r"chased target's velocity.*pass velocity \(m/s, the env's target_vel"):
        drive_selected(pol, torch.zeros(1, 2, 2), torch.ones(1, 3, 2), torch.zeros(1, 2, dtype=torch.long))


def test_drive_selected_hands_each_herder_its_own_targets_velocity() -> None:
    pol = _velocity_policy()
    g = torch.Generator().manual_seed(2)
    b, n, m = 4, 3, 5
    h, t, v = torch.randn(b, n, 2, generator=g) * 10, torch.randn(b, m, 2, generator=g) * 10, torch.randn(b, m, 2, generator=g)
    sel = torch.randint(0, m, (b, n), generator=g)
    with torch.no_grad():
        u = drive_selected(pol, h, t, sel, velocities=v)
        expected = torch.stack([torch.stack([pol(h[i, j], t[i, sel[i, j]], velocity=v[i, sel[i, j]])
                                             for j in range(n)]) for i in range(b)])
        torch.testing.assert_close(u, expected)
        other = v.clone()
        other[torch.arange(b), sel[:, 0]] += 3.0  # the first herder's target moves differently
        assert not torch.allclose(drive_selected(pol, h, t, sel, velocities=other)[:, 0], u[:, 0])


def test_velocity_driver_file_round_trip(tmp_path) -> None:
    pol = _velocity_policy()
    arch = {"hidden": [16, 16], "features": "relative_velocity", "v_h": 8.0, "feature_scale": 25.0, "bins": 5}
    back = load_driving_policy(save_driving_policy(pol, arch, tmp_path / "vel.pt"))
    h, t, v = torch.randn(20, 2) * 10, torch.randn(20, 2) * 10, torch.randn(20, 2)
    assert back.reads_velocity
    with torch.no_grad():
        assert torch.equal(back(h, t, velocity=v), pol(h, t, velocity=v))


def test_apg_widens_the_shipped_driver_and_trains_through_the_velocity() -> None:
    from shepherd.algorithms.apg import APG, APGConfig

    base = ScenarioParams()
    scenario = dataclasses.replace(base, physics=dataclasses.replace(base.physics, dt=0.05))
    cfg = APGConfig(num_envs=32, rollout_steps=10, lr=1e-3, init_actor="driving_herd_robust",
                    features="relative_velocity")
    algo = APG(cfg, scenario, generator=torch.Generator().manual_seed(0))
    assert algo.actor_net.features.reads_velocity and cfg.features == "relative_velocity"
    assert algo.policy_arch()["features"] == "relative_velocity"
    first = algo.actor_net.net[0]
    assert torch.equal(first.weight[:, 4:], torch.zeros(first.out_features, 2))
    stats = algo.train_iteration()
    assert stats["grad_norm"] > 0
    assert first.weight[:, 4:].abs().max() > 0, "the velocity columns take gradient: the cost depends on V"
    # a relative run keeps the shipped driver's inputs
    plain = APG(dataclasses.replace(cfg, features="relative"), scenario, generator=torch.Generator().manual_seed(0))
    assert not plain.actor_net.features.reads_velocity
