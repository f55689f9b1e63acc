"""Hand-computed checks of shepherd.metrics against the paper's "Metrics" section.

Shared setting unless stated otherwise: dt = 0.5 s, containment_steps = 2 (Delta t_c = 1.0 s),
horizon_steps = 10 (t_h = 5.0 s), so a full episode has states k = 0 .. 10 (K = 10 steps).
A state string such as "00110011100" lists inside_all[k] (chi(t_k) >= chi*) for k = 0 .. 10.
"""

from __future__ import annotations

import json
import math

import pytest
import torch

from shepherd import metrics
from shepherd.metrics import METRIC_NAMES, chi, cooperation_series, episode_metrics, summarize

DT = 0.5
C_STEPS = 2
H_STEPS = 10
K = 10  # steps per padded episode, K + 1 = 11 states

# the paper's six metrics, in its order
SIX = ("gathering_time", "settling_time", "path_length_gathering", "path_length_final", "cooperation_gathering",
       "cooperation_final")


# --------------------------------------------------------------------------- helpers


def states(*rows: str) -> torch.Tensor:
    """inside_all [B, K+1] from strings of '0'/'1'."""
    return torch.tensor([[c == "1" for c in r] for r in rows], dtype=torch.bool)


def lens(*values: int) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.long)


def path_increments(herders: torch.Tensor) -> torch.Tensor:
    """``mean over herders of |H(t_{k+1}) - H(t_k)|`` ``[B, K]`` from positions ``[B, K+1, N, 2]`` (m):
    the per-step increments of d(t) that ``episode_metrics`` takes."""
    return (herders[:, 1:] - herders[:, :-1]).norm(dim=-1).mean(dim=-1)


def run(inside, lengths, increments=None, cooperation=None):
    b, k1 = inside.shape
    if increments is None:
        increments = torch.zeros(b, k1 - 1)
    return episode_metrics(inside, lengths, DT, C_STEPS, H_STEPS, increments, cooperation)


def val(out, key, b=0):
    return float(out[key][b])


def is_nan(out, key, b=0):
    return math.isnan(float(out[key][b]))


def herder_tracks(batch: int = 1) -> torch.Tensor:
    """Two herders on straight lines, ``[batch, K+1, 2, 2]``.

    Herder 0: H_0(t_k) = (3k, 4k)            -> |step| = sqrt(9 + 16) = 5 every step.
    Herder 1: H_1(t_k) = (0, 0) for k <= 4, then (-6(k-4), 8(k-4))
              -> |step| = 0 for steps k = 0..3, sqrt(36 + 64) = 10 for steps k = 4..9.
    Mean increment: (5 + 0)/2 = 2.5 for k = 0..3, (5 + 10)/2 = 7.5 for k = 4..9.
    Cumulative d(t_k): 2.5 k for k <= 4 (d(t_4) = 10), 10 + 7.5 (k - 4) for k >= 4
              -> d: [0, 2.5, 5, 7.5, 10, 17.5, 25, 32.5, 40, 47.5, 55].
    """
    k = torch.arange(K + 1, dtype=torch.float32)
    h0 = torch.stack([3 * k, 4 * k], dim=-1)
    s = (k - 4).clamp_min(0)
    h1 = torch.stack([-6 * s, 8 * s], dim=-1)
    tracks = torch.stack([h0, h1], dim=1)  # [K+1, 2, 2]
    return tracks.unsqueeze(0).expand(batch, -1, -1, -1).clone()


D_CUM = [0.0, 2.5, 5.0, 7.5, 10.0, 17.5, 25.0, 32.5, 40.0, 47.5, 55.0]


def coop_from_bits(bits: str) -> torch.Tensor:
    """N = 2 selections whose cooperation is the given 0/1 string: '1' -> [0, 1], '0' -> [2, 2]."""
    return torch.tensor([[0, 1] if c == "1" else [2, 2] for c in bits], dtype=torch.long)


# --------------------------------------------------------------------------- chi


