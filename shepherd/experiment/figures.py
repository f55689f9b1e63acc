"""Paper-style figures from trained runs and shipped policies.

    python -m shepherd.experiment.figures driving --runs RUN_PPO RUN_DQN --out docs/figures
    python -m shepherd.experiment.figures selection --runs RUN_MAPPO RUN_DQN --labels MAPPO DQN

writes ``driving_learning_curves.png`` (fig:rewards_driving) and ``driving_example.png``
(fig:driving_task_example: one episode of each policy and their velocity components). The box
plots with Mann-Whitney p-values (fig:metrics_driving) come from
``python evaluate.py level=driving compare=[ppo,dqn]``.

``selection`` writes ``selection_learning_curves.png`` (fig:rewards_selection) and
``selection_example.png`` (fig:example_selection: one episode of the shipped MAPPO hierarchy,
every target's and herder's distance from the goal over time and each herder's chosen target).
The selection box plots come from ``python evaluate.py compare=[mappo,dqn_ps]`` and
``python evaluate.py`` (MAPPO against P2P).

``field`` writes ``driving_fields.png``: each driver's commanded velocity over a grid of herder
positions around one target 10 m from the goal (one panel per driver), the quickest way to see
where a driver pushes from and how it approaches from the goal side.

    python -m shepherd.experiment.figures field --policies driving_ppo driving_ppo_paper driving_herd

``chi`` draws chi(t) (mean over episodes, 10-90% band) of several ``evaluate.py level=scaling``
runs in one figure, from the ``chi_t.npz`` each writes (docs/scaling.md's figure of three controllers):

    python -m shepherd.experiment.figures chi RUN_A RUN_B/p2p --labels set-based P2P --name chi_5x50.png

A run directory without its files, a bad number or an ``--out`` that cannot be written is one line
on stderr and exit status 2 (docs/errors.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from shepherd.config import ConfigError, validate_seed
from shepherd.controllers import make_controller
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.experiment.hydra_setup import OneLineParser, one_line_errors, unwritable_reason
from shepherd.experiment.plots import learning_curves
from shepherd.physics import ScenarioParams
from shepherd.policy_io import resolve_policy

COLORS = {"ppo": "tab:blue", "dqn": "tab:orange"}


def driving_example(out: Path, episode_seed: int = 0, checkpoints: dict[str, str | None] | None = None) -> Path:
    """Trajectories of the PPO and DQN drivers on the same episode, and their velocities."""
    from shepherd.viz.render import plot_trajectory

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


def selection_example(out: Path, episode_seed: int = 0, controller: str = "mappo",
                      checkpoint: str | None = None) -> Path:
    """One episode of a hierarchy: distances from the goal over time and the herders' selections."""
    scenario = ScenarioParams()
    ctrl = make_controller({"name": controller, "checkpoint": checkpoint}, scenario)
    res = evaluate_controller(ctrl, scenario, 1, episode_seed, progress=False, name=controller)
    ex = res.example
    dt = float(ex["dt"])
    t = np.arange(len(ex["targets"])) * dt
    c = ex["centers"][:, None, :]
    r_t = np.linalg.norm(ex["targets"] - c, axis=-1)
    r_h = np.linalg.norm(ex["herders"] - c, axis=-1)
    fig = Figure(figsize=(11, 7), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax_d, ax_s = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    cmap = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink"]
    for i in range(r_t.shape[1]):
        ax_d.plot(t, r_t[:, i], color=cmap[i % len(cmap)], lw=1.0, label=f"target {i}")
    for j in range(r_h.shape[1]):
        ax_d.plot(t, r_h[:, j], color="k", lw=1.4, ls=["-", "--", ":"][j % 3], label=f"herder {j}")
    ax_d.axhline(scenario.goal_radius, color="grey", lw=1, ls="-.", label="goal radius")
    t_star = res.summary["settling_time"]["median"]
    if t_star is not None:
        ax_d.axvline(t_star, color="tab:green", lw=1, ls=":", label=f"t* = {t_star:.2f} s")
    ax_d.set_ylabel("distance from goal centre (m)")
    ax_d.legend(loc="upper right", fontsize=8, ncol=2)
    ax_d.grid(alpha=0.3)
    sel = ex["selected"]
    ts = np.arange(len(sel)) * dt
    for j in range(sel.shape[1]):
        ax_s.step(ts, sel[:, j] + 0.08 * (j - 0.5), where="post", color="k", ls=["-", "--", ":"][j % 3],
                  label=f"herder {j}")
    ax_s.set_yticks(range(scenario.n_targets))
    ax_s.set_ylabel("selected target")
    ax_s.set_xlabel("t (s)")
    ax_s.legend(loc="upper right", fontsize=8)
    ax_s.grid(alpha=0.3)
    fig.suptitle(f"{controller}: one validation episode (seed {episode_seed}, N=2, M=5)")
    path = out / "selection_example.png"
    fig.savefig(path, dpi=110)
    return path


def driving_fields(out: Path, policies: list[str], target_radius: float = 10.0, half_width: float = 8.0,
                   points: int = 17) -> Path:
    """Quiver plots of each driving policy ``(H, T) -> u`` with the target at ``(target_radius, 0)``
    (m, goal-centred) and the herder on a ``points x points`` grid of half-width ``half_width`` (m)
    about it. Arrows give the direction, colour the speed (m/s)."""
    import torch

    from shepherd.policy_io import load_driving_policy, resolve_policy

    target = torch.tensor([target_radius, 0.0])
    xs = torch.linspace(target_radius - half_width, target_radius + half_width, points)
    ys = torch.linspace(-half_width, half_width, points)
    gx, gy = torch.meshgrid(xs, ys, indexing="xy")
    herders = torch.stack([gx.reshape(-1), gy.reshape(-1)], dim=-1)
    fig = Figure(figsize=(5.2 * len(policies), 5.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    goal_radius, v_h = ScenarioParams().goal_radius, ScenarioParams().physics.v_h
    for k, name in enumerate(policies):
        ax = fig.add_subplot(1, len(policies), k + 1)
        policy = load_driving_policy(resolve_policy(name, key="--policies", prefix="driving_"))
        with torch.no_grad():
            # the goal radius is read by a goal-aware driver only; a velocity-aware one sees the target at rest
            at_rest = torch.zeros_like(herders) if policy.reads_velocity else None
            u = policy(herders, target.expand_as(herders), goal_radius, at_rest)
        speed = u.norm(dim=-1)
        direction = u / speed.clamp_min(1e-9).unsqueeze(-1)
        q = ax.quiver(herders[:, 0], herders[:, 1], direction[:, 0], direction[:, 1], speed, angles="xy",
                      scale=points * 1.4, width=0.005, cmap="viridis", clim=(0.0, v_h))
        ax.add_artist(Circle((0, 0), goal_radius, fill=False, color="tab:green", lw=1.5))
        ax.plot([target_radius], [0], "o", color="tab:red", ms=8, label="target")
        ax.plot([0], [0], "*", color="tab:green", ms=12, label="goal centre")
        ax.set_xlim(min(-1.0, target_radius - half_width - 1.5), target_radius + half_width + 1)
        ax.set_ylim(-half_width - 1, half_width + 1)
        ax.set_aspect("equal")
        ax.set_title(Path(name).stem if name.endswith(".pt") else name)
        ax.set_xlabel("x (m)")
        if k == 0:
            ax.set_ylabel("y (m)")
            ax.legend(loc="lower left", fontsize=8)
    fig.colorbar(q, ax=fig.axes, shrink=0.8, label="commanded speed (m/s)")
    path = out / "driving_fields.png"
    fig.savefig(path, dpi=90)
    return path


def chi_figure(dirs: list[Path], path: Path, labels: list[str] | None = None, title: str = "") -> Path:
    """One chi(t) figure from the ``chi_t.npz`` of several ``evaluate.py level=scaling`` runs."""
    from shepherd.experiment.plots import chi_plot

    labels = labels or [Path(d).name for d in dirs]
    if len(labels) != len(dirs):
        raise ConfigError(f"--labels: {len(labels)} given for {len(dirs)} directories: allowed one per directory")
    series = []
    for d, name in zip(dirs, labels):
        f = Path(d) / "chi_t.npz"
        if not f.exists():
            raise ConfigError(f"{f} does not exist: allowed the output directory of an evaluate.py level=scaling run "
                              f"(or one controller's subdirectory of a compare run)")
        series.append((name, np.load(f)["chi"]))
    return chi_plot(series, path, title)


def check_arguments(args: argparse.Namespace) -> None:
    """Raise :class:`ConfigError` for arguments :func:`main` cannot use, before anything is drawn."""
    reason = unwritable_reason(args.out)
    if reason is not None:
        raise ConfigError(f"--out={str(args.out)!r} cannot be created ({reason}): allowed a writable directory")
    for run in getattr(args, "runs", []):
        if not (Path(run) / "progress.csv").is_file():
            raise ConfigError(f"--runs: {str(run)!r} holds no progress.csv: allowed train.py run directories")
    if getattr(args, "labels", None) and getattr(args, "runs", None) and len(args.labels) != len(args.runs):
        raise ConfigError(f"--labels: {len(args.labels)} given for {len(args.runs)} runs: allowed one per run")
    if hasattr(args, "episode_seed"):
        validate_seed(args.episode_seed, "--episode-seed")
    for name in getattr(args, "policies", []):
        try:
            resolve_policy(name, key="--policies", prefix="driving_")
        except FileNotFoundError as err:  # neither a file nor a shipped name
            raise ConfigError(str(err)) from None


def main(argv: list[str] | None = None) -> None:
    ap = OneLineParser(prog="python -m shepherd.experiment.figures", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    d = sub.add_parser("driving", help="learning curves and an example episode of the PPO and DQN drivers")
    d.add_argument("--runs", nargs="*", default=[], help="training run directories (PPO then DQN)")
    d.add_argument("--labels", nargs="*", default=None)
    d.add_argument("--out", type=Path, default=Path("docs/figures"))
    d.add_argument("--episode-seed", type=int, default=0)
    sel = sub.add_parser("selection", help="learning curves of MAPPO and DQN, and an example episode")
    sel.add_argument("--runs", nargs="*", default=[], help="training run directories (level=selection)")
    sel.add_argument("--labels", nargs="*", default=None)
    sel.add_argument("--out", type=Path, default=Path("docs/figures"))
    sel.add_argument("--episode-seed", type=int, default=0)
    sel.add_argument("--controller", default="mappo")
    f = sub.add_parser("field", help="velocity fields of driving policies around one target")
    f.add_argument("--policies", nargs="+", default=["driving_ppo", "driving_ppo_paper", "driving_herd"],
                   help="shipped driver names or policy .pt files")
    f.add_argument("--out", type=Path, default=Path("docs/figures"))
    c = sub.add_parser("chi", help="chi(t) of large-herd evaluations (their chi_t.npz) in one figure")
    c.add_argument("dirs", nargs="+", type=Path, help="evaluation output directories, each holding chi_t.npz")
    c.add_argument("--labels", nargs="*", default=None, help="one per directory (default: the directory names)")
    c.add_argument("--title", default="")
    c.add_argument("--out", type=Path, default=Path("docs/figures"))
    c.add_argument("--name", default="chi_t.png", help="file name under --out")
    args = ap.parse_args(argv)
    with one_line_errors(f"--out={str(args.out)!r}"):
        check_arguments(args)
        args.out.mkdir(parents=True, exist_ok=True)
        _draw(args)


def _draw(args: argparse.Namespace) -> None:
    if args.what == "chi":
        print(chi_figure(args.dirs, args.out / args.name, args.labels, args.title))
        return
    if args.what == "field":
        print(driving_fields(args.out, args.policies))
        return
    if args.what == "selection":
        if args.runs:
            print(learning_curves([Path(r) for r in args.runs], args.out / "selection_learning_curves.png",
                                  args.labels))
        print(selection_example(args.out, args.episode_seed, args.controller))
        return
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
