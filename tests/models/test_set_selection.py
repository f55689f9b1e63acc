"""The size-agnostic set-based selector of issue 11 (``algo=mappo algo.arch=set``): symmetry by
construction, padding masks, one module at every size, k-nearest / radius sensing against a
brute-force per-herder computation, its policy file, and a smoke run through train.py and
evaluate.py at level=selection and level=scaling."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from shepherd.config import ConfigError
from shepherd.models.set_selection import (MASKED_LOGIT, TARGET_KEYS, Sensing, SetCritic, SetSelectionActor,
                                           SetSelectionPolicy, entity_features, k_nearest, split_observation)
from shepherd.tasks.base import herder_observations, observation_permutation
from shepherd.tasks.topological import nearest_neighbours

SCALE = 25.0  # rho_0 (m)
SENSINGS = {"all": Sensing(), "k-nearest": Sensing(targets=3, herders=1), "radius": Sensing(radius=20.0),
            "k-and-radius": Sensing(targets=4, herders=2, radius=25.0)}
QUIET = ["hydra/job_logging=disabled", "hydra/hydra_logging=disabled", "hydra.output_subdir=null"]


def _actor(sensing: Sensing = Sensing(), seed: int = 0, dtype=torch.float64, keys: str = "all",
           goal_radius: float = 5.0) -> SetSelectionActor:
    torch.manual_seed(seed)
    return SetSelectionActor(2, 5, [16], SCALE, dim=16, heads=2, layers=2, sensing=sensing, target_keys=keys,
                             goal_radius=goal_radius).to(dtype).eval()


def _critic(seed: int = 1, dtype=torch.float64) -> SetCritic:
    torch.manual_seed(seed)
    return SetCritic([16], SCALE, dim=16, heads=2).to(dtype).eval()


def _state(b: int, n: int, m: int, seed: int = 0, dtype=torch.float64) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(b, n, 2, generator=g, dtype=dtype) * 20, torch.randn(b, m, 2, generator=g, dtype=dtype) * 20)


def _obs(h: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    return herder_observations(h, t, observation_permutation(h.shape[-2]))


@pytest.mark.parametrize("keys", TARGET_KEYS)
@pytest.mark.parametrize("name", sorted(SENSINGS))
def test_permuting_targets_permutes_scores_and_permuting_herders_changes_nothing(name: str, keys: str) -> None:
    actor, critic = _actor(SENSINGS[name], keys=keys), _critic()
    h, t = _state(4, 3, 7)
    with torch.no_grad():
        logits, value = actor(_obs(h, t)), critic(_obs(h, t))
        perm = torch.randperm(7, generator=torch.Generator().manual_seed(3))
        # targets reordered: the scores follow their targets, the values do not move
        torch.testing.assert_close(actor(_obs(h, t[:, perm]))[..., perm.argsort()], logits, rtol=0, atol=1e-10)
        torch.testing.assert_close(critic(_obs(h, t[:, perm])), value, rtol=0, atol=1e-10)
        # herders reordered: row i is now herder p[i], and its others come in another order
        p = torch.tensor([2, 0, 1])
        torch.testing.assert_close(actor(_obs(h[:, p], t)), logits[:, p], rtol=0, atol=1e-10)
        torch.testing.assert_close(critic(_obs(h[:, p], t)), value[:, p], rtol=0, atol=1e-10)
        # and literally: the H_others slots of every row reversed, the rows' scores do not move
        obs = _obs(h, t)
        swapped = torch.cat([obs[..., :2], obs[..., 2:6].unflatten(-1, (2, 2)).flip(-2).flatten(-2), obs[..., 6:]], -1)
        torch.testing.assert_close(actor(swapped), logits, rtol=0, atol=1e-10)
        torch.testing.assert_close(critic(swapped), value, rtol=0, atol=1e-10)


@pytest.mark.parametrize("keys", TARGET_KEYS)
@pytest.mark.parametrize("name", sorted(SENSINGS))
def test_padded_targets_and_herders_change_nothing(name: str, keys: str) -> None:
    actor, critic = _actor(SENSINGS[name], keys=keys), _critic()
    h, t = _state(3, 3, 6)
    # padding placed right next to the herders, where k-nearest or radius sensing would pick it up
    h_pad = torch.cat([h, h[:, :2] + 0.5], dim=1)
    t_pad = torch.cat([t, h[:, :1] + 0.1, h[:, 1:2] - 0.2, torch.zeros_like(h[:, :1])], dim=1)
    herder_mask = torch.tensor([True] * 3 + [False] * 2).expand(3, 5)
    target_mask = torch.tensor([True] * 6 + [False] * 3).expand(3, 9)
    with torch.no_grad():
        logits, value = actor(_obs(h, t)), critic(_obs(h, t))
        padded = actor(_obs(h_pad, t_pad), target_mask, herder_mask)
        torch.testing.assert_close(padded[:, :3, :6], logits, rtol=0, atol=1e-10)
        assert (padded[:, :3, 6:] == MASKED_LOGIT).all(), "a padded target could be chosen"
        v_pad = critic(_obs(h_pad, t_pad), target_mask, herder_mask)
        torch.testing.assert_close(v_pad[:, :3], value, rtol=0, atol=1e-10)
        policy = SetSelectionPolicy(actor)
        assert (policy(_obs(h_pad, t_pad), target_mask, herder_mask)[:, :3] < 6).all()


@pytest.mark.parametrize("keys", TARGET_KEYS)
@pytest.mark.parametrize("name", ["all", "k-nearest"])
def test_no_masks_give_the_bits_of_all_true_masks(name: str, keys: str) -> None:
    """Without masks (and without a radius) the actor skips every mask op; the logits are those of
    the masked path with every target and herder real, to the bit, in float32 as deployed."""
    actor = _actor(SENSINGS[name], keys=keys, dtype=torch.float32)
    h, t = _state(64, 3, 7, dtype=torch.float32)
    with torch.no_grad():
        dense = actor(_obs(h, t))
        masked = actor(_obs(h, t), torch.ones(64, 7, dtype=torch.bool), torch.ones(64, 3, dtype=torch.bool))
    assert torch.equal(dense, masked)


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_mlp_layers_as_functions_give_the_bits_and_gradients_of_module_calls(activation: str) -> None:
    """:class:`shepherd.models.mlp.MLP` applies its layers as functions: the output and every
    weight's gradient are those of calling the layers one by one (``nn.Sequential``), to the bit."""
    from torch import nn

    from shepherd.models.mlp import mlp

    torch.manual_seed(0)
    net = mlp(6, 2, [32, 32], activation=activation)
    net.append(nn.ELU())  # a layer it has no function for: called as a module
    plain = nn.Sequential(*net)  # the same layer objects, called one by one
    x = torch.randn(100, 6)
    out_fn, out_mod = net(x), plain(x)
    assert torch.equal(out_fn, out_mod)
    grads = [torch.autograd.grad(o.square().sum(), list(net.parameters())) for o in (out_fn, out_mod)]
    assert all(torch.equal(a, b) for a, b in zip(*grads))