def test_chi_is_reexported_goal_fraction():
    assert metrics.chi is chi


def test_chi_hand_placed_with_boundary_counts_inside():
    center = torch.tensor([0.0, 0.0])
    targets = torch.tensor(
        [
            [0.0, 0.0],  # |.| = 0           inside
            [3.0, 4.0],  # |.| = 5 = radius  boundary -> inside (<=)
            [-3.0, -4.0],  # |.| = 5        boundary -> inside
            [5.0, 0.1],  # |.| = sqrt(25.01) > 5 outside
            [6.0, 8.0],  # |.| = 10        outside
        ]
    )
    # 3 of 5 inside -> 0.6
    assert float(chi(targets, center, 5.0)) == pytest.approx(0.6)


def test_chi_shifted_center_and_batched():
    # batch 0: center (1, -2), radius 5
    #   (4, 2)   -> diff (3, 4), |.| = 5   boundary, inside
    #   (1, -2)  -> diff 0                 inside
    #   (1, 4)   -> diff (0, 6), |.| = 6   outside
    #   (-5, -2) -> diff (-6, 0), |.| = 6  outside     => 2/4 = 0.5
    # batch 1: center (10, 10), radius 1
    #   (10, 11) -> |.| = 1 boundary inside, (10, 10) twice inside,
    #   (12, 10) -> |.| = 2 outside                      => 3/4 = 0.75
    targets = torch.tensor(
        [
            [[4.0, 2.0], [1.0, -2.0], [1.0, 4.0], [-5.0, -2.0]],
            [[10.0, 11.0], [10.0, 10.0], [10.0, 10.0], [12.0, 10.0]],
        ]
    )
    center = torch.tensor([[1.0, -2.0], [10.0, 10.0]])
    # radius is a scalar in the API; evaluate each batch with its own radius
    out0 = chi(targets[0], center[0], 5.0)
    out1 = chi(targets[1], center[1], 1.0)
    assert float(out0) == pytest.approx(0.5)
    assert float(out1) == pytest.approx(0.75)
    # batched call with a common radius 5: batch 1 all within 2 of (10,10) -> 1.0
    both = chi(targets, center, 5.0)
    assert both.shape == (2,)
    assert both.tolist() == pytest.approx([0.5, 1.0])


# --------------------------------------------------------------------------- times


def test_never_gathered():
    inside = states("00000000000")
    out = run(inside, lens(10), path_increments(herder_tracks()),
              cooperation_series(coop_from_bits("1010101010")).unsqueeze(0))
    assert out["success"].dtype == torch.bool
    assert not bool(out["success"][0])
    assert val(out, "length") == pytest.approx(5.0)  # L = 10 -> 10 * 0.5
    for key in ("gathering_time", "settling_time", "path_length_gathering", "cooperation_gathering"):
        assert is_nan(out, key), key
    # d_f = d(t_end) and Psi_f = Psi(t_end) (docstring; paper: t_f = min(t* + dt_c, t_h) = t_h
    # when t* is infinite) are still defined for a failed episode: d(t_10) = 55 and
    # Psi(t_10) = 5/10 = 0.5. They never reach the summary, which only uses successes.
    assert val(out, "path_length_final") == pytest.approx(55.0)
    assert val(out, "cooperation_final") == pytest.approx(0.5)
    s = summarize(out)
    assert s["success_rate"] == 0.0
    for name in SIX:
        assert s[name] == {"mean": None, "std": None, "median": None}
    json.dumps(s, allow_nan=False)


def test_gathered_escaped_regathered_and_held():
    # k:       0 1 2 3 4 5 6 7 8 | 9 10 (padding past L = 8)
    # inside:  0 0 1 1 0 0 1 1 1 | 1 1
    # t_g = 2 * 0.5 = 1.0; the streak 2..3 has 2 states but the window [t, t + 1.0 s] needs
    # 3 states (k, k+1, k+2) -> not settled; streak 6..8 holds the window -> t* = 6 * 0.5 = 3.0.
    inside = states("00110011111")
    out = run(inside, lens(8))
    assert bool(out["success"][0])
    assert val(out, "gathering_time") == pytest.approx(1.0)
    assert val(out, "settling_time") == pytest.approx(3.0)
    assert val(out, "length") == pytest.approx(4.0)


