"""``train.py``'s job: a TorchRL ``Collector`` over the batched env feeding one algorithm, with
logging, periodic validation on the paper's protocol, atomic checkpoints, resume and export.

Run directory contents: ``progress.csv`` (one row per iteration), ``validation.csv``,
``checkpoint.pt`` (everything needed to resume), ``policy.pt`` + ``policy.json`` (the
deterministic policy that ``evaluate.py controller=<algo> controller.checkpoint=...`` loads),
``learning_curve.png``, ``run_info.json``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from tqdm.auto import tqdm

from shepherd.algorithms import ALGORITHMS
from shepherd.config import ConfigError, TrainConfig, build_goal, build_scenario
from shepherd.controllers.learned import DrivingController, HierarchicalController, save_driving_policy
from shepherd.envs.rewards import RewardParams
from shepherd.envs.herd_driving_env import HerdDrivingEnv
from shepherd.envs.selection_env import SelectionEnv
from shepherd.envs.shepherd_env import ShepherdEnv
from shepherd.experiment.checkpoint import load, save_atomic
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.experiment.logger import CSVLogger, WandbLogger
from shepherd.experiment.report import metrics_json, write_json
from shepherd.experiment.run_info import git_commit, json_restore, json_safe, run_info

log = logging.getLogger(__name__)


def level_kind(level: DictConfig) -> str:
    """``"driving"`` (one herder, one target, or ``level=herd_driving``: a driver inside a herd with
    P2P choosing its targets) or ``"selection"`` (a target choice per herder over a frozen driver)."""
    if level.name == "herd_driving" or (level.n_herders == 1 and level.n_targets == 1):
        return "driving"
    return "selection"


def algo_config(cfg: DictConfig):
    """The algorithm's dataclass config from ``cfg.algo`` (unknown keys are an error)."""
    name, kind = cfg.algo.name, level_kind(cfg.level)
    if name not in ALGORITHMS[kind]:
        other = [lv for lv, algos in ALGORITHMS.items() if name in algos]
        hint = f" ({name} trains the {other[0]} level)" if other else ""
        raise ConfigError(f"algo.name={name!r} is not available at level={cfg.level.name!r} "
                          f"(N={cfg.level.n_herders}, M={cfg.level.n_targets}){hint}: "
                          f"allowed one of {sorted(ALGORITHMS[kind])}")
    cls, cfg_cls = ALGORITHMS[kind][name]
    values = OmegaConf.to_container(cfg.algo, resolve=True)
    allowed = {f.name for f in dataclasses.fields(cfg_cls)}
    unknown = sorted(set(values) - allowed)
    if unknown:
        raise ConfigError(f"algo.{unknown[0]} is not a parameter of {name!r}: allowed {sorted(allowed)}")
    a = cfg_cls(**values)
    for key in ("num_envs", "rollout_steps", "total_frames", "minibatch_size"):
        if getattr(a, key) < 1:
            raise ConfigError(f"algo.{key}={getattr(a, key)} is out of range: allowed an integer >= 1")
    if a.lr <= 0:
        raise ConfigError(f"algo.lr={a.lr} is out of range: allowed > 0")
    if not 0 < a.gamma <= 1:
        raise ConfigError(f"algo.gamma={a.gamma} is out of range: allowed in (0, 1]")
    if kind == "selection":
        if a.n_w < 1:
            raise ConfigError(f"algo.n_w={a.n_w} is out of range: allowed an integer >= 1 (physics steps per decision)")
        if a.warm_start not in (None, "p2p"):
            raise ConfigError(f"algo.warm_start={a.warm_start!r} is unknown: allowed 'p2p' or null")
    return cls, a


