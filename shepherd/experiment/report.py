"""Writing evaluation results: ``metrics.json``, the per-episode CSV, plots and console tables."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from shepherd.experiment.evaluation import EvaluationResult
from shepherd.metrics import (
    DIAGNOSTIC_NAMES,
    METRIC_NAMES,
    SCALING_NAMES,
    TRACKING_NAMES,
    summarize,
    summarize_scaling,
    summarize_tracking,
)
from shepherd.policy_io import write_json  # noqa: F401  (the project's one atomic writer, re-exported)

LABELS = {
    "gathering_time": "t_g (s)",
    "settling_time": "t* (s)",
    "path_length_gathering": "d_g (m)",
    "path_length_final": "d_f (m)",
    "cooperation_gathering": "Psi_g",
    "cooperation_final": "Psi_f",
    "chi_after_gathering": "mean chi after t_g",
    "inside_fraction_after_gathering": "chi >= chi* after t_g",
    "centroid_within_fraction": "centroid in goal after t_g",
    "centroid_distance_mean": "centroid-c(t) mean (m)",
    "centroid_distance_max": "centroid-c(t) max (m)",
    "chi_after_first_minute": "mean chi after 60 s",
}


def metrics_json(result: EvaluationResult) -> dict[str, Any]:
    """The ``metrics.json`` content: ``episodes``, ``success_rate``, ``wall_time_s``, the six metrics and
    ``jumps`` (and the level's extras: ``perturbation``, ``tracking``, ``scaling``)."""
    s = result.summary
    out: dict[str, Any] = {"episodes": s["episodes"], "success_rate": s["success_rate"], "wall_time_s": result.wall_time_s}
    out.update({name: s[name] for name in METRIC_NAMES})
    for key in ("jumps", "diagnostics", "perturbation", "tracking", "scaling"):
        if key in s:
            out[key] = s[key]
    return out


def write_episode_table(path: Path, result: EvaluationResult) -> None:
    """One row per episode: success, length (s), every metric (empty where undefined) and the
    episode's conditions (``EvaluationResult.episode_info``: drawn constants, floored flags)."""
    tracking = [k for k in (*TRACKING_NAMES, "tracked", *SCALING_NAMES, "chi_reached_one", "criterion")
                if k in result.per_episode]
    extra = [k for k in ("jumps", *DIAGNOSTIC_NAMES) if k in result.per_episode]
    cols = ["success", "length"] + list(METRIC_NAMES) + extra + tracking + list(result.episode_info)
    data = {k: result.per_episode[k].cpu().numpy().astype(float) for k in cols if k in result.per_episode}
    data.update({k: v.cpu().numpy().astype(float) for k, v in result.episode_info.items()})
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode"] + cols)
        for e in range(len(data["success"])):
            row: list[Any] = [e, int(data["success"][e])]
            for k in cols[1:]:
                v = float(data[k][e])
                row.append("" if np.isnan(v) else f"{v:.6g}")
            w.writerow(row)


BOOLEAN_COLUMNS = ("success", "tracked", "chi_reached_one", "criterion")


def read_episode_table(path: Path, name: str | None = None) -> EvaluationResult:
    """The twin of :func:`write_episode_table`: an ``episodes.csv`` (or the evaluation directory
    holding it) back as an :class:`EvaluationResult` with its summary recomputed, so it prints with
    :func:`format_table`. Which episodes gathered (the tracking metrics' denominator) is read back
    from ``chi_after_gathering``, which is empty exactly where an episode never gathered; the wall
    time is metrics.json's beside it (NaN without one). ``name``: the directory's name by default."""
    path = Path(path)
    if path.is_dir():
        path = path / "episodes.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: give an evaluation directory or its episodes.csv")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    missing = [k for k in ("episode", "success", *METRIC_NAMES) if not rows or k not in rows[0]]
    if missing:
        raise ValueError(f"{path} is not an evaluate.py episodes.csv: no rows, or no {missing[0]!r} column")
    per_episode = {k: torch.tensor([float(r[k]) if r[k] != "" else math.nan for r in rows], dtype=torch.float64)
                   for k in rows[0]}
    for k in BOOLEAN_COLUMNS:
        if k in per_episode:
            per_episode[k] = per_episode[k] > 0.5
    summary = summarize(per_episode)
    if all(k in per_episode for k in (*TRACKING_NAMES, "tracked")):
        per_episode["gathered"] = ~torch.isnan(per_episode["chi_after_gathering"])
        summary["tracking"] = summarize_tracking(per_episode)
    if all(k in per_episode for k in (*SCALING_NAMES, "chi_reached_one", "criterion")):
        summary["scaling"] = summarize_scaling(per_episode)
    metrics = path.parent / "metrics.json"
    wall = float(json.loads(metrics.read_text()).get("wall_time_s", math.nan)) if metrics.is_file() else math.nan
    return EvaluationResult(name or path.parent.name, per_episode, summary, wall)