def test_streak_starting_less_than_containment_before_horizon_counts():
    # t_f = min(t + Delta t_c, t_h). Streak at k = 9, 10 (t = 4.5, 5.0), horizon t_h = 5.0:
    # window [4.5, min(5.5, 5.0)] = [4.5, 5.0] -> states 9 and 10, both inside -> t* = 4.5.
    # Only the final state inside (k = 10): window [5.0, 5.0] -> t* = 5.0 (literal definition).
    inside = states("00000000011", "00000000001")
    out = run(inside, lens(10, 10))
    assert out["success"].tolist() == [True, True]
    assert out["gathering_time"].tolist() == pytest.approx([4.5, 5.0])
    assert out["settling_time"].tolist() == pytest.approx([4.5, 5.0])


def test_streak_too_short_in_the_middle_is_not_settled():
    # inside at k = 3, 4 only (2 states < 3 needed for a 1.0 s window) -> t_g = 1.5, no t*.
    inside = states("00011000000")
    out = run(inside, lens(10), path_increments(herder_tracks()))
    assert not bool(out["success"][0])
    assert val(out, "gathering_time") == pytest.approx(1.5)
    assert is_nan(out, "settling_time")
    # d_g = d(t_3) = 3 * 2.5 = 7.5
    assert val(out, "path_length_gathering") == pytest.approx(7.5)


def test_first_window_wins_per_literal_definition():
    # inf over t: the first streak 2..4 already satisfies the window [1.0, 2.0] (states 2, 3, 4)
    # even though it escapes at k = 5 -> t* = 1.0 (the paper's window definition).
    inside = states("00111000111")
    out = run(inside, lens(10))
    assert bool(out["success"][0])
    assert val(out, "settling_time") == pytest.approx(1.0)


def test_gathered_at_time_zero():
    # inside at k = 0, 1, 2, terminated at L = 2 (held for Delta t_c = 2 steps).
    # t_g = t* = 0; d_g = d(0) = 0; d_f = d(t_2) = 5.0 (from herder_tracks).
    # cooperation c = [1, 0, ...]: Psi_g = Psi(0) = first sample = 1; Psi_f = (1 + 0)/2 = 0.5.
    inside = states("11100000000")
    coop = cooperation_series(coop_from_bits("1011111111")).unsqueeze(0)
    out = run(inside, lens(2), path_increments(herder_tracks()), coop)
    assert bool(out["success"][0])
    assert val(out, "gathering_time") == 0.0
    assert val(out, "settling_time") == 0.0
    assert val(out, "length") == pytest.approx(1.0)
    assert val(out, "path_length_gathering") == 0.0
    assert val(out, "path_length_final") == pytest.approx(5.0)
    assert val(out, "cooperation_gathering") == pytest.approx(1.0)
    assert val(out, "cooperation_final") == pytest.approx(0.5)


def test_window_must_be_recorded_padding_true_ignored():
    # L = 8 (< horizon 10): inside at 7, 8 and (padding) 9, 10. Within the recorded part the
    # streak 7..8 has only 2 states; the window [3.5, 4.5] needs state 9, which lies past L.
    inside = states("00000001111")
    out = run(inside, lens(8))
    assert not bool(out["success"][0])
    assert is_nan(out, "settling_time")
    assert val(out, "gathering_time") == pytest.approx(3.5)


# --------------------------------------------------------------------------- padded batches


