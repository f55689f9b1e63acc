"""Which validated policy a training run keeps (shepherd/experiment/validation.py)."""

from __future__ import annotations

import math

from shepherd.experiment.validation import PolicyRanking, speed_score


def validation(success: float, t_star: float | None = None, d_f: float | None = None) -> dict:
    """A validation's metrics as ``metrics_json`` writes them (medians only)."""
    return {"success_rate": success, "settling_time": None if t_star is None else {"median": t_star},
            "path_length_final": None if d_f is None else {"median": d_f}}


def test_policy_ranking_picks_the_policy_a_run_keeps() -> None:
    assert speed_score(validation(1.0, 20.0, 100.0)) == 2000.0  # median t* (s) x median d_f (m)
    assert speed_score(validation(0.0)) == math.inf
    # training that stops at the bar (driving): higher success wins, a tie only on the full protocol
    r = PolicyRanking(stop_on_target=True, target_success=0.99)
    assert r.is_best(validation(0.5, 20.0, 100.0), full=False)
    r.take(validation(0.5, 20.0, 100.0))
    assert not r.is_best(validation(0.5, 10.0, 50.0), full=False) and r.is_best(validation(0.5, 10.0, 50.0), full=True)
    assert r.is_best(validation(0.6, 30.0, 100.0), full=False)
    # training to its budget (selection): at the bar on the full protocol, the lower speed score wins
    r = PolicyRanking(stop_on_target=False, target_success=0.99)
    r.take(validation(0.995, 20.0, 100.0))
    assert (r.best_success, r.best_score) == (0.995, 2000.0)
    assert not r.is_best(validation(1.0, 25.0, 100.0), full=True), "higher success but slower"
    assert r.is_best(validation(0.99, 10.0, 100.0), full=True)
    assert not r.is_best(validation(0.999, 10.0, 100.0), full=False), "a quick check never beats a policy at the bar"
    below = PolicyRanking(stop_on_target=False, target_success=0.99)
    below.take(validation(0.5, 20.0, 100.0))
    assert below.is_best(validation(0.6, 50.0, 100.0), full=False)  # below the bar: higher success
    assert below.is_best(validation(0.99, 50.0, 100.0), full=True)  # reaching the bar beats any below it
    assert not below.is_best(validation(0.4, 1.0, 1.0), full=True)
