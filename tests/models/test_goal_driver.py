"""The goal-aware driver (``features="relative_goal"``): its inputs, where the goal radius comes
from, its file round trip, and that distilling it at two goals learns both (P2P's polar driving
parks at rho_G + margin inside the goal and pushes from behind outside it, so one pair (H, T)
needs different velocities at different goals)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from shepherd.controllers import DrivingController
from shepherd.experiment.imitation import distill_driver, driving_goal_scenarios, driving_pairs, polar_driving_labels
from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor
from shepherd.physics.simulator import ScenarioParams
from shepherd.policy_io import load_driving_policy, save_driving_policy, shipped_policy_path


def _policy(seed: int = 0, hidden=(32, 32)) -> DrivingPolicy:
    torch.manual_seed(seed)
    return DrivingPolicy("ppo", GaussianDrivingActor(list(hidden), 8.0, DrivingFeatures("relative_goal", 25.0)).eval())


def test_goal_features_are_the_relative_ones_plus_the_goal_radius() -> None:
    h, t = torch.tensor([[3.0, -4.0]]), torch.tensor([[6.0, 8.0]])
    obs = torch.cat([h, t], dim=-1)
    goal = DrivingFeatures("relative_goal", 25.0)(obs, 7.0)
    rel = DrivingFeatures("relative", 25.0)(obs)
    assert goal.shape == (1, 6)
    torch.testing.assert_close(goal[:, :4], rel)
    torch.testing.assert_close(goal[:, 4:], torch.tensor([[7.0, 10.0 - 7.0]]) / 25.0)  # rho_G, |T| - rho_G


def test_goal_features_need_a_goal_radius() -> None:
    with pytest.raises(ValueError, match="goal_radius"):
        DrivingFeatures("relative_goal", 25.0)(torch.zeros(3, 4))
    # the default given at construction (what a training run on one goal sets) is used when a call gives none
    feats = DrivingFeatures("relative_goal", 25.0, goal_radius=5.0)
    torch.testing.assert_close(feats(torch.zeros(3, 4)), feats(torch.zeros(3, 4), 5.0))


def test_per_pair_radii_equal_one_radius_per_call() -> None:
    pol = _policy()
    g = torch.Generator().manual_seed(1)
    h, t = torch.randn(2, 7, 2, generator=g) * 10, torch.randn(2, 7, 2, generator=g) * 10
    per_pair = pol(h, t, torch.full((2, 7), 9.0))
    torch.testing.assert_close(per_pair, pol(h, t, 9.0))
    assert not torch.allclose(pol(h, t, 9.0), pol(h, t, 4.0))  # the radius is an input, not decoration


def test_goal_driver_file_round_trip(tmp_path) -> None:
    pol = _policy()
    arch = {"hidden": [32, 32], "features": "relative_goal", "v_h": 8.0, "feature_scale": 25.0, "bins": 5}
    path = save_driving_policy(pol, arch, tmp_path / "goal_driver.pt")
    back = load_driving_policy(path)
    assert back.goal_aware and not load_driving_policy(shipped_policy_path("driving_herd_bc")).goal_aware
    h, t = torch.randn(50, 2) * 10, torch.randn(50, 2) * 10
    assert torch.equal(back(h, t, 6.0), pol(h, t, 6.0))


def test_driving_controller_feeds_the_scenario_goal_radius() -> None:
    pol = _policy()
    scenario = dataclasses.replace(ScenarioParams(n_herders=1, n_targets=1), goal_radius=9.0)
    ctrl = DrivingController(scenario, pol)
    h, t = torch.tensor([[[12.0, 1.0]]]), torch.tensor([[[8.0, 0.5]]])
    u, sel = ctrl.act(h, t, torch.zeros(1, 2), None)
    assert torch.equal(u, pol(h, t, 9.0))
    assert not torch.allclose(u, pol(h, t, 5.0))


@pytest.mark.slow  # a training run (~25 s)
def test_distilling_at_two_goals_learns_each_goal() -> None:
    """After a short distillation over rho_G in {5, 12}, the driver fits P2P's labels at each goal
    better than the other goal's labels do: it uses the radius it is given."""
    torch.manual_seed(0)
    actor = GaussianDrivingActor([64, 64, 64], ScenarioParams().physics.v_h, DrivingFeatures("relative_goal", 25.0))
    base = ScenarioParams()
    history = distill_driver(actor, base, samples=100_000, steps=1500, goal_radii=[5.0, 12.0])  # ~10 s
    assert history[-1] < history[0] / 3
    g = torch.Generator().manual_seed(5)
    small, large = driving_goal_scenarios(base, [5.0, 12.0])
    h, t = driving_pairs(20_000, large, g)
    inside = (t.norm(dim=-1) > 6.0) & (t.norm(dim=-1) < 11.0)  # inside the 12 m goal, outside the 5 m one
    h, t = h[inside], t[inside]
    with torch.no_grad():
        u = actor.mean(torch.cat([h, t], dim=-1), 12.0)
    own = (u - polar_driving_labels(h, t, large)).square().mean()
    other = (u - polar_driving_labels(h, t, small)).square().mean()
    assert own < 0.6 * other, (float(own), float(other))  # 14 against 30 (m/s)^2 when written


