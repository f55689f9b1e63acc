"""The selection level: training smoke tests for MAPPO and DQN with parameter sharing (each
preset), the hierarchy's file format and controller, the warm start, and the shipped policies;
the herd-driving level's training (PPO and APG fine-tuning of the shipped driver)."""

from __future__ import annotations

import dataclasses

import json
import math
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from shepherd.config import ConfigError
from shepherd.controllers import HierarchicalController, make_controller
from shepherd.envs import ShepherdEnv
from shepherd.experiment.imitation import agreement, distill_selector, p2p_selection_states, polar_driving_labels
from shepherd.experiment.train_job import run
from shepherd.models.selection import SelectionActor, SelectionPolicy, make_selection_net
from shepherd.physics import ScenarioParams
from shepherd.policy_io import PolicyFileError, load_driving_policy, load_hierarchy, save_hierarchy, shipped_policy_path
from shepherd.tasks import drive_selected


@pytest.mark.parametrize("algo", ["mappo", "mappo_paper", "dqn_ps",
                                  pytest.param("dqn_ps_paper", marks=pytest.mark.slow)])
def test_selection_training_smoke_each_algo_and_preset(algo: str, tmp_path: Path, train_cfg) -> None:
    cfg = train_cfg(algo)
    summary = run(cfg, tmp_path)
    assert summary["frames"] >= cfg.algo.total_frames
    for name in ("checkpoint.pt", "policy.pt", "policy.json", "progress.csv", "validation.csv", "run_info.json"):
        assert (tmp_path / name).exists(), name
    assert (tmp_path / "warm_start.json").exists() == (cfg.algo.warm_start is not None)
    meta = json.loads((tmp_path / "policy.json").read_text())
    assert meta["algo"] == cfg.algo.name and meta["preset"] == cfg.algo.preset and meta["driver"] == cfg.algo.driver
    selector, driver = load_hierarchy(tmp_path / "policy.pt")
    assert selector.kind == ("mappo" if algo.startswith("mappo") else "dqn")
    assert (selector.n_herders, selector.n_targets) == (2, 5)
    idx = selector(torch.randn(3, 2, 14) * 10)
    assert idx.shape == (3, 2) and idx.min() >= 0 and idx.max() < 5
    assert torch.isfinite(driver(torch.zeros(3, 2), torch.ones(3, 2))).all()


def test_selection_presets_follow_the_paper(compose) -> None:
    mappo = compose("train", ["level=selection", "algo=mappo_paper"]).algo
    assert (mappo.lr, mappo.gamma, mappo.gae_lambda, mappo.clip_epsilon, mappo.entropy_coeff) == (5e-4, 0.98, 0.95, 0.2, 0.0)
    assert (mappo.epochs, mappo.rollout_steps, mappo.num_envs) == (10, 32, 32)
    assert mappo.minibatch_size == mappo.num_envs * mappo.rollout_steps, "no minibatching"
    assert list(mappo.hidden) == [256, 128] and mappo.warm_start is None
    # both paper presets run over the 1H1T driver trained with the paper's PPO preset, whose record says so
    assert mappo.driver == "driving_ppo_paper"
    dqn = compose("train", ["level=selection", "algo=dqn_ps_paper"]).algo
    assert dqn.name == "dqn_ps" and dqn.driver == "driving_ppo_paper" and dqn.warm_start is None
    meta = json.loads(shipped_policy_path("driving_ppo_paper").with_suffix(".json").read_text())
    assert (meta["algo"], meta["preset"], meta["heuristic_free"]) == ("ppo", "paper", True)
    assert meta["validation"]["episodes"] == 1000 and meta["validation"]["success_rate"] >= 0.99
    assert list(dqn.hidden) == [512, 256]
    assert (dqn.lr, dqn.minibatch_size, dqn.gamma, dqn.target_update_interval) == (1e-4, 64, 0.99, 1000)
    # epsilon decays by 5e-5 per episode (of up to 600 decisions) from 1 to 0.05, read as at the driving level
    assert dqn.eps_anneal_frames == pytest.approx((1.0 - 0.05) / 5e-5 * 600)
    assert mappo.critic_input == "global" and dqn.feature_scale == 1.0
    assert dqn.reward.k_t == 1.0 and mappo.reward.k_t == 0.01
    # the driving level keeps its own DQN
    assert list(compose("train", ["algo=dqn"]).algo.hidden) == [256, 128]


