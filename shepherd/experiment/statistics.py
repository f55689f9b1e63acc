"""Two-sided Mann-Whitney U tests between controllers, per metric, as in the paper's figures.

``python -m shepherd.experiment.statistics A B`` runs them on two evaluations made apart (their
``episodes.csv``), for example a controller and P2P each evaluated with ``baseline=null``. A
missing or unreadable ``A`` or ``B``, or two evaluations of different episodes, is one line on
stderr and exit status 2."""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch
from scipy.stats import mannwhitneyu

from shepherd.experiment.evaluation import EvaluationResult
from shepherd.experiment.report import format_table, read_episode_table
from shepherd.metrics import METRIC_NAMES, SCALING_NAMES, TRACKING_NAMES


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


def _recorded_seed(path: Path) -> int | None:
    """The evaluation seed in the run_info.json beside ``path`` (or one level up: a compared
    controller's directory), if there is one."""
    d = path.parent if path.is_file() else path
    for info in (d / "run_info.json", d.parent / "run_info.json"):
        if info.is_file():
            seed = json.loads(info.read_text()).get("config", {}).get("seed")
            return None if seed is None else int(seed)
    return None


def compare_runs(a: Path, b: Path) -> tuple[list[EvaluationResult], dict[str, float | None]]:
    """Two evaluations run apart (each with ``baseline=null``, say) as evaluate.py compares two
    controllers: their results (:func:`~shepherd.experiment.report.read_episode_table`) and the
    Mann-Whitney p of each metric. The two must hold the same episodes: the same ``episode``
    column, and the same seed where their run_info.json records one."""
    ra, rb = read_episode_table(a), read_episode_table(b)
    seeds = [_recorded_seed(Path(x)) for x in (a, b)]
    if None not in seeds and seeds[0] != seeds[1]:
        raise ValueError(f"{a} and {b} were evaluated with seed={seeds[0]} and seed={seeds[1]}: "
                         f"compare evaluations of the same seed")
    ea, eb = ra.per_episode, rb.per_episode
    if not torch.equal(ea["episode"], eb["episode"]):
        raise ValueError(f"{a} and {b} hold different episodes ({len(ea['episode'])} and {len(eb['episode'])} rows): "
                         f"compare evaluations of the same seed and episode count")
    return [ra, rb], mann_whitney(ea, eb)


def main(argv: list[str] | None = None) -> None:
    from shepherd.experiment.hydra_setup import OneLineParser, fail

    ap = OneLineParser(prog="python -m shepherd.experiment.statistics",
                       description="Mann-Whitney U tests between two evaluations' episodes.csv "
                                   "(same seed and episodes, e.g. each run with baseline=null).")
    ap.add_argument("a", type=Path, metavar="A", help="evaluation directory or episodes.csv (column A)")
    ap.add_argument("b", type=Path, metavar="B", help="the other (column B)")
    args = ap.parse_args(argv)
    for key, path in (("A", args.a), ("B", args.b)):
        if not path.exists() or (path.is_dir() and not (path / "episodes.csv").is_file()):
            what = "does not exist" if not path.exists() else "holds no episodes.csv"
            fail(f"config error: {key}={str(path)!r} {what}: allowed an evaluate.py output directory "
                 f"or its episodes.csv")
    try:
        results, p = compare_runs(args.a, args.b)
    except (FileNotFoundError, ValueError) as err:
        fail(f"config error: {err}")
    print(f"{results[0].name}: {args.a}\n{results[1].name}: {args.b}\n{format_table(results, p)}")


if __name__ == "__main__":
    main()
