"""The shipped hierarchy on GRITSBots in the Robotarium's own simulator, over seeded start layouts.

    python -m shepherd.robotarium [--seeds 10] [--first-seed 0] [--preset paper] [--horizon 150]
                                  [--barrier si|unicycle|robust] [--controller mappo] [--out DIR]

writes, under ``--out`` (default ``outputs/robotarium/<date>/<time>``):

- ``run_info.json``: the parameters, seeds, command, git commit, versions;
- ``runs/seed_<s>/metrics.json``, ``trajectory.npz`` (poses, selections, commands) and
  ``robotarium.png`` (the paper's panels, :mod:`shepherd.robotarium.figures`);
- ``summary.json`` and ``table.md``: success count, t* median and range, same-target steps,
  the simulator's and our own violation counts, wall times.

``--preset paper`` is the paper's appendix "Robotarium scaling" (1:10 in space, none in time,
targets (zeta, sigma, beta) = (60, 0, 0.1)); ``--space-scale``, ``--time-scale``, ``--zeta``,
``--sigma`` and ``--beta`` override it. A bad value, a start layout outside the arena or a missing
simulator is one line on stderr and exit status 2 (docs/robotarium.md).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import shlex
import statistics
import sys
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tqdm.auto import tqdm

from shepherd.config import ConfigError
from shepherd.experiment.hydra_setup import OneLineParser, one_line_errors
from shepherd.experiment.run_info import json_safe, run_info
from shepherd.policy_io import resolve_policy, write_atomic, write_json, write_text
from shepherd.robotarium.setup import (BARRIER_NAMES, PRESETS, TransferParams, check_layout, start_layout, validate,
                                       with_overrides)
from shepherd.robotarium.simulator import load_rps

PAPER = {"settling_time_s": 62.3, "simultaneous_selection_steps": 0}


def parser() -> OneLineParser:
    ap = OneLineParser(prog="python -m shepherd.robotarium", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10, help="number of seeded start layouts (default 10)")
    ap.add_argument("--first-seed", type=int, default=0, help="runs use seeds first..first+seeds-1")
    ap.add_argument("--preset", choices=sorted(PRESETS), default="paper")
    ap.add_argument("--horizon", type=float, default=None, help="run length (robot s; preset: 150)")
    ap.add_argument("--containment-time", type=float, default=None, help="Delta t_c of t* (s; preset: 10)")
    ap.add_argument("--barrier", choices=BARRIER_NAMES, default=None, help="velocity certificate (preset: si)")
    ap.add_argument("--controller", default=None, help="a registered controller (preset: mappo, the shipped hierarchy)")
    ap.add_argument("--checkpoint", default=None, help="the controller's policy file (default: the shipped one)")
    ap.add_argument("--space-scale", type=float, default=None, help="policy m per robot m (preset: 10)")
    ap.add_argument("--time-scale", type=float, default=None, help="policy s per robot s (preset: 1)")
    ap.add_argument("--zeta", type=float, default=None, help="target damping (1/s; preset: 60)")
    ap.add_argument("--sigma", type=float, default=None, help="target noise (m/s^1.5; preset: 0)")
    ap.add_argument("--beta", type=float, default=None, help="herder repulsion (m^3/s^2; preset: 0.1)")
    ap.add_argument("--herder-corner", type=float, nargs=2, default=None, metavar=("X", "Y"),
                    help="herder 0's start (m); herder 1 starts at (-X, -Y) (preset: 1.4 0.8)")
    ap.add_argument("--target-radius", type=float, nargs=2, default=None, metavar=("R_MIN", "R_MAX"),
                    help="annulus the targets start in (m; preset: 0.6 0.85)")
    ap.add_argument("--spacing", type=float, default=None, help="least start distance between robots (m; 0.25)")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default outputs/robotarium/<date>/<time>)")
    ap.add_argument("--figures", choices=("all", "first", "none"), default="all", help="per-run PNGs to write")
    ap.add_argument("--no-trajectories", action="store_true", help="do not write trajectory.npz")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (a batch of one: more only add overhead)")
    return ap


def params_from(args: argparse.Namespace) -> TransferParams:
    p = with_overrides(PRESETS[args.preset], horizon=args.horizon, containment_time=args.containment_time,
                       barrier=args.barrier, controller=args.controller, checkpoint=args.checkpoint,
                       space=args.space_scale, time=args.time_scale, zeta=args.zeta, sigma=args.sigma, beta=args.beta,
                       herder_corner=tuple(args.herder_corner) if args.herder_corner else None,
                       target_radius=tuple(args.target_radius) if args.target_radius else None, spacing=args.spacing)
    validate(p)
    return p


def summarize(metrics: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary over the runs: successes, settling times, violations, distances and wall time."""
    ok = [m for m in metrics if m["success"]]
    t_star = [m["settling_time"] for m in ok]
    same = [m["simultaneous_selection_steps"] for m in metrics]

    def total(key: str) -> dict[str, int]:
        return {k: sum(m[key][k] for m in metrics) for k in ("boundary", "collision", "actuator")}

    wall = [m["wall_time_s"] for m in metrics]
    steps = sum(m["steps"] for m in metrics)
    return {
        "runs": len(metrics),
        "successes": len(ok),
        "contained_to_end": sum(m["contained_to_end"] for m in metrics),
        "settling_time_s": {"median": statistics.median(t_star) if t_star else None,
                            "min": min(t_star, default=None), "max": max(t_star, default=None)},
        "simultaneous_selection_steps": {"per_run": same, "total": sum(same),
                                         "runs_with_any": sum(s > 0 for s in same)},
        "violations": total("violations"),
        "simulator_violations": total("simulator_violations"),
        "simulator_reports_clean": sum(m["simulator_report_clean"] for m in metrics),
        "min_robot_distance_m": min(m["min_robot_distance"] for m in metrics),
        "min_herder_target_distance_m": min(m["min_herder_target_distance"] for m in metrics),
        "barrier_active_step_fraction": sum(m["barrier_active_steps"] for m in metrics) / steps,
        "wheel_scaled_step_fraction": sum(m["wheel_scaled_steps"] for m in metrics) / steps,
        "max_wheel_velocity": max(m["max_wheel_velocity"] for m in metrics),
        "wall_time_s": {"per_run": wall, "median": statistics.median(wall)},
        "paper": PAPER,
    }