def resolve_driver(name: str):
    """A frozen driving policy: a shipped name (``driving_ppo``, ``driving_herd``...) or a ``.pt`` path."""
    from shepherd.controllers.learned import PRETRAINED, load_driving_policy, shipped_policy_path

    path = Path(name)
    if not path.exists():
        path = shipped_policy_path(name)
    if not path.exists():
        shipped = sorted(p.stem for p in PRETRAINED.glob("driving_*.pt"))
        raise ConfigError(f"algo.driver={name!r} is neither a file nor a shipped driver: allowed a path or one of {shipped}")
    return load_driving_policy(path), path


class Trainer:
    def __init__(self, cfg: DictConfig, run_dir: Path):
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.kind = level_kind(cfg.level)
        self.algo_cls, self.a = algo_config(cfg)
        self.scenario = build_scenario(cfg.level, cfg.env)
        self.val_scenario = build_scenario(cfg.level, cfg.eval_env)
        seed = int(cfg.seed)
        torch.manual_seed(seed)
        self.device = torch.device(cfg.device)
        self.generator = torch.Generator(device=self.device).manual_seed(seed)  # minibatch shuffling
        env_kw = dict(goal=build_goal(cfg.env), seed=seed, device=self.device, compile_physics=bool(cfg.env.compile))
        self.env = None
        if getattr(self.algo_cls, "differentiable", False):  # gradients through the physics: no env, no collector
            self.algo = self.algo_cls(self.a, self.scenario, device=self.device, generator=self.generator)
        elif self.kind == "driving":
            reward = RewardParams(kind="driving", **self.a.reward)
            herd = self.scenario.n_herders > 1 or self.scenario.n_targets > 1
            env_cls = HerdDrivingEnv if herd else ShepherdEnv
            self.env = env_cls(self.scenario, self.a.num_envs, reward=reward, **env_kw)
            p = self.scenario.physics
            kw = {"state_dim": 2 * (self.scenario.n_herders + self.scenario.n_targets)} if self.a.name == "ppo" else {}
            self.algo = self.algo_cls(self.a, p.v_h, self.scenario.start_radius, device=self.device,
                                      generator=self.generator, **kw)
        else:
            reward = RewardParams(kind="selection", **{k: v for k, v in self.a.reward.items()
                                                       if k in ("k_t", "k_u")})
            self.driver, self.driver_path = resolve_driver(self.a.driver)
            self.env = SelectionEnv(self.scenario, self.a.num_envs, self.driver, n_w=self.a.n_w, reward=reward,
                                    **env_kw)
            self.algo = self.algo_cls(self.a, self.scenario, device=self.device, generator=self.generator)
        self.frames_per_batch = self.a.num_envs * self.a.rollout_steps
        self.counters = {"frames": 0, "iterations": 0, "wall_time_s": 0.0, "episodes": 0,
                         "bar_met_frames": None, "bar_met_wall_time_s": None, "last_validation_frames": 0}
        self.best_success, self.best_score = -1.0, float("inf")
        self.commit = git_commit()
        self.running_return = torch.zeros(self.a.num_envs, device=self.device)
        self.validation_rows: list[dict[str, Any]] = []
        self.warm_started = False  # a warm-started policy is validated before training: it is a candidate too

    # ------------------------------------------------------------------ persistence
    def checkpoint(self) -> None:
        state = {"algo": self.algo.state_dict(), "counters": dict(self.counters),
                 "config": json_safe(OmegaConf.to_container(self.cfg, resolve=True)),
                 "seed": int(self.cfg.seed), "git_commit": self.commit,
                 "torch_rng": torch.get_rng_state(), "generator": self.generator.get_state(),
                 "env_generator": self.env.sim.generator.get_state() if self.env is not None else None,
                 "best_success": self.best_success,
                 "best_score": self.best_score}
        save_atomic(state, self.run_dir / "checkpoint.pt")

    def restore(self, path: Path) -> None:
        state = load(path)
        self.algo.load_state_dict(state["algo"])
        self.counters.update(state["counters"])
        torch.set_rng_state(state["torch_rng"])
        self.generator.set_state(state["generator"])
        if self.env is not None:
            self.env.sim.generator.set_state(state["env_generator"])
        self.best_success = float(state.get("best_success", -1.0))
        self.best_score = float(state.get("best_score", float("inf")))
        # rows logged after this checkpoint belong to training that is now redone
        for name in ("progress.csv", "validation.csv"):
            _truncate_csv(self.run_dir / name, self.counters["frames"])
        log.info("resumed from %s at %d frames", path, self.counters["frames"])

    def export(self, path: Path, metrics: dict[str, Any] | None = None) -> None:
        if self.kind == "selection":
            return self._export_hierarchy(path, metrics)
        policy = self.algo.deployment_policy()
        a = self.a
        arch = {"hidden": list(a.hidden), "features": a.features, "v_h": self.scenario.physics.v_h,
                "feature_scale": (a.feature_scale if a.features == "absolute" and hasattr(a, "feature_scale")
                                  else self.scenario.start_radius),
                "bins": getattr(a, "bins", 5)}
        save_driving_policy(policy, arch, path)
        meta = {"algo": a.name, "preset": a.preset, "arch": arch, "frames": self.counters["frames"],
                "wall_time_s": self.counters["wall_time_s"], "seed": int(self.cfg.seed),
                "validation": metrics, **{k: v for k, v in run_info(self.cfg).items() if k != "config"}}
        write_json(path.with_suffix(".json"), json_safe(meta))

    def _export_hierarchy(self, path: Path, metrics: dict[str, Any] | None) -> None:
        from shepherd.controllers.learned import driving_from_blob, save_hierarchy

        blob = torch.load(self.driver_path, map_location="cpu", weights_only=True)
        driving_from_blob(blob)  # fails loudly now rather than at evaluation time
        save_hierarchy(self.algo.deployment_policy(), self.algo.arch(), blob, path)
        meta = {"algo": self.a.name, "preset": self.a.preset, "arch": self.algo.arch(), "driver": str(self.a.driver),
                "frames": self.counters["frames"], "wall_time_s": self.counters["wall_time_s"],
                "seed": int(self.cfg.seed), "validation": metrics,
                **{k: v for k, v in run_info(self.cfg).items() if k != "config"}}
        write_json(path.with_suffix(".json"), json_safe(meta))

    def warm_start(self) -> None:
        """Behaviour-clone P2P's choices into the selection network (counted as training time)."""
        from shepherd.experiment.imitation import agreement, distill_selector, p2p_selection_states

        t0 = time.perf_counter()
        a = self.a
        obs, labels = p2p_selection_states(self.val_scenario, int(a.warm_start_episodes), seed=int(self.cfg.seed) + 17)
        net = self.algo.warm_start_net()
        history = distill_selector(net, obs.to(self.device), labels.to(self.device), steps=int(a.warm_start_steps),
                                   seed=int(self.cfg.seed))
        if hasattr(self.algo, "after_warm_start"):
            self.algo.after_warm_start()
        seconds = time.perf_counter() - t0
        self.counters["wall_time_s"] += seconds
        info = {"states": int(obs.shape[0]), "final_cross_entropy": history[-1],
                "agreement_with_p2p": agreement(net, obs.to(self.device), labels.to(self.device)), "seconds": seconds}
        write_json(self.run_dir / "warm_start.json", info)
        self.warm_started = True
        log.info("warm start from P2P: %s", info)

    # ------------------------------------------------------------------ validation
    def validation_controller(self):
        if self.kind == "selection":
            return HierarchicalController(self.val_scenario, self.algo.deployment_policy(), self.driver,
                                          decision_steps=1, name=self.a.name)
        return DrivingController(self.val_scenario, self.algo.deployment_policy(), name=self.a.name)

    def validate(self, episodes: int) -> dict[str, Any]:
        ctrl = self.validation_controller()
        v = self.cfg.validation
        res = evaluate_controller(ctrl, self.val_scenario, episodes, int(v.seed), batch_size=v.batch_size,
                                  goal=build_goal(self.cfg.eval_env), device=str(self.device),
                                  compile_physics=bool(self.cfg.eval_env.compile), progress=False, name=self.a.name)
        return metrics_json(res)

    def maybe_validate(self, pbar) -> bool:
        """Validate if due; returns True when the success bar is met on ``final_episodes``."""
        v, c = self.cfg.validation, self.counters
        if c["frames"] - c["last_validation_frames"] < v.every_frames:
            return False
        c["last_validation_frames"] = c["frames"]
        m = self.validate(int(v.episodes))
        full = None
        if m["success_rate"] >= v.target_success:
            # the quick check is the final one when it already has final_episodes episodes
            full = self.validate(int(v.final_episodes)) if v.final_episodes > v.episodes else m
        best = full or m
        row = {"frames": c["frames"], "wall_time_s": round(c["wall_time_s"], 2), "episodes": best["episodes"],
               "success_rate": best["success_rate"],
               "settling_time_median": (best["settling_time"] or {}).get("median"),
               "path_length_final_median": (best["path_length_final"] or {}).get("median")}
        self.validation_rows.append(row)
        self._val_log.log(row)
        pbar.write(f"validation @ {c['frames']:,} frames ({c['wall_time_s']:.0f} s): "
                   f"{100 * best['success_rate']:.1f}% of {best['episodes']} episodes")
        # a warm start's own validation is reported, but the policy a run exports is one it trained
        candidate = c["frames"] > 0 or not self.warm_started
        if candidate and self._is_best(best, full is not None):
            self.best_success = best["success_rate"]
            self.best_score = _speed_score(best)
            self.export(self.run_dir / "policy.pt", best)
        met = full is not None and full["success_rate"] >= v.target_success
        if met and c["bar_met_frames"] is None:
            c["bar_met_frames"], c["bar_met_wall_time_s"] = c["frames"], c["wall_time_s"]
        return met

    def _is_best(self, m: dict[str, Any], full: bool) -> bool:
        """Training that stops at the bar (driving): higher success wins. Training that runs to its
        budget (selection, herd driving: the warm start is at the bar already, so success alone
        cannot rank the fine-tuned policies): a policy at the success bar on the full protocol beats
        any below it, and among those the lower ``median t* x median d_f`` wins (equal weight on
        relative changes of settling time and path length, the two metrics the paper compares)."""
        if self.cfg.validation.stop_on_target:
            return m["success_rate"] > self.best_success or (full and m["success_rate"] >= self.best_success)
        target = self.cfg.validation.target_success
        at_bar, best_at_bar = full and m["success_rate"] >= target, self.best_success >= target
        if at_bar:
            return not best_at_bar or _speed_score(m) < self.best_score
        return not best_at_bar and m["success_rate"] > self.best_success

    # ------------------------------------------------------------------ loop
    def run(self) -> dict[str, Any]:
        cfg, a, c = self.cfg, self.a, self.counters
        logger = (WandbLogger(self.run_dir, json_safe(OmegaConf.to_container(cfg, resolve=True)),
                              name=f"{cfg.level.name}-{a.name}-s{cfg.seed}", mode=cfg.logger.get("mode"),
                              project=cfg.logger.get("project", "shepherd"))
                  if cfg.logger.name == "wandb" else CSVLogger(self.run_dir / "progress.csv"))
        self._val_log = CSVLogger(self.run_dir / "validation.csv")
        collector = (Collector(self.env, self.algo.policy, frames_per_batch=self.frames_per_batch, total_frames=-1)
                     if self.env is not None else None)
        pbar = tqdm(total=a.total_frames, initial=c["frames"], unit="frame", unit_scale=True,
                    disable=not cfg.progress, desc=f"{cfg.level.name}/{a.name}", mininterval=1.0)
        stop_reason = "total_frames"
        if (cfg.validation.get("at_start") or self.warm_started) and c["frames"] == 0:
            c["last_validation_frames"] = -cfg.validation.every_frames  # validate the starting policy first
            self.maybe_validate(pbar)
        t_last = t_checkpoint = time.perf_counter()
        try:
            for batch in (collector if collector is not None else iter(int, 1)):
                if collector is None:  # differentiable: one forward window and one backward pass
                    t_collect, t0 = 0.0, time.perf_counter()
                    stats = self.algo.train_iteration()
                    frames, ep = stats.pop("frames"), {"episodes_ended": stats.pop("episodes_ended")}
                    t_update = time.perf_counter() - t0
                else:
                    t_collect = time.perf_counter() - t_last
                    ep = self._episode_stats(batch)
                    t0 = time.perf_counter()
                    stats = self.algo.update(batch)
                    t_update = time.perf_counter() - t0
                    frames = batch.numel()
                c["frames"] += frames
                c["iterations"] += 1
                c["wall_time_s"] += time.perf_counter() - t_last
                t_last = time.perf_counter()
                row = {"frames": c["frames"], "iteration": c["iterations"], "wall_time_s": round(c["wall_time_s"], 3),
                       "fps": round(frames / max(t_collect + t_update, 1e-9)),
                       "collect_s": round(t_collect, 4), "update_s": round(t_update, 4), **ep, **stats}
                logger.log(row)
                pbar.update(frames)
                pbar.set_postfix(ret=f"{ep.get('episode_return', float('nan')):.0f}",
                                 succ=f"{ep.get('train_success', float('nan')):.2f}", refresh=False)
                met = self.maybe_validate(pbar)
                if time.perf_counter() - t_checkpoint >= cfg.checkpoint_every_s:
                    self.checkpoint()
                    t_checkpoint = time.perf_counter()
                t_last = time.perf_counter()  # validation and checkpoints are not training time
                if met and cfg.validation.stop_on_target:
                    stop_reason = "validation target met"
                    break
                if c["frames"] >= a.total_frames:
                    break
                if cfg.get("time_budget_s") and c["wall_time_s"] >= cfg.time_budget_s:
                    stop_reason = "time budget"
                    break
            if stop_reason != "validation target met" and c["frames"] > c["last_validation_frames"]:
                # the final policy is always validated, so that it can be the one exported
                c["last_validation_frames"] = c["frames"] - cfg.validation.every_frames
                self.maybe_validate(pbar)
        finally:
            if collector is not None:
                collector.shutdown()
            pbar.close()
        self.checkpoint()
        if not (self.run_dir / "policy.pt").exists():
            self.export(self.run_dir / "policy.pt", None)
        summary = {"stop_reason": stop_reason, **c, "best_success": self.best_success}
        write_json(self.run_dir / "train_summary.json", json_safe(summary))
        _plot_curves(self.run_dir)
        if cfg.logger.name == "wandb":
            _log_episode_video(self, logger)
        logger.close()
        log.info("%s", summary)
        return summary

    def _episode_stats(self, batch) -> dict[str, float]:
        """Returns and outcomes of the training episodes that ended in this batch ``[B, T]``.

        Vectorised over envs and time: each env's cumulative reward, minus its value at the
        previous episode end, is the return of the episode ending at a done step.
        """
        reward = batch.get(("next", "herders", "reward")).sum(dim=(-2, -1))  # [B, T]
        done = batch.get(("next", "done")).squeeze(-1)
        terminated = batch.get(("next", "terminated")).squeeze(-1)
        t_end = batch.get(("next", "time")).squeeze(-1)
        b, t = reward.shape
        cum = self.running_return.unsqueeze(-1) + reward.cumsum(dim=1)
        steps = torch.arange(t, device=reward.device).expand(b, t)
        last_done = torch.where(done, steps, torch.full_like(steps, -1)).cummax(dim=1).values
        prev_done = torch.cat([torch.full_like(last_done[:, :1], -1), last_done[:, :-1]], dim=1)
        offset = torch.where(prev_done >= 0, cum.gather(1, prev_done.clamp_min(0)), torch.zeros_like(cum))
        episode_returns = (cum - offset)[done]
        final = last_done[:, -1]
        self.running_return = cum[:, -1] - torch.where(final >= 0, cum.gather(1, final.clamp_min(0).unsqueeze(-1))
                                                         .squeeze(-1), torch.zeros_like(final, dtype=cum.dtype))
        if episode_returns.numel() == 0:
            return {}
        success = terminated[done].float()
        settle = t_end[done & terminated] - self.scenario.containment_time
        self.counters["episodes"] += int(episode_returns.numel())
        out = {"episode_return": float(episode_returns.mean()), "train_success": float(success.mean()),
               "episodes_ended": int(episode_returns.numel())}
        if settle.numel():
            out["train_settling_time"] = float(settle.mean())
        return out