@pytest.mark.parametrize(("overrides", "key"), [
    (["level=selection", "algo=ppo"], "algo.name"),
    (["algo=mappo"], "algo.name"),  # MAPPO at the driving level (N = M = 1)
    (["level=selection", "algo=mappo", "algo.decision_steps=0"], "algo.decision_steps"),
    (["level=selection", "algo=dqn_ps", "algo.decision_steps=-1"], "algo.decision_steps"),
    (["level=selection", "algo=dqn"], "algo.name"),  # the driving DQN: the selection one is dqn_ps
    (["algo=dqn_ps"], "algo.name"),
    (["level=selection", "algo=mappo", "algo.warm_start=lama"], "algo.warm_start"),
    (["level=selection", "algo=mappo", "algo.driver=nope"], "algo.driver"),
    (["level=selection", "algo=mappo", "algo.reward.k_dup=-0.5"], "algo.reward.k_dup=-0.5"),
    (["level=selection", "algo=mappo", "+algo.reward.k_a=1"], "algo.reward.k_a"),  # a driving gain
    (["level=selection", "algo=mappo", "algo.reward.k_t=abc"], "algo.reward.k_t='abc'"),
    (["level=selection", "algo=mappo_set", "algo.set_critic_pool=env"], "algo.set_critic_pool='env'"),
    (["level=selection", "algo=mappo", "algo.train_sizes=[[5,50,25,10]]"], "algo.train_sizes=.*needs algo.arch=set"),
    (["level=selection", "algo=mappo_set", "algo.scaling_driver=driving_herd_goal"],
     "algo.scaling_driver='driving_herd_goal' drives at the algo.train_sizes entries, and there are none"),
    (["level=selection", "algo=mappo_set", "algo.train_sizes=[[5,50,25,10]]", "algo.scaling_driver=nope"],
     "algo.scaling_driver"),
    (["level=selection", "algo=mappo_set", "algo.train_sizes=[[5,50,10,25]]"],
     (r"algo.train_sizes entry \[5, 50, 10, 25\] is out of range: allowed \[N, M, rho_0, rho_G\] with integers "
      r"N, M >= 1 and 0 < rho_G < rho_0")),
])
def test_bad_selection_configs_fail_clearly(overrides, key, tmp_path: Path, compose) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.").replace(r"\.*", ".*")):
        run(compose("train", [*overrides, "progress=false"]), tmp_path)


def test_hierarchy_batched_driving_equals_per_herder_calls(shipped_driver) -> None:
    """The controller's one batched driver call gives what calling the driver herder by herder gives."""
    torch.manual_seed(0)
    scenario = ScenarioParams()
    driver = shipped_driver("driving_herd")
    selector = SelectionPolicy("mappo", SelectionActor(2, 5, [32, 16], 25.0))
    ctrl = HierarchicalController(scenario, selector, driver)
    env = ShepherdEnv(scenario, 6, seed=3)
    td = ctrl(env.reset())
    u, sel = td[("herders", "action")], td[("herders", "selected")]
    center = td["goal_center"].unsqueeze(-2)
    h, t = td["herder_pos"] - center, td["target_pos"] - center
    assert torch.equal(sel, selector(td[("herders", "observation")]))
    for b in range(6):
        for j in range(2):
            expected = driver(h[b, j], t[b, sel[b, j]])
            torch.testing.assert_close(u[b, j], expected)
    torch.testing.assert_close(drive_selected(driver, h, t, sel), u)


def test_hierarchy_holds_its_choice_between_decisions(shipped_driver) -> None:
    scenario = ScenarioParams()
    driver = shipped_driver("driving_herd")
    selector = SelectionPolicy("mappo", SelectionActor(2, 5, [8], 25.0))
    ctrl = HierarchicalController(scenario, selector, driver, decision_steps=3)
    env = ShepherdEnv(scenario, 4, seed=0)
    td = env.reset()
    picks = []
    for _ in range(6):
        td = ctrl(td)
        picks.append(td[("herders", "selected")].clone())
        # scramble the observation: only a due decision may look at it
        td = env.step(td)["next"]
        td[("herders", "observation")] = torch.randn_like(td[("herders", "observation")]) * 30
    assert torch.equal(picks[0], picks[1]) and torch.equal(picks[1], picks[2])
    assert torch.equal(picks[3], picks[4]) and torch.equal(picks[4], picks[5])