def test_padded_batch_values_past_length_ignored():
    # b0: L = 8, regathered and held (as above): t_g = 1.0, t* = 3.0
    # b1: L = 6, never inside up to k = 6, True padding at 7..10 -> failed, t_g NaN
    # b2: L = 2, inside from 0: t_g = t* = 0
    # b3: L = 10, streak at the horizon 9..10: t_g = t* = 4.5
    inside = states("00110011111", "00000001111", "11111111111", "00000000011")
    lengths = lens(8, 6, 2, 10)
    inc = path_increments(herder_tracks(4))
    # garbage past each episode's end must not enter d(t_end)
    inc[0, 8:] = 1e6
    inc[1, 6:] = 1e6
    inc[2, 2:] = 1e6
    coop = cooperation_series(torch.stack([
        coop_from_bits("1001101111"),
        coop_from_bits("1111110000"),
        coop_from_bits("0111111111"),
        coop_from_bits("1010101010"),
    ]))
    coop[0, 8:] = float("nan")  # padding past L, must be ignored
    coop[2, 2:] = 100.0
    out = run(inside, lengths, inc, coop)

    assert out["success"].tolist() == [True, False, True, True]
    assert out["length"].tolist() == pytest.approx([4.0, 3.0, 1.0, 5.0])
    g = out["gathering_time"].tolist()
    assert g[0] == pytest.approx(1.0) and math.isnan(g[1]) and g[2] == 0.0 and g[3] == pytest.approx(4.5)
    s = out["settling_time"].tolist()
    assert s[0] == pytest.approx(3.0) and math.isnan(s[1]) and s[2] == 0.0 and s[3] == pytest.approx(4.5)

    # d_g = d(t_g): b0 d(t_2) = 5.0; b2 d(0) = 0; b3 d(t_9) = 47.5
    dg = out["path_length_gathering"].tolist()
    assert dg[0] == pytest.approx(5.0) and math.isnan(dg[1]) and dg[2] == 0.0 and dg[3] == pytest.approx(47.5)
    # d_f = d(t_end): b0 d(t_8) = 40; b1 d(t_6) = 25; b2 d(t_2) = 5; b3 d(t_10) = 55
    assert out["path_length_final"].tolist() == pytest.approx([40.0, 25.0, 5.0, 55.0])

    # Psi(t_k) = mean(c[0:k]):
    # b0 c = 1,0,0,1,1,0,1,1 | padding: Psi_g = Psi(t_2) = (1+0)/2 = 0.5;
    #    Psi_f = Psi(t_8) = (1+0+0+1+1+0+1+1)/8 = 5/8 = 0.625
    # b1 c = 1,1,1,1,1,1 | 0..: Psi_f = Psi(t_6) = 6/6 = 1.0
    # b2 c = 0,1 | 100..: Psi_g = Psi(0) = c[0] = 0; Psi_f = (0+1)/2 = 0.5
    # b3 c = 1,0,1,0,1,0,1,0,1,0: Psi_g = Psi(t_9) = 5/9; Psi_f = Psi(t_10) = 5/10 = 0.5
    pg = out["cooperation_gathering"].tolist()
    assert pg[0] == pytest.approx(0.5) and math.isnan(pg[1]) and pg[2] == 0.0 and pg[3] == pytest.approx(5 / 9)
    assert out["cooperation_final"].tolist() == pytest.approx([0.625, 1.0, 0.5, 0.5])


def test_failed_episode_with_true_past_end_not_counted():
    # L = 4 (failed, e.g. cut short); everything past k = 4 is True padding.
    inside = states("00000111111")
    out = run(inside, lens(4))
    assert not bool(out["success"][0])
    assert is_nan(out, "gathering_time")
    assert is_nan(out, "settling_time")
    s = summarize(out)
    assert s["success_rate"] == 0.0
    assert s["gathering_time"]["mean"] is None


# --------------------------------------------------------------------------- path length


def test_path_increments_straight_lines_two_herders():
    tracks = herder_tracks(2)
    inc = path_increments(tracks)
    assert inc.shape == (2, K)
    # see herder_tracks: 2.5 for steps 0..3, 7.5 for steps 4..9
    expected = [2.5] * 4 + [7.5] * 6
    assert inc[0].tolist() == pytest.approx(expected)
    assert inc[1].tolist() == pytest.approx(expected)


