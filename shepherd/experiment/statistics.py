"""Two-sided Mann-Whitney U tests between controllers, per metric, as in the paper's figures."""

from __future__ import annotations

import math

import torch
from scipy.stats import mannwhitneyu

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
