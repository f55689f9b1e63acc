"""The suite keeps every controller's episodes beside its result, and a run after one controller
changed evaluates that controller alone: evaluate.py is replaced by a stand-in that writes
hand-made tables, so what was evaluated, what was kept and what was computed can be checked."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest
from scipy.stats import mannwhitneyu

from shepherd.experiment.report import read_episode_table
from shepherd.metrics import METRIC_NAMES, TRACKING_NAMES
from shepherd.suite import runner
from shepherd.suite.spec import parse

EXP = parse("toy", {"title": "t", "kind": "evaluate", "controllers": ["mappo", "p2p", "mappo_scratch"], "seeds": [0],
                    "episodes": {"quick": 6, "paper": 1000}, "metrics": ["settling_time"],
                    "claims": [{"metric": "settling_time", "than": "p2p"}]})
# each controller's t* (s) per episode; a version bump changes what the stand-in "evaluates"
TIMES = {"mappo": [9.0, 10.0, 11.0, 12.0, 13.0, 14.0], "p2p": [20.0, 21.0, 22.0, 23.0, 24.0, 25.0],
         "mappo_scratch": [10.5, 11.5, 12.5, 13.5, 14.5, 15.5]}


def _table(path: Path, times: list[float]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "success", "length", *METRIC_NAMES])
        for e, t in enumerate(times):
            w.writerow([e, 1, t + 10, t / 2, t, 50, 100, 1, 1])


@pytest.fixture
def suite(tmp_path: Path, monkeypatch):
    """``(run, calls, times)``: ``run()`` measures EXP into ``tmp_path/res``; ``calls`` collects the
    controllers each evaluate.py run was asked for; ``times`` is what the stand-in writes."""
    calls: list[list[str]] = []
    times = {k: list(v) for k, v in TIMES.items()}
    inputs = {n: {"preset": {"name": n}, "policies": {}} for n in EXP.controllers}

    def fake_call(argv: list[str], log: Path) -> None:
        names = re.fullmatch(r"compare=\[(.*)\]", next(a for a in argv if a.startswith("compare="))).group(1).split(",")
        run_dir = Path(next(a for a in argv if a.startswith("hydra.run.dir=")).split("=", 1)[1])
        calls.append(names)
        for n in names:
            _table(run_dir / ("" if len(names) == 1 else n) / "episodes.csv", times[n])

    monkeypatch.setattr(runner, "_call", fake_call)
    monkeypatch.setattr(runner, "controller_inputs", lambda exp, controller: json.loads(json.dumps(inputs)))
    result = tmp_path / "res" / "toy.json"

    def run(reuse: bool = True) -> dict:
        return runner.run_experiment(EXP, "quick", tmp_path / f"work{len(calls)}", result, reuse=reuse,
                                     progress=lambda msg: None)

    return run, calls, times, inputs, result


def test_every_controller_is_evaluated_once_and_its_episodes_are_stored(suite) -> None:
    run, calls, _, _, result = suite
    data = run()
    assert calls == [["mappo", "p2p", "mappo_scratch"]]
    store = result.parent / "episodes" / "toy" / "seed_0"
    assert sorted(p.name for p in store.iterdir()) == ["mappo.csv", "mappo_scratch.csv", "p2p.csv"]
    seed = data["runs"]["seed_0"]
    assert seed["reused"] == [] and seed["controllers"]["mappo"]["metrics"]["settling_time"]["median"] == 11.5
    # the p of every pair, from the stored tables: scipy on the hand-made t*
    want = mannwhitneyu(TIMES["mappo"], TIMES["p2p"], alternative="two-sided").pvalue
    assert seed["mann_whitney_p"]["mappo_vs_p2p"]["settling_time"] == pytest.approx(want, rel=1e-12)
    assert set(seed["mann_whitney_p"]) == {"mappo_vs_p2p", "mappo_vs_mappo_scratch", "p2p_vs_mappo_scratch"}
    assert runner.finished(result, EXP, "quick", None)  # the next run skips it


def test_only_the_changed_controller_is_evaluated_again(suite) -> None:
    run, calls, times, inputs, _ = suite
    first = run()
    inputs["mappo_scratch"]["policies"] = {"selection_mappo_scratch": "1" * 64}  # a new policy file
    times["mappo_scratch"] = [30.0, 31.0, 32.0, 33.0, 34.0, 35.0]
    times["p2p"] = [0.0] * 6  # would show if p2p were evaluated again
    second = run()
    assert calls == [["mappo", "p2p", "mappo_scratch"], ["mappo_scratch"]]
    a, b = first["runs"]["seed_0"], second["runs"]["seed_0"]
    assert b["reused"] == ["mappo", "p2p"]
    for n in ("mappo", "p2p"):
        assert b["controllers"][n] == a["controllers"][n]  # kept, with the commit it was measured at
    assert b["controllers"]["mappo_scratch"]["metrics"]["settling_time"]["median"] == 32.5
    assert b["mann_whitney_p"]["mappo_vs_p2p"] == a["mann_whitney_p"]["mappo_vs_p2p"]
    want = mannwhitneyu(TIMES["p2p"], times["mappo_scratch"], alternative="two-sided").pvalue
    assert b["mann_whitney_p"]["p2p_vs_mappo_scratch"]["settling_time"] == pytest.approx(want, rel=1e-12)


def test_a_missing_or_short_table_a_new_config_and_rerun_evaluate_again(suite) -> None:
    run, calls, _, _, result = suite
    run()
    store = result.parent / "episodes" / "toy" / "seed_0"
    (store / "p2p.csv").unlink()
    run()
    assert calls[-1] == ["p2p"]
    _table(store / "mappo.csv", TIMES["mappo"][:3])  # fewer rows than the tier's episodes
    run()
    assert calls[-1] == ["mappo"]
    run(reuse=False)  # rerun=true
    assert calls[-1] == ["mappo", "p2p", "mappo_scratch"]
    data = json.loads(result.read_text())
    data["config"]["episodes"] = 7  # a result of another config keeps nothing
    result.write_text(json.dumps(data))
    run()
    assert calls[-1] == ["mappo", "p2p", "mappo_scratch"]


def test_a_tracking_table_reads_back_which_episodes_gathered(tmp_path: Path) -> None:
    """``chi_after_gathering`` is empty exactly where an episode never gathered: read back, the
    tracking summary counts the others, so p-values of the tracking metrics need no run in memory."""
    path = tmp_path / "episodes.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "success", "length", *METRIC_NAMES, *TRACKING_NAMES, "tracked"])
        w.writerow([0, 1, 100, 5, 5, 50, 60, 1, 1, 0.98, 0.97, 1.0, 0.4, 0.9, 1])
        w.writerow([1, 0, 150, "", "", "", "", "", "", "", "", "", "", "", 0])
        w.writerow([2, 1, 100, 6, 6, 50, 60, 1, 1, 0.90, 0.80, 0.9, 0.8, 1.5, 0])
    res = read_episode_table(path)
    assert res.per_episode["gathered"].tolist() == [True, False, True]
    tracking = res.summary["tracking"]
    assert tracking["gathered_rate"] == pytest.approx(2 / 3) and tracking["tracked_rate"] == pytest.approx(1 / 3)
    assert tracking["centroid_distance_mean"]["mean"] == pytest.approx(0.6)


def test_a_controller_measured_with_another_policy_file_is_marked_stale_in_the_tables() -> None:
    """The docs say which numbers predate a controller's current preset or policy files: the
    summary's status, the experiment's table (with the command that measures it again) and the
    heuristic-free table name it; a controller made as it was is not marked."""
    from shepherd.suite import render
    from shepherd.suite.job import load_specs

    specs = load_specs(["hierarchy"])
    inputs = runner.controller_inputs(specs["hierarchy"], None)
    metrics = {"success_rate": {"rate": 1.0, "successes": 10, "ci95": [0.7, 1.0]},
               "settling_time": {"n": 10, "median": 10.0, "median_ci95": [9.0, 11.0], "mean": 10.0,
                                 "mean_ci95": [9.0, 11.0], "std": 1.0}}
    data = {"experiment": "hierarchy", "title": "Hierarchy", "status": "reproduced", "tier": "paper",
            "config": {"episodes": 10, "seeds": [0], "metrics": ["success_rate", "settling_time"]},
            "inputs": inputs, "runs": {"seed_0": {"seed": 0, "mann_whitney_p": {}, "controllers": {
                n: {"episodes": 10, "metrics": metrics} for n in inputs}}}}
    assert render.stale_controllers({"hierarchy": data}, specs) == {}
    changed = json.loads(json.dumps(inputs))
    changed["mappo_scratch"]["policies"]["selection_mappo_scratch"] = "0" * 64
    data["inputs"] = changed
    stale = render.stale_controllers({"hierarchy": data}, specs)
    assert stale == {"hierarchy": {"mappo_scratch"}}
    table = render.experiment_table(data, stale["hierarchy"])
    assert "| 0 | mappo_scratch (stale) |" in table and "| 0 | mappo |" in table
    assert "`python reproduce.py tier=paper experiment=hierarchy` measures it again" in table
    assert "| reproduced; stale: mappo_scratch |" in render.summary_table({"hierarchy": data}, specs, stale=stale)
    assert "Hierarchy (stale): mappo_scratch" in render.heuristic_free_table({"hierarchy": data}, specs, stale)


def test_a_users_policy_file_goes_with_its_controller_only(tmp_path: Path) -> None:
    """``controller=<policy.pt>``: the file's override is passed when its controller is evaluated,
    and not when only the baseline is (compare=[p2p] alone would otherwise load it for nothing)."""
    exp = EXP.with_controller("mappo")
    extra = ["controller.checkpoint=/x/policy.pt"]
    both = runner._evaluate_argv(exp, "quick", 0, tmp_path, extra, None, ["mappo", "p2p"])
    assert "compare=[mappo,p2p]" in both and "controller=mappo" in both and extra[0] in both
    alone = runner._evaluate_argv(exp, "quick", 0, tmp_path, extra, None, ["p2p"])
    assert "compare=[p2p]" in alone and extra[0] not in alone and "controller=mappo" not in alone