def test_path_increments_small_hand_case():
    # B = 1, K = 2, N = 2:
    # herder 0: (0,0) -> (3,4) -> (3,4)    steps 5, 0
    # herder 1: (1,1) -> (1,1) -> (-5,9)   steps 0, |(-6, 8)| = 10
    # mean per step: (5+0)/2 = 2.5, (0+10)/2 = 5.0
    h = torch.tensor([[[[0.0, 0.0], [1.0, 1.0]],
                       [[3.0, 4.0], [1.0, 1.0]],
                       [[3.0, 4.0], [-5.0, 9.0]]]])
    inc = path_increments(h)
    assert inc.shape == (1, 2)
    assert inc[0].tolist() == pytest.approx([2.5, 5.0])
    # d_g and d_f through episode_metrics: inside at k = 1, 2 with containment 1, horizon 2
    out = episode_metrics(states("011"), lens(2), 1.0, 1, 2, inc, None)
    assert bool(out["success"][0])
    assert val(out, "gathering_time") == pytest.approx(1.0)
    assert val(out, "path_length_gathering") == pytest.approx(2.5)  # d(t_1) = 2.5
    assert val(out, "path_length_final") == pytest.approx(7.5)  # d(t_2) = 2.5 + 5.0


def test_path_length_from_episode_metrics():
    # regathered-and-held episode (t_g at k = 2, L = 8), herder_tracks:
    # d_g = d(t_2) = 2 * 2.5 = 5.0; d_f = d(t_8) = 10 + 7.5 * 4 = 40.0
    out = run(states("00110011100"), lens(8), path_increments(herder_tracks()))
    assert val(out, "path_length_gathering") == pytest.approx(5.0)
    assert val(out, "path_length_final") == pytest.approx(40.0)


def test_increments_shape_is_validated():
    with pytest.raises(ValueError):
        episode_metrics(states("011"), lens(2), DT, 1, 2, torch.zeros(1, 3), None)


# --------------------------------------------------------------------------- cooperation


def test_cooperation_two_herders():
    sel = torch.tensor([[0, 0], [0, 1], [3, 3], [5, 2]])
    # same -> (1-1)/1 = 0, different -> (2-1)/1 = 1
    assert cooperation_series(sel).tolist() == pytest.approx([0.0, 1.0, 0.0, 1.0])


def test_cooperation_three_herders():
    sel = torch.tensor([[0, 0, 1], [1, 0, 0], [0, 1, 2], [4, 4, 4], [2, 0, 2]])
    # |S| = 2 -> (2-1)/2 = 0.5; |S| = 3 -> 1; |S| = 1 -> 0
    assert cooperation_series(sel).tolist() == pytest.approx([0.5, 0.5, 1.0, 0.0, 0.5])


def test_cooperation_no_target_adds_nothing_and_floored():
    # N = 3 (denominator N - 1 = 2 stays the herder count):
    # [-1, 0, 1]  -> S = {0, 1}, (2-1)/2 = 0.5
    # [-1, -1, 0] -> S = {0},    0
    # [-1, 0, 0]  -> S = {0},    0
    # [-1,-1,-1]  -> S = {},     (0-1)/2 floored at 0
    sel3 = torch.tensor([[-1, 0, 1], [-1, -1, 0], [-1, 0, 0], [-1, -1, -1], [1, -1, 0]])
    assert cooperation_series(sel3).tolist() == pytest.approx([0.5, 0.0, 0.0, 0.0, 0.5])
    # N = 2: [-1, 3] -> S = {3} -> 0; [-1, -1] -> 0 (floored)
    sel2 = torch.tensor([[-1, 3], [-1, -1], [3, -1]])
    assert cooperation_series(sel2).tolist() == pytest.approx([0.0, 0.0, 0.0])


