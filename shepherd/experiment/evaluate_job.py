"""``evaluate.py``'s job: build the scenario and controllers from config, run the protocol, write results.

Outputs in the run directory: ``metrics.json``, ``episodes.csv``, ``boxplots.png``,
``trajectory.png``, ``episode.gif`` (``video=true``), ``trajectories.npz``
(``save_trajectories=true``) and ``run_info.json`` (config, seed, git commit, versions). With
``compare=[a,b,...]`` each controller gets a subdirectory and the top level gets
``comparison.json`` (summaries and Mann-Whitney p-values), ``comparison.png`` and ``comparison.txt``.
By default (``baseline`` composed from ``controller/p2p``) the controller is compared with the
P2P heuristic in this way; ``baseline.<key>=...`` overrides its parameters.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from shepherd.config import ConfigError, build_goal, build_scenario, validate_evaluation
from shepherd.controllers import CONTROLLERS, HierarchyParams, LearnedParams, controller_config, make_controller
from shepherd.envs import get_level
from shepherd.experiment.background import Background
from shepherd.experiment.evaluation import EvaluationResult, cpu_cores, evaluate_controller
from shepherd.experiment.report import format_table, metrics_json, write_episode_table, write_trajectories
from shepherd.experiment.run_info import run_info
from shepherd.policy_io import (DRIVING_FORMAT, FORMATS, SELECTION_FORMAT, PolicyFileError, load_torch, resolve_policy,
                                write_json)

log = logging.getLogger(__name__)


def controller_configs(cfg: DictConfig) -> dict[str, tuple[str, dict]]:
    """``name -> (config key, controller config)`` of every controller this run evaluates, in order.

    ``compare=[a,b,...]`` lists names: each is the composed ``controller`` or ``baseline`` when
    that has the name (so their command-line overrides apply), else the controller's preset
    (``conf/controller/<name>.yaml``).
    """
    composed = {}
    for key in ("baseline", "controller"):  # the controller wins a tie
        node = cfg.get(key)
        if node is not None:
            values = controller_config(node, key)
            composed[values["name"]] = (key, values)
    if cfg.compare:
        names = list(cfg.compare)
        if len(set(names)) != len(names):
            raise ConfigError(f"compare={names} lists a controller twice")
        return {n: composed.get(n, ("compare", controller_config(n, "compare"))) for n in names}
    main = controller_config(cfg.controller, "controller")
    out = {main["name"]: ("controller", main)}
    if cfg.get("baseline") is not None:
        base = controller_config(cfg.baseline, "baseline")
        out.setdefault(base["name"], ("baseline", base))
    return out


# which policy file format a learned controller's ``checkpoint`` holds, by its parameter class
POLICY_FORMATS = {LearnedParams: DRIVING_FORMAT, HierarchyParams: SELECTION_FORMAT}


def check_policy_files(configs: dict[str, tuple[str, dict]]) -> None:
    """Check every ``<key>.checkpoint`` given on the command line before a controller loads it, so
    that a corrupt file or one of the other format is named by its own key (``baseline.checkpoint``,
    ``controller.checkpoint``) and the message says which controllers take what it holds."""
    for key, values in configs.values():
        _, params = CONTROLLERS.get(values["name"], (None, None))  # an unknown name: make_controller says so
        fmt = POLICY_FORMATS.get(params)
        if fmt is None or not values.get("checkpoint"):
            continue
        prefix = "driving_" if fmt == DRIVING_FORMAT else "selection_"  # the shipped names it may be
        try:
            path = resolve_policy(values["checkpoint"], key=f"{key}.checkpoint", prefix=prefix)  # readable, whole
        except FileNotFoundError as err:
            raise ConfigError(str(err)) from None
        blob = load_torch(path)
        found = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        if found != fmt:
            takers = sorted(n for n, (_, params) in CONTROLLERS.items() if POLICY_FORMATS.get(params) == found)
            hint = f"; a {found} file is evaluated with {key}={' or '.join(takers)}" if takers else ""
            raise PolicyFileError(f"{key}.checkpoint={str(path)!r} is not a {fmt} file (found {found!r}): "
                                  f"allowed {FORMATS[fmt]}{hint}")


def run(cfg: DictConfig, out_dir: Path) -> list[EvaluationResult]:
    """Evaluate the configured controller (or each of ``cfg.compare``) and write everything to ``out_dir``."""
    scenario = build_scenario(cfg.level, cfg.env)
    goal = build_goal(cfg.env)
    validate_evaluation(cfg)  # episodes, batch_size, seed, device: before any controller loads a file
    configs = controller_configs(cfg)
    check_policy_files(configs)
    names = list(configs)
    controllers = {n: make_controller(values, scenario, key) for n, (key, values) in configs.items()}
    level = get_level(cfg.level.name)
    torch.manual_seed(int(cfg.seed))  # nothing should use the global RNG; this makes sure of it
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "run_info.json", run_info(cfg))

    # each controller's files are written in a forked process while the next one is evaluated
    # (matplotlib and the GIF are single-threaded); nothing forks with workers=1
    workers = cfg.workers or cpu_cores()
    background = Background(enabled=workers > 1 and torch.device(cfg.device).type == "cpu")
    results = []
    for name, ctrl in controllers.items():
        res = evaluate_controller(ctrl, scenario, int(cfg.episodes), int(cfg.seed), batch_size=cfg.batch_size,
                                  goal=goal, device=cfg.device, compile_physics=bool(cfg.env.compile),
                                  save_trajectories=bool(cfg.save_trajectories), progress=bool(cfg.progress),
                                  name=name, task=level.eval_task, tracking=level.tracking,
                                  scaling=level.scaling, workers=workers, diagnostics=bool(cfg.diagnostics),
                                  while_waiting=None if results else _import_writers)
        target = out_dir / name if len(names) > 1 else out_dir
        if cfg.video:  # the GIF takes as long as the rest together: a task of its own
            background.submit(_write_video, res, target, scenario)
        results.append(res)
        if len(results) < len(controllers):
            background.submit(_write_single, res, target, scenario, cfg, level)
        else:  # the last controller's files and the comparison: one task beside its GIF
            background.submit(_write_last, results, target, out_dir, scenario, cfg, level)
    p_values = background.join()[-1]
    table = format_table(results, p_values)
    (out_dir / ("comparison.txt" if len(results) > 1 else "summary.txt")).write_text(table + "\n")
    print(f"\n{cfg.level.name}: N={scenario.n_herders}, M={scenario.n_targets}, {cfg.episodes} episodes, "
          f"seed {cfg.seed}, dt={scenario.physics.dt}\n{table}\nresults in {out_dir}")
    return results


def _import_writers() -> None:
    """What the writers import (matplotlib, scipy.stats), imported in this process while the first
    controller's workers compute, so that every forked writer inherits it instead of importing it."""
    import shepherd.experiment.plots  # noqa: F401
    import shepherd.experiment.statistics  # noqa: F401
    import shepherd.viz.render  # noqa: F401


