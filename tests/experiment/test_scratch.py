"""The scratch hierarchy (issue 13): no heuristic anywhere in its training loop. The trainer refuses
every way a heuristic could enter (warm start, P2P chooser, a driver or starting policy whose record
is not heuristic-free), and a scratch run completes with every heuristic entry point made to fail."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
import torch

from shepherd.config import ConfigError
from shepherd.controllers import heuristics
from shepherd.experiment import imitation, train_job
from shepherd.experiment.builders import algo_config
from shepherd.experiment.train_job import run

HERD_TINY = ["level=herd_driving", "env=training_herd", "progress=false", "validation.episodes=3",
             "validation.final_episodes=3", "validation.every_frames=1", "level.horizon=2", "eval_env.physics.dt=0.05",
             "checkpoint_every_s=0", "algo.num_envs=8", "algo.rollout_steps=5", "algo.total_frames=80"]
DRV_TINY = ["level=driving", "level.stop_on_target=false", "progress=false", "validation.episodes=3",
            "validation.final_episodes=3", "validation.every_frames=1", "level.horizon=2", "eval_env.physics.dt=0.05",
            "checkpoint_every_s=0", "algo.num_envs=8", "algo.rollout_steps=5", "algo.total_frames=80"]
SEL_TINY = ["level=selection", "progress=false", "validation.episodes=3", "validation.final_episodes=3",
            "validation.every_frames=1", "level.horizon=2", "level.containment_time=0.5", "eval_env.physics.dt=0.05",
            "checkpoint_every_s=0", "algo.num_envs=8", "algo.rollout_steps=4", "algo.total_frames=64",
            "algo.minibatch_size=16", "algo.driver=driving_ppo"]


@pytest.fixture
def no_heuristics(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every way a heuristic acts or teaches raises: P2P's and Lama's choices and actions, and the warm starts."""
    def forbidden(*args, **kwargs):
        raise AssertionError("a heuristic was called on the scratch training path")

    for cls in (heuristics.P2PController, heuristics.LamaController):
        monkeypatch.setattr(cls, "__init__", forbidden)
    from shepherd.algorithms import apg

    monkeypatch.setattr(heuristics, "p2p_targets", forbidden)
    monkeypatch.setattr(apg, "p2p_targets", forbidden)  # where APG looks it up
    monkeypatch.setattr(heuristics, "polar_driving", forbidden)
    for name in ("p2p_selection_states", "distill_selector", "warm_start_selector", "distill_driver"):
        monkeypatch.setattr(imitation, name, forbidden)
    monkeypatch.setattr(train_job, "warm_start_selector", forbidden)


@pytest.mark.parametrize("overrides, key", [
    (["level=selection", "algo=mappo_scratch", "algo.warm_start=p2p"], "algo.warm_start='p2p'"),
    (["level=selection", "algo=mappo_scratch", "algo.driver=driving_herd"], "algo.driver='driving_herd'"),
    (["level=herd_driving", "algo=apg_scratch", "algo.chooser=p2p"], "algo.chooser='p2p'"),
    (["level=herd_driving", "algo=ppo_herd_scratch", "algo.chooser=p2p"], "algo.chooser='p2p'"),
    (["level=herd_driving", "algo=apg_scratch", "algo.init_actor=driving_herd_bc"], "algo.init_actor='driving_herd_bc'"),
    (["level=driving", "algo=ppo", "algo.scratch=true", "algo.init_actor=driving_herd"], "algo.init_actor='driving_herd'"),
    (["level=selection", "algo=mappo_scratch", "algo.init_actor=selection_mappo"], "algo.init_actor='selection_mappo'"),
    (["level=selection", "algo=mappo_scratch", "algo.train_sizes=[[5,50,25,10]]", "algo.scaling_driver=driving_herd_goal"],
     "algo.scaling_driver='driving_herd_goal'"),
])
def test_a_scratch_run_refuses_every_heuristic_input(compose, overrides: list[str], key: str) -> None:
    with pytest.raises(ConfigError, match="algo.scratch=true refuses " + key.replace("(", r"\(")):
        algo_config(compose("train", overrides))


def test_one_target_leaves_nothing_to_choose(compose) -> None:
    """At level=driving (M = 1) the chooser picks nothing, so PPO's default chooser is not a heuristic."""
    cls, a = algo_config(compose("train", ["level=driving", "algo=ppo", "algo.scratch=true"]))
    assert a.chooser == "p2p" and a.scratch