def test_the_goal_edge_feature_is_the_signed_distance_outside_the_goal() -> None:
    own = torch.tensor([[10.0, 0.0]], dtype=torch.float64)
    pts = torch.tensor([[[3.0, 4.0], [0.0, -9.0], [0.0, 0.0]]], dtype=torch.float64)  # radii 5, 9, 0 m
    f = entity_features(own, pts, SCALE, goal_radius=7.0)
    torch.testing.assert_close(f[0, :, -1], torch.tensor([-2.0, 2.0, -7.0], dtype=torch.float64) / SCALE)
    torch.testing.assert_close(f[0, :, 4], torch.tensor([5.0, 9.0, 0.0], dtype=torch.float64) / SCALE)
    # the actor reads it: the same state scores differently when told another goal radius
    actor = _actor()
    h, t = _state(2, 2, 5)
    with torch.no_grad():
        before = actor(_obs(h, t))
        actor.goal_radius = 10.0
        assert not torch.allclose(actor(_obs(h, t)), before)


def test_the_set_hierarchy_tells_its_selector_the_scenarios_goal_radius(tmp_path: Path) -> None:
    from shepherd.controllers import SetHierarchicalController
    from shepherd.physics import ScenarioParams
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    actor = _actor(dtype=torch.float32, goal_radius=5.0)
    driver = load_driving_policy(shipped_policy_path("driving_herd"))
    SetHierarchicalController(ScenarioParams(n_herders=5, n_targets=50, goal_radius=7.5), SetSelectionPolicy(actor),
                              driver)
    assert actor.goal_radius == 7.5
    assert actor.arch()["goal_radius"] == 7.5 and actor.arch()["entity_features"] == 8