def test_hierarchy_file_round_trip_and_mismatched_scenario(tmp_path: Path, shipped_driver) -> None:
    net = make_selection_net("dqn", 2, 5, [16], 25.0)
    blob = torch.load(shipped_policy_path("driving_herd"), weights_only=True)
    path = save_hierarchy(SelectionPolicy("dqn", net), {"n_herders": 2, "n_targets": 5, "hidden": [16], "scale": 25.0},
                          blob, tmp_path / "h.pt")
    selector, _ = load_hierarchy(path)
    obs = torch.randn(5, 2, 14)
    assert torch.equal(selector(obs), net(obs).argmax(-1))
    with pytest.raises(ValueError, match="N=2, M=5"):
        HierarchicalController(ScenarioParams(n_herders=3, n_targets=5), selector, shipped_driver("driving_herd"))
    # a driving file is not a hierarchy, and the other way round: the format is checked, not guessed
    assert issubclass(PolicyFileError, ValueError)
    with pytest.raises(PolicyFileError, match=r"selection\.v1.*found 'shepherd\.driving\.v1'"):
        load_hierarchy(shipped_policy_path("driving_herd"))
    with pytest.raises(PolicyFileError, match=r"driving\.v1.*found 'shepherd\.selection\.v1'"):
        load_driving_policy(path)


def test_polar_labels_and_distilled_herd_driver_agree(shipped_driver) -> None:
    """The shipped warm-start driver is P2P's polar driving distilled: it pushes the way P2P does."""
    scenario = ScenarioParams()
    driver = shipped_driver("driving_herd_bc")
    g = torch.Generator().manual_seed(0)
    t = torch.randn(2000, 2, generator=g) * 12
    h = t + torch.randn(2000, 2, generator=g) * 4
    label = polar_driving_labels(h, t, scenario)
    u = driver(h, t)
    cos = torch.nn.functional.cosine_similarity(u, label, dim=-1)
    assert cos.median() > 0.95, "the distilled driver must point where polar driving points"
    # a herder just outside a target (on the goal->target ray) pushes it towards the goal, and so
    # does the fine-tuned driver that the hierarchy ships with
    for name in ("driving_herd_bc", "driving_herd"):
        push = shipped_driver(name)(torch.tensor([[0.0, 16.0]]), torch.tensor([[0.0, 14.0]]))
        assert push[0, 1] < -2.0 and push[0, 0].abs() < push[0, 1].abs(), name


def test_warm_start_learns_p2p_choices() -> None:
    scenario = ScenarioParams(horizon=3.0)
    obs, labels = p2p_selection_states(scenario, 16, seed=0, every=2)
    assert obs.shape[1:] == (2, 14) and labels.shape == obs.shape[:2]
    assert labels.min() >= 0 and labels.max() < 5
    actor = SelectionActor(2, 5, [64, 32], 25.0)
    before = agreement(actor, obs, labels)
    history = distill_selector(actor, obs, labels, steps=300, batch=256, lr=3e-3)
    assert history[-1] < history[0]
    assert agreement(actor, obs, labels) > max(0.7, before + 0.2)


# (controller, shipped file): each preset's own file, and selection_mappo_set (the default's trained
# selector over its training driver), which has no preset and loads through controller.checkpoint
SHIPPED_SELECTION = [("mappo", "selection_mappo"), ("dqn_ps", "selection_dqn_ps"),
                     ("mappo_scratch", "selection_mappo_scratch"), ("mappo", "selection_mappo_set")]


@pytest.mark.parametrize("name, shipped", SHIPPED_SELECTION, ids=[f for _, f in SHIPPED_SELECTION])
def test_shipped_selection_policies_load_and_act(name: str, shipped: str) -> None:
    ctrl = make_controller({"name": name, "checkpoint": shipped}, ScenarioParams())
    assert isinstance(ctrl, HierarchicalController) and ctrl.name == name
    want = load_hierarchy(shipped_policy_path(shipped))[0].state_dict()
    assert all(torch.equal(ctrl.selector.state_dict()[k], v) for k, v in want.items()), "the file's own weights"
    assert (ctrl.commitment is not None) == (shipped == "selection_mappo_scratch"), "only committed selectors commit"
    env = ShepherdEnv(ScenarioParams(), 3, seed=0)
    td = ctrl(env.reset())
    u, sel = td[("herders", "action")], td[("herders", "selected")]
    assert u.shape == (3, 2, 2) and torch.isfinite(u).all() and u.abs().max() <= 12.0 + 1e-5
    assert sel.shape == (3, 2) and sel.min() >= 0 and sel.max() < 5
    meta = json.loads(shipped_policy_path(shipped).with_suffix(".json").read_text())
    assert meta["validation"]["success_rate"] >= 0.99 and "made_by" in meta
    assert math.isfinite(meta["validation"]["settling_time"]["median"])


