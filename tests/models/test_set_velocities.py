"""Target velocities as inputs of the set selector and critic (``algo.set_velocities``): the
features against hand-computed frames, the zero-initialised warm start that computes exactly what
the position-only network did, the k-nearest gather of velocities, the policy file, the
deployed hierarchy passing the env's ``target_vel``, and the config checks."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from shepherd.config import ConfigError
from shepherd.models.set_selection import (VELOCITY_FEATURES, Sensing, SetCritic, SetSelectionActor,
                                           SetSelectionPolicy, load_position_only, velocity_features)
from shepherd.tasks.base import herder_observations, observation_permutation

SCALE = 25.0  # rho_0 (m)


def _actor(velocities: bool, sensing: Sensing = Sensing(), seed: int = 0, keys: str = "all") -> SetSelectionActor:
    torch.manual_seed(seed)
    return SetSelectionActor(2, 5, [16], SCALE, dim=16, heads=2, layers=2, sensing=sensing, target_keys=keys,
                             goal_radius=5.0, velocities=velocities).to(torch.float64).eval()


def _state(b: int, n: int, m: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    f = torch.float64
    return (torch.randn(b, n, 2, generator=g, dtype=f) * 20, torch.randn(b, m, 2, generator=g, dtype=f) * 20,
            torch.randn(b, m, 2, generator=g, dtype=f) * 2)


def _obs(h: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    return herder_observations(h, t, observation_permutation(h.shape[-2]))


def _randomise_velocity_weights(net: torch.nn.Module) -> None:
    """Give the zero-initialised velocity columns weights, as training would."""
    with torch.no_grad():
        w = net.encoder.target[0].weight
        w[:, -VELOCITY_FEATURES:] = torch.randn_like(w[:, -VELOCITY_FEATURES:])


def test_velocity_features_are_the_velocity_in_the_herders_frame_and_its_radial_speed() -> None:
    own = torch.tensor([[0.0, 10.0]])  # herder at 90 degrees: its frame is the world turned by -90 degrees
    points = torch.tensor([[[3.0, 4.0], [0.0, -2.0]]])
    velocity = torch.tensor([[[1.0, 0.0], [0.0, 3.0]]])  # m/s
    f = velocity_features(own, points, velocity, scale=2.0)
    # (1, 0) turned by -90 degrees is (0, -1); (0, 3) is (3, 0); radial: (1,0).(3,4)/5 = 0.6 and (0,3).(0,-1) = -3
    expected = torch.tensor([[[0.0, -1.0, 0.6], [3.0, 0.0, -3.0]]]) / 2.0
    torch.testing.assert_close(f, expected, rtol=0, atol=1e-6)


@pytest.mark.parametrize("keys", ["all", "mean"])
def test_a_position_only_warm_start_computes_exactly_what_it_did_at_any_velocity(keys: str) -> None:
    source = _actor(False, keys=keys)
    net = _actor(True, seed=7, keys=keys)
    load_position_only(net, source.state_dict())
    for n, m in [(2, 5), (3, 12)]:
        h, t, v = _state(4, n, m)
        obs = _obs(h, t)
        # zero weights times any velocity add exact zeros; only the wider matmul's summation order differs
        torch.testing.assert_close(net(obs, velocities=v), source(obs), rtol=0, atol=1e-12)
        torch.testing.assert_close(net(obs, velocities=100 * v), source(obs), rtol=0, atol=1e-12)
    # a fresh velocity network starts with those columns at zero too: velocities change nothing yet
    fresh = _actor(True)
    h, t, v = _state(4, 2, 5)
    torch.testing.assert_close(fresh(_obs(h, t), velocities=v), fresh(_obs(h, t)), rtol=0, atol=1e-12)


def test_trained_velocity_weights_change_the_scores_and_permute_with_their_targets() -> None:
    net = _actor(True)
    _randomise_velocity_weights(net)
    h, t, v = _state(3, 2, 5)
    obs = _obs(h, t)
    scores = net(obs, velocities=v)
    assert not torch.allclose(scores, net(obs, velocities=-v), atol=1e-3)
    perm = torch.tensor([3, 0, 4, 1, 2])
    permuted = net(_obs(h, t[:, perm]), velocities=v[:, perm])
    torch.testing.assert_close(permuted, scores[..., perm], rtol=0, atol=1e-10)


@pytest.mark.parametrize("keys", ["all", "mean"])
def test_k_nearest_sensing_reads_the_velocities_of_the_targets_it_senses(keys: str) -> None:
    """Scores of the k nearest targets are those of a network given only those targets and their velocities."""
    k = 3
    net = _actor(True, Sensing(targets=k), keys=keys)
    _randomise_velocity_weights(net)
    h, t, v = _state(2, 1, 8)
    scores = net(_obs(h, t), velocities=v)  # [B, 1, M]
    everything = _actor(True, keys=keys)
    everything.load_state_dict(net.state_dict())
    for b in range(2):
        near = (t[b] - h[b, 0]).norm(dim=-1).topk(k, largest=False).indices
        alone = everything(_obs(h[b:b + 1], t[b:b + 1, near]), velocities=v[b:b + 1, near])
        torch.testing.assert_close(scores[b, 0, near], alone[0, 0], rtol=0, atol=1e-10)


def test_the_critic_reads_velocities_and_starts_blind_to_them() -> None:
    torch.manual_seed(0)
    critic = SetCritic([16], SCALE, dim=16, heads=2, velocities=True).to(torch.float64)
    h, t, v = _state(3, 2, 5)
    obs = _obs(h, t)
    torch.testing.assert_close(critic(obs, velocities=v), critic(obs), rtol=0, atol=1e-12)
    _randomise_velocity_weights(critic)
    assert not torch.allclose(critic(obs, velocities=v), critic(obs), atol=1e-4)


def test_the_policy_file_keeps_the_velocity_inputs(tmp_path: Path) -> None:
    from shepherd.policy_io import load_hierarchy, load_torch, save_hierarchy, shipped_policy_path

    net = _actor(True).float()
    _randomise_velocity_weights(net)
    save_hierarchy(SetSelectionPolicy(net), net.arch(), load_torch(shipped_policy_path("driving_herd")),
                   tmp_path / "vel.pt")
    selector, _ = load_hierarchy(tmp_path / "vel.pt")
    assert selector.net.velocities and selector.net.arch()["velocities"] is True
    h, t, v = _state(2, 2, 5)
    obs = _obs(h, t).float()
    assert torch.equal(selector.net(obs, velocities=v.float()), net(obs, velocities=v.float()))


def test_the_deployed_hierarchy_gives_its_selector_the_envs_target_velocities() -> None:
    from tensordict import TensorDict

    from shepherd.controllers import SetHierarchicalController
    from shepherd.physics import ScenarioParams
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    net = _actor(True).float()
    seen: list[torch.Tensor] = []
    forward = net.forward
    net.forward = lambda obs, tm=None, hm=None, velocities=None: (seen.append(velocities), forward(obs, tm, hm, velocities))[1]
    ctrl = SetHierarchicalController(ScenarioParams(n_herders=2, n_targets=5), SetSelectionPolicy(net),
                                     load_driving_policy(shipped_policy_path("driving_herd")))
    h, t, v = (x.float() for x in _state(3, 2, 5))
    td = TensorDict({"herder_pos": h, "target_pos": t, "target_vel": v, "goal_center": torch.zeros(3, 2)},
                    batch_size=[3])
    ctrl(td)
    assert len(seen) == 1 and torch.equal(seen[0], v)


@pytest.mark.parametrize(("overrides", "needle"), [
    (["algo.set_velocities=true"], r"algo\.set_velocities=true needs algo\.arch=set.*allowed false"),
    (["algo.arch=set", "algo.set_velocities=true", "algo.commit=true"],
     r"algo\.set_velocities=true with algo\.commit=true.*allowed one of them"),
])
def test_velocities_refuse_what_they_do_not_implement(overrides: list[str], needle: str, compose) -> None:
    from shepherd.experiment.builders import algo_config

    with pytest.raises(ConfigError, match=needle) as err:
        algo_config(compose("train", ["level=selection", "algo=mappo", *overrides]))
    assert "\n" not in str(err.value)


def test_mappo_reads_target_vel_and_loads_a_position_only_actor(compose) -> None:
    """algo.init_actor=selection_mappo_set with set_velocities: the actor computes the shipped selector's logits."""
    from shepherd.algorithms import MAPPO
    from shepherd.experiment.builders import algo_config
    from shepherd.physics import ScenarioParams
    from shepherd.policy_io import load_hierarchy, resolve_policy

    cfg = compose("train", ["level=selection", "algo=mappo_set", "algo.warm_start=null", "algo.warm_start_sizes=[]",
                            "algo.set_velocities=true", "algo.init_actor=selection_mappo_set"])
    _, a = algo_config(cfg)
    learner = MAPPO(a, ScenarioParams(n_herders=2, n_targets=5))
    shipped, _ = load_hierarchy(resolve_policy("selection_mappo_set", key="k", prefix="selection_"))
    h, t, v = (x.float() for x in _state(4, 2, 5))
    obs = _obs(h, t)
    torch.testing.assert_close(learner.actor_net(obs, velocities=v), shipped.net(obs), rtol=0, atol=1e-5)
    assert "target_vel" in learner.loss_keys
    assert learner.policy_arch()["velocities"] is True


