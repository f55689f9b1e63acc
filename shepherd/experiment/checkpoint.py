"""A training run's checkpoint: everything needed to resume it, written atomically
(:func:`shepherd.policy_io.save_torch`) and loaded with ``weights_only=True``.

``checkpoint.pt`` holds the learner's state, the counters, the resolved config, the seed and
commit, torch's global RNG, the minibatch and env generators, the best validation so far, and
the environments' own state with the collector's carrier (:func:`env_state`): a resumed run
continues every episode where it stopped, so a split run gives the numbers of an unbroken one.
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
import dataclasses
import io
import logging
import signal
import threading
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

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


def env_state(obj: Any) -> dict[str, Any]:
    """The mutable state of a simulator or task object ``obj``, as a flat ``{"a.b": value}`` of
    tensors, numbers, None, generator states and tuples of tensors (``weights_only`` loads it).

    It walks ``obj.__dict__`` and, recursively, every shepherd object held there, except networks
    (the frozen driver's weights are the config's) and dataclasses (parameters, not state)."""
    out: dict[str, Any] = {}

    def walk(node: Any, prefix: str, seen: set[int]) -> None:
        if id(node) in seen:
            return
        seen.add(id(node))
        for name, value in vars(node).items():
            key = f"{prefix}{name}"
            if isinstance(value, torch.Tensor):
                out[key] = value.detach().clone()
            elif isinstance(value, torch.Generator):
                out[key] = {"generator_state": value.get_state()}
            elif value is None or isinstance(value, (bool, int, float)):
                out[key] = value
            elif isinstance(value, tuple) and value and all(isinstance(v, torch.Tensor) for v in value):
                out[key] = {"tensors": [v.detach().clone() for v in value]}
            elif (type(value).__module__.startswith("shepherd.") and hasattr(value, "__dict__")
                  and not isinstance(value, torch.nn.Module) and not dataclasses.is_dataclass(value)):
                walk(value, key + ".", seen)

    walk(obj, "", set())
    return out


def load_env_state(obj: Any, state: dict[str, Any]) -> None:
    """Write ``state`` (from :func:`env_state` of an object built by the same config) back into ``obj``."""
    for key, value in state.items():
        *path, name = key.split(".")
        node = obj
        for part in path:
            node = getattr(node, part)
        current = getattr(node, name, None)
        if isinstance(value, dict) and "generator_state" in value:
            current.set_state(value["generator_state"])
        elif isinstance(value, dict) and "tensors" in value:
            setattr(node, name, type(current)(*value["tensors"]))  # the NamedTuple type it had
        else:
            setattr(node, name, value)


def save_env(runner, base_env, extra_envs: tuple = ()) -> dict[str, Any] | None:
    """The env's state and the collector's carrier (and, with ``algo.train_sizes``, each other
    size's env and carrier under ``"extra"``), or None for a learner that rolls its own physics
    (its state_dict holds that) or before the runner exists."""
    carriers = runner.carrier_states() if hasattr(runner, "carrier_states") else None
    if carriers is None or base_env is None:
        return None
    states = [{"sim": env_state(env.sim), "task": env_state(env.task), "carrier": carrier, "size": _size(env)}
              for env, carrier in zip((base_env, *(e.base_env for e in extra_envs)), carriers)]
    return {**states[0], **({"extra": states[1:]} if extra_envs else {})}


def _size(env) -> list[float]:
    """``[N, M, rho_0, rho_G]`` of a training env (what an ``algo.train_sizes`` entry names)."""
    sc = env.sim.scenario
    return [sc.n_herders, sc.n_targets, float(sc.start_radius), float(sc.goal_radius)]


def check_sizes(state: dict[str, Any] | None, extra_envs: tuple) -> None:
    """A checkpoint's other herd sizes must be the run's ``algo.train_sizes``: a one-line
    ``ConfigError`` naming the key otherwise (before any collector is built)."""
    saved = [part.get("size") for part in (state or {}).get("extra", [])]
    ours = [_size(e.base_env) for e in extra_envs]
    if state is not None and saved != ours:
        raise ConfigError(f"algo.train_sizes gives the sizes {ours} and the checkpoint was trained at {saved}: "
                          f"allowed the checkpointed run's own algo.train_sizes")


def restore_env(runner, base_env, state: dict[str, Any] | None, extra_envs: tuple = ()) -> None:
    """Apply :func:`save_env`'s ``state`` after the collectors are built (building one resets its env)."""
    if state is None or base_env is None or not hasattr(runner, "load_carrier"):
        return
    extra = state.get("extra", [])  # its sizes were checked by restore(), before the collectors existed
    for which, (env, part) in enumerate(zip((base_env, *(e.base_env for e in extra_envs)), [state, *extra])):
        load_env_state(env.sim, part["sim"])
        load_env_state(env.task, part["task"])
        runner.load_carrier(part["carrier"], which)


# what a checkpoint must hold for restore(); written by save()
REQUIRED = ("algo", "counters", "config", "torch_rng", "generator")


def load(path: str | Path, key: str = "resume") -> Any:
    """A checkpoint's content (``weights_only=True``); ``FileNotFoundError`` naming a missing file,
    :class:`~shepherd.policy_io.PolicyFileError` naming ``key`` for one that is not a torch file."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    return load_torch(path, key)


def _summary(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:200]}"


def save(trainer, path: Path) -> None:
    """Write ``trainer``'s resumable state to ``path`` atomically."""
    s = trainer.setup
    state = {"algo": s.learner.state_dict(), "counters": dict(trainer.counters),
             "config": json_safe(OmegaConf.to_container(trainer.cfg, resolve=True)),
             "seed": int(trainer.cfg.seed), "git_commit": trainer.commit,
             "torch_rng": torch.get_rng_state(), "generator": s.generator.get_state(),
             "env_generator": s.base_env.sim.generator.get_state() if s.base_env is not None else None,
             "env_state": save_env(getattr(trainer, "runner", None), s.base_env, s.extra_envs),
             **trainer.ranking.state_dict()}
    save_torch(state, path)


def restore(trainer, path: Path) -> None:
    """Load ``path`` into ``trainer`` (its run directory's CSVs are truncated to the checkpoint)."""
    s, state = trainer.setup, load(path)
    try:
        s.learner.load_state_dict(state["algo"])
        trainer.counters.update(state["counters"])
        torch.set_rng_state(state["torch_rng"])
        s.generator.set_state(state["generator"])
        if s.base_env is not None:
            s.base_env.sim.generator.set_state(state["env_generator"])
        trainer.ranking.load_state_dict(state)
        trainer.pending_env_state = state.get("env_state")  # applied once the collector exists
        check_sizes(trainer.pending_env_state, s.extra_envs)  # here, before any collector is built
        # and torch's global RNG again then: building the collector runs the policy once, and an
        # exploring policy (DQN's epsilon-greedy) draws from it there, which the unbroken run did not
        trainer.pending_torch_rng = state["torch_rng"]
    except ConfigError:
        raise
    except (KeyError, RuntimeError, TypeError, ValueError) as err:
        # only the file's content is applied here: a learner state of another algorithm or
        # architecture (a checkpoint.pt copied from another run), or a damaged RNG state
        raise ConfigError(f"resume={str(trainer.run_dir)!r}: {path.name} does not fit the run's "
                          f"algo.name={s.algo_cfg.name!r} ({_summary(err)}): allowed a checkpoint written by "
                          f"train.py for that run's algorithm and config") from None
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


def resume_config(resume: str, overrides: DictConfig | dict, auto: bool = False) -> DictConfig:
    """The config of the run in directory ``resume``; only ``overrides`` typed on this command line change it.

    ``auto`` (``resume=auto``, a requeued job): the command line is the one that started the run,
    so its group choices (``algo=dqn``) are already in the saved config and are skipped."""
    ckpt = Path(resume) / NAME
    if not ckpt.exists():
        raise ConfigError(f"resume={resume!r}: no {NAME} in that directory: allowed the directory of a train.py run")
    state = load(ckpt)
    missing = [k for k in REQUIRED if k not in state] if isinstance(state, dict) else list(REQUIRED)
    if not missing and not (isinstance(state["config"], dict) and isinstance(state["config"].get("algo"), dict)):
        missing = ["config.algo"]
    if missing:
        raise ConfigError(f"resume={resume!r}: {ckpt} is not a train.py checkpoint (it lacks {missing}): "
                          f"allowed the directory of a train.py run")
    saved = json_restore(state["config"])
    plain = OmegaConf.to_container(overrides) if OmegaConf.is_config(overrides) else dict(overrides)
    if auto:
        plain = {k: v for k, v in plain.items() if not (isinstance(saved.get(k), dict) and not isinstance(v, dict))}
        overrides = OmegaConf.create(plain)
    _check_no_group_change(saved, plain, resume)
    try:
        return OmegaConf.merge(OmegaConf.structured(TrainConfig), saved, overrides, {"resume": str(resume)})
    except OmegaConfBaseException as err:  # a config saved by another version of the schema
        raise ConfigError(f"resume={resume!r}: the config saved in {NAME} does not fit this version's schema "
                          f"({_summary(err)}): allowed a checkpoint written by this version of train.py") from None


def _check_no_group_change(saved: dict, overrides: dict, resume: str, prefix: str = "") -> None:
    """A resumed run keeps its algorithm, level and envs: ``algo=dqn`` on the command line of a ppo
    run's resume would replace a whole config node by a name; only single values may change."""
    for key, value in overrides.items():
        old = saved.get(key) if isinstance(saved, dict) else None
        if isinstance(old, dict) and isinstance(value, dict):
            _check_no_group_change(old, value, resume, f"{prefix}{key}.")
        elif isinstance(old, dict):
            was = f"{prefix}{key}={old['name']!r}" if "name" in old else f"its own {prefix}{key}"
            raise ConfigError(f"{prefix}{key}={value!r} cannot change when resuming: the run in resume={resume!r} "
                              f"was trained with {was}; allowed overrides of single values (e.g. "
                              f"algo.total_frames=...), or a new run without resume=")


def cli_overrides() -> DictConfig:
    """Overrides typed on the command line of a ``resume=`` run (empty outside Hydra)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        task = [o for o in HydraConfig.get().overrides.task if not o.startswith("resume=")]
    except Exception:  # not launched by Hydra (tests, notebooks)
        return OmegaConf.create({})
    return OmegaConf.from_dotlist([o.lstrip("+") for o in task if "=" in o and not o.split("=")[0].startswith("~")])