@pytest.mark.parametrize("name", ["mappo_paper", "dqn_ps"])
def test_hierarchy_controller_refuses_the_driving_level(name: str) -> None:
    """An MLP selector (trained for N=2, M=5) refuses another size and names level=selection."""
    with pytest.raises(ConfigError, match=r"trained for N=2, M=5; this scenario has N=1, M=1 \(use level=selection\)"):
        make_controller(name, ScenarioParams(n_herders=1, n_targets=1, horizon=60.0))


def test_the_set_hierarchy_runs_at_the_driving_level() -> None:
    """controller=mappo (size-agnostic) builds and acts at N=1, M=1, where an MLP selector refuses."""
    from shepherd.controllers import SetHierarchicalController

    scenario = ScenarioParams(n_herders=1, n_targets=1, horizon=60.0)
    ctrl = make_controller("mappo", scenario)
    assert isinstance(ctrl, SetHierarchicalController)
    sel = ctrl(ShepherdEnv(scenario, 2, seed=0).reset())[("herders", "selected")]
    assert sel.tolist() == [[0], [0]]


HERD_TINY = ["level=herd_driving", "env=training_herd", "progress=false", "validation.episodes=3",
             "validation.final_episodes=3", "validation.every_frames=1", "level.horizon=2", "eval_env.physics.dt=0.05",
             "checkpoint_every_s=0", "algo.num_envs=8"]


def test_herd_driving_training_smoke_fine_tunes_the_shipped_driver(tmp_path: Path, compose, shipped_driver) -> None:
    """PPO from the distilled driver (``algo.init_actor``) on the herd-driving task through train.py."""
    cfg = compose("train", ["algo=ppo", *HERD_TINY, "algo.rollout_steps=4", "algo.total_frames=64",
                            "algo.minibatch_size=16", "algo.critic_warmup_iterations=1",
                            "algo.init_actor=driving_herd_bc", "algo.log_std_init=-1", "algo.lr=5e-5",
                            "algo.clip_epsilon=0.1"])
    run(cfg, tmp_path)
    tuned = load_driving_policy(tmp_path / "policy.pt")
    start = shipped_driver("driving_herd_bc")
    h, t = torch.randn(50, 2) * 10, torch.randn(50, 2) * 10
    assert (tuned(h, t) - start(h, t)).abs().max() < 3.0, "a few updates from the warm start stay close to it"


def test_apg_fine_tuning_smoke_lowers_the_window_cost(tmp_path: Path, compose) -> None:
    from shepherd.algorithms.apg import APG, APGConfig

    scenario = ScenarioParams(physics=ScenarioParams().physics.__class__(dt=0.05, alpha=40.0))
    algo = APG(APGConfig(num_envs=64, rollout_steps=10, lr=1e-3), scenario, generator=torch.Generator().manual_seed(0))
    before = {k: v.clone() for k, v in algo.actor_net.state_dict().items()}
    stats = algo.train_iteration()
    assert stats["frames"] == 640 and math.isfinite(stats["cost"]) and stats["grad_norm"] > 0
    after = algo.actor_net.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before if k != "log_std")
    # through train.py: validation, checkpoint and a loadable exported driver
    cfg = compose("train", ["algo=apg", *HERD_TINY, "algo.rollout_steps=5", "algo.total_frames=80"])
    summary = run(cfg, tmp_path)
    assert summary["frames"] == 80 and summary["iterations"] == 2
    assert load_driving_policy(tmp_path / "policy.pt").kind == "ppo"
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert state["algo"]["herders"].shape == (8, 2, 2)


