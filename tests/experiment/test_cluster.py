"""Sweeps through Hydra's submitit launcher, and ``resume=auto`` (how a requeued job continues).

The sweep test is a real ``python train.py -m hydra/launcher=submitit_local ...``: two jobs, each
its own submitit job. One is preempted (submitit's signal, USR2, as SLURM sends it) after it has
checkpointed: submitit requeues it with its original arguments, hence in its own run directory,
and ``resume=auto`` continues it from there. ``hydra/launcher=slurm`` composes the same way.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shepherd.experiment.train_job import run

FRAMES_PER_ITERATION = 128  # algo.num_envs * algo.rollout_steps below
TOTAL_FRAMES = 48 * FRAMES_PER_ITERATION  # a few seconds of training per job
VALIDATE_EVERY = 16 * FRAMES_PER_ITERATION
SWEEP = ["algo.num_envs=16", "algo.rollout_steps=8", f"algo.total_frames={TOTAL_FRAMES}", "algo.minibatch_size=64",
         "validation.episodes=4", "validation.final_episodes=4", f"validation.every_frames={VALIDATE_EVERY}", "level.horizon=3",
         "eval_env.physics.dt=0.05", "checkpoint_every_s=0.3", "progress=false"]


def _submitit_processes(folder: Path, module: str) -> list[int]:
    """Pids of this sweep's running submitit processes ``python -m <module> ... <folder>...``: the
    tasks (``submitit.core._submit``) or their local controllers (``submitit.local._local``)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if module.encode() in cmd and any(str(folder).encode() in c for c in cmd):
            pids.append(int(proc.name))
    return pids


def _wait_for(predicate, proc: subprocess.Popen, what: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended (status {proc.returncode}) before {what}: {proc.stderr.read()[-3000:]}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.mark.slow  # a submitit sweep of two training jobs, one preempted and requeued
def test_submitit_local_sweep_runs_both_jobs_and_a_preempted_job_resumes(tmp_path: Path, repo_root: Path,
                                                                          read_csv, read_json) -> None:
    import hydra_plugins.hydra_submitit_launcher  # noqa: F401  (the test extra installs it; no skip)

    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1", WANDB_MODE="disabled",
               PYTHONPATH=str(repo_root) + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else ""))
    sweep = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "train.py", "-m", "hydra/launcher=submitit_local", "resume=auto",
                             "seed=0,1", *SWEEP, f"hydra.sweep.dir={sweep}"],
                            cwd=repo_root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    names = ["driving_ppo_fast_s0", "driving_ppo_fast_s1"]
    try:
        # both jobs train and have checkpointed; then preempt one of them as SLURM would
        _wait_for(lambda: all((sweep / n / "checkpoint.pt").exists() for n in names), proc, "both checkpoints")
        tasks = _submitit_processes(sweep / ".submitit", "submitit.core._submit")
        assert tasks, "no running submitit task to preempt"
        os.kill(tasks[0], signal.SIGUSR2)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:  # a failed test leaves no sweep, controller or task of its own running
            proc.kill()
            proc.wait()
            for module in ("submitit.local._local", "submitit.core._submit"):
                for pid in _submitit_processes(sweep / ".submitit", module):
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
    assert proc.returncode == 0, err[-3000:]

    resumed = []
    for name in names:
        d = sweep / name
        for f in ("policy.pt", "policy.json", "progress.csv", "validation.csv", "run_info.json", "train_summary.json"):
            assert (d / f).exists(), f"{name}/{f}"
        rows = read_csv(d / "progress.csv")
        frames = [int(r["frames"]) for r in rows]
        assert frames == list(range(FRAMES_PER_ITERATION, TOTAL_FRAMES + 1, FRAMES_PER_ITERATION)), name
        assert [int(r["iteration"]) for r in rows] == list(range(1, len(rows) + 1)), name
        val = read_csv(d / "validation.csv")
        assert [int(r["frames"]) for r in val] == list(range(VALIDATE_EVERY, TOTAL_FRAMES + 1, VALIDATE_EVERY)), name
        assert read_json(d / "train_summary.json")["frames"] == TOTAL_FRAMES
        assert read_json(d / "run_info.json")["config"]["seed"] == int(name[-1])
        if list(d.glob("run_info_resume_*.json")):
            resumed.append(name)
    assert len(resumed) == 1, f"exactly the preempted job resumed from its checkpoint: {resumed}"
    logs = "".join(p.read_text() for p in (sweep / ".submitit").rglob("*_log.*"))
    assert "Requeued job" in logs and "this job is preempted" in logs, logs[-3000:]
    assert "stopping at the end of this iteration to checkpoint" in logs, "the trainer held the signal"


