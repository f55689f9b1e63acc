"""A training run's checkpoint: everything needed to resume it, written atomically
(:func:`shepherd.policy_io.save_torch`) and loaded with ``weights_only=True``.

``checkpoint.pt`` holds the learner's state, the counters, the resolved config, the seed and
commit, torch's global RNG, the minibatch and env generators, and the best validation so far.
Resuming truncates ``progress.csv`` and ``validation.csv`` to the checkpoint's frame count, so
rows logged after it (training that is now redone) are never duplicated.

``resume=auto`` resumes the run's own directory when it already holds ``checkpoint.pt`` and starts
afresh otherwise: a SLURM job requeued after preemption or a timeout is re-run by submitit with
its original arguments, hence in the same Hydra output directory, and continues from there.
:class:`HeldSignal` makes that requeue signal wait for the end of a training iteration, where the
trainer checkpoints first: a requeued job redoes no training.
"""

from __future__ import annotations

import csv
import io
import logging
import signal
import threading
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from shepherd.config import ConfigError, TrainConfig
from shepherd.experiment.run_info import json_restore, json_safe
from shepherd.policy_io import load_torch, save_torch, write_text

log = logging.getLogger(__name__)
NAME = "checkpoint.pt"
AUTO = "auto"  # resume=auto: this run's own directory, if it holds a checkpoint


class HeldSignal:
    """Holds back ``signum`` while its handler is a Python callable: submitit's preemption/timeout
    handler (USR2) in a SLURM or ``submitit_local`` job, which requeues the job and exits from
    wherever the process happens to be. The trainer polls :attr:`pending` at the end of each
    iteration, checkpoints and stops, then :meth:`release` runs the handler. Elsewhere (the signal's
    default action, not the main thread) nothing changes."""

    def __init__(self, signum: int = signal.SIGUSR2):
        self.signum, self.pending, self._handler = signum, None, None
        handler = signal.getsignal(signum)
        if callable(handler) and threading.current_thread() is threading.main_thread():
            self._handler = handler
            signal.signal(signum, self._hold)

    def _hold(self, signum: int, frame) -> None:
        log.warning("signal %d received: stopping at the end of this iteration to checkpoint", signum)
        self.pending = (signum, frame)

    def restore(self) -> None:
        """Put the held handler back."""
        if self._handler is not None and signal.getsignal(self.signum) == self._hold:
            signal.signal(self.signum, self._handler)

    def release(self) -> None:
        """Restore the handler and run it on a held signal (submitit's requeues the job and exits)."""
        self.restore()
        if self.pending is not None and self._handler is not None:
            pending, self.pending = self.pending, None
            self._handler(*pending)


def load(path: str | Path) -> Any:
    """A checkpoint's content (``weights_only=True``); ``FileNotFoundError`` naming a missing file."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    return load_torch(path)


def save(trainer, path: Path) -> None:
    """Write ``trainer``'s resumable state to ``path`` atomically."""
    s = trainer.setup
    state = {"algo": s.learner.state_dict(), "counters": dict(trainer.counters),
             "config": json_safe(OmegaConf.to_container(trainer.cfg, resolve=True)),
             "seed": int(trainer.cfg.seed), "git_commit": trainer.commit,
             "torch_rng": torch.get_rng_state(), "generator": s.generator.get_state(),
             "env_generator": s.base_env.sim.generator.get_state() if s.base_env is not None else None,
             **trainer.ranking.state_dict()}
    save_torch(state, path)


def restore(trainer, path: Path) -> None:
    """Load ``path`` into ``trainer`` (its run directory's CSVs are truncated to the checkpoint)."""
    s, state = trainer.setup, load(path)
    s.learner.load_state_dict(state["algo"])
    trainer.counters.update(state["counters"])
    torch.set_rng_state(state["torch_rng"])
    s.generator.set_state(state["generator"])
    if s.base_env is not None:
        s.base_env.sim.generator.set_state(state["env_generator"])
    trainer.ranking.load_state_dict(state)
    for name in ("progress.csv", "validation.csv"):
        truncate_csv(trainer.run_dir / name, trainer.counters["frames"])
    log.info("resumed from %s at %d frames", path, trainer.counters["frames"])


def truncate_csv(path: Path, max_frames: int) -> None:
    """Keep the rows of ``path`` whose ``frames`` is at most ``max_frames``."""
    if not path.exists():
        return
    with open(path) as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames or [], [r for r in reader if int(float(r["frames"])) <= max_frames]
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    write_text(path, text.getvalue())  # atomic: a crash here must not lose the rows before the checkpoint


def resume_dir(resume: str | None, run_dir: Path) -> str | None:
    """The directory to resume from: ``resume`` as given, or for ``resume=auto`` ``run_dir`` if it
    holds a checkpoint (``None``: a fresh run)."""
    if resume != AUTO:
        return resume
    if (Path(run_dir) / NAME).exists():
        log.info("resume=auto: continuing the run in %s", run_dir)
        return str(run_dir)
    return None


def resume_config(resume: str, overrides: DictConfig) -> DictConfig:
    """The config of the run in directory ``resume``; only ``overrides`` typed on this command line change it."""
    ckpt = Path(resume) / NAME
    if not ckpt.exists():
        raise ConfigError(f"resume={resume!r}: no {NAME} in that directory")
    saved = json_restore(load(ckpt)["config"])
    return OmegaConf.merge(OmegaConf.structured(TrainConfig), saved, overrides, {"resume": str(resume)})


def cli_overrides() -> DictConfig:
    """Overrides typed on the command line of a ``resume=`` run (empty outside Hydra)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        task = [o for o in HydraConfig.get().overrides.task if not o.startswith("resume=")]
    except Exception:  # not launched by Hydra (tests, notebooks)
        return OmegaConf.create({})
    return OmegaConf.from_dotlist([o.lstrip("+") for o in task if "=" in o and not o.split("=")[0].startswith("~")])