def test_goal_scenarios_widen_the_start_disk_like_the_scaling_presets() -> None:
    base = ScenarioParams()  # rho_0 = 25 m
    radii = [sc.start_radius for sc in driving_goal_scenarios(base, [5.0, 10.0, 14.14])]
    assert radii == pytest.approx([25.0, 25.0, 35.35])


def test_distilling_goal_radii_needs_a_goal_aware_actor() -> None:
    actor = GaussianDrivingActor([8], 8.0, DrivingFeatures("relative", 25.0))
    with pytest.raises(ValueError, match="relative_goal"):
        distill_driver(actor, ScenarioParams(), samples=100, steps=1, goal_radii=[5.0])


@pytest.mark.parametrize("fraction", [0.0, -0.5, 1.5])
def test_aim_fraction_out_of_range_is_refused(fraction: float) -> None:
    actor = GaussianDrivingActor([8], 8.0, DrivingFeatures("relative_goal", 25.0))
    with pytest.raises(ValueError, match=r"aim_fraction=.*allowed \(0, 1\]"):
        distill_driver(actor, ScenarioParams(), samples=100, steps=1, goal_radii=[5.0], aim_fraction=fraction)


def test_aim_fraction_labels_are_p2p_at_the_smaller_goal(monkeypatch) -> None:
    """The labels of ``aim_fraction = 0.5`` at rho_G = 10 m are P2P's driving for a 5 m goal, while the
    actor is told 10 m."""
    import shepherd.experiment.imitation as imitation

    seen = {}

    def spy_fit(net, loss_fn, n, sample, steps, generator=None, **kw):
        obs, u, rg = sample(64)
        seen.update(obs=obs, u=u, rg=rg)
        return [0.0]

    monkeypatch.setattr(imitation, "fit", spy_fit)
    actor = GaussianDrivingActor([8], 8.0, DrivingFeatures("relative_goal", 25.0))
    imitation.distill_driver(actor, ScenarioParams(), samples=64, steps=1, goal_radii=[10.0], aim_fraction=0.5)
    h, t = seen["obs"][:, :2], seen["obs"][:, 2:]
    small = dataclasses.replace(ScenarioParams(), goal_radius=5.0)
    torch.testing.assert_close(seen["u"], polar_driving_labels(h, t, small))
    assert torch.all(seen["rg"] == 10.0)


def test_imitation_cli_refuses_aim_fraction_without_goal_radii(tmp_path, capsys) -> None:
    from shepherd.experiment.imitation import main

    with pytest.raises(SystemExit) as exit_:
        main(["--out", str(tmp_path / "unused.pt"), "--aim-fraction", "0.7"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1, err
    assert "--aim-fraction=0.7" in err and "allowed (0, 1], and only with --goal-radii" in err, err
    assert not (tmp_path / "unused.pt").exists()