def write_trajectories(path: Path, result: EvaluationResult) -> None:
    """``.npz`` with every agent's positions at every step and the herders' selections."""
    assert result.trajectories is not None
    np.savez_compressed(path, **result.trajectories)


def _fmt(stat: dict[str, float | None], digits: int = 2) -> str:
    if stat["mean"] is None:
        return "-"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f} (med {stat['median']:.{digits}f})"


def format_table(results: list[EvaluationResult], p_values: dict[str, float | None] | None = None) -> str:
    """A plain-text table: one column per controller (mean ± std, median), plus Mann-Whitney p."""
    header = ["metric"] + [r.name for r in results] + (["p (Mann-Whitney)"] if p_values is not None else [])
    rows = [["success rate"] + [f"{100 * r.summary['success_rate']:.1f}%" for r in results]
            + ([""] if p_values is not None else [])]
    for name in METRIC_NAMES:
        row = [LABELS[name]] + [_fmt(r.summary[name]) for r in results]
        if p_values is not None:
            p = p_values.get(name)
            row.append("-" if p is None else f"{p:.2e}")
        rows.append(row)
    if all("tracking" in r.summary for r in results):
        rows.append(["tracked (episodes)"] + [f"{100 * r.summary['tracking']['tracked_rate']:.1f}%" for r in results]
                    + ([""] if p_values is not None else []))
        for name in TRACKING_NAMES:
            row = [LABELS[name]] + [_fmt(r.summary["tracking"][name], 3) for r in results]
            if p_values is not None:
                p = p_values.get(name)
                row.append("-" if p is None else f"{p:.2e}")
            rows.append(row)
    if all("scaling" in r.summary for r in results):
        blank = [""] if p_values is not None else []
        rows.append(["chi reaches 1"] + [f"{100 * r.summary['scaling']['chi_reached_one_rate']:.1f}%" for r in results]
                    + blank)
        rows.append(["paper's criterion"] + [f"{100 * r.summary['scaling']['criterion_rate']:.1f}%" for r in results]
                    + blank)
        p = (p_values or {}).get("chi_after_first_minute")
        rows.append([LABELS["chi_after_first_minute"]]
                    + [_fmt(r.summary["scaling"]["chi_after_first_minute"], 3) for r in results]
                    + ([("-" if p is None else f"{p:.2e}")] if p_values is not None else []))
    if all("jumps" in r.summary for r in results):
        rows.append(["jumps, per episode"] + [f"{r.summary['jumps']['per_episode_mean']:.2f} "
                                              f"({r.summary['jumps']['episodes_with_jumps']} episodes)" for r in results]
                    + ([""] if p_values is not None else []))
    if all("diagnostics" in r.summary for r in results):
        d = [r.summary["diagnostics"] for r in results]
        rows.append(["jumps: herder / target"] + [f"{x['jumps_herder_contact']:.2f} / {x['jumps_target_contact']:.2f}"
                                                  + (f" (+{x['jumps_no_contact']:.2f})" if x["jumps_no_contact"] else "")
                                                  for x in d] + ([""] if p_values is not None else []))
        rows.append(["  same target"] + [f"{x['jumps_same_target']:.2f}" for x in d]
                    + ([""] if p_values is not None else []))
        rows.append(["target exits, per ep."] + [f"{x['target_exits']:.2f}" for x in d]
                    + ([""] if p_values is not None else []))
        if all("flings_target_contact" in x for x in d):  # absent from tables written before the count
            rows.append(["flings: target / other"]
                        + [f"{x['flings_target_contact']:.2f} / {x['flings_no_target_contact']:.2f}" for x in d]
                        + ([""] if p_values is not None else []))
    rows.append(["wall time (s)"] + [f"{r.wall_time_s:.1f}" for r in results] + ([""] if p_values is not None else []))
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths])] + [line(r) for r in rows])