def table(metrics: list[dict[str, Any]]) -> str:
    """A markdown table of the runs (docs/robotarium.md)."""
    head = ("| seed | success | t* (s) | t_g (s) | stays in to end | same-target steps | min distance (m) | "
            "own checks b/c/a | simulator b/c/a | wall (s) |")
    rows = [head, "|" + "---|" * (head.count("|") - 1)]

    def f(v: float | None, digits: int = 1) -> str:
        return "-" if v is None else f"{v:.{digits}f}"

    for m in metrics:
        own, sim = m["violations"], m["simulator_violations"]
        rows.append(f"| {m['seed']} | {'yes' if m['success'] else 'no'} | {f(m['settling_time'])} | "
                    f"{f(m['gathering_time'])} | {'yes' if m['contained_to_end'] else 'no'} | "
                    f"{m['simultaneous_selection_steps']} | {m['min_robot_distance']:.3f} | "
                    f"{own['boundary']}/{own['collision']}/{own['actuator']} | "
                    f"{sim['boundary']}/{sim['collision']}/{sim['actuator']} | {m['wall_time_s']:.1f} |")
    return "\n".join(rows) + "\n"


def run(args: argparse.Namespace, argv: list[str]) -> dict[str, Any]:
    from shepherd.robotarium.figures import run_figure
    from shepherd.robotarium.transfer import PolicyFrameController, run_transfer

    p = params_from(args)
    if args.seeds < 1:
        raise ConfigError(f"--seeds={args.seeds!r} is out of range: allowed an integer >= 1")
    if args.first_seed < 0:
        raise ConfigError(f"--first-seed={args.first_seed!r} is out of range: allowed an integer >= 0")
    if args.threads < 1:
        raise ConfigError(f"--threads={args.threads!r} is out of range: allowed an integer >= 1")
    if p.checkpoint is not None:  # named by its option here; the controller checks its format
        try:
            resolve_policy(p.checkpoint, key="--checkpoint")
        except FileNotFoundError as err:  # neither a file nor a shipped name
            raise ConfigError(str(err)) from None
    load_rps()  # a missing simulator, a bad controller or layout fail before anything is written
    torch.set_num_threads(args.threads)
    PolicyFrameController(p)
    now = datetime.now()
    out = args.out or Path("outputs/robotarium") / now.strftime("%Y-%m-%d") / now.strftime("%H-%M-%S")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    for seed in seeds:
        check_layout(start_layout(p, seed), p.n_herders,
                     key=f"seed {seed}'s start layout (--herder-corner, --target-radius)")
    cfg = {"preset": args.preset, "params": p.as_dict(), "seeds": seeds, "seed": seeds[0]}
    info = run_info(OmegaConf.create(json_safe(cfg)))
    info["command"] = shlex.join(["python", "-m", "shepherd.robotarium", *argv])  # as typed, not __main__.py's path
    info["versions"].update({k: importlib.metadata.version(k) for k in ("robotarium_python_simulator", "cvxopt")})
    write_json(out / "run_info.json", json_safe(info))
    metrics = []
    bar = tqdm(seeds, desc="robotarium", unit="run", disable=args.no_progress)
    for i, seed in enumerate(bar):
        result = run_transfer(p, seed, progress=not args.no_progress)
        m = result.metrics
        m["simulator_report"] = result.simulator_report.strip()
        m["simulator_report_clean"] = "No errors in your simulation!" in result.simulator_report
        run_dir = out / "runs" / f"seed_{seed}"
        write_json(run_dir / "metrics.json", json_safe(m))
        if not args.no_trajectories:
            write_atomic(run_dir / "trajectory.npz", lambda f, s=result.series: np.savez_compressed(f, **s))
        if args.figures == "all" or (args.figures == "first" and i == 0):
            t = m["settling_time"]
            title = (f"Robotarium simulator, seed {seed}: {p.controller}, N={p.n_herders}, M={p.n_targets}, "
                     f"barrier {p.barrier}; " + (f"t* = {t:.1f} s" if t is not None else "not settled"))
            run_figure(result.series, m, run_dir / "robotarium.png", title)
        metrics.append(m)
        bar.set_postfix(successes=sum(x["success"] for x in metrics), t_star=m["settling_time"])
    bar.close()
    summary = summarize(metrics)
    write_json(out / "summary.json", json_safe({"params": p.as_dict(), "seeds": seeds, **summary}))
    write_text(out / "table.md", table(metrics))
    print(table(metrics), end="")
    st = summary["settling_time_s"]
    span = "-" if st["median"] is None else f"{st['median']:.1f} s (range {st['min']:.1f}-{st['max']:.1f} s)"
    same = summary["simultaneous_selection_steps"]
    print(f"{summary['successes']}/{summary['runs']} settled (paper: 62.3 s on real robots), t* median {span}; "
          f"same-target steps {same['total']} in {same['runs_with_any']} runs (paper: none); "
          f"simulator reports without errors: {summary['simulator_reports_clean']}/{summary['runs']} "
          f"(boundary/collision/actuator counts {'/'.join(map(str, summary['simulator_violations'].values()))}); "
          f"wall time per run median {summary['wall_time_s']['median']:.1f} s; wrote {out}")
    return summary


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser().parse_args(argv)
    with one_line_errors(f"--out={str(args.out)!r}"):
        run(args, argv)


if __name__ == "__main__":
    main()