def test_resume_auto_starts_fresh_then_continues_its_own_directory(tmp_path: Path, train_cfg, read_csv) -> None:
    # an attempt that died before its first checkpoint left rows behind: a fresh start drops them
    (tmp_path / "progress.csv").write_text("frames,iteration\n999,7\n")
    first = run(train_cfg("ppo", "resume=auto"), tmp_path)
    assert [int(r["frames"]) for r in read_csv(tmp_path / "progress.csv")] == [128, 256]
    assert not list(tmp_path.glob("run_info_resume_*.json"))
    # the same command again (a requeued job): resumes its own directory; the run is complete, so no more rows
    second = run(train_cfg("ppo", "resume=auto"), tmp_path)
    assert list(tmp_path.glob("run_info_resume_*.json"))
    assert (second["frames"], second["iterations"]) == (first["frames"], first["iterations"]) == (256, 2)
    assert [int(r["frames"]) for r in read_csv(tmp_path / "progress.csv")] == [128, 256]


def _compose_with_hydra(conf_dir: Path, overrides: list[str]):
    import hydra
    from hydra.core.global_hydra import GlobalHydra

    from shepherd.experiment.hydra_setup import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with hydra.initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        cfg = hydra.compose("train", overrides=overrides, return_hydra_config=True)
    GlobalHydra.instance().clear()
    return cfg


def test_slurm_launcher_requeues_preempted_and_timed_out_jobs(repo_root: Path) -> None:
    # the README's command (less the sweep lists)
    cfg = _compose_with_hydra(repo_root / "conf", ["hydra/launcher=slurm", "hydra.launcher.partition=gpu", "resume=auto",
                                                   "hydra.launcher.timeout_min=240",
                                                   "hydra.launcher.array_parallelism=16", "algo=dqn", "seed=2"])
    slurm = cfg.hydra.launcher
    assert slurm._target_.endswith("submitit_launcher.SlurmLauncher") and slurm.partition == "gpu"
    assert (slurm.timeout_min, slurm.array_parallelism) == (240, 16)
    assert slurm.cpus_per_task > 0 and slurm.mem_gb > 0
    assert slurm.max_num_timeout > 0, "a job that hits timeout_min is requeued and resumes"
    assert slurm.additional_parameters.requeue is True, "sbatch --requeue"
    assert cfg.resume == "auto"
    local = _compose_with_hydra(repo_root / "conf", []).hydra.launcher  # the default: joblib, two jobs at a time
    assert local._target_.endswith("JoblibLauncher") and local.n_jobs == 2


def test_a_requeue_signal_waits_for_the_end_of_an_iteration(tmp_path: Path, train_cfg, read_csv,
                                                            monkeypatch) -> None:
    """submitit's USR2 handler requeues the job and exits from wherever the process is (inside
    TorchRL's collector, say). The trainer holds the signal until its iteration ends, checkpoints,
    and only then lets the handler run; the requeued run resumes from exactly there."""
    from shepherd.experiment.train_job import Trainer

    calls = []

    def submitit_like(signum, frame):  # requeue (here: nothing) and exit, as submitit does
        calls.append(signum)
        raise SystemExit(173)

    validate = Trainer.maybe_validate

    def validate_then_preempt(self, pbar, force=False):
        met = validate(self, pbar, force)
        if self.counters["iterations"] == 3 and not calls:
            os.kill(os.getpid(), signal.SIGUSR2)  # arrives mid-iteration
        return met

    monkeypatch.setattr(Trainer, "maybe_validate", validate_then_preempt)
    previous = signal.signal(signal.SIGUSR2, submitit_like)
    try:
        cfg = train_cfg("ppo", "algo.total_frames=768", "resume=auto")  # 6 iterations, validated after each
        with pytest.raises(SystemExit) as exit_:
            run(cfg, tmp_path)
        assert exit_.value.code == 173 and calls == [signal.SIGUSR2], "the handler ran, once, after the checkpoint"
        assert signal.getsignal(signal.SIGUSR2) is submitit_like, "the handler is back in place"
        from shepherd.experiment.checkpoint import load

        assert load(tmp_path / "checkpoint.pt")["counters"]["frames"] == 3 * 128
        assert [int(r["frames"]) for r in read_csv(tmp_path / "progress.csv")] == [128, 256, 384]
        assert [int(r["frames"]) for r in read_csv(tmp_path / "validation.csv")] == [128, 256, 384]
        assert not (tmp_path / "train_summary.json").exists()

        summary = run(cfg, tmp_path)  # the requeued job: the same command
        assert (summary["frames"], summary["iterations"]) == (768, 6)
        assert [int(r["frames"]) for r in read_csv(tmp_path / "progress.csv")] == list(range(128, 769, 128))
        assert [int(r["frames"]) for r in read_csv(tmp_path / "validation.csv")] == list(range(128, 769, 128))
    finally:
        signal.signal(signal.SIGUSR2, previous)