def test_the_scratch_presets_are_scratch(compose) -> None:
    sel = compose("train", ["level=selection", "algo=mappo_scratch"]).algo
    assert sel.scratch and sel.warm_start is None and sel.commit and sel.driver == "driving_herd_scratch"
    drv = compose("train", ["level=herd_driving", "algo=apg_scratch"]).algo
    assert drv.scratch and drv.chooser == "random" and drv.init_actor == "driving_ppo_paper"
    one = compose("train", ["level=driving", "algo=apg_drive_scratch"]).algo
    assert one.scratch and one.chooser == "random" and one.init_actor == "driving_ppo" and one.name == "apg"
    ppo = compose("train", ["level=herd_driving", "algo=ppo_herd_scratch"]).algo
    assert ppo.scratch and ppo.chooser == "random" and ppo.init_actor == "driving_ppo"
    assert ppo.reward.k_a == 0 and ppo.reward.k_s == 0 and ppo.reward.k_p > 0
    assert algo_config(compose("train", ["level=selection", "algo=mappo", "algo.commit=true"]))[1].commit
    with pytest.raises(ConfigError, match="algo.commit=true is implemented for mappo only"):
        algo_config(compose("train", ["level=selection", "algo=dqn_ps", "algo.commit=true"]))


def test_scratch_driver_and_selector_train_with_every_heuristic_disabled(tmp_path: Path, compose,
                                                                        no_heuristics) -> None:
    run(compose("train", ["algo=apg_scratch", *HERD_TINY]), tmp_path / "drv")
    drv = json.loads((tmp_path / "drv" / "policy.json").read_text())
    assert drv["heuristic_free"] is True and drv["preset"] == "scratch"
    run(compose("train", ["algo=mappo_scratch", *SEL_TINY, f"algo.driver={tmp_path / 'drv' / 'policy.pt'}"]),
        tmp_path / "sel")
    sel = json.loads((tmp_path / "sel" / "policy.json").read_text())
    assert sel["heuristic_free"] is True and sel["arch"]["commit"] is True
    assert not (tmp_path / "sel" / "warm_start.json").exists()


def test_the_three_step_scratch_driver_chains_with_every_heuristic_disabled(tmp_path: Path, compose,
                                                                            no_heuristics) -> None:
    """APG at 1H1T from driving_ppo (apg_drive_scratch), then APG in the herd from its output
    (apg_scratch): each record says heuristic_free, so the next step's guard accepts it."""
    run(compose("train", ["algo=apg_drive_scratch", *DRV_TINY]), tmp_path / "one")
    one = json.loads((tmp_path / "one" / "policy.json").read_text())
    assert one["heuristic_free"] is True and one["algo"] == "apg" and one["preset"] == "scratch"
    run(compose("train", ["algo=apg_scratch", *HERD_TINY, f"algo.init_actor={tmp_path / 'one' / 'policy.pt'}"]),
        tmp_path / "herd")
    assert json.loads((tmp_path / "herd" / "policy.json").read_text())["heuristic_free"] is True


def test_apg_from_a_fresh_network_is_heuristic_free(tmp_path: Path, compose, no_heuristics) -> None:
    """algo.init_actor=null starts APG from a freshly drawn actor of algo.hidden's widths."""
    run(compose("train", ["algo=apg", "algo.init_actor=null", "algo.chooser=random", "algo.scratch=true",
                          "algo.hidden=[16,16]", *DRV_TINY]), tmp_path)
    rec = json.loads((tmp_path / "policy.json").read_text())
    assert rec["heuristic_free"] is True and rec["arch"]["hidden"] == [16, 16]


def test_mappo_fine_tunes_from_a_heuristic_free_hierarchy(compose) -> None:
    """algo.init_actor copies the shipped scratch selector into the actor; the guard accepts it (its
    record says heuristic_free), and a network of other widths fails naming the key."""
    from shepherd.experiment.builders import build_training
    from shepherd.policy_io import PolicyFileError, load_hierarchy, shipped_policy_path

    shipped, _ = load_hierarchy(shipped_policy_path("selection_mappo_scratch"))
    setup = build_training(compose("train", ["algo=mappo_scratch", *SEL_TINY, "algo.init_actor=selection_mappo_scratch"]))
    got = setup.learner.actor_net.state_dict()
    assert all(torch.equal(got[k], v) for k, v in shipped.net.state_dict().items())
    fresh = build_training(compose("train", ["algo=mappo_scratch", *SEL_TINY])).learner.actor_net.state_dict()
    assert not all(torch.equal(fresh[k], v) for k, v in shipped.net.state_dict().items())
    with pytest.raises(PolicyFileError, match="algo.init_actor='selection_mappo_scratch': its selector's layers"):
        build_training(compose("train", ["algo=mappo_scratch", *SEL_TINY, "algo.init_actor=selection_mappo_scratch",
                                         "algo.set_hidden=[32]"]))


