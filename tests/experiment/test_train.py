"""Training smoke tests (each algorithm and preset, a few iterations), checkpoint round trip and
resume, shipped policies, clear errors for bad training configs, and episode statistics."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from shepherd.config import ConfigError
from shepherd.controllers import make_controller
from shepherd.experiment.checkpoint import load
from shepherd.experiment.train_job import run
from shepherd.physics import ScenarioParams
from shepherd.policy_io import load_driving_policy, shipped_policy_path


@pytest.mark.parametrize("algo", ["ppo", "ppo_paper", "dqn", pytest.param("dqn_paper", marks=pytest.mark.slow)])
def test_training_smoke_each_algo_and_preset(algo: str, tmp_path: Path, train_cfg, read_csv) -> None:
    cfg = train_cfg(algo)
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


def test_checkpoint_round_trip_and_resume_keeps_counters(tmp_path: Path, train_cfg, read_csv) -> None:
    cfg = train_cfg("ppo", "algo.total_frames=256")
    first = run(cfg, tmp_path)
    state = load(tmp_path / "checkpoint.pt")  # weights_only=True inside
    assert state["counters"]["frames"] == first["frames"] == 256
    assert state["config"]["algo"]["name"] == "ppo"
    before = {k: v.clone() for k, v in state["algo"]["actor"].items()}
    # resume with a larger budget: counters continue from the checkpoint, rows are appended
    ckpt_cfg = train_cfg("ppo", f"resume={tmp_path}")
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
    from shepherd import policy_io
    from shepherd.experiment import checkpoint

    path = tmp_path / "c.pt"
    policy_io.save_torch({"a": torch.ones(2)}, path)

    def boom(obj, f):
        raise RuntimeError("disk full")

    monkeypatch.setattr(policy_io.torch, "save", boom)
    with pytest.raises(RuntimeError):
        policy_io.save_torch({"a": torch.zeros(2)}, path)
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
def test_bad_training_configs_fail_clearly(override: str, key: str, tmp_path: Path, train_cfg) -> None:
    cfg = train_cfg("ppo", override)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run(cfg, tmp_path)


@pytest.mark.parametrize("algo", ["ppo", "dqn", "apg"])
def test_unknown_algo_key_fails_at_compose(algo: str, train_cfg) -> None:
    """The algorithm's config dataclass is its Hydra schema: an unknown key is Hydra's error."""
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException, match=r"algo\.foo") as info:
        train_cfg(algo, "algo.foo=1")
    assert f"Key 'foo' not in '{algo.upper()}Config'" in str(info.value.__cause__), info.value.__cause__


def test_resume_from_a_directory_without_checkpoint_fails_clearly(tmp_path: Path, train_cfg) -> None:
    cfg = train_cfg("ppo", f"resume={tmp_path}")
    with pytest.raises(ConfigError, match="resume"):
        run(cfg, tmp_path / "x")


def test_a_new_run_refuses_to_overwrite_an_existing_one(tmp_path: Path, train_cfg) -> None:
    run(train_cfg("ppo", "algo.total_frames=128"), tmp_path)
    with pytest.raises(ConfigError, match="resume="):
        run(train_cfg("ppo", "algo.total_frames=128"), tmp_path)


@pytest.mark.slow  # a subprocess sweep of four training runs
def test_multirun_sweep_runs_every_job(tmp_path: Path, run_script) -> None:
    out = run_script("train.py", "-m", "algo=ppo,dqn", "seed=0,1", "algo.num_envs=8", "algo.rollout_steps=4",
                     "algo.total_frames=32", "algo.minibatch_size=16", "validation.episodes=2",
                     "validation.final_episodes=2", "validation.every_frames=1000000", "level.horizon=2",
                     "progress=false", f"hydra.sweep.dir={tmp_path}")
    assert out.returncode == 0, out.stderr[-2000:]
    jobs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert jobs == ["driving_dqn_fast_s0", "driving_dqn_fast_s1", "driving_ppo_fast_s0", "driving_ppo_fast_s1"]
    for job in jobs:
        assert (tmp_path / job / "policy.pt").exists(), job


def test_episode_returns_are_split_at_episode_ends(tmp_path: Path, train_cfg) -> None:
    """The training env's RewardSum, read at each episode end by ``episode_stats``, sums the rewards
    of exactly that episode, also when it spans two batches; outcomes and settling times follow
    the done flags. Checked against a hand accumulation over the collected batches."""
    from torchrl.collectors import Collector

    from shepherd.experiment.runners import episode_stats
    from shepherd.experiment.train_job import Trainer

    # 10-step episodes (0.5 s at dt = 0.05) in batches of 8 steps; a wide goal so that some terminate
    cfg = train_cfg("ppo", "algo.num_envs=2", "level.horizon=0.5", "level.containment_time=0.1", "env.goal.radius=20")
    setup = Trainer(cfg, tmp_path).setup
    c_time = setup.scenario.containment_time
    collector = Collector(setup.env, setup.learner.policy, frames_per_batch=16, total_frames=-1,
                          auto_register_policy_transforms=False)
    running, outcomes, spans = torch.zeros(2, dtype=torch.float64), [], 0
    try:
        for i, batch in enumerate(collector):
            assert batch.shape == (2, 8)
            rewards = batch["next", "herders", "reward"].sum(dim=(-2, -1)).double()
            done = batch["next", "done"].squeeze(-1)
            terminated = batch["next", "terminated"].squeeze(-1)
            time = batch["next", "time"].squeeze(-1)
            returns, success, settle = [], [], []
            for b in range(2):
                spans += int(bool(running[b] != 0) and bool(done[b].any()))  # a carried-over episode ends here
                for k in range(8):
                    running[b] += rewards[b, k]
                    if done[b, k]:
                        returns.append(float(running[b]))
                        success.append(bool(terminated[b, k]))
                        if terminated[b, k]:
                            settle.append(float(time[b, k]) - c_time)
                        running[b] = 0.0
            out = episode_stats(batch, c_time)
            if not returns:
                assert out == {}
                continue
            outcomes += success
            assert out["episodes_ended"] == len(returns)
            assert out["episode_return"] == pytest.approx(sum(returns) / len(returns), rel=1e-5)
            assert out["train_success"] == pytest.approx(sum(success) / len(success))
            if settle:
                assert out["train_settling_time"] == pytest.approx(sum(settle) / len(settle), abs=1e-5)
            else:
                assert "train_settling_time" not in out
            if i == 5:
                break
    finally:
        collector.shutdown()
    assert spans > 0, "no episode carried its return over a batch boundary"
    assert any(outcomes) and not all(outcomes), "both terminated and truncated episodes must be checked"
