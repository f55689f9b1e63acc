"""``train.py``'s job: the training loop. One learner, fed by its runner (a TorchRL ``Collector``
or its own differentiable rollouts), logged per iteration, validated on the paper's protocol,
checkpointed atomically and exported.

Run directory: ``progress.csv`` (one row per iteration), ``validation.csv``, ``checkpoint.pt``
(everything needed to resume), ``policy.pt`` + ``policy.json`` (the policy ``evaluate.py
controller=<name> controller.checkpoint=...`` loads), ``learning_curve.png``, ``run_info.json``.
How things are built: :mod:`~shepherd.experiment.builders`; which policy is kept:
:mod:`~shepherd.experiment.validation`; the files: :mod:`~shepherd.experiment.checkpoint`,
:mod:`~shepherd.experiment.export`.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig
from tqdm.auto import tqdm

from shepherd.algorithms import GradientLearner
from shepherd.config import ConfigError, build_goal
from shepherd.experiment import checkpoint
from shepherd.experiment.allocator import keep_freed_memory
from shepherd.experiment.builders import build_training, validation_controller
from shepherd.experiment.export import export_policy
from shepherd.experiment.imitation import warm_start_selector
from shepherd.experiment.logger import CSVLogger, make_logger
from shepherd.experiment.plots import learning_curve_or_warn
from shepherd.experiment.run_info import git_commit, json_safe, run_info
from shepherd.experiment.runners import CollectorRunner, GradientRunner
from shepherd.experiment.validation import PolicyRanking, Validator
from shepherd.policy_io import write_json

log = logging.getLogger(__name__)


class Trainer:
    def __init__(self, cfg: DictConfig, run_dir: Path):
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.setup = build_training(cfg)
        self.algo_cfg = self.setup.algo_cfg
        v = cfg.validation
        self.validator = Validator(v, self.setup.val_scenario, build_goal(cfg.eval_env), str(self.setup.learner.device),
                                   bool(cfg.eval_env.compile))
        self.ranking = PolicyRanking(bool(v.stop_on_target), float(v.target_success))
        self.counters = {"frames": 0, "iterations": 0, "wall_time_s": 0.0, "episodes": 0,
                         "bar_met_frames": None, "bar_met_wall_time_s": None, "last_validation_frames": 0}
        self.commit = git_commit()
        self.runner = None  # built by run(); a checkpoint saves its collector's carrier
        self.pending_env_state = None  # a resumed run's env state, applied once run() builds the collector
        self.pending_torch_rng = None  # ... and its global RNG state, set again after that
        self.warm_started = False  # a warm-started policy is validated before training: reported, never exported

    def warm_start(self) -> None:
        """Behaviour-clone P2P's choices into the selector (counted as training time)."""
        info = warm_start_selector(self.setup.learner, self.setup.val_scenario, self.algo_cfg, int(self.cfg.seed))
        self.counters["wall_time_s"] += info["seconds"]
        write_json(self.run_dir / "warm_start.json", info)
        self.warm_started = True
        log.info("warm start from P2P: %s", info)

    def export(self, metrics: dict[str, Any] | None) -> None:
        export_policy(self.setup, self.cfg, self.run_dir / "policy.pt", self.counters, metrics)

    def maybe_validate(self, pbar, force: bool = False) -> bool:
        """Validate if due (or ``force``); returns True when the bar is met on the full protocol."""
        v, c = self.cfg.validation, self.counters
        every = v.every_frames if v.every_frames is not None else self.algo_cfg.validate_every_frames
        if not force and c["frames"] - c["last_validation_frames"] < every:
            return False
        c["last_validation_frames"] = c["frames"]
        m, full = self.validator.check(lambda: validation_controller(self.setup), self.algo_cfg.name)
        row = {"frames": c["frames"], "wall_time_s": round(c["wall_time_s"], 2), "episodes": m["episodes"],
               "success_rate": m["success_rate"],
               "settling_time_median": (m["settling_time"] or {}).get("median"),
               "path_length_final_median": (m["path_length_final"] or {}).get("median")}
        self._val_log.log(row)
        self._logger.log_validation(row)
        pbar.write(f"validation @ {c['frames']:,} frames ({c['wall_time_s']:.0f} s): "
                   f"{100 * m['success_rate']:.1f}% of {m['episodes']} episodes")
        if (c["frames"] > 0 or not self.warm_started) and self.ranking.is_best(m, full):
            self.ranking.take(m)
            self.export(m)
        met = full and m["success_rate"] >= v.target_success
        if met and c["bar_met_frames"] is None:
            c["bar_met_frames"], c["bar_met_wall_time_s"] = c["frames"], c["wall_time_s"]
        return met

    def run(self) -> dict[str, Any]:
        cfg, a, c, s = self.cfg, self.algo_cfg, self.counters, self.setup
        logger = self._logger = make_logger(cfg, self.run_dir, name=f"{cfg.level.name}-{a.name}-s{cfg.seed}")
        self._val_log = CSVLogger(self.run_dir / "validation.csv")
        runner = self.runner = (GradientRunner(s.learner) if isinstance(s.learner, GradientLearner) else
                                CollectorRunner(s.env, s.learner, a.num_envs * a.rollout_steps,
                                                s.scenario.containment_time, s.extra_envs, c["iterations"]))
        # a resumed run continues its episodes: the env state is applied after the collector's reset
        checkpoint.restore_env(runner, s.base_env, self.pending_env_state, s.extra_envs)
        if self.pending_torch_rng is not None:
            torch.set_rng_state(self.pending_torch_rng)
        self.pending_env_state = self.pending_torch_rng = None
        # tqdm's own rate and remaining time would count warm start, validation and checkpoints as
        # training: the postfix carries the rate and ETA over training time instead
        pbar = tqdm(total=a.total_frames, initial=c["frames"], unit="frame", unit_scale=True,
                    disable=not cfg.progress, desc=f"{cfg.level.name}/{a.name}", mininterval=1.0,
                    bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")
        latest: dict[str, float] = {}  # the last training episodes' return and success, once any has ended
        frames_start, train_s = c["frames"], 0.0
        pbar.set_postfix(progress_postfix(latest, a.total_frames - c["frames"], 0, 0.0), refresh=False)
        stop_reason = "total_frames"
        if (cfg.validation.get("at_start") or self.warm_started) and c["frames"] == 0:
            self.maybe_validate(pbar, force=True)  # the starting policy first
        t_last = t_checkpoint = time.perf_counter()
        held = checkpoint.HeldSignal()  # a submitit job's requeue signal waits for the end of an iteration
        try:
            # a run resumed after its last iteration (a requeued job preempted while exporting) trains no more
            for it in (runner if c["frames"] < a.total_frames else ()):
                c["frames"] += it.frames
                c["iterations"] += 1
                c["episodes"] += int(it.episodes.get("episodes_ended", 0))
                train_s += time.perf_counter() - t_last
                c["wall_time_s"] += time.perf_counter() - t_last
                logger.log({"frames": c["frames"], "iteration": c["iterations"],
                            "wall_time_s": round(c["wall_time_s"], 3),
                            "fps": round(it.frames / max(it.collect_s + it.update_s, 1e-9)),
                            "collect_s": round(it.collect_s, 4), "update_s": round(it.update_s, 4),
                            **it.episodes, **it.stats})
                pbar.update(it.frames)
                latest.update({k: it.episodes[k] for k in ("episode_return", "train_success") if k in it.episodes})
                pbar.set_postfix(progress_postfix(latest, a.total_frames - c["frames"], c["frames"] - frames_start,
                                                  train_s), refresh=False)
                met = self.maybe_validate(pbar)
                if held.pending or time.perf_counter() - t_checkpoint >= cfg.checkpoint_every_s:
                    checkpoint.save(self, self.run_dir / checkpoint.NAME)
                    t_checkpoint = time.perf_counter()
                t_last = time.perf_counter()  # validation and checkpoints are not training time
                if held.pending:
                    stop_reason = "preempted"  # the requeued job resumes from this checkpoint
                    break
                if met and cfg.validation.stop_on_target:
                    stop_reason = "validation target met"
                    break
                if c["frames"] >= a.total_frames:
                    break
                if cfg.get("time_budget_s") and c["wall_time_s"] >= cfg.time_budget_s:
                    stop_reason = "time budget"
                    break
            if stop_reason not in ("validation target met", "preempted") and c["frames"] > c["last_validation_frames"]:
                self.maybe_validate(pbar, force=True)  # the final policy is always validated: it may be the best
        finally:
            held.restore()
            runner.close()
            pbar.close()
        checkpoint.save(self, self.run_dir / checkpoint.NAME)
        held.release()  # a held signal now runs submitit's handler: it requeues the job and exits
        if not (self.run_dir / "policy.pt").exists():
            self.export(None)
        summary = {"stop_reason": stop_reason, **c, "best_success": self.ranking.best_success}
        write_json(self.run_dir / "train_summary.json", json_safe(summary))
        learning_curve_or_warn(self.run_dir)
        if logger.wants_video:
            logger.log_episode(validation_controller(s), s.val_scenario, int(cfg.validation.seed), c["frames"])
        logger.close()
        log.info("%s", summary)
        return summary


def progress_postfix(latest: dict[str, float], frames_left: int, frames_trained: int,
                     train_s: float) -> dict[str, str]:
    """The progress bar's postfix: the return and success of the last training episodes to end
    (``latest``: ``episode_return``, ``train_success``), the training rate and the time left at that
    rate, over ``frames_trained`` frames in ``train_s`` seconds of training alone. A dash stands for a
    value that does not exist yet (no episode has ended, no frame has been trained)."""
    ret, succ = latest.get("episode_return"), latest.get("train_success")
    rate = frames_trained / train_s if frames_trained > 0 and train_s > 0 else None
    return {"ret": "-" if ret is None else f"{ret:.0f}",
            "succ": "-" if succ is None else f"{succ:.2f}",
            "train": "-" if rate is None else f"{tqdm.format_sizeof(rate)}frame/s",
            "eta": "-" if rate is None else tqdm.format_interval(max(frames_left, 0) / rate)}


def run(cfg: DictConfig, run_dir: Path) -> dict[str, Any]:
    """Train as ``cfg`` says in ``run_dir``, or resume the run in ``cfg.resume`` (``auto``: ``run_dir``
    itself when it holds a checkpoint, a fresh run otherwise)."""
    keep_freed_memory()  # per-iteration tensors reuse their pages (allocator.py): faster, the same bits
    run_dir = Path(run_dir)
    resume = checkpoint.resume_dir(cfg.get("resume"), run_dir)
    if resume:
        auto = cfg.get("resume") == checkpoint.AUTO
        cfg, run_dir = checkpoint.resume_config(resume, checkpoint.cli_overrides(), auto=auto), Path(resume)
    elif (run_dir / checkpoint.NAME).exists():
        raise ConfigError(f"hydra.run.dir={str(run_dir)!r} already holds a training run: "
                          f"continue it with resume={run_dir} or choose another directory")
    else:  # a fresh start: rows left by an attempt that died before its first checkpoint are dropped
        for name in ("progress.csv", "validation.csv"):
            checkpoint.truncate_csv(run_dir / name, -1)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json(run_dir / ("run_info.json" if not resume else f"run_info_resume_{int(time.time())}.json"), run_info(cfg))
    trainer = Trainer(cfg, run_dir)
    if resume:
        checkpoint.restore(trainer, run_dir / checkpoint.NAME)
    elif trainer.setup.family == "selection" and trainer.algo_cfg.warm_start:
        trainer.warm_start()
    return trainer.run()
