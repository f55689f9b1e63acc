"""``python -m shepherd.experiment.statistics A B``: Mann-Whitney U between two evaluations run
apart, from their episodes.csv, with evaluate.py's statistics."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from scipy.stats import mannwhitneyu

from shepherd.experiment.statistics import compare_runs, main
from shepherd.metrics import METRIC_NAMES


def _write(path: Path, settling: list[float | None], chi: list[float]) -> Path:
    path.mkdir(parents=True)
    with open(path / "episodes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "success", "length", *METRIC_NAMES, "chi_after_first_minute", "chi_reached_one",
                    "criterion"])
        for e, (t, c) in enumerate(zip(settling, chi)):  # every metric is t here; only settling_time is read
            w.writerow([e, int(t is not None), 300.0 if t is None else t, *["" if t is None else t] * len(METRIC_NAMES), c,
                        int(c == 1.0), int(c == 1.0)])
    return path


def test_two_runs_compare_over_successful_episodes_with_evaluates_statistics(tmp_path: Path, capsys) -> None:
    a = _write(tmp_path / "a", [10.0, 12.0, None, 11.0], [0.99, 0.98, 0.50, 1.0])
    b = _write(tmp_path / "b", [20.0, 21.0, 25.0, 22.0], [0.97, 0.96, 0.95, 0.94])
    results, p = compare_runs(a, b / "episodes.csv")
    ra, rb = results
    assert ra.per_episode["success"].tolist() == [True, True, False, True]  # an empty cell (a failure) is NaN
    assert (ra.name, rb.name) == ("a", "b")
    assert (ra.summary["success_rate"], rb.summary["success_rate"]) == (0.75, 1.0)
    # t* over the successful episodes only; an even count's median is the mean of the middle two
    assert (ra.summary["settling_time"]["median"], rb.summary["settling_time"]["median"]) == (11.0, 21.5)
    want = mannwhitneyu([10.0, 12.0, 11.0], [20.0, 21.0, 25.0, 22.0], alternative="two-sided").pvalue
    assert p["settling_time"] == pytest.approx(want, rel=1e-9)
    # chi after the first minute is over every episode, failures included, and a mean
    chi = ra.summary["scaling"]["chi_after_first_minute"]["mean"]
    assert chi == pytest.approx((0.99 + 0.98 + 0.5 + 1.0) / 4, abs=1e-9)
    assert ra.summary["scaling"]["criterion_rate"] == 0.25
    # the command prints evaluate.py's own table
    main([str(a), str(b / "episodes.csv")])
    out = capsys.readouterr().out
    assert f"{want:.2e}" in next(line for line in out.splitlines() if line.startswith("t* (s)"))
    assert "(med 11.00)" in out and "(med 21.50)" in out and "75.0%" in out


def test_runs_of_different_episodes_or_a_missing_file_are_one_line_errors(tmp_path: Path, capsys) -> None:
    a = _write(tmp_path / "a", [10.0, 12.0], [0.99, 0.98])
    b = _write(tmp_path / "b", [10.0, 12.0, 13.0], [0.99, 0.98, 0.97])
    with pytest.raises(ValueError, match="different episodes"):
        compare_runs(a, b)
    c = _write(tmp_path / "c", [10.0, 12.0], [0.99, 0.98])  # the same rows, another seed (run_info.json says)
    (a / "run_info.json").write_text(json.dumps({"config": {"seed": 0}}))
    (c / "run_info.json").write_text(json.dumps({"config": {"seed": 1}}))
    with pytest.raises(ValueError, match="seed=0 and seed=1"):
        compare_runs(a, c)
    def one_line(argv: list[str]) -> str:
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and err.count("\n") == 1 and err.startswith("config error: "), err
        return err

    err = one_line([str(a), str(tmp_path / "nowhere")])
    assert "B='" in err and "nowhere' does not exist: allowed an evaluate.py output directory or its episodes" in err
    (tmp_path / "progress.csv").write_text("frames,iteration\n128,1\n")  # a CSV, but not an episodes table
    err = one_line([str(a), str(tmp_path / "progress.csv")])
    assert "progress.csv is not an evaluate.py episodes.csv" in err and "'episode'" in err, err
    err = one_line([str(a), str(b)])
    assert "different episodes" in err and "compare evaluations of the same seed and episode count" in err, err
