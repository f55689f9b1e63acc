"""Interval estimates for the suite's JSON, from scipy: Clopper-Pearson for success rates,
percentile bootstrap for medians and means, and the verdict of a result against the paper's value."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 2000


def success_interval(successes: int, n: int) -> tuple[float, float]:
    """95% Clopper-Pearson interval of a success rate ``successes / n``."""
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence_level=CONFIDENCE, method="exact")
    return float(ci.low), float(ci.high)


def bootstrap_interval(values: np.ndarray, statistic, seed: int = 0) -> tuple[float, float]:
    """95% percentile-bootstrap interval of ``statistic`` (``np.median``, ``np.mean``) over ``values``;
    NaN where fewer than two values exist, and the value itself where all values are equal."""
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2:
        return math.nan, math.nan
    if np.all(values == values[0]):
        return float(values[0]), float(values[0])
    res = stats.bootstrap((values,), statistic, confidence_level=CONFIDENCE, n_resamples=BOOTSTRAP_RESAMPLES,
                          method="percentile", random_state=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def describe(values: np.ndarray, seed: int = 0) -> dict:
    """``n``, ``median`` and ``mean`` of ``values`` with their 95% bootstrap intervals."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return {"n": 0, "median": None, "median_ci95": None, "mean": None, "mean_ci95": None, "std": None}
    def interval(statistic) -> list[float] | None:
        ci = bootstrap_interval(values, statistic, seed)
        return None if math.isnan(ci[0]) else list(ci)

    return {"n": len(values), "median": float(np.median(values)), "median_ci95": interval(np.median),
            "mean": float(np.mean(values)), "mean_ci95": interval(np.mean), "std": float(np.std(values))}


def verdict(ci: tuple[float, float] | list[float] | None, paper: float, higher_is_better: bool,
            value: float | None = None) -> str:
    """Where our 95% interval lies against the paper's value: ``reproduced`` (the paper's value is
    inside it), ``better`` (the whole interval is on the better side), ``worse``, or ``no data``.
    Without an interval (a single value), ``value`` itself is compared."""
    if ci is None or any(x is None or math.isnan(x) for x in ci):
        if value is None:
            return "no data"
        ci = (value, value)
    low, high = ci
    if low <= paper <= high:
        return "reproduced"
    above = low > paper
    return "better" if above == higher_is_better else "worse"