def _speed_score(m: dict[str, Any]) -> float:
    """``median t* (s) x median d_f (m)`` of a validation; lower is better, inf without successes."""
    t = (m.get("settling_time") or {}).get("median")
    d = (m.get("path_length_final") or {}).get("median")
    return float(t) * float(d) if t is not None and d is not None else float("inf")


def _truncate_csv(path: Path, max_frames: int) -> None:
    import csv

    if not path.exists():
        return
    with open(path) as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames or [], [r for r in reader if int(float(r["frames"])) <= max_frames]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def _cli_overrides() -> DictConfig:
    """Overrides typed on the command line of a ``resume=`` run (empty outside Hydra)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        task = [o for o in HydraConfig.get().overrides.task if not o.startswith("resume=")]
    except Exception:  # not launched by Hydra (tests, notebooks)
        return OmegaConf.create({})
    return OmegaConf.from_dotlist([o.lstrip("+") for o in task if "=" in o and not o.split("=")[0].startswith("~")])


def _plot_curves(run_dir: Path) -> None:
    from shepherd.experiment.plots import learning_curves

    try:
        learning_curves([run_dir], run_dir / "learning_curve.png")
    except Exception as err:  # a plot must never lose a trained policy
        log.warning("learning curve plot failed: %s", err)


def _log_episode_video(trainer: Trainer, logger) -> None:
    from shepherd.envs.render import write_animation

    ctrl = trainer.validation_controller()
    res = evaluate_controller(ctrl, trainer.val_scenario, 1, int(trainer.cfg.validation.seed), progress=False)
    ex = res.example
    path = write_animation(trainer.run_dir / "episode.gif", ex["herders"], ex["targets"], ex["centers"],
                           trainer.val_scenario.goal_radius, dt=float(ex["dt"]))
    logger.log_video(path, trainer.counters["frames"])


def run(cfg: DictConfig, run_dir: Path) -> dict[str, Any]:
    run_dir = Path(run_dir)
    resume = cfg.get("resume")
    if resume:
        ckpt = Path(resume) / "checkpoint.pt"
        if not ckpt.exists():
            raise ConfigError(f"resume={resume!r}: no checkpoint.pt in that directory")
        saved = json_restore(load(ckpt)["config"])
        # the saved run's config wins; only overrides given on this command line change it
        cfg = OmegaConf.merge(OmegaConf.structured(TrainConfig), saved, _cli_overrides(), {"resume": str(resume)})
        run_dir = Path(resume)
    elif (run_dir / "checkpoint.pt").exists():
        raise ConfigError(f"hydra.run.dir={str(run_dir)!r} already holds a training run: "
                          f"continue it with resume={run_dir} or choose another directory")
    run_dir.mkdir(parents=True, exist_ok=True)
    info = run_dir / ("run_info.json" if not resume else f"run_info_resume_{int(time.time())}.json")
    write_json(info, run_info(cfg))
    trainer = Trainer(cfg, run_dir)
    if resume:
        trainer.restore(run_dir / "checkpoint.pt")
    elif trainer.kind == "selection" and trainer.a.warm_start:
        trainer.warm_start()
    return trainer.run()