def test_apg_under_perturbed_physics_draws_constants_per_episode_and_resumes_them() -> None:
    """``env.perturbation.scale > 0`` reaches APG's own rollouts: each env holds its own sigma, zeta,
    beta, a restarted episode draws fresh ones (the others keep theirs), and a checkpoint restores them."""
    from shepherd.algorithms.apg import APG, APGConfig
    from shepherd.physics.perturbation import Perturbation

    base = ScenarioParams()
    scenario = dataclasses.replace(base, physics=dataclasses.replace(base.physics, dt=0.05),
                                   perturbation=Perturbation(scale=0.2))
    cfg = APGConfig(num_envs=32, rollout_steps=10, episode_time=1.0)
    algo = APG(cfg, scenario, generator=torch.Generator().manual_seed(0))
    first = algo.env_physics
    assert first is not None and first.zeta.shape == (32,) and float(first.zeta.std()) > 0.1 * base.physics.zeta
    algo.age.fill_(algo.episode_steps - 10)  # every env restarts after this window ...
    algo.age[:4] = 0  # ... but these four
    algo.train_iteration()
    kept, drawn = algo.env_physics.zeta[:4], algo.env_physics.zeta[4:]
    assert torch.equal(kept, first.zeta[:4]) and not torch.equal(drawn, first.zeta[4:])
    other = APG(cfg, scenario, generator=torch.Generator().manual_seed(1))
    other.load_state_dict(algo.state_dict())
    assert all(torch.equal(a, b) for a, b in zip(other.env_physics, algo.env_physics))
    nominal = APG(APGConfig(num_envs=8), ScenarioParams(), generator=torch.Generator().manual_seed(0))
    assert nominal.env_physics is None  # nominal physics: nothing is drawn, the random stream is unchanged