@pytest.mark.slow  # behaviour cloning of a set selector at two sizes (300 steps)
def test_the_mixed_size_warm_start_fits_every_size() -> None:
    """distill_mixed over 2x5 and 4x20 states labelled by a rule any size can follow (chase the
    target farthest outside the goal, whose radius differs per size): the fit holds at both."""
    from shepherd.experiment.imitation import SizeStates, distill_mixed
    from shepherd.physics import ScenarioParams

    data = []
    for k, (n, m, rg) in enumerate(((2, 5, 5.0), (4, 20, 9.0))):
        h, t = _state(512, n, m, seed=10 + k, dtype=torch.float32)
        labels = t.norm(dim=-1).argmax(dim=-1, keepdim=True).expand(512, n)
        data.append(SizeStates(ScenarioParams(n_herders=n, n_targets=m, goal_radius=rg), _obs(h, t), labels))
    torch.manual_seed(0)
    actor = SetSelectionActor(2, 5, [32], SCALE, dim=16, heads=2, layers=1, target_keys="mean")
    history = distill_mixed(actor, data, steps=300, batch=256, lr=3e-3)
    assert history[-1] < 0.5 * history[0]
    for d in data:
        actor.goal_radius = d.scenario.goal_radius
        with torch.no_grad():
            hit = (actor(d.obs).argmax(-1) == d.labels).float().mean()
        assert hit > 0.8, (d.name, float(hit))  # chance: 1/5 and 1/20
    # warm_start.json keys each size by N, M and rho_G: two radii at one size are two entries
    assert [d.name for d in data] == ["2x5_rhoG5", "4x20_rhoG9"]


def test_one_module_runs_at_every_size() -> None:
    actor, critic = _actor(dtype=torch.float32), _critic(dtype=torch.float32)
    sensed = _actor(Sensing(targets=5, herders=1), dtype=torch.float32)
    sensed.load_state_dict(actor.state_dict())  # sensing is not in the weights
    policy = SetSelectionPolicy(actor)
    for n, m in ((2, 5), (5, 50), (10, 100)):
        h, t = _state(2, n, m, dtype=torch.float32)
        with torch.no_grad():
            logits, value = actor(_obs(h, t)), critic(_obs(h, t))
            choice = policy(_obs(h, t))
            few = sensed(_obs(h, t))
        assert logits.shape == (2, n, m) and torch.isfinite(logits).all()
        assert value.shape == (2, n, 1) and torch.isfinite(value).all()
        assert choice.shape == (2, n) and 0 <= int(choice.min()) and int(choice.max()) < m
        assert ((few > MASKED_LOGIT).sum(-1) == 5).all(), "each herder scores exactly its 5 nearest"


def _brute_force_choice(actor_all: SetSelectionActor, h: torch.Tensor, t: torch.Tensor, j: int, sensing: Sensing
                        ) -> tuple[int, torch.Tensor, list[int]]:
    """Herder j of one environment, by hand: pick the sensed entities in Python, run the network
    with no sensing on that small problem alone, and map its argmax back to the global index."""
    d_t = [float((t[i] - h[j]).norm()) for i in range(t.shape[0])]
    order_t = sorted(range(len(d_t)), key=lambda i: (d_t[i], i))
    others = [i for i in range(h.shape[0]) if i != j]
    order_h = sorted(others, key=lambda i: (float((h[i] - h[j]).norm()), i))
    if sensing.targets:
        order_t = order_t[:sensing.targets]
    if sensing.herders:
        order_h = order_h[:sensing.herders]
    if sensing.radius:
        order_t = [order_t[0]] + [i for i in order_t[1:] if d_t[i] <= sensing.radius]
        order_h = [i for i in order_h if float((h[i] - h[j]).norm()) <= sensing.radius]
    sub_h = torch.stack([h[j]] + [h[i] for i in order_h]).unsqueeze(0)
    sub_t = t[order_t].unsqueeze(0)
    scores = actor_all(_obs(sub_h, sub_t))[0, 0]  # row 0 is herder j
    return order_t[int(scores.argmax())], scores, order_t


@pytest.mark.parametrize("name", ["k-nearest", "radius", "k-and-radius"])
def test_sensing_maps_choices_back_to_the_global_target(name: str) -> None:
    sensing = SENSINGS[name]
    actor, actor_all = _actor(sensing), _actor(Sensing())  # same seed: same weights
    h, t = _state(3, 4, 12, seed=5)
    with torch.no_grad():
        logits = actor(_obs(h, t))
        choice = logits.argmax(dim=-1)
        for b in range(3):
            for j in range(4):
                expected, scores, sensed = _brute_force_choice(actor_all, h[b], t[b], j, sensing)
                assert int(choice[b, j]) == expected, (b, j)
                torch.testing.assert_close(logits[b, j, sensed], scores, rtol=0, atol=1e-10)
                unsensed = [i for i in range(12) if i not in sensed]
                assert (logits[b, j, unsensed] == MASKED_LOGIT).all()