def test_ppo_herd_driver_trains_with_every_heuristic_disabled(tmp_path: Path, compose, no_heuristics) -> None:
    run(compose("train", ["algo=ppo_herd_scratch", *HERD_TINY, "algo.minibatch_size=20",
                          "algo.critic_warmup_iterations=0"]), tmp_path)
    drv = json.loads((tmp_path / "policy.json").read_text())
    assert drv["heuristic_free"] is True and drv["preset"] == "scratch"


def test_the_guard_catches_a_heuristic_run(tmp_path: Path, compose, no_heuristics) -> None:
    """The disabled heuristics do fail a run that uses one: the test above can fail."""
    with pytest.raises(AssertionError, match="heuristic was called"):
        run(compose("train", ["algo=apg", *HERD_TINY]), tmp_path)


def _pipeline_trains(script: Path, variant: str) -> dict[str, list[str]]:
    """``{run name: train.py overrides}`` of benchmarks/default_pipeline.sh's ``train`` lines that
    ``VARIANT=variant`` runs, with the script's own argument lists (``$set_arch`` ...) expanded."""
    text = script.read_text().replace("\\\n", " ")
    lists = {k: shlex.split(text.split(f'\n{k}="', 1)[1].split('"', 1)[0]) for k in ("set_arch", "robust_args")}
    common = shlex.split(text.split('common="', 1)[1].split('"', 1)[0])
    branches = text.split('if [ "$variant" = warm_started ]; then', 1)
    shared, rest = branches[0], branches[1].split("\nelse\n", 1)
    body = shared + (rest[0] if variant == "warm_started" else rest[1].split("\nfi\n", 1)[0])
    trains = {}
    for line in body.splitlines():
        words = shlex.split(line.strip(), comments=True) if line.strip().startswith(("train ", "robust_search ")) else []
        if words and "$" not in words[1]:  # not the calls inside the script's own functions
            args = [a for w in words[2:] for a in (lists[w[1:]] if w.startswith("$") and w[1:] in lists else [w])]
            trains[words[1]] = args + common
    return trains


def test_the_heuristic_free_pipeline_pins_the_shipped_runs_seeds_and_frames(repo_root: Path, compose) -> None:
    """VARIANT=heuristic_free of benchmarks/default_pipeline.sh trains the shipped heuristic-free
    layers: each training step composes with the previous step's output in place of its shipped
    file, names the shipped run's seed, preset and frame count, and is heuristic-free by its config."""
    steps = _pipeline_trains(repo_root / "benchmarks" / "default_pipeline.sh", "heuristic_free")
    assert list(steps) == ["drv", "herd", "sel_free", "robust_free", "velocity_free"]
    assert "algo.init_actor=$out/drv/policy.pt" in steps["herd"]  # each step trains on the one before
    assert "algo.driver=$out/herd/policy.pt" in steps["sel_free"]
    assert "algo.init_actor=$out/herd/policy.pt" in steps["robust_free"]
    assert "algo.init_actor=$out/robust_free/policy.pt" in steps["velocity_free"]
    shipped = {"drv": "driving_ppo_paper", "herd": "driving_herd_scratch", "sel_free": "selection_mappo_scratch"}
    text = (repo_root / "benchmarks" / "default_pipeline.sh").read_text()
    # the pair deploys sel_free's selector over velocity_free's driver
    assert '--selector "$out/sel_free/policy.pt" --driver "$out/velocity_free/policy.pt"' in text
    inputs = {"$out/drv/policy.pt": "driving_ppo_paper", "$out/herd/policy.pt": "driving_herd_scratch",
              "$out/robust_free/policy.pt": "driving_herd_robust_free"}
    for name, overrides in steps.items():
        overrides = [f"{k}={inputs.get(v, v)}" for k, v in (o.split("=", 1) for o in overrides)]
        cfg = compose("train", [o for o in overrides if not o.startswith(("hydra.", "resume="))])
        if name in ("robust_free", "velocity_free"):  # they search seeds from 0 (the shipped driver is the one kept)
            kept = {"robust_free": "driving_herd_robust_free", "velocity_free": "driving_herd_velocity_free"}[name]
            record = json.loads((repo_root / "shepherd" / "pretrained" / f"{kept}.json").read_text())
            assert cfg.algo.scratch and cfg.algo.chooser == "random" and record["heuristic_free"] is True
            assert record["frames"] == cfg.algo.total_frames and record["preset"] == cfg.algo.preset
            assert 0 <= record["seed"] < 5
            continue
        record = json.loads((repo_root / "shepherd" / "pretrained" / f"{shipped[name]}.json").read_text())
        training = record.get("selector_training", record)  # a paired hierarchy keeps its selector's record
        assert training["seed"] == cfg.seed and record["preset"] == cfg.algo.preset, name
        if name == "sel_free":  # the kept policy is the best validated one, at or before the end
            assert training["frames"] <= cfg.algo.total_frames and cfg.algo.scratch and not cfg.algo.warm_start
            assert record["arch"]["network"] == "set" and record["arch"]["commit"] is True
        else:
            assert training["frames"] == cfg.algo.total_frames, name