def test_cooperation_batched_shape():
    sel = torch.tensor([[[0, 1], [1, 1], [2, 0]],
                        [[4, 4], [0, 3], [-1, 2]]])  # [2, 3, N=2]
    out = cooperation_series(sel)
    assert out.shape == (2, 3)
    assert out.dtype.is_floating_point
    assert out.tolist() == [[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]]


def test_cooperation_single_herder_nan_then_summary_none():
    sel = torch.zeros(2, K, 1, dtype=torch.long)  # [B=2, K, N=1]
    coop = cooperation_series(sel)
    assert coop.shape == (2, K)
    assert torch.isnan(coop).all()
    out = run(states("00110011100", "11100000000"), lens(8, 2), path_increments(
        torch.zeros(2, K + 1, 1, 2)), coop)
    assert out["success"].tolist() == [True, True]
    assert torch.isnan(out["cooperation_gathering"]).all()
    assert torch.isnan(out["cooperation_final"]).all()
    s = summarize(out)
    assert s["cooperation_gathering"] == {"mean": None, "std": None, "median": None}
    assert s["cooperation_final"] == {"mean": None, "std": None, "median": None}
    # the other metrics still exist: t_g over successes {1.0, 0.0} -> mean 0.5
    assert s["gathering_time"]["mean"] == pytest.approx(0.5)
    json.dumps(s, allow_nan=False)


def test_cooperation_none_gives_nan():
    out = run(states("11100000000"), lens(2), None, None)
    assert is_nan(out, "cooperation_gathering")
    assert is_nan(out, "cooperation_final")


def test_psi_time_average_over_half_open_interval():
    # c = [1, 0, 0, 1, 1, 0, 1, 1, 0, 0] (N = 2), inside "00110011100", L = 8.
    # Psi(t_k) = (1/t_k) * sum_{j<k} c_j * dt = mean(c[0:k])  (interval [0, t_k), step j
    # covers [t_j, t_{j+1})): Psi_g = Psi(t_2) = (1+0)/2 = 0.5,
    # Psi_f = Psi(t_8) = (1+0+0+1+1+0+1+1)/8 = 0.625 (c_8 applies after t_8: excluded).
    coop = cooperation_series(coop_from_bits("1001101100")).unsqueeze(0)
    out = run(states("00110011100"), lens(8), None, coop)
    assert val(out, "cooperation_gathering") == pytest.approx(0.5)
    assert val(out, "cooperation_final") == pytest.approx(0.625)


def test_psi_three_herders():
    # N = 3 selections per step, L = 4, inside "01111..." with containment 2 -> settled at k=1.
    # c: [0,0,1] -> 0.5, [0,1,2] -> 1, [1,1,1] -> 0, [-1,0,1] -> 0.5, padding.
    # Psi_g = Psi(t_1) = 0.5; Psi_f = Psi(t_4) = (0.5 + 1 + 0 + 0.5)/4 = 0.5
    sel = torch.tensor([[[0, 0, 1], [0, 1, 2], [1, 1, 1], [-1, 0, 1]] + [[0, 1, 2]] * 6])
    out = run(states("01111000000"), lens(4), None, cooperation_series(sel))
    assert bool(out["success"][0])
    assert val(out, "settling_time") == pytest.approx(0.5)
    assert val(out, "cooperation_gathering") == pytest.approx(0.5)
    assert val(out, "cooperation_final") == pytest.approx(0.5)


# --------------------------------------------------------------------------- summarize


def _per_episode(success, values):
    t = torch.tensor(values, dtype=torch.float32)
    return {"success": torch.tensor(success, dtype=torch.bool),
            "length": torch.ones(len(success)), **{n: t.clone() for n in SIX}}


def test_metric_names_are_the_six():
    assert tuple(METRIC_NAMES) == SIX