def test_k_nearest_is_the_scaling_levels_neighbour_search() -> None:
    h, t = _state(5, 5, 50, seed=2, dtype=torch.float32)
    _, seen = nearest_neighbours(h, t, 5)
    own, _, targets = split_observation(_obs(h, t))
    idx, ok = k_nearest((targets - own.unsqueeze(-2)).norm(dim=-1), torch.ones(5, 5, 50, dtype=torch.bool), 5)
    assert torch.equal(idx, seen) and ok.all()


# ---------------------------------------------------------------------------- configs and files
SET_SMALL = ["algo.arch=set", "algo.set_dim=16", "algo.set_heads=2", "algo.set_layers=1", "algo.set_hidden=[16]",
             "algo.set_critic_hidden=[16]"]


def test_default_mappo_keeps_its_mlp_networks(compose) -> None:
    from shepherd.algorithms import MAPPO
    from shepherd.experiment.builders import algo_config
    from shepherd.models.selection import CentralCritic, SelectionActor
    from shepherd.physics import ScenarioParams

    cfg = compose("train", ["level=selection", "algo=mappo"])
    _, a = algo_config(cfg)
    assert a.arch == "mlp"
    learner = MAPPO(a, ScenarioParams(n_herders=2, n_targets=5))
    assert type(learner.actor_net) is SelectionActor and type(learner.critic_net) is CentralCritic
    assert "network" not in learner.policy_arch(), "the default policy.json must stay as it was"


@pytest.mark.parametrize(("override", "key"), [
    ("algo.arch=transformer", "algo.arch"),
    ("algo.set_heads=3", "algo.set_heads"),
    ("algo.set_layers=0", "algo.set_layers"),
    ("algo.set_hidden=[]", "algo.set_hidden"),
    ("algo.sensed_targets=-1", "algo.sensed_targets"),
    ("algo.sensing_radius=-2", "algo.sensing_radius"),
    ("algo.set_target_keys=some", "algo.set_target_keys"),
    ("algo.warm_start_sizes=[[5,50,25]]", "algo.warm_start_sizes"),
    ("algo.warm_start_sizes=[[5,50,10,25]]", "algo.warm_start_sizes"),
    ("algo.warm_start_sizes=[[0,50,25,10]]", "algo.warm_start_sizes"),
])
def test_bad_set_keys_name_the_key_and_what_is_allowed(override: str, key: str, compose) -> None:
    from shepherd.experiment.builders import algo_config

    arch = [] if override.startswith("algo.arch") else ["algo.arch=set"]
    with pytest.raises(ConfigError, match=key.replace(".", r"\.") + r".*allowed") as err:
        algo_config(compose("train", ["level=selection", "algo=mappo", *arch, override]))
    assert "\n" not in str(err.value)


def test_bad_arch_is_one_config_error_line_from_train_py(cli, tmp_path: Path) -> None:
    code, err = cli("train.py", f"hydra.run.dir={tmp_path / 'run'}", "level=selection", "algo=mappo",
                    "algo.arch=transformer", "progress=false", *QUIET)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("config error: algo.arch='transformer'") and "['mlp', 'set']" in lines[0], lines[0]


def test_bad_arch_network_in_a_policy_file_is_refused(tmp_path: Path) -> None:
    from shepherd.policy_io import PolicyFileError, load_hierarchy, load_torch, save_hierarchy, shipped_policy_path

    actor = _actor(dtype=torch.float32)
    blob = load_torch(shipped_policy_path("driving_herd"))
    save_hierarchy(SetSelectionPolicy(actor), actor.arch(), blob, tmp_path / "ok.pt")
    selector, _ = load_hierarchy(tmp_path / "ok.pt")
    assert isinstance(selector, SetSelectionPolicy) and selector.net.arch() == actor.arch()
    save_hierarchy(SetSelectionPolicy(actor), {**actor.arch(), "network": "transformer"}, blob, tmp_path / "bad.pt")
    with pytest.raises(PolicyFileError, match=r"arch\.network='transformer'.*allowed"):
        load_hierarchy(tmp_path / "bad.pt")