@pytest.mark.slow  # evaluate.py in a subprocess
def test_evaluate_with_defaults_compares_the_shipped_hierarchy_with_p2p(tmp_path: Path, run_script) -> None:
    """``python evaluate.py`` with no arguments is the project's main job (here with fewer, shorter episodes)."""
    proc = run_script("evaluate.py", "episodes=6", "level.horizon=4", "level.containment_time=1", "progress=false",
                      "video=false", f"hydra.run.dir={tmp_path}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    comparison = json.loads((tmp_path / "comparison.json").read_text())
    assert comparison["controllers"] == ["mappo", "p2p"]
    assert set(comparison["summaries"]) == {"mappo", "p2p"}
    assert "mappo_vs_p2p" in comparison["mann_whitney_p"]
    for name in ("comparison.png", "comparison.txt", "mappo/metrics.json", "p2p/metrics.json", "mappo/boxplots.png"):
        assert (tmp_path / name).exists(), name
    assert "t* (s)" in proc.stdout and "mappo" in proc.stdout


def test_selection_training_resumes_from_its_checkpoint(tmp_path: Path, train_cfg) -> None:
    from shepherd.experiment.checkpoint import load

    first = run(train_cfg("mappo"), tmp_path)
    assert first["frames"] == 64
    state = load(tmp_path / "checkpoint.pt")
    state["config"]["algo"]["total_frames"] = 128
    torch.save(state, tmp_path / "checkpoint.pt")
    second = run(train_cfg("mappo", f"resume={tmp_path}"), tmp_path / "ignored")
    assert second["frames"] == 128 and second["iterations"] == 2 * first["iterations"]
    assert not (tmp_path / "ignored").exists()
    assert load(tmp_path / "checkpoint.pt")["algo"]["updates"] == second["iterations"]


def test_mappo_training_emits_no_warning(tmp_path: Path, train_cfg) -> None:
    """``train.py level=selection algo=mappo`` as a newcomer runs it warns nothing: in particular
    TorchRL's ClipPPOLoss does not warn that the advantage normalisation runs over the agents."""
    import warnings

    cfg = train_cfg("mappo", "algo.total_frames=32")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run(cfg, tmp_path)
    assert not caught, [f"{w.category.__name__}: {w.message}" for w in caught]


def test_advantage_is_normalised_over_the_team(tmp_path: Path, train_cfg) -> None:
    """MAPPO's shared actor learns from every herder's samples, so its advantages are standardised
    over the minibatch and the herders together: the numbers are those of a reduction over every
    dimension of the ``[minibatch, herders, 1]`` advantage, and not those of one per herder."""
    import warnings

    from torchrl.collectors import Collector

    from shepherd.algorithms.base import expand_done
    from shepherd.experiment.builders import build_training

    torch.manual_seed(0)
    learner, env = (lambda s: (s.learner, s.env))(build_training(train_cfg("mappo")))
    collector = Collector(env, learner.policy, frames_per_batch=32, total_frames=-1,
                          auto_register_policy_transforms=False)
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    expand_done(batch)
    with torch.no_grad():
        learner.gae(batch)
    flat = batch.select(*learner.loss_keys).reshape(-1)
    assert flat["advantage"].shape == (32, 2, 1)
    flat["advantage"][:, 1] += 5.0  # herder 1's advantages sit higher: per-herder statistics would remove it
    loss = learner.loss
    assert loss.normalize_advantage and tuple(loss.normalize_advantage_exclude_dims) == (-1,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        team = loss(flat.clone())["loss_objective"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchRL's warning about exactly this reduction
        loss.normalize_advantage_exclude_dims = ()
        everything = loss(flat.clone())["loss_objective"]
        loss.normalize_advantage_exclude_dims = (-2,)
        per_herder = loss(flat.clone())["loss_objective"]
    assert torch.equal(team, everything)
    assert not torch.allclose(team, per_herder)


def test_recorded_command_has_no_machine_paths(monkeypatch: pytest.MonkeyPatch, repo_root: Path) -> None:
    import sys

    from shepherd.experiment.run_info import command_line

    monkeypatch.setattr(sys, "argv", [str(repo_root / "shepherd" / "experiment" / "imitation.py"), "--steps", "5"])
    assert command_line() == "shepherd/experiment/imitation.py --steps 5"


# columns of progress.csv that measure this machine's speed, not the run
_TIMING = {"wall_time_s", "fps", "collect_s", "update_s"}


# MAPPO over two herd sizes in turn (algo.train_sizes): a small set network, the level's 2 x 5 and 3 x 12
MIXED_SIZES = ("algo.arch=set", "algo.warm_start=null", "algo.set_dim=16", "algo.set_heads=2", "algo.set_layers=1",
               "algo.train_sizes=[[3,12,25,6]]")


@pytest.mark.parametrize("algo", ["mappo", pytest.param("mappo+sizes", marks=pytest.mark.slow), "ppo",
                                  pytest.param("dqn_ps", marks=pytest.mark.slow),
                                  pytest.param("dqn", marks=pytest.mark.slow)])
def test_a_split_run_gives_the_same_counters_and_curve_as_an_unbroken_one(tmp_path: Path, train_cfg, read_csv,
                                                                          algo: str) -> None:
    """Train 128 decisions in one go, and 64 then a resume to 128: same counters, the same
    progress.csv and validation.csv (timing columns aside) and the same final weights: the
    checkpoint carries the environments' state, so the resumed run continues their episodes, and
    DQN's replay buffer, so a resumed DQN samples the same minibatches. Over two herd sizes the
    resumed run also continues at the size the cycle had reached, with that size's episodes."""
    from shepherd.experiment.checkpoint import load

    algo, extra = ("mappo", MIXED_SIZES) if algo == "mappo+sizes" else (algo, ())
    # over two sizes: three iterations of 32 decisions, so that the resumed run starts at the other size
    half = 96 if extra else int(train_cfg(algo).algo.total_frames)
    whole = run(train_cfg(algo, *extra, f"algo.total_frames={2 * half}"), tmp_path / "whole")
    run(train_cfg(algo, *extra, f"algo.total_frames={half}"), tmp_path / "split")
    state = load(tmp_path / "split" / "checkpoint.pt")
    state["config"]["algo"]["total_frames"] = 2 * half  # what a longer time_budget_s on resume does
    torch.save(state, tmp_path / "split" / "checkpoint.pt")
    split = run(train_cfg(algo, *extra, f"resume={tmp_path / 'split'}"), tmp_path / "ignored")
    for key in ("frames", "iterations", "episodes", "last_validation_frames", "best_success"):
        assert split[key] == whole[key], key
    if extra:  # the iterations took their batches from the level's size and the other one in turn
        assert [row["train_size"] for row in read_csv(tmp_path / "split" / "progress.csv")] == ["0.0", "1.0"] * 3
    for name in ("progress.csv", "validation.csv"):
        a, b = read_csv(tmp_path / "whole" / name), read_csv(tmp_path / "split" / name)
        assert len(a) == len(b) > 0, name
        for row_a, row_b in zip(a, b):
            assert {k: v for k, v in row_a.items() if k not in _TIMING} == \
                   {k: v for k, v in row_b.items() if k not in _TIMING}, name
    end_a, end_b = load(tmp_path / "whole" / "checkpoint.pt"), load(tmp_path / "split" / "checkpoint.pt")
    net = "actor" if "actor" in end_a["algo"] else "loss"  # DQN: the Q-network and its target copy
    for k, v in end_a["algo"][net].items():
        assert torch.equal(v, end_b["algo"][net][k]), k
    if "replay" in end_a["algo"]:  # and DQN's replay buffer, row for row
        rows_a, rows_b = end_a["algo"]["replay"], end_b["algo"]["replay"]
        assert rows_a["writer"] == rows_b["writer"]
        for key, value in TensorDict(rows_a["rows"], batch_size=[]).items(include_nested=True, leaves_only=True):
            assert torch.equal(value, TensorDict(rows_b["rows"], batch_size=[])[key]), key


def test_the_shipped_set_selector_runs_with_the_same_weights_at_every_size() -> None:
    """controller=mappo: one file, at N=2, M=5 and at the large-herd sizes, told each goal radius."""
    from shepherd.controllers import SetHierarchicalController

    want = load_hierarchy(shipped_policy_path("selection_mappo"))[0].state_dict()
    for n, m, r0, rg in ((2, 5, 25.0, 5.0), (5, 50, 25.0, 7.5), (10, 100, 35.36, 14.14)):
        scenario = ScenarioParams(n_herders=n, n_targets=m, start_radius=r0, goal_radius=rg)
        ctrl = make_controller("mappo", scenario)
        assert isinstance(ctrl, SetHierarchicalController) and ctrl.schedule.decision_steps == 5  # 0.05 s
        assert all(torch.equal(ctrl.selector.state_dict()[k], v) for k, v in want.items()), (n, m)
        assert ctrl.selector.net.goal_radius == rg
        td = ctrl(ShepherdEnv(scenario, 2, seed=0).reset())
        sel = td[("herders", "selected")]
        assert sel.shape == (2, n) and sel.min() >= 0 and sel.max() < m


def test_controller_keys_override_the_set_selectors_sensing_and_bad_values_name_the_key() -> None:
    """controller.sensed_targets=1: each herder senses only its nearest target, so that is its choice
    (with the policy's own all-sensing it is not); the weights are the same file's."""
    scenario = ScenarioParams(n_herders=5, n_targets=50, start_radius=25.0, goal_radius=10.0)
    gen = torch.Generator().manual_seed(3)
    herders, targets = torch.rand(8, 5, 2, generator=gen) * 40 - 20, torch.rand(8, 50, 2, generator=gen) * 40 - 20
    nearest = torch.cdist(herders, targets).argmin(-1)  # [B, N]

    sensing = make_controller("mappo", scenario).selector.net.sensing
    assert (sensing.targets, sensing.herders) == (10, 3)  # the controller's default
    as_trained = make_controller({"name": "mappo", "sensed_targets": None, "sensed_herders": None}, scenario)
    assert as_trained.selector.net.sensing.targets == 0  # the policy's own: every target
    assert not torch.equal(as_trained.choose(herders, targets, None), nearest)
    one = make_controller({"name": "mappo", "sensed_targets": 1, "sensing_radius": 100.0}, scenario)
    assert (one.selector.net.sensing.targets, one.selector.net.sensing.radius) == (1, 100.0)
    assert torch.equal(one.choose(herders, targets, None), nearest)
    # at N=2, M=5 the default (10 targets, 3 herders) senses everything: the choices as trained
    small = ScenarioParams()
    h2, t5 = torch.rand(64, 2, 2, generator=gen) * 40 - 20, torch.rand(64, 5, 2, generator=gen) * 40 - 20
    as_trained_2x5 = make_controller({"name": "mappo", "sensed_targets": None, "sensed_herders": None}, small)
    assert torch.equal(make_controller("mappo", small).choose(h2, t5, None), as_trained_2x5.choose(h2, t5, None))
    for key, bad in (("sensed_targets", -1), ("sensed_herders", 2.5), ("sensing_radius", float("inf"))):
        with pytest.raises(ConfigError, match=f"^controller.{key}=.* out of range"):
            make_controller({"name": "mappo", key: bad}, scenario)


@pytest.mark.slow  # a training run
def test_mappo_over_herd_sizes_builds_an_env_per_size(tmp_path: Path, train_cfg) -> None:
    """algo.train_sizes: one env per [N, M, rho_0, rho_G] besides the level's, each its own size,
    radii and starts, and a checkpoint that holds every size's episodes."""
    from shepherd.experiment.builders import build_training
    from shepherd.experiment.checkpoint import load

    cfg = train_cfg("mappo", *MIXED_SIZES[:-1], "algo.train_sizes=[[3,12,25,6],[4,20,30,8]]",
                    "algo.scaling_driver=driving_herd_goal")
    setup = build_training(cfg)
    goal_driver = setup.extra_envs[0].base_env.task.driver
    assert setup.env.base_env.task.driver is not goal_driver  # the level's size keeps algo.driver
    assert goal_driver is setup.extra_envs[1].base_env.task.driver
    sizes = [(e.base_env.sim.scenario.n_herders, e.base_env.sim.scenario.n_targets,
              e.base_env.sim.scenario.start_radius, e.base_env.sim.scenario.goal_radius)
             for e in (setup.env, *setup.extra_envs)]
    assert sizes == [(2, 5, 25.0, 5.0), (3, 12, 25.0, 6.0), (4, 20, 30.0, 8.0)]
    first, other = (e.reset().get("herder_pos")[:, 0] for e in (setup.env, setup.extra_envs[0]))
    assert not torch.equal(first, other)  # its own seed: other starts
    summary = run(cfg, tmp_path)
    assert summary["iterations"] == 2
    extra = load(tmp_path / "checkpoint.pt")["env_state"]["extra"]
    assert [tuple(part["sim"]["herders"].shape) for part in extra] == [(8, 3, 2), (8, 4, 2)]
    # resuming with other sizes is refused with one line naming the key (checkpoint.restore calls
    # check_sizes before any collector is built); the run's own sizes pass
    from shepherd.experiment.checkpoint import check_sizes

    saved = load(tmp_path / "checkpoint.pt")["env_state"]
    check_sizes(saved, setup.extra_envs)
    other = build_training(train_cfg("mappo", *MIXED_SIZES[:-1], "algo.train_sizes=[[3,12,25,6],[4,20,30,9]]"))
    with pytest.raises(ConfigError, match=r"algo\.train_sizes gives the sizes .*\[4, 20, 30\.0, 9\.0\]\] and the "
                                          r"checkpoint was trained at .*\[4, 20, 30\.0, 8\.0\]\]: allowed"):
        check_sizes(saved, other.extra_envs)


def test_mappo_over_herd_sizes_collects_and_learns_at_each_sizes_goal_radius_and_reward_scale(train_cfg) -> None:
    """Over algo.train_sizes each batch is collected and learned from with its own size's goal
    radius in the set networks' features (the loss's copies of the networks included), as the
    deployed selector is told the radius of the level it runs at; between batches the networks
    hold the level's radius, which validation and the exported arch read. The other size's
    selection reward is per target at the level's scale: k_t x 5 / 12."""
    from shepherd.experiment.builders import build_training
    from shepherd.experiment.runners import CollectorRunner

    setup = build_training(train_cfg("mappo", *MIXED_SIZES))
    level, other = setup.env.base_env.task.reward_params, setup.extra_envs[0].base_env.task.reward_params
    assert other.k_t == pytest.approx(level.k_t * 5 / 12, rel=1e-12) and other.k_u == level.k_u
    a = setup.algo_cfg
    runner = CollectorRunner(setup.env, setup.learner, a.num_envs * a.rollout_steps,
                             setup.scenario.containment_time, setup.extra_envs)
    seen: list[tuple[int, float]] = []  # (iteration, goal radius) at every forward pass
    nets = {id(m): m for m in (setup.learner.actor_net, setup.learner.critic_net, *setup.learner.loss.modules())
            if hasattr(m, "goal_radius")}
    assert len(nets) >= 2  # the actor and the critic
    hooks = [m.register_forward_pre_hook(lambda mod, args: seen.append((runner.iteration, mod.goal_radius)))
             for m in nets.values()]
    try:
        for k, _ in zip(range(2), runner):
            assert setup.learner.actor_net.goal_radius == setup.learner.critic_net.goal_radius == 5.0
    finally:
        for h in hooks:
            h.remove()
        runner.close()
    by_iteration = {k: {r for i, r in seen if i == k} for k in (0, 1)}
    assert by_iteration == {0: {5.0}, 1: {6.0}}
