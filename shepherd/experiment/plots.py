"""Figures of the evaluation protocol: metric box plots (with Mann-Whitney p-values) and one
episode's trajectory. Object-oriented matplotlib on the Agg backend: no global pyplot state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from shepherd.experiment.evaluation import EvaluationResult
from shepherd.experiment.report import LABELS
from shepherd.experiment.statistics import successful_values

PANELS = (("settling_time", "gathering_time"), ("path_length_final", "path_length_gathering"),
          ("cooperation_final", "cooperation_gathering"))
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def _significant(p_values: dict[str, float | None] | None, metric: str) -> bool:
    p = (p_values or {}).get(metric)
    return p is not None and p < 1e-3  # p may be exactly 0.0 (underflow), which is falsy


def boxplots(results: list[EvaluationResult], path: Path, p_values: dict[str, float | None] | None = None,
             title: str | None = None) -> Path:
    """Box plots of each metric over successful episodes, controllers side by side, like the
    paper's Figs. metrics_*; a star marks p < 0.001 when ``p_values`` are given."""
    panels = [pair for pair in PANELS if any(successful_values(r.per_episode, m).numel() for r in results for m in pair)]
    fig = Figure(figsize=(4.2 * max(1, len(panels)), 4.0), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, max(1, len(panels)), squeeze=False)[0]
    width = 0.8 / len(results)
    for ax, pair in zip(axes, panels):
        for i, r in enumerate(results):
            data = [successful_values(r.per_episode, m).numpy() for m in pair]
            pos = np.arange(len(pair)) + (i - (len(results) - 1) / 2) * width
            bp = ax.boxplot([d if len(d) else [np.nan] for d in data], positions=pos, widths=width * 0.9,
                            patch_artist=True, showfliers=True, flierprops={"markersize": 2})
            for box in bp["boxes"]:
                box.set_facecolor(COLORS[i % len(COLORS)])
                box.set_alpha(0.6)
        ax.set_xticks(np.arange(len(pair)))
        ax.set_xticklabels([LABELS[m] + (" *" if _significant(p_values, m) else "") for m in pair])
        ax.grid(alpha=0.3)
    handles = [axes[0].plot([], [], "s", color=COLORS[i % len(COLORS)], alpha=0.6, label=r.name)[0]
               for i, r in enumerate(results)]
    axes[0].legend(handles=handles, loc="best")
    if title or p_values:
        fig.suptitle(title or ("* Mann-Whitney U p < 0.001" if p_values else ""))
    fig.savefig(path, dpi=120)
    return Path(path)


def tracking_plot(result: EvaluationResult, goal_radius: float, start_radius: float, path: Path) -> Path:
    """The paper's ``fig:tracking_example`` from episode 0, with chi(t) and the centroid's
    distance from c(t) beside it."""
    from shepherd.viz.render import plot_tracking

    ex = result.example
    fig = Figure(figsize=(11, 5), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax_xy, ax_r = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.2]})
    dt = float(ex["dt"])
    k = len(ex["centers"])
    plot_tracking(ax_xy, ex["herders"], ex["targets"], ex["centers"], goal_radius, start_radius,
                  title=f"{result.name}: episode 0, snapshots t_0, t_1, t_2 = 0, {(k - 1) * dt / 2:.0f}, "
                        f"{(k - 1) * dt:.0f} s")
    t = np.arange(k) * dt
    dist = np.linalg.norm(ex["targets"] - ex["centers"][:, None], axis=-1)
    chi = (dist <= goal_radius).mean(axis=-1)
    centroid = np.linalg.norm(ex["targets"].mean(axis=1) - ex["centers"], axis=-1)
    ax_r.plot(t, centroid, color="magenta", lw=1.0, label="|targets' mean - c(t)| (m)")
    ax_r.axhline(goal_radius, color="green", ls="--", label="rho_G")
    ax_r.set_xlabel("t (s)")
    ax_r.set_ylabel("distance (m)")
    ax_r.grid(alpha=0.3)
    ax_chi = ax_r.twinx()
    ax_chi.plot(t, chi, color="0.3", lw=0.8, alpha=0.8, label="chi(t)")
    ax_chi.set_ylim(0, 1.05)
    ax_chi.set_ylabel("chi(t)")
    lines = ax_r.get_legend_handles_labels()
    more = ax_chi.get_legend_handles_labels()
    ax_r.legend(lines[0] + more[0], lines[1] + more[1], loc="upper right", fontsize=8)
    fig.savefig(path, dpi=120)
    return Path(path)