@pytest.mark.slow  # a training run, then two evaluations
def test_train_then_evaluate_at_selection_and_scaling_through_the_cli(cli, tmp_path: Path, read_json) -> None:
    """A few iterations of ``train.py level=selection algo=mappo algo.arch=set`` after a warm start
    over two sizes, then its policy.pt, unchanged, through ``evaluate.py controller=mappo`` at
    N=2, M=5 and at N=5, M=50."""
    run = tmp_path / "train"
    tiny = ["progress=false", "validation.episodes=2", "validation.final_episodes=2", "validation.every_frames=1",
            "level.horizon=2", "level.containment_time=0.5", "eval_env.physics.dt=0.05", "checkpoint_every_s=0",
            "algo.warm_start_episodes=2", "algo.warm_start_steps=3", "algo.num_envs=8", "algo.rollout_steps=4",
            "algo.total_frames=64", "algo.minibatch_size=16", "algo.critic_warmup_iterations=1"]
    code, err = cli("train.py", f"hydra.run.dir={run}", "level=selection", "algo=mappo", *tiny, *SET_SMALL,
                    "algo.sensed_targets=3", "algo.sensed_herders=1", "algo.warm_start_sizes=[[4,20,20,8]]", *QUIET)
    assert code == 0, err
    # the mixed-size warm start: P2P's states at the level's 2x5 and at 4x20, each fitted
    sizes = json.loads((run / "warm_start.json").read_text())["sizes"]
    assert set(sizes) == {"2x5_rhoG5", "4x20_rhoG8"} and all(v["states"] > 0 for v in sizes.values())
    arch = json.loads((run / "policy.json").read_text())["arch"]
    assert arch["network"] == "set" and (arch["sensed_targets"], arch["sensed_herders"], arch["dim"]) == (3, 1, 16)
    quick = ["baseline=null", "episodes=2", "video=false", "plots=false", "progress=false", "workers=1",
             "controller=mappo", f"controller.checkpoint={run / 'policy.pt'}", *QUIET]
    for level, extra in (("selection", ["level.horizon=2"]),
                         ("scaling", ["level.horizon=1", "controller.decision_interval=0.1"])):
        out = tmp_path / level
        code, err = cli("evaluate.py", f"hydra.run.dir={out}", f"level={level}", *quick, *extra)
        assert code == 0, err
        metrics = read_json(out / "metrics.json")
        assert metrics["episodes"] == 2
        assert ("scaling" in metrics) == (level == "scaling")


def test_mixed_warm_start_sizes_need_a_set_network(compose) -> None:
    from shepherd.experiment.builders import algo_config

    with pytest.raises(ConfigError, match=r"algo\.warm_start_sizes=.*algo\.arch=set.*allowed \[\]") as err:
        algo_config(compose("train", ["level=selection", "algo=mappo", "algo.warm_start_sizes=[[5,50,25,10]]"]))
    assert "\n" not in str(err.value)


def test_the_mappo_set_preset_is_the_shipped_policys_training_command(compose) -> None:
    import shlex

    from shepherd.policy_io import shipped_policy_path

    meta = json.loads(shipped_policy_path("selection_mappo_set").with_suffix(".json").read_text())
    argv = shlex.split(meta["made_by"][0])
    shipped = compose("train", [a for a in argv[2:] if a.startswith(("algo", "level="))]).algo
    preset = compose("train", ["level=selection", "algo=mappo_set"]).algo
    assert dict(preset) == dict(shipped)
    assert meta["arch"]["network"] == "set" and meta["arch"]["target_keys"] == "mean"


def test_team_critic_is_the_per_herder_critics_first_row_for_every_herder() -> None:
    """set_critic_pool=team: the same weights give herder 1's per-row value to every herder, so it
    is invariant to the order of the targets and blind to padded targets, like the per-row critic."""
    per_row = _critic()
    team = SetCritic([16], SCALE, dim=16, heads=2, pool="team").to(torch.float64).eval()
    team.load_state_dict(per_row.state_dict())
    h, t = _state(4, 3, 7)
    with torch.no_grad():
        rows, value = per_row(_obs(h, t)), team(_obs(h, t))
        assert value.shape == rows.shape == (4, 3, 1)
        torch.testing.assert_close(value, rows[:, :1].expand(4, 3, 1), rtol=0, atol=0)
        assert not torch.allclose(rows[:, 0], rows[:, 1]), "the rows differ: the test would not see a wrong row"
        perm = torch.randperm(7, generator=torch.Generator().manual_seed(3))
        torch.testing.assert_close(team(_obs(h, t[:, perm])), value, rtol=0, atol=1e-10)
        t_pad = torch.cat([t, h[:, :2] + 0.5], dim=1)
        mask = torch.arange(9).expand(4, 9) < 7
        torch.testing.assert_close(team(_obs(h, t_pad), mask), value, rtol=0, atol=1e-10)
    with pytest.raises(ValueError, match="set_critic_pool='env' is unknown"):
        SetCritic([16], SCALE, pool="env")
