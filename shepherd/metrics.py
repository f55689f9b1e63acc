"""The paper's metrics (section "Metrics"), computed for a batch of recorded episodes.

Conventions. Episode ``b`` has states ``k = 0 .. L_b`` at times ``t_k = k dt`` (s), where
``L_b = lengths[b]`` is the step at which it terminated or was truncated. Per-step series
are padded to a common length; entries past ``L_b`` are ignored.

- ``inside_all[b, k]``: chi(t_k) >= chi* (bool, ``[B, K+1]``).
- ``path_increments[b, k]``: mean over herders of ``|H_j(t_{k+1}) - H_j(t_k)|`` (m, ``[B, K]``),
  accumulated step by step by the evaluator (``shepherd.experiment.evaluation``).
- ``cooperation[b, k]``: ``(|S(t_k)| - 1) / (N - 1)`` for the selections applied during step k
  (``[B, K]``); undefined for N = 1.

Definitions (chi* = 0.99):
- gathering time ``t_g``: first ``t_k`` with chi >= chi*.
- settling time ``t*``: first ``t`` such that chi(t_k) >= chi* for every ``t_k`` in
  ``[t, t_f]``, ``t_f = min(t + Delta t_c, t_h)``, exactly as the paper writes it (so a streak that
  started less than Delta t_c before the horizon and lasts to it also counts). Success = finite t*.
- ``d_g = d(t_g)``, ``d_f = d(t_end)`` with ``d(t)`` the mean herder path length up to ``t``.
- ``Psi(t)``: time average of the cooperation series over ``[0, t)``; ``Psi(0)`` is taken as the
  first sample. ``Psi_g = Psi(t_g)``, ``Psi_f = Psi(t_end)``.
- ``jumps``: the number of (herder, step) pairs of the episode in which a herder moved farther
  than its control alone can take it, ``sqrt(2) v_H dt`` (each control component is bounded by
  ``v_H``): a push by the short-range repulsion when two agents come within ``r_c``, which the
  contact law bounds (``force_cap * dt`` = 10 m at cap 1000, dt 0.01, under ``contact=force_cap``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from shepherd.physics.goal import fraction_inside as chi  # noqa: F401  (chi(t), re-exported)

METRIC_NAMES = (
    "gathering_time",
    "settling_time",
    "path_length_gathering",
    "path_length_final",
    "cooperation_gathering",
    "cooperation_final",
)


JUMP_TOLERANCE = 1e-3  # relative: a step at the control bound may round a hair above it in float32


def jump_threshold(physics) -> float:
    """The longest step (m) a herder's bounded control alone allows, ``sqrt(2) v_H dt``, plus
    :data:`JUMP_TOLERANCE`; ``physics`` is a :class:`~shepherd.physics.dynamics.PhysicsParams`."""
    return math.sqrt(2.0) * physics.v_h * physics.dt * (1.0 + JUMP_TOLERANCE)


def cooperation_series(selections: Tensor) -> Tensor:
    """``(|S| - 1) / (N - 1)`` per step from target indices ``[..., N]`` (``-1`` = no target).

    Returns ``[...]`` (float). A herder with no target adds nothing to the set ``S``; the value is
    floored at 0. For N = 1 the index is undefined and NaN is returned.
    """
    n = selections.shape[-1]
    if n < 2:
        return torch.full(selections.shape[:-1], math.nan, device=selections.device)
    s, _ = selections.sort(dim=-1)
    first = torch.ones_like(s[..., :1], dtype=torch.bool)
    new = torch.cat([first, s[..., 1:] != s[..., :-1]], dim=-1) & (s >= 0)
    return (new.sum(dim=-1) - 1).clamp_min(0).float() / (n - 1)


def _first_true(mask: Tensor) -> Tensor:
    """Index of the first True along the last dim, ``-1`` where there is none."""
    k = mask.shape[-1]
    idx = torch.arange(k, device=mask.device).expand_as(mask)
    first = torch.where(mask, idx, torch.full_like(idx, k)).min(dim=-1).values
    return torch.where(first < k, first, torch.full_like(first, -1))


def settling_index(inside_all: Tensor, lengths: Tensor, containment_steps: int, horizon_steps: int) -> Tensor:
    """Step index of t* per episode, ``-1`` if the episode never settled. Shapes ``[B, K+1]``, ``[B]``."""
    b, k1 = inside_all.shape
    idx = torch.arange(k1, device=inside_all.device).expand(b, k1)
    valid = idx <= lengths.unsqueeze(-1)
    ok = inside_all & valid
    # run[k]: number of consecutive True states starting at k (reverse cumulative min of the
    # positions of the next False).
    false_pos = torch.where(ok, torch.full_like(idx, k1), idx)
    next_false = false_pos.flip(-1).cummin(dim=-1).values.flip(-1)
    run = next_false - idx
    t_f = torch.clamp(idx + containment_steps, max=horizon_steps)
    need = t_f - idx + 1
    # the window [k, t_f] must also have been recorded
    settled = ok & (run >= need) & (t_f <= lengths.unsqueeze(-1))
    return _first_true(settled)


def _gather(series: Tensor, index: Tensor) -> Tensor:
    """``series[b, index[b]]`` with NaN where ``index < 0``."""
    safe = index.clamp_min(0).unsqueeze(-1)
    out = series.gather(-1, safe).squeeze(-1).float()
    return torch.where(index >= 0, out, torch.full_like(out, math.nan))


def _running_mean(x: Tensor) -> Tensor:
    """``m[k] = mean(x[:k])`` for ``k >= 1`` and ``m[0] = x[0]``; ``x`` is ``[B, K]`` -> ``[B, K+1]``."""
    csum = torch.cat([torch.zeros_like(x[:, :1]), x.cumsum(dim=-1)], dim=-1)
    count = torch.arange(x.shape[-1] + 1, device=x.device, dtype=x.dtype).clamp_min(1)
    m = csum / count
    m[:, 0] = x[:, 0] if x.shape[-1] > 0 else math.nan
    return m


def episode_metrics(inside_all: Tensor, lengths: Tensor, dt: float, containment_steps: int, horizon_steps: int,
                    path_increments: Tensor, cooperation: Tensor | None = None, jumps: Tensor | None = None
                    ) -> dict[str, Tensor]:
    """All per-episode metrics; each value is ``[B]`` float (NaN where undefined) or bool.

    Keys: ``success``, ``length`` (s), :data:`METRIC_NAMES` (times in s, lengths in m), and
    ``jumps`` (a count, counted by the evaluator) when ``jumps [B]`` is given.
    """
    b, k1 = inside_all.shape
    if path_increments.shape != (b, k1 - 1):
        raise ValueError(f"path_increments must be {(b, k1 - 1)}, got {tuple(path_increments.shape)}")
    idx = torch.arange(k1, device=inside_all.device).expand(b, k1)
    inside_valid = inside_all & (idx <= lengths.unsqueeze(-1))
    k_g = _first_true(inside_valid)
    k_s = settling_index(inside_all, lengths, containment_steps, horizon_steps)
    dist = torch.cat([torch.zeros_like(path_increments[:, :1]), path_increments.cumsum(dim=-1)], dim=-1)
    out = {
        "success": k_s >= 0,
        "length": lengths.double() * dt,
        "gathering_time": torch.where(k_g >= 0, k_g.double() * dt, _nan(b, inside_all.device, torch.float64)),
        "settling_time": torch.where(k_s >= 0, k_s.double() * dt, _nan(b, inside_all.device, torch.float64)),
        "path_length_gathering": _gather(dist, k_g),
        "path_length_final": _gather(dist, lengths),
    }
    if cooperation is None or k1 < 2 or torch.isnan(cooperation).all():
        nan = _nan(b, inside_all.device)
        out["cooperation_gathering"], out["cooperation_final"] = nan, nan.clone()
    else:
        psi = _running_mean(cooperation.float())
        out["cooperation_gathering"] = _gather(psi, k_g)
        out["cooperation_final"] = _gather(psi, lengths)
    if jumps is not None:
        out["jumps"] = jumps.double()
    return out


TRACKING_NAMES = (
    "chi_after_gathering",
    "inside_fraction_after_gathering",
    "centroid_within_fraction",
    "centroid_distance_mean",
    "centroid_distance_max",
)


def tracking_metrics(chi_t: Tensor, centroid_distance: Tensor, lengths: Tensor, chi_star: float, goal_radius: float,
                     chi_bar: float = 0.95, within_bar: float = 0.99) -> dict[str, Tensor]:
    """Tracking a moving goal, per episode, over the states from first gathering ``k_g`` to ``L_b``
    (docs/model.md, "Tracking metrics"). ``chi_t`` (chi per state) and ``centroid_distance`` (|targets' centroid -
    c(t)|, m) are ``[B, K+1]``.

    Keys (``[B]``, NaN for an episode that never gathered):
    ``chi_after_gathering`` (time average of chi), ``inside_fraction_after_gathering`` (fraction of
    states with chi >= chi*), ``centroid_within_fraction`` (fraction with the centroid within
    ``goal_radius`` of c(t)), ``centroid_distance_mean`` and ``_max`` (m); ``gathered`` (bool) and
    ``tracked``: gathered with ``chi_after_gathering >= chi_bar`` and ``centroid_within_fraction >= within_bar``.
    """
    b, k1 = chi_t.shape
    idx = torch.arange(k1, device=chi_t.device).expand(b, k1)
    k_g = _first_true((chi_t >= chi_star) & (idx <= lengths.unsqueeze(-1)))
    after = (idx >= k_g.unsqueeze(-1)) & (idx <= lengths.unsqueeze(-1)) & (k_g >= 0).unsqueeze(-1)
    count = after.sum(dim=-1).double()
    gathered = k_g >= 0

    def mean_after(x: Tensor) -> Tensor:
        total = torch.where(after, x.double(), torch.zeros_like(x, dtype=torch.float64)).sum(dim=-1)
        return torch.where(gathered, total / count.clamp_min(1), _nan(b, chi_t.device, torch.float64))

    dist_max = torch.where(after, centroid_distance.double(), torch.full_like(centroid_distance, -math.inf,
                                                                              dtype=torch.float64)).amax(dim=-1)
    out = {
        "chi_after_gathering": mean_after(chi_t),
        "inside_fraction_after_gathering": mean_after((chi_t >= chi_star).double()),
        "centroid_within_fraction": mean_after((centroid_distance <= goal_radius).double()),
        "centroid_distance_mean": mean_after(centroid_distance),
        "centroid_distance_max": torch.where(gathered, dist_max, _nan(b, chi_t.device, torch.float64)),
        "gathered": gathered,
    }
    out["tracked"] = gathered & (out["chi_after_gathering"] >= chi_bar) & (out["centroid_within_fraction"] >= within_bar)
    return out


SCALING_NAMES = ("chi_after_first_minute",)
# evaluate.py diagnostics=true (counted by the evaluator, per episode): jumps by what the herder had
# within r_c before the step (another herder, of which: one pursuing the same target; else a target;
# else neither), targets leaving the goal disk, and targets flung (a step changed the velocity by more than a
# herder's top speed) with another target within r_c before the step, and without
DIAGNOSTIC_NAMES = ("jumps_herder_contact", "jumps_same_target", "jumps_target_contact", "jumps_no_contact",
                    "target_exits", "flings_target_contact", "flings_no_target_contact")


def scaling_metrics(chi_t: Tensor, mean_distance: Tensor, lengths: Tensor, dt: float, goal_radius: float,
                    after: float = 60.0) -> dict[str, Tensor]:
    """Large herds (docs/model.md, "Scaling metrics"), per episode, from ``chi_t`` (chi per state) and the mean
    target distance from the goal centre (m), both ``[B, K+1]``.

    ``chi_after_first_minute``: the time average of chi over the states from ``after`` s to the
    episode's end (an episode that terminated earlier, all targets contained, counts its last chi);
    ``chi_reached_one``: chi = 1 at some state; ``criterion``: the paper's ``fig:scalability_example``
    criterion, chi reaches 1 and the mean target distance falls below ``goal_radius``.
    """
    b, k1 = chi_t.shape
    idx = torch.arange(k1, device=chi_t.device).expand(b, k1)
    valid = idx <= lengths.unsqueeze(-1)
    start = torch.minimum(torch.full_like(lengths, int(round(after / dt))), lengths)
    window = valid & (idx >= start.unsqueeze(-1))
    mean_chi = torch.where(window, chi_t.double(), torch.zeros_like(chi_t, dtype=torch.float64)).sum(-1)
    reached = ((chi_t >= 1.0) & valid).any(dim=-1)
    return {"chi_after_first_minute": mean_chi / window.sum(-1).clamp_min(1),
            "chi_reached_one": reached,
            "criterion": reached & ((mean_distance < goal_radius) & valid).any(dim=-1)}


def summarize_scaling(per_episode: dict[str, Tensor]) -> dict[str, object]:
    """``{"chi_reached_one_rate", "criterion_rate", "chi_after_first_minute": {...}}`` over all episodes."""
    return {"chi_reached_one_rate": float(per_episode["chi_reached_one"].float().mean()),
            "criterion_rate": float(per_episode["criterion"].float().mean()),
            "chi_after_first_minute": _stat(per_episode["chi_after_first_minute"])}


def summarize_tracking(per_episode: dict[str, Tensor]) -> dict[str, object]:
    """``{"tracked_rate", "gathered_rate", <tracking metric>: {"mean", "std", "median"}}`` over the
    episodes that gathered."""
    gathered = per_episode["gathered"]
    out: dict[str, object] = {"tracked_rate": float(per_episode["tracked"].float().mean()),
                              "gathered_rate": float(gathered.float().mean())}
    for name in TRACKING_NAMES:
        out[name] = _stat(per_episode[name][gathered])
    return out


def _nan(b: int, device: torch.device, dtype: torch.dtype = torch.float32) -> Tensor:
    return torch.full((b,), math.nan, device=device, dtype=dtype)


def _stat(values: Tensor) -> dict[str, float | None]:
    v = values[~torch.isnan(values)].double()
    if v.numel() == 0:
        return {"mean": None, "std": None, "median": None}
    return {
        "mean": float(v.mean()),
        "std": float(v.std(unbiased=False)) if v.numel() > 1 else 0.0,
        "median": float(v.median()) if v.numel() % 2 else float(v.quantile(0.5)),
    }


def summarize(per_episode: dict[str, Tensor]) -> dict[str, object]:
    """``{"episodes", "success_rate", <metric>: {"mean", "std", "median"}}`` over successful episodes.

    Values are plain floats or ``None`` (never NaN), ready for ``metrics.json``.
    """
    success = per_episode["success"]
    summary: dict[str, object] = {
        "episodes": int(success.numel()),
        "success_rate": float(success.float().mean()) if success.numel() else 0.0,
    }
    for name in METRIC_NAMES:
        summary[name] = _stat(per_episode[name][success])
    if "jumps" in per_episode:  # over every episode, failed ones too: a jump is an artifact wherever it happens
        j = per_episode["jumps"].double()
        summary["jumps"] = {"total": int(j.sum()), "per_episode_mean": float(j.mean()) if j.numel() else 0.0,
                            "episodes_with_jumps": int((j > 0).sum())}
    if "target_exits" in per_episode:  # evaluate.py diagnostics=true: per-episode means over every episode
        # a table written before a count existed lacks its column: left out, not an error
        summary["diagnostics"] = {k: float(per_episode[k].double().mean()) if per_episode[k].numel() else 0.0
                                  for k in DIAGNOSTIC_NAMES if k in per_episode}
    return summary