def scaling_plot(result: EvaluationResult, goal_radius: float, path: Path) -> Path:
    """The paper's ``fig:scalability_example`` from episode 0: the mean target distance from the
    goal (line) with its standard deviation over targets (band) against rho_G, chi(t) inset."""
    ex = result.example
    mean, std, chi = (np.asarray(ex[k]) for k in ("mean_distance", "std_distance", "chi"))
    t = np.arange(len(mean)) * float(ex["dt"])
    fig = Figure(figsize=(7, 4.5), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.fill_between(t, mean - std, mean + std, color="magenta", alpha=0.2, linewidth=0)
    ax.plot(t, mean, color="magenta", lw=1.5, label="mean target distance from the goal")
    ax.axhline(goal_radius, color="green", ls="--", label="rho_G")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("distance (m)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", fontsize=8)
    ax.set_title(f"{result.name}: episode 0")
    inset = ax.inset_axes([0.62, 0.5, 0.35, 0.3])
    inset.plot(t, chi, color="0.2", lw=0.8)
    inset.set_ylim(0, 1.05)
    inset.set_title("chi(t)", fontsize=8)
    inset.tick_params(labelsize=7)
    fig.savefig(path, dpi=120)
    return Path(path)


def chi_plot(series: list[tuple[str, np.ndarray]], path: Path, title: str = "") -> Path:
    """chi(t) of large-herd evaluations, one line per ``(name, chi [E, K])`` (chi once a second,
    :attr:`EvaluationResult.chi_per_second`): the mean over episodes, with the band between the
    10th and 90th percentiles."""
    fig = Figure(figsize=(7, 4), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for k, (name, chi) in enumerate(series):
        chi = np.asarray(chi)
        t = np.arange(chi.shape[1])
        color = f"C{k}"
        lo, hi = np.percentile(chi, [10, 90], axis=0)
        ax.fill_between(t, lo, hi, color=color, alpha=0.15, linewidth=0)
        ax.plot(t, chi.mean(axis=0), color=color, lw=1.5, label=f"{name} (mean, 10-90%)")
    ax.axvline(60.0, color="0.5", ls=":", lw=1, label="first minute")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("chi, fraction of targets inside the goal")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.savefig(path, dpi=120)
    return Path(path)


def trajectory_plot(result: EvaluationResult, goal_radius: float, path: Path) -> Path:
    """Episode 0's trajectory (colour gradient over time) and the agents' distance from the goal."""
    from shepherd.viz.render import plot_trajectory

    ex = result.example
    fig = Figure(figsize=(10, 4.5), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax_xy, ax_r = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
    plot_trajectory(ax_xy, ex["herders"], ex["targets"], ex["centers"], goal_radius)
    ax_xy.set_title(f"{result.name}: episode 0")
    t = np.arange(len(ex["herders"])) * float(ex["dt"])
    rel_t = np.linalg.norm(ex["targets"] - ex["centers"][:, None], axis=-1)
    rel_h = np.linalg.norm(ex["herders"] - ex["centers"][:, None], axis=-1)
    ax_r.plot(t, rel_t, color="magenta", lw=0.8)
    ax_r.plot(t, rel_h, color="blue", lw=0.8)
    ax_r.axhline(goal_radius, color="green", ls="--", label="rho_G")
    ax_r.set_xlabel("t (s)")
    ax_r.set_ylabel("distance from goal centre (m)")
    ax_r.plot([], [], color="magenta", label="targets")
    ax_r.plot([], [], color="blue", label="herders")
    ax_r.legend(loc="upper right")
    ax_r.grid(alpha=0.3)
    fig.savefig(path, dpi=120)
    return Path(path)


def learning_curves(run_dirs: list[Path], path: Path, labels: list[str] | None = None, window: int = 20) -> Path:
    """Training episode return and success against env frames from each run's ``progress.csv``
    (moving average over ``window`` iterations), with validation success where recorded."""
    import csv

    import csv as _csv

    def _validation(run_dir):
        val = Path(run_dir) / "validation.csv"
        if not val.exists():
            return []
        with open(val) as f:
            return list(_csv.DictReader(f))

    with_settling = any(r.get("settling_time_median") for d in run_dirs for r in _validation(d))
    fig = Figure(figsize=(16 if with_settling else 11, 4), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3 if with_settling else 2)
    ax_r, ax_s = axes[0], axes[1]
    for i, run_dir in enumerate(run_dirs):
        label = labels[i] if labels else Path(run_dir).name
        color = COLORS[i % len(COLORS)]
        with open(Path(run_dir) / "progress.csv") as f:
            rows = [r for r in csv.DictReader(f) if r.get("episode_return")]
        if rows:
            frames = np.array([float(r["frames"]) for r in rows])
            ret = np.array([float(r["episode_return"]) for r in rows])
            k = max(1, min(window, len(ret)))
            smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
            ax_r.plot(frames[k - 1:], smooth, color=color, label=label)
            succ = np.array([float(r["train_success"]) for r in rows])
            ax_s.plot(frames[k - 1:], np.convolve(succ, np.ones(k) / k, mode="valid"), color=color, alpha=0.5,
                      label=f"{label} (training episodes)")
        vrows = _validation(run_dir)
        if vrows:
            ax_s.plot([float(r["frames"]) for r in vrows], [float(r["success_rate"]) for r in vrows], "o-",
                      color=color, label=f"{label} (validation)")
            if with_settling:
                pts = [(float(r["frames"]), float(r["settling_time_median"])) for r in vrows
                       if r.get("settling_time_median")]
                if pts:
                    axes[2].plot(*zip(*pts), "o-", color=color, label=label)
    ax_r.set_xlabel("env frames")
    ax_r.set_ylabel("episode return (moving average)")
    ax_s.set_xlabel("env frames")
    ax_s.set_ylabel("success rate")
    ax_s.set_ylim(-0.02, 1.02)
    if with_settling:
        axes[2].set_xlabel("env frames")
        axes[2].set_ylabel("validation median t* (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=120)
    return Path(path)


def learning_curve_or_warn(run_dir: Path) -> None:
    """``run_dir/learning_curve.png``; a failed plot is logged, never raised: it must not lose a trained policy."""
    import logging

    try:
        learning_curves([run_dir], Path(run_dir) / "learning_curve.png")
    except Exception as err:
        logging.getLogger(__name__).warning("learning curve plot failed: %s", err)