def test_summarize_keys_and_successful_only_even_median():
    # successes carry 1, 2, 4, 10; the failed episode's 1000 must be excluded.
    # mean = 17/4 = 4.25; median of even count = (2 + 4)/2 = 3.0
    # population std: deviations -3.25, -2.25, -0.25, 5.75 -> squares 10.5625 + 5.0625 +
    # 0.0625 + 33.0625 = 48.75 -> /4 = 12.1875 -> sqrt = 3.491060...
    pe = _per_episode([True, True, False, True, True], [1.0, 2.0, 1000.0, 4.0, 10.0])
    s = summarize(pe)
    assert set(s) == {"episodes", "success_rate", *SIX}
    assert s["episodes"] == 5 and isinstance(s["episodes"], int)
    assert s["success_rate"] == pytest.approx(0.8)  # 4/5
    for name in SIX:
        assert set(s[name]) == {"mean", "std", "median"}
        assert s[name]["mean"] == pytest.approx(4.25)
        assert s[name]["median"] == pytest.approx(3.0)
        assert s[name]["std"] == pytest.approx(math.sqrt(12.1875))
        for v in s[name].values():
            assert type(v) is float
    json.dumps(s, allow_nan=False)


def test_summarize_odd_count_and_single():
    # successes 3, 1, 2 -> median 2, mean 2, population std sqrt((1+1+0)/3)
    s = summarize(_per_episode([True, True, True], [3.0, 1.0, 2.0]))
    assert s["settling_time"]["median"] == pytest.approx(2.0)
    assert s["settling_time"]["mean"] == pytest.approx(2.0)
    assert s["settling_time"]["std"] == pytest.approx(math.sqrt(2 / 3))
    # one success -> std 0, median = mean = its value
    s1 = summarize(_per_episode([False, True], [7.0, 2.5]))
    assert s1["success_rate"] == pytest.approx(0.5)
    assert s1["gathering_time"] == {"mean": 2.5, "std": 0.0, "median": 2.5}


def test_summarize_no_success_all_none():
    pe = _per_episode([False, False, False], [1.0, 2.0, 3.0])
    s = summarize(pe)
    assert s["episodes"] == 3
    assert s["success_rate"] == 0.0
    for name in SIX:
        assert s[name] == {"mean": None, "std": None, "median": None}
    text = json.dumps(s, allow_nan=False)
    assert "NaN" not in text


def test_summarize_end_to_end_from_episode_metrics():
    # Same padded batch as above: successes b0, b2, b3.
    inside = states("00110011111", "00000001111", "11111111111", "00000000011")
    out = run(inside, lens(8, 6, 2, 10), path_increments(herder_tracks(4)), cooperation_series(
        torch.stack([coop_from_bits("1001101111"), coop_from_bits("1111110000"),
                     coop_from_bits("0111111111"), coop_from_bits("1010101010")])))
    s = summarize(out)
    assert s["episodes"] == 4
    assert s["success_rate"] == pytest.approx(0.75)
    # t_g over successes: 1.0, 0.0, 4.5 -> mean 5.5/3, median 1.0
    assert s["gathering_time"]["mean"] == pytest.approx(5.5 / 3)
    assert s["gathering_time"]["median"] == pytest.approx(1.0)
    # t*: 3.0, 0.0, 4.5 -> mean 2.5, median 3.0
    assert s["settling_time"]["mean"] == pytest.approx(2.5)
    assert s["settling_time"]["median"] == pytest.approx(3.0)
    # d_f: 40, 5, 55 (b1's 25 excluded) -> mean 100/3, median 40
    assert s["path_length_final"]["mean"] == pytest.approx(100 / 3)
    assert s["path_length_final"]["median"] == pytest.approx(40.0)
    # Psi_f: 0.625, 0.5, 0.5 -> mean 1.625/3, median 0.5
    assert s["cooperation_final"]["mean"] == pytest.approx(1.625 / 3)
    assert s["cooperation_final"]["median"] == pytest.approx(0.5)
    json.dumps(s, allow_nan=False)