def test_the_pipelines_velocity_step_is_the_shipped_velocity_drivers_command(repo_root: Path, compose) -> None:
    """The warm-started pipeline's velocity step runs the command recorded in driving_herd_velocity.json
    (the same overrides, over the pipeline's own robust driver instead of the shipped one), and the
    pair deploys the default's selector over that step's driver."""
    steps = _pipeline_trains(repo_root / "benchmarks" / "default_pipeline.sh", "warm_started")
    assert list(steps) == ["drv", "herd", "sel", "robust", "velocity"]
    assert "algo.init_actor=$out/robust/policy.pt" in steps["velocity"]
    record = json.loads((repo_root / "shepherd" / "pretrained" / "driving_herd_velocity.json").read_text())
    shipped = shlex.split(record["training_command"])[1:]

    def own(overrides: list[str]) -> list[str]:  # less where it reads and writes, and the searched seed
        return sorted(o for o in overrides if not o.startswith(("hydra.", "resume=", "algo.init_actor=", "seed=")))

    assert own(steps["velocity"]) == own(shipped) and "seed=0" in shipped  # the search's first seed
    assert "algo.init_actor=driving_herd_robust" in shipped
    cfg = compose("train", [o.replace("$out/robust/policy.pt", "driving_herd_robust") for o in steps["velocity"]
                            if not o.startswith(("hydra.", "resume="))] + ["seed=0"])
    assert cfg.algo.features == "relative_velocity" == record["arch"]["features"]
    assert cfg.seed == record["seed"] and record["frames"] <= cfg.algo.total_frames
    text = (repo_root / "benchmarks" / "default_pipeline.sh").read_text()
    assert '--selector "$out/sel/policy.pt" \\\n        --driver "$out/velocity/policy.pt"' in text


def test_the_heuristic_free_velocity_step_is_the_shipped_drivers_command(repo_root: Path) -> None:
    """VARIANT=heuristic_free's velocity step runs the command recorded in driving_herd_velocity_free.json
    (over the pipeline's own robust_free driver instead of the shipped one), and that record is
    heuristic-free: the shipped heuristic-free driver is the pipeline's, not a hand-tuned run."""
    steps = _pipeline_trains(repo_root / "benchmarks" / "default_pipeline.sh", "heuristic_free")
    record = json.loads((repo_root / "shepherd" / "pretrained" / "driving_herd_velocity_free.json").read_text())
    shipped = shlex.split(record["training_command"])[1:]

    def own(overrides: list[str]) -> list[str]:  # less where it reads and writes, and the searched seed
        return sorted(o for o in overrides if not o.startswith(("hydra.", "resume=", "algo.init_actor=", "seed=")))

    assert own(steps["velocity_free"]) == own(shipped) and "seed=0" in shipped
    assert "algo.init_actor=driving_herd_robust_free" in shipped
    assert record["heuristic_free"] is True and record["arch"]["features"] == "relative_velocity"


@pytest.mark.parametrize("env, message", [
    ({"VARIANT": "warm"}, "VARIANT=warm is not a variant: allowed warm_started, heuristic_free"),
    ({"ROBUST_BAR": "1.5"}, "ROBUST_BAR=1.5 is out of range: allowed a number in [0, 1]"),
    ({"ROBUST_SEEDS": "0"}, "ROBUST_SEEDS=0 is out of range: allowed an integer >= 1"),
])
def test_the_pipeline_refuses_a_bad_setting_before_it_writes(repo_root: Path, tmp_path: Path, env: dict,
                                                             message: str) -> None:
    import os
    import subprocess

    out = tmp_path / "pipe"
    proc = subprocess.run(["bash", str(repo_root / "benchmarks" / "default_pipeline.sh"), str(out)],
                          env={**os.environ, **env}, capture_output=True, text=True, cwd=repo_root, timeout=60)
    assert proc.returncode == 2 and proc.stderr.strip() == message and not out.exists()