def _write_last(results: list[EvaluationResult], target: Path, out_dir: Path, scenario, cfg: DictConfig,
                level) -> dict[str, float] | None:
    """The last controller's files, then the comparison of all (if several); its p-values."""
    _write_single(results[-1], target, scenario, cfg, level)
    if len(results) > 1 and level.scaling and cfg.plots:
        from shepherd.experiment.plots import chi_plot

        chi_plot([(r.name, r.chi_per_second) for r in results], out_dir / "chi_t.png",
                 f"N={scenario.n_herders}, M={scenario.n_targets}, "
                 f"rho_G={scenario.goal_radius:g} m: {cfg.episodes} episodes, seed {cfg.seed}")
    return _write_comparison(results, out_dir, cfg) if len(results) > 1 else None


def _write_comparison(results: list[EvaluationResult], out_dir: Path, cfg: DictConfig) -> dict[str, float]:
    """``comparison.json`` (summaries, and the Mann-Whitney p of every pair of controllers under
    ``"<a>_vs_<b>"``, ``a`` before ``b`` in the order given) and ``comparison.png``; returns the
    p-values of the first pair, for the printed table."""
    from shepherd.experiment.statistics import mann_whitney

    names = [r.name for r in results]
    # every pair, not only the first controller against each other: a third one (the heuristic-free
    # hierarchy beside the default) is compared with the baseline too
    pairs = {f"{a.name}_vs_{b.name}": mann_whitney(a.per_episode, b.per_episode)
             for i, a in enumerate(results) for b in results[i + 1:]}
    p_values = pairs[f"{names[0]}_vs_{names[1]}"]
    comparison: dict[str, Any] = {
        "controllers": names, "episodes": int(cfg.episodes), "seed": int(cfg.seed),
        "summaries": {r.name: metrics_json(r) for r in results}, "mann_whitney_p": pairs,
    }
    write_json(out_dir / "comparison.json", comparison)
    if cfg.plots:
        from shepherd.experiment.plots import boxplots

        boxplots(results, out_dir / "comparison.png", p_values,
                 title=f"{' vs '.join(names)}: {cfg.episodes} episodes, seed {cfg.seed} (* p < 0.001)")
    return p_values


def _write_single(res: EvaluationResult, out: Path, scenario, cfg: DictConfig, level) -> None:
    from shepherd.experiment.plots import boxplots, chi_plot, scaling_plot, tracking_plot, trajectory_plot

    goal_radius = scenario.goal_radius
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "metrics.json", metrics_json(res))
    write_episode_table(out / "episodes.csv", res)
    if cfg.save_trajectories:
        write_trajectories(out / "trajectories.npz", res)
    if cfg.plots:
        boxplots([res], out / "boxplots.png", title=f"{res.name}: {res.summary['episodes']} episodes")
        trajectory_plot(res, goal_radius, out / "trajectory.png")
        if level.tracking:
            tracking_plot(res, goal_radius, scenario.start_radius, out / "tracking.png")
        if level.scaling:
            scaling_plot(res, goal_radius, out / "scaling.png")
            chi_plot([(res.name, res.chi_per_second)], out / "chi_t.png",
                     f"{res.name}: {res.summary['episodes']} episodes")
    if level.scaling:
        np.savez_compressed(out / "chi_t.npz", t=np.arange(res.chi_per_second.shape[1], dtype=np.float32),
                            chi=res.chi_per_second)


def _write_video(res: EvaluationResult, out: Path, scenario) -> None:
    """``episode.gif``: episode 0 of ``res``."""
    from shepherd.viz.render import write_animation

    ex = res.example
    # one selection per state: the last state keeps the last step's choice
    selected = np.concatenate([ex["selected"], ex["selected"][-1:]]) if len(ex["selected"]) else None
    path = write_animation(out / "episode.gif", ex["herders"], ex["targets"], ex["centers"], scenario.goal_radius,
                           dt=float(ex["dt"]), selected=selected)
    log.info("wrote %s", path)
