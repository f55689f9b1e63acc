"""Two-sided Mann-Whitney U tests between controllers, per metric, as in the paper's figures.

``python -m shepherd.experiment.statistics A B`` runs them on two evaluations made apart (their
``episodes.csv``), for example a controller and P2P each evaluated with ``baseline=null``."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import torch
from scipy.stats import mannwhitneyu

from shepherd.metrics import METRIC_NAMES, SCALING_NAMES, TRACKING_NAMES, _stat


def successful_values(per_episode: dict[str, torch.Tensor], metric: str, over: str | None = "success") -> torch.Tensor:
    """Finite values of ``metric`` over the episodes where ``per_episode[over]`` holds (all if None)."""
    v = per_episode[metric] if over is None else per_episode[metric][per_episode[over]]
    return v[~torch.isnan(v)].cpu()


def mann_whitney(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> dict[str, float | None]:
    """p-value of a two-sided Mann-Whitney U test for each metric (the tracking metrics too, over
    the episodes that gathered, when both sides have them); ``None`` if either side is empty or all
    values are identical (the test is undefined there)."""
    out: dict[str, float | None] = {}
    pairs = [(m, "success") for m in METRIC_NAMES]
    if "gathered" in a and "gathered" in b:
        pairs += [(m, "gathered") for m in TRACKING_NAMES]
    if SCALING_NAMES[0] in a and SCALING_NAMES[0] in b:
        pairs += [(m, None) for m in SCALING_NAMES]
    for metric, over in pairs:
        # float64: scipy computes the p-value in the input's precision, and float32 flushes
        # anything below ~1e-38 to exactly 0
        x = successful_values(a, metric, over).double().numpy()
        y = successful_values(b, metric, over).double().numpy()
        if len(x) == 0 or len(y) == 0:
            out[metric] = None
            continue
        try:
            p = float(mannwhitneyu(x, y, alternative="two-sided").pvalue)
        except ValueError:
            p = math.nan
        out[metric] = None if math.isnan(p) else p
    return out


def read_episodes(path: Path) -> dict[str, torch.Tensor]:
    """An ``episodes.csv`` (or the evaluation directory holding it) as ``{column: [E]}``:
    ``success`` and ``criterion`` bool, the rest float64 with NaN where a cell is empty."""
    path = Path(path)
    if path.is_dir():
        path = path / "episodes.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: give an evaluation directory or its episodes.csv")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "success" not in rows[0]:
        raise ValueError(f"{path} holds no episode rows with a 'success' column")
    out = {k: torch.tensor([float(r[k]) if r[k] != "" else math.nan for r in rows], dtype=torch.float64)
           for k in rows[0]}
    for k in ("success", "criterion", "chi_reached_one"):
        if k in out:
            out[k] = out[k] > 0.5
    return out


def _recorded_seed(path: Path) -> int | None:
    """The evaluation seed in the run_info.json beside ``path`` (or one level up: a compared
    controller's directory), if there is one."""
    d = path.parent if path.is_file() else path
    for info in (d / "run_info.json", d.parent / "run_info.json"):
        if info.is_file():
            seed = json.loads(info.read_text()).get("config", {}).get("seed")
            return None if seed is None else int(seed)
    return None


def compare_runs(a: Path, b: Path) -> str:
    """The table ``evaluate.py`` prints for two controllers, from two evaluations run apart (each
    with ``baseline=null``, say): success and median of each metric, and the Mann-Whitney p. The
    two must hold the same episodes (same ``episode`` column: same seed and count)."""
    ea, eb = read_episodes(a), read_episodes(b)
    seeds = [_recorded_seed(Path(x)) for x in (a, b)]
    if None not in seeds and seeds[0] != seeds[1]:
        raise ValueError(f"{a} and {b} were evaluated with seed={seeds[0]} and seed={seeds[1]}: "
                         f"compare evaluations of the same seed")
    if not torch.equal(ea["episode"], eb["episode"]):
        raise ValueError(f"{a} and {b} hold different episodes ({len(ea['episode'])} and {len(eb['episode'])} rows): "
                         f"compare evaluations of the same seed and episode count")
    p = mann_whitney(ea, eb)
    lines = [f"{'metric':<34}{'A':>14}{'B':>14}{'p (Mann-Whitney)':>20}",
             f"{'success rate':<34}{float(ea['success'].double().mean()):>14.1%}{float(eb['success'].double().mean()):>14.1%}"]
    for metric, value in p.items():
        over = None if metric in SCALING_NAMES else ("gathered" if metric in TRACKING_NAMES else "success")
        if metric not in ea or metric not in eb:
            continue
        stat = "mean" if metric in SCALING_NAMES else "median"
        # the statistics evaluate.py reports (metrics._stat: the median averages the middle two)
        fa, fb = (_stat(successful_values(e, metric, over if over in e else None))[stat] for e in (ea, eb))
        fa, fb = (math.nan if v is None else v for v in (fa, fb))
        lines.append(f"{metric + f' ({stat})':<34}{fa:>14.4g}{fb:>14.4g}{('-' if value is None else f'{value:.2e}'):>20}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Mann-Whitney U tests between two evaluations' episodes.csv "
                                             "(same seed and episodes, e.g. each run with baseline=null).")
    ap.add_argument("a", type=Path, help="evaluation directory or episodes.csv (column A)")
    ap.add_argument("b", type=Path, help="the other (column B)")
    args = ap.parse_args(argv)
    try:
        print(f"A: {args.a}\nB: {args.b}\n{compare_runs(args.a, args.b)}")
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(f"error: {err}") from None


if __name__ == "__main__":
    main()
