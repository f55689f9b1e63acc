"""Two-sided Mann-Whitney U tests between controllers, per metric, as in the paper's figures."""

from __future__ import annotations

import math

import torch
from scipy.stats import mannwhitneyu

from shepherd.metrics import METRIC_NAMES


def successful_values(per_episode: dict[str, torch.Tensor], metric: str) -> torch.Tensor:
    """Finite values of ``metric`` over the successful episodes."""
    v = per_episode[metric][per_episode["success"]]
    return v[~torch.isnan(v)].cpu()


def mann_whitney(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> dict[str, float | None]:
    """p-value of a two-sided Mann-Whitney U test for each metric; ``None`` if either side is empty
    or all values are identical (the test is undefined there)."""
    out: dict[str, float | None] = {}
    for metric in METRIC_NAMES:
        # float64: scipy computes the p-value in the input's precision, and float32 flushes
        # anything below ~1e-38 to exactly 0
        x = successful_values(a, metric).double().numpy()
        y = successful_values(b, metric).double().numpy()
        if len(x) == 0 or len(y) == 0:
            out[metric] = None
            continue
        try:
            p = float(mannwhitneyu(x, y, alternative="two-sided").pvalue)
        except ValueError:
            p = math.nan
        out[metric] = None if math.isnan(p) else p
    return out