def test_the_evaluator_gives_a_velocity_selector_the_simulators_velocities() -> None:
    """evaluate.py's rollout (not only a TensorDict caller) passes target_vel: the selector sees the
    simulator's velocities at every decision, and they are not all zero once targets move."""
    from shepherd.controllers import SetHierarchicalController
    from shepherd.experiment.evaluation import evaluate_controller
    from shepherd.physics import ScenarioParams
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    net = _actor(True).float()
    _randomise_velocity_weights(net)
    seen: list[torch.Tensor | None] = []
    forward = net.forward
    net.forward = lambda obs, tm=None, hm=None, velocities=None: (seen.append(velocities), forward(obs, tm, hm, velocities))[1]
    scenario = ScenarioParams(n_herders=2, n_targets=5, horizon=0.2)
    ctrl = SetHierarchicalController(scenario, SetSelectionPolicy(net),
                                     load_driving_policy(shipped_policy_path("driving_herd")))
    evaluate_controller(ctrl, scenario, 3, 0, progress=False, workers=1)
    assert seen and all(v is not None and v.shape[-2:] == (5, 2) for v in seen)  # the batch is padded
    assert any(bool(v.abs().sum() > 0) for v in seen)


def test_a_velocity_selector_without_velocities_is_refused_not_run_at_rest() -> None:
    from shepherd.controllers import SetHierarchicalController
    from shepherd.physics import ScenarioParams
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    ctrl = SetHierarchicalController(ScenarioParams(), SetSelectionPolicy(_actor(True).float()),
                                     load_driving_policy(shipped_policy_path("driving_herd")))
    h, t, _ = (x.float() for x in _state(2, 2, 5))
    with pytest.raises(ValueError, match=r"reads the targets' velocities .*no target_vel: allowed a caller"):
        ctrl.act(h, t, torch.zeros(2, 2), {})