def test_mann_whitney_keeps_tiny_p_values_of_float32_metrics() -> None:
    """Metrics are float32 tensors; scipy works in the input precision, where p < 1e-38 became 0."""
    import numpy as np
    from scipy.stats import mannwhitneyu

    from shepherd.experiment.statistics import mann_whitney
    from shepherd.metrics import METRIC_NAMES

    g = torch.Generator().manual_seed(0)
    a = {k: torch.randn(1000, generator=g) * 10 + 180 for k in METRIC_NAMES}
    b = {k: torch.randn(1000, generator=g) * 10 + 200 for k in METRIC_NAMES}
    for d in (a, b):
        d["success"] = torch.ones(1000, dtype=torch.bool)
    p = mann_whitney(a, b)["path_length_final"]
    expected = mannwhitneyu(a["path_length_final"].double().numpy(), b["path_length_final"].double().numpy()).pvalue
    assert 0.0 < p < 1e-38
    assert p == pytest.approx(expected, rel=1e-6)
    assert np.isfinite(np.log10(p))


def test_tracking_metrics_against_a_hand_computation():
    from shepherd.metrics import tracking_metrics

    chi = torch.tensor([[0.0, 0.6, 1.0, 1.0, 0.8, 1.0, 0.0], [0.0] * 7])
    dist = torch.tensor([[9.0, 6.0, 2.0, 4.0, 6.0, 1.0, 99.0], [9.0] * 7])
    out = tracking_metrics(chi, dist, torch.tensor([5, 5]), chi_star=0.99, goal_radius=5.0)
    # episode 0 gathers at k = 2; states 2..5 count (state 6 is past its length)
    assert out["chi_after_gathering"][0].item() == pytest.approx((1 + 1 + 0.8 + 1) / 4)
    assert out["inside_fraction_after_gathering"][0].item() == pytest.approx(3 / 4)
    assert out["centroid_within_fraction"][0].item() == pytest.approx(3 / 4)
    assert out["centroid_distance_mean"][0].item() == pytest.approx(13 / 4)
    assert out["centroid_distance_max"][0].item() == 6.0
    assert out["gathered"].tolist() == [True, False] and not out["tracked"].any()
    assert torch.isnan(out["chi_after_gathering"][1])


def test_scaling_metrics_against_a_hand_computation():
    from shepherd.metrics import scaling_metrics

    chi = torch.tensor([[0.2, 0.5, 1.0, 0.8, 0.9], [0.2, 0.4, 0.6, 0.8, 0.9], [0.0, 1.0, 0.0, 0.0, 0.0]])
    dist = torch.tensor([[9.0, 8.0, 4.0, 6.0, 7.0], [9.0, 8.0, 4.0, 6.0, 7.0], [9.0, 9.0, 9.0, 9.0, 9.0]])
    out = scaling_metrics(chi, dist, torch.tensor([4, 4, 1]), dt=1.0, goal_radius=5.0, after=2.0)
    # from t = 2 s to the end: episode 0 -> (1 + 0.8 + 0.9) / 3; episode 2 ended at k = 1 -> its last chi
    assert out["chi_after_first_minute"].tolist() == pytest.approx([2.7 / 3, 2.3 / 3, 1.0])
    assert out["chi_reached_one"].tolist() == [True, False, True]
    assert out["criterion"].tolist() == [True, False, False]  # episode 2 never came below rho_G


def test_chi_per_second_samples_every_second_and_holds_the_last_value():
    from shepherd.experiment.evaluation import chi_per_second

    # dt = 0.5 s: every second state; episode 1 ended at state 3 (1.5 s), so 2 s shows its chi at 1.5 s;
    # the horizon (6 steps, 3 s) is past what the batch recorded: its last second holds each last chi
    chi = torch.tensor([[0.1, 0.2, 0.3, 0.4, 0.5], [0.2, 0.4, 0.6, 0.8, 0.0]])
    out = chi_per_second(chi, torch.tensor([4, 3]), dt=0.5, horizon_steps=6)
    assert out.shape == (2, 4)
    assert out.ravel().tolist() == pytest.approx([0.1, 0.3, 0.5, 0.5, 0.2, 0.6, 0.8, 0.8])
