"""Training smoke tests (each algorithm and preset, a few iterations), checkpoint round trip and
resume, shipped policies, and clear errors for bad training configs."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import torch
from hydra_helpers import compose_config

from shepherd.config import ConfigError
from shepherd.controllers import make_controller
from shepherd.controllers.learned import load_driving_policy, shipped_policy_path
from shepherd.experiment.checkpoint import load
from shepherd.experiment.train_job import run
from shepherd.physics import ScenarioParams

TINY = ["progress=false", "validation.episodes=4", "validation.final_episodes=4", "validation.every_frames=1",
        "level.horizon=3", "eval_env.physics.dt=0.05", "checkpoint_every_s=0"]
SMALL = {
    "ppo": ["algo.num_envs=16", "algo.rollout_steps=8", "algo.total_frames=256", "algo.minibatch_size=64"],
    "ppo_paper": ["algo.num_envs=8", "algo.rollout_steps=16", "algo.total_frames=128"],
    "dqn": ["algo.num_envs=16", "algo.rollout_steps=4", "algo.total_frames=256", "algo.warmup_frames=64",
            "algo.minibatch_size=32", "algo.updates_per_batch=2"],
    "dqn_paper": ["algo.total_frames=64", "algo.warmup_frames=16"],
}


def cfg_for(algo: str, *extra: str):
    return compose_config("train", [f"algo={algo}", *TINY, *SMALL.get(algo, []), *extra])


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("algo", ["ppo", "ppo_paper", "dqn", "dqn_paper"])
def test_training_smoke_each_algo_and_preset(algo: str, tmp_path: Path) -> None:
    cfg = cfg_for(algo)
    summary = run(cfg, tmp_path)
    assert summary["frames"] >= cfg.algo.total_frames
    rows = read_csv(tmp_path / "progress.csv")
    assert len(rows) == summary["iterations"] >= 1
    assert all(math.isfinite(float(r["fps"])) for r in rows)
    for name in ("checkpoint.pt", "policy.pt", "policy.json", "run_info.json", "validation.csv",
                 "learning_curve.png", "train_summary.json"):
        assert (tmp_path / name).exists(), name
    meta = json.loads((tmp_path / "policy.json").read_text())
    assert meta["algo"] == cfg.algo.name and meta["preset"] == cfg.algo.preset
    assert "git_commit" in meta and meta["seed"] == 0
    policy = load_driving_policy(tmp_path / "policy.pt")
    u = policy(torch.zeros(7, 2), torch.full((7, 2), 10.0))
    assert u.shape == (7, 2) and torch.isfinite(u).all() and u.abs().max() <= 12.0 + 1e-5


def test_checkpoint_round_trip_and_resume_keeps_counters(tmp_path: Path) -> None:
    cfg = cfg_for("ppo", "algo.total_frames=256")
    first = run(cfg, tmp_path)
    state = load(tmp_path / "checkpoint.pt")  # weights_only=True inside
    assert state["counters"]["frames"] == first["frames"] == 256
    assert state["config"]["algo"]["name"] == "ppo"
    before = {k: v.clone() for k, v in state["algo"]["actor"].items()}
    # resume with a larger budget: counters continue from the checkpoint, rows are appended
    ckpt_cfg = cfg_for("ppo", f"resume={tmp_path}")
    # the saved config is used; raise its budget through the saved file's own value
    state["config"]["algo"]["total_frames"] = 512
    torch.save(state, tmp_path / "checkpoint.pt")
    second = run(ckpt_cfg, tmp_path / "ignored")
    assert second["frames"] == 512 and second["iterations"] == first["iterations"] * 2
    rows = read_csv(tmp_path / "progress.csv")
    assert [int(r["frames"]) for r in rows] == [128, 256, 384, 512]
    after = load(tmp_path / "checkpoint.pt")["algo"]["actor"]
    assert any(not torch.equal(before[k], after[k]) for k in before), "resumed training must update the policy"


def test_checkpoint_is_written_atomically(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from shepherd.experiment import checkpoint

    path = tmp_path / "c.pt"
    checkpoint.save_atomic({"a": torch.ones(2)}, path)

    def boom(obj, f):
        raise RuntimeError("disk full")

    monkeypatch.setattr(checkpoint.torch, "save", boom)
    with pytest.raises(RuntimeError):
        checkpoint.save_atomic({"a": torch.zeros(2)}, path)
    assert torch.equal(checkpoint.load(path)["a"], torch.ones(2)), "a failed write must keep the old file"
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"], "no temp files left behind"


@pytest.mark.parametrize("kind", ["ppo", "dqn"])
def test_shipped_policies_load_and_act(kind: str) -> None:
    path = shipped_policy_path(f"driving_{kind}")
    assert path.exists(), f"{path} must ship with the package"
    policy = load_driving_policy(path)
    assert policy.kind == kind
    herder, target = torch.tensor([[0.0, -15.0]]), torch.tensor([[0.0, 12.0]])
    u = policy(herder, target)
    assert u.shape == (1, 2) and u.abs().max() <= 12.0 + 1e-5
    assert u[0, 1] > 0, "a herder below a target that sits above the goal should move up, towards the target"
    ctrl = make_controller(kind, ScenarioParams(n_herders=1, n_targets=1, horizon=60.0))
    assert ctrl.policy.kind == kind


@pytest.mark.parametrize(("override", "key"), [
    ("algo.lr=-1", "algo.lr"),
    ("algo.num_envs=0", "algo.num_envs"),
    ("algo.gamma=1.5", "algo.gamma"),
    ("+algo.learning_rate=0.1", "algo.learning_rate"),
    ("level=selection", "level"),
])
def test_bad_training_configs_fail_clearly(override: str, key: str, tmp_path: Path) -> None:
    cfg = cfg_for("ppo", override)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run(cfg, tmp_path)


def test_resume_from_a_directory_without_checkpoint_fails_clearly(tmp_path: Path) -> None:
    cfg = cfg_for("ppo", f"resume={tmp_path}")
    with pytest.raises(ConfigError, match="resume"):
        run(cfg, tmp_path / "x")


def test_a_new_run_refuses_to_overwrite_an_existing_one(tmp_path: Path) -> None:
    run(cfg_for("ppo", "algo.total_frames=128"), tmp_path)
    with pytest.raises(ConfigError, match="resume="):
        run(cfg_for("ppo", "algo.total_frames=128"), tmp_path)


def test_wandb_logger_works_offline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    run(cfg_for("ppo", "logger=wandb", "algo.total_frames=128"), tmp_path)
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1, "one offline wandb run directory, no network needed"
    assert (tmp_path / "episode.gif").exists(), "the episode video logged to wandb"
    assert read_csv(tmp_path / "progress.csv"), "the CSV is written alongside wandb"


def test_multirun_sweep_runs_every_job(tmp_path: Path) -> None:
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, "train.py", "-m", "algo=ppo,dqn", "seed=0,1", "algo.num_envs=8", "algo.rollout_steps=4",
           "algo.total_frames=32", "algo.minibatch_size=16", "validation.episodes=2", "validation.final_episodes=2",
           "validation.every_frames=1000000", "level.horizon=2", "progress=false", f"hydra.sweep.dir={tmp_path}"]
    out = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    jobs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert jobs == ["driving_dqn_fast_s0", "driving_dqn_fast_s1", "driving_ppo_fast_s0", "driving_ppo_fast_s1"]
    for job in jobs:
        assert (tmp_path / job / "policy.pt").exists(), job


def test_episode_returns_are_split_at_episode_ends(tmp_path: Path) -> None:
    """Two envs, hand-made rewards and done flags across two batches: returns sum each episode."""
    from tensordict import TensorDict

    from shepherd.experiment.train_job import Trainer

    trainer = Trainer(cfg_for("ppo", "algo.num_envs=2"), tmp_path)

    def batch(rewards, dones, terms):
        r = torch.tensor(rewards, dtype=torch.float32).view(2, -1, 1, 1)
        d = torch.tensor(dones, dtype=torch.bool).view(2, -1, 1)
        return TensorDict({"next": {"herders": {"reward": r}, "done": d, "terminated": torch.tensor(terms, dtype=torch.bool).view(2, -1, 1),
                                    "time": torch.full(d.shape, 12.0)}}, batch_size=[2, r.shape[1]])

    # env 0: episode of 1+2 ends at t=1, then 3 carries over; env 1: nothing ends
    out = trainer._episode_stats(batch([[1, 2, 3], [4, 5, 6]], [[0, 1, 0], [0, 0, 0]], [[0, 1, 0], [0, 0, 0]]))
    assert out["episode_return"] == 3.0 and out["episodes_ended"] == 1 and out["train_success"] == 1.0
    assert out["train_settling_time"] == pytest.approx(12.0 - trainer.scenario.containment_time)
    # next batch: env 0 ends at t=0 (3 + 10), env 1 ends twice (4+5+6+1, then 2)
    out = trainer._episode_stats(batch([[10, 0, 0], [1, 2, 0]], [[1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 0, 0]]))
    assert out["episodes_ended"] == 3
    assert out["episode_return"] == pytest.approx((13 + 16 + 2) / 3)
    assert out["train_success"] == pytest.approx(1 / 3)
    assert trainer.running_return.tolist() == [0.0, 0.0]
