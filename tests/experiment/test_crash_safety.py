"""Crash safety: a ``train.py`` run killed with SIGKILL mid-run (after it has checkpointed a few
times) and resumed with ``resume=<run dir>`` continues from its last checkpoint: counters and
``progress.csv`` pick up there without duplicate rows, and the final policy is validated."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shepherd.experiment.checkpoint import load

BATCH = 128  # algo.num_envs * algo.rollout_steps
RUN = ["progress=false", "algo.num_envs=16", "algo.rollout_steps=8", "algo.minibatch_size=64",
       "validation.episodes=4", "validation.final_episodes=4", f"validation.every_frames={8 * BATCH}",
       "level.horizon=3", "eval_env.physics.dt=0.05", "checkpoint_every_s=0.2"]


def _checkpoint_versions(path: Path, proc: subprocess.Popen, n: int, timeout: float = 90.0) -> None:
    """Wait until ``path`` has been (re)written ``n`` times (each atomic write is a new inode)."""
    seen, deadline = set(), time.monotonic() + timeout
    while len(seen) < n:
        assert proc.poll() is None, f"training ended (status {proc.returncode}) before {n} checkpoints"
        assert time.monotonic() < deadline, f"timed out waiting for {n} checkpoints"
        try:
            st = path.stat()
            seen.add((st.st_ino, st.st_mtime_ns))
        except FileNotFoundError:
            pass
        time.sleep(0.02)


@pytest.mark.slow  # train.py killed mid-run, then resumed, in subprocesses
def test_sigkill_mid_run_then_resume_continues_from_the_last_checkpoint(tmp_path: Path, repo_root: Path, run_script,
                                                                       read_csv, read_json) -> None:
    run_dir = tmp_path / "run"
    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1", WANDB_MODE="disabled", PYTHONPATH=str(repo_root))
    # far more frames than it will get through: it is killed, never finishes on its own
    proc = subprocess.Popen([sys.executable, "train.py", *RUN, "algo.total_frames=100000000",
                             f"hydra.run.dir={run_dir}"], cwd=repo_root, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _checkpoint_versions(run_dir / "checkpoint.pt", proc, 3)
        time.sleep(0.1)  # somewhere between two checkpoints
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL

    saved = load(run_dir / "checkpoint.pt")["counters"]
    at = saved["frames"]
    assert at > 0 and saved["iterations"] == at // BATCH
    before = read_csv(run_dir / "progress.csv")
    assert int(before[-1]["frames"]) >= at, "every row up to the checkpoint was on disk"
    assert not (run_dir / "train_summary.json").exists()

    end = at + 4 * BATCH
    out = run_script("train.py", f"resume={run_dir}", f"algo.total_frames={end}", f"hydra.run.dir={tmp_path / 'resume'}",
                     timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]

    rows = read_csv(run_dir / "progress.csv")
    frames = [int(r["frames"]) for r in rows]
    assert frames == list(range(BATCH, end + 1, BATCH)), "one row per iteration, none duplicated or lost"
    assert [int(r["iteration"]) for r in rows] == list(range(1, len(rows) + 1))
    # the rows up to the checkpoint are kept as they were; a column first logged after the resume
    # (the episode columns, when no episode had ended before the kill: a loaded machine) is blank there
    for old, new in zip(before[:at // BATCH], rows[:at // BATCH], strict=True):
        assert {k: new[k] for k in old} == old, "the rows up to the checkpoint are kept as they were"
        assert all(new[k] == "" for k in set(new) - set(old)), "a later column is blank in earlier rows"
    wall = [float(r["wall_time_s"]) for r in rows]
    assert all(a < b for a, b in itertools.pairwise(wall)), "training time continues from the checkpoint's"
    summary = read_json(run_dir / "train_summary.json")
    assert (summary["frames"], summary["iterations"]) == (end, end // BATCH)
    assert summary["wall_time_s"] > saved["wall_time_s"]

    val = [int(r["frames"]) for r in read_csv(run_dir / "validation.csv")]
    assert all(a < b for a, b in itertools.pairwise(val)), f"no duplicate validations: {val}"
    assert val[-1] == end, "the final policy is validated"
    assert (run_dir / "policy.pt").exists() and (run_dir / "policy.json").exists()
    assert list(run_dir.glob("run_info_resume_*.json"))
    assert len(out.stdout.splitlines()) == sum(f > at for f in val), "one stdout line per validation after resuming"
