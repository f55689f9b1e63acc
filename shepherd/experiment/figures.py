"""Paper-style figures from trained runs and shipped policies.

    python -m shepherd.experiment.figures driving --runs RUN_PPO RUN_DQN --out docs/figures

writes ``driving_learning_curves.png`` (fig:rewards_driving) and ``driving_example.png``
(fig:driving_task_example: one episode of each policy and their velocity components). The box
plots with Mann-Whitney p-values (fig:metrics_driving) come from
``python evaluate.py level=driving compare=[ppo,dqn]``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from shepherd.controllers import make_controller
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.experiment.plots import learning_curves
from shepherd.physics import ScenarioParams

COLORS = {"ppo": "tab:blue", "dqn": "tab:orange"}


def driving_example(out: Path, episode_seed: int = 0, checkpoints: dict[str, str | None] | None = None) -> Path:
    """Trajectories of the PPO and DQN drivers on the same episode, and their velocities."""
    from shepherd.envs.render import plot_trajectory

    scenario = ScenarioParams(n_herders=1, n_targets=1, horizon=60.0)
    fig = Figure(figsize=(12, 8), constrained_layout=True)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, height_ratios=[1.2, 1])
    ax_v = [fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    for i, kind in enumerate(("dqn", "ppo")):
        ckpt = (checkpoints or {}).get(kind)
        ctrl = make_controller({"name": kind, "checkpoint": ckpt}, scenario)
        res = evaluate_controller(ctrl, scenario, 1, episode_seed, progress=False, name=kind)
        ex = res.example
        ax = fig.add_subplot(grid[0, i])
        plot_trajectory(ax, ex["herders"], ex["targets"], ex["centers"], scenario.goal_radius)
        t_star = res.summary["settling_time"]["median"]
        ax.set_title(f"{kind.upper()}: t* = {t_star:.2f} s" if t_star is not None else f"{kind.upper()}: not settled")
        vel = np.diff(ex["herders"][:, 0], axis=0) / float(ex["dt"])
        t = np.arange(len(vel)) * float(ex["dt"])
        for j, comp in enumerate("xy"):
            ax_v[j].plot(t, vel[:, j], color=COLORS[kind], lw=0.8, label=kind.upper())
    for j, comp in enumerate("xy"):
        ax_v[j].set_xlabel("t (s)")
        ax_v[j].set_ylabel(f"herder velocity {comp} (m/s)")
        ax_v[j].grid(alpha=0.3)
        ax_v[j].legend(loc="upper right")
    path = out / "driving_example.png"
    fig.savefig(path, dpi=110)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    d = sub.add_parser("driving", help="learning curves and an example episode of the PPO and DQN drivers")
    d.add_argument("--runs", nargs="*", default=[], help="training run directories (PPO then DQN)")
    d.add_argument("--labels", nargs="*", default=None)
    d.add_argument("--out", type=Path, default=Path("docs/figures"))
    d.add_argument("--episode-seed", type=int, default=0)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.runs:
        print(learning_curves([Path(r) for r in args.runs], args.out / "driving_learning_curves.png", args.labels))
    # the example episode uses the given runs' policies, else the shipped ones
    checkpoints: dict[str, str | None] = {}
    for r in args.runs:
        meta = Path(r) / "policy.json"
        if meta.exists():
            checkpoints[json.loads(meta.read_text())["algo"]] = str(Path(r) / "policy.pt")
    print(driving_example(args.out, args.episode_seed, checkpoints))


if __name__ == "__main__":
    main()
