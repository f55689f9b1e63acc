"""The benchmark suite (``reproduce.py``, shepherd/suite): experiment files that parse, interval
estimates against known values, results read from hand-written episodes, verdicts, the report
and the generated docs blocks, and one tiny experiment end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from shepherd.config import ConfigError
from shepherd.suite import render, runner, stats
from shepherd.suite.job import load_specs
from shepherd.suite.spec import Claim, parse

REPO = Path(__file__).resolve().parents[2]

BASE = {"title": "t", "kind": "evaluate", "controllers": ["mappo", "p2p"], "seeds": [0],
        "episodes": {"quick": 10, "paper": 1000}, "metrics": ["settling_time"]}


def test_every_experiment_file_parses() -> None:
    specs = load_specs()
    assert len(specs) >= 10
    for name, spec in specs.items():
        assert spec.name == name and spec.episodes["quick"] <= spec.episodes["paper"], name


@pytest.mark.parametrize("change, needle", [
    ({"kind": "train"}, r"experiment=x: kind='train' is out of range: allowed one of \['evaluate', 'robotarium', 'headline'\]"),
    ({"episodes": {"quick": 0, "paper": 10}}, r"experiment=x: episodes=.* allowed an integer >= 1 for each tier"),
    ({"claims": [{"metric": "settling_time", "than": "lama"}]}, r"claims=.* allowed better lower\|higher, than one of"),
    ({"controllers": []}, r"controllers=\[\] is out of range: allowed a list of >= 1"),
])
def test_bad_experiment_files_are_refused(change: dict, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        parse("x", {**BASE, **change})


def test_missing_key_is_named() -> None:
    raw = dict(BASE)
    del raw["seeds"]
    with pytest.raises(ConfigError, match=r"experiment=x: seeds is missing"):
        parse("x", raw)


def test_clopper_pearson_against_closed_form() -> None:
    """0 of n: the upper bound is 1 - (alpha/2)^(1/n); n of n: the lower bound is (alpha/2)^(1/n)."""
    low, high = stats.success_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-9)
    low, high = stats.success_interval(1000, 1000)
    assert high == 1.0 and low == pytest.approx(0.025 ** (1 / 1000), rel=1e-9)


def test_bootstrap_interval_holds_the_median() -> None:
    values = np.arange(1.0, 202.0)  # median 101
    low, high = stats.bootstrap_interval(values, np.median)
    assert low < 101.0 < high and high - low < 30
    assert stats.bootstrap_interval(np.full(5, 3.0), np.median) == (3.0, 3.0)
    assert all(math.isnan(x) for x in stats.bootstrap_interval(np.array([1.0]), np.median))


@pytest.mark.parametrize("ci, paper, higher, expected", [
    ((0.99, 1.0), 1.0, True, "reproduced"), ((0.90, 0.95), 1.0, True, "worse"),
    ((10.0, 12.0), 14.0, False, "better"), ((15.0, 16.0), 14.0, False, "worse"), (None, 1.0, True, "no data"),
])
def test_verdict(ci, paper, higher, expected) -> None:
    assert stats.verdict(ci, paper, higher) == expected


def test_controller_result_from_hand_written_episodes() -> None:
    """4 episodes, 3 successes (t* 10, 20, 30 s; the failure has none): 75% [CP interval], median 20."""
    rows = [{"success": "1", "settling_time": "10"}, {"success": "1", "settling_time": "20"},
            {"success": "0", "settling_time": ""}, {"success": "1", "settling_time": "30"}]
    got = runner._controller_result(rows, ("settling_time",), seed=0)
    assert got["episodes"] == 4
    assert got["metrics"]["success_rate"]["rate"] == 0.75 and got["metrics"]["success_rate"]["successes"] == 3
    assert got["metrics"]["success_rate"]["ci95"] == pytest.approx(list(stats.success_interval(3, 4)))
    t = got["metrics"]["settling_time"]
    assert (t["n"], t["median"], t["mean"]) == (3, 20.0, 20.0)


def _runs(ours: float, theirs: float, p: float) -> dict:
    def ctrl(t: float, rate: float) -> dict:
        return {"episodes": 100, "metrics": {"success_rate": {"rate": rate, "successes": int(100 * rate),
                                                              "ci95": list(stats.success_interval(int(100 * rate), 100))},
                                             "settling_time": {"n": 100, "median": t, "median_ci95": [t - 1, t + 1],
                                                               "mean": t, "mean_ci95": [t - 1, t + 1], "std": 1.0}}}
    return {"seed_0": {"seed": 0, "controllers": {"mappo": ctrl(ours, 1.0), "p2p": ctrl(theirs, 0.9)},
                       "mann_whitney_p": {"mappo_vs_p2p": {"settling_time": p}}, "wall_time_s": 1.0}}


@pytest.mark.parametrize("ours, theirs, p, expected", [
    (14.0, 24.0, 1e-9, "reproduced"), (14.0, 24.0, 0.01, "not reproduced"), (30.0, 24.0, 1e-9, "not reproduced"),
])
def test_claims(ours: float, theirs: float, p: float, expected: str) -> None:
    exp = parse("x", {**BASE, "claims": [{"metric": "settling_time", "than": "p2p"}]})
    (v,) = runner._claim_verdicts(exp, _runs(ours, theirs, p))
    assert v["verdict"] == expected


def test_paper_verdicts_and_status() -> None:
    exp = parse("x", {**BASE, "paper": {"mappo": {"success_rate": 1.0}, "p2p": {"success_rate": 1.0}}})
    verdicts = runner._paper_verdicts(exp, _runs(14.0, 24.0, 1e-9))
    assert [v["verdict"] for v in verdicts] == ["reproduced", "worse"]  # p2p: 90% [82.4, 95.1] < 100%
    assert runner.status(verdicts, []) == "differs"
    assert runner.status(verdicts[:1], []) == "reproduced"
    assert runner.status([], []) == "no paper value"


def test_heuristic_free_table_sets_the_scratch_hierarchy_beside_the_default() -> None:
    """One row per metric (the first rate, the first other metric) of each experiment that runs both
    hierarchies: their values and P2P's, the heuristic-free one over the default, and its p against P2P."""
    runs = _runs(10.0, 24.0, 1e-9)
    run = runs["seed_0"]
    run["controllers"]["mappo_scratch"] = _runs(13.0, 24.0, 1e-9)["seed_0"]["controllers"]["mappo"]
    run["mann_whitney_p"]["p2p_vs_mappo_scratch"] = {"settling_time": 2e-7}
    data = {"title": "T", "status": "reproduced", "config": {"metrics": ["settling_time"]}, "runs": runs}
    spec = parse("x", {**BASE, "controllers": ["mappo", "p2p", "mappo_scratch"]})
    rows = render.heuristic_free_table({"x": data}, {"x": spec}).splitlines()[2:]
    assert rows == ["| T | 0 | success | 100.0% [96.4, 100.0] | 100.0% [96.4, 100.0] | 90.0% [82.4, 95.1] | 1.00 |  |",
                    "| T | 0 | t* (s) | 10.00 [9.00, 11.00] | 13.00 [12.00, 14.00] | 24.00 [23.00, 25.00] | 1.30 "
                    "| 2.0e-07 |"]
    # the experiment's own rate comes first (as the summary's cells), and the p is found under either order
    for c in ("mappo", "mappo_scratch", "p2p"):
        run["controllers"][c]["metrics"] = {"success_rate": run["controllers"][c]["metrics"]["success_rate"],
                                            "criterion_rate": {"rate": 0.5, "successes": 50, "ci95": [0.4, 0.6]},
                                            **{k: v for k, v in run["controllers"][c]["metrics"].items()
                                               if k != "success_rate"}}
    data["config"]["metrics"] = ["criterion_rate", "settling_time"]
    run["mann_whitney_p"] = {"mappo_scratch_vs_p2p": {"settling_time": 3e-4}}
    rows = render.heuristic_free_table({"x": data}, {"x": spec}).splitlines()[2:]
    assert [r.split(" | ")[2] for r in rows] == ["paper's criterion", "t* (s)"]
    assert rows[1].endswith("| 1.30 | 3.0e-04 |")
    for c, d_f in (("mappo", 150.0), ("mappo_scratch", 165.0), ("p2p", 215.0)):  # a listed d_f gets its row
        run["controllers"][c]["metrics"]["path_length_final"] = {"n": 100, "median": d_f, "median_ci95": [d_f, d_f]}
    data["config"]["metrics"].append("path_length_final")
    run["mann_whitney_p"]["mappo_scratch_vs_p2p"]["path_length_final"] = 1e-12
    rows = render.heuristic_free_table({"x": data}, {"x": spec}).splitlines()[2:]
    assert rows[2] == "| T | 0 | d_f (m) | 150.0 [150.0, 150.0] | 165.0 [165.0, 165.0] | 215.0 [215.0, 215.0] | 1.10 | 1.0e-12 |"
    del run["controllers"]["mappo_scratch"]  # an experiment without it has no row
    assert render.heuristic_free_table({"x": data}, {"x": spec}).count("\n") == 1


def test_user_controller_replaces_ours_and_faces_p2p() -> None:
    exp = parse("x", {**BASE, "controllers": ["mappo", "dqn_ps"], "paper": {"mappo": {"success_rate": 1.0}},
                      "claims": [{"metric": "settling_time", "than": "dqn_ps"}]})
    mine = exp.with_controller("lama")
    assert mine.controllers == ("lama", "p2p") and mine.paper == {}
    assert mine.claims == (Claim("settling_time", "p2p"),)
    assert exp.with_controller("p2p").controllers == ("p2p",)


@pytest.mark.parametrize("name, expected", [("driving_ppo", "ppo"), ("driving_dqn", "dqn"),
                                            ("selection_mappo", "mappo"), ("selection_dqn_ps", "dqn_ps"),
                                            ("selection_mappo_set", "mappo"),
                                            ("selection_mappo_scratch", "mappo"),
                                            ("selection_mappo_paper", "mappo")])
def test_policy_file_picks_its_controller(name: str, expected: str) -> None:
    path = REPO / "shepherd" / "pretrained" / f"{name}.pt"
    got, overrides = runner.controller_overrides(str(path))
    assert got == expected and overrides == [f"controller.checkpoint={path.resolve()}"]
    assert runner.controller_overrides("p2p") == ("p2p", [])
    # and that controller's preset runs the file (an MLP selector leaves the preset's sensing to the level)
    from shepherd.controllers import make_controller
    from shepherd.physics import ScenarioParams

    make_controller({"name": got, "checkpoint": str(path)}, ScenarioParams())


def test_unknown_controller_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"controller='nope' is unknown: allowed one of \[.*'p2p'.*\] or the path"):
        runner.controller_overrides("nope")


def _result() -> dict:
    return {"experiment": "x", "title": "X", "tier": "paper", "command": "python reproduce.py tier=paper experiment=x",
            "commit": "0" * 40, "uncommitted_changes": False, "machine": {"cpu": "cpu"},
            "config": {"episodes": 100, "seeds": [0]}, "paper_ref": "", "runs": _runs(14.0, 24.0, 1e-9),
            "paper_verdicts": [], "claim_verdicts": [], "status": "reproduced", "wall_time_s": 1.0}


def test_experiment_table_lists_every_controller_with_intervals() -> None:
    table = render.experiment_table(_result())
    lines = table.splitlines()
    assert lines[0] == "| seed | controller | success | t* (s) |"
    assert lines[2].startswith("| 0 | mappo | 100.0% [96.4, 100.0] | 14.00 [13.00, 15.00] |")
    assert "(p 1.0e-09)" in lines[3]


def test_render_blocks_replaces_only_named_blocks() -> None:
    text = ("a\n<!-- suite:x:begin (generated) -->\nold\n<!-- suite:x:end -->\n"
            "<!-- suite:y:begin -->\nkeep\n<!-- suite:y:end -->\n")
    out = render.render_blocks(text, {"x": "new"})
    assert out == ("a\n<!-- suite:x:begin (generated) -->\nnew\n<!-- suite:x:end -->\n"
                   "<!-- suite:y:begin -->\nkeep\n<!-- suite:y:end -->\n")


def test_summary_marks_skipped_and_missing_experiments() -> None:
    specs = {"x": parse("x", BASE), "r": parse("r", {**BASE, "title": "R", "requires": {
        "module": "no_such_module_here", "install": "pip install -e '.[robotarium]'"}}), "z": parse("z", {**BASE, "title": "Z"})}
    table = render.summary_table({"x": _result()}, specs)
    assert "| R | skipped: needs `pip install -e '.[robotarium]'` |" in table
    assert "| Z | not run |" in table and "| X | mappo: success 100.0%" in table


def test_docs_are_rendered_from_the_committed_results() -> None:
    """README.md and docs/results.md hold what `python reproduce.py render` writes from results/paper:
    a number edited by hand in a generated block fails here."""
    results, specs = render.load_results(), load_specs()
    blocks = render.doc_blocks(results, specs)
    docs = render.docs_with_blocks()
    assert {d.name for d in docs} >= {"README.md", "index.md", "results.md", "benchmarks.md"}
    for doc in docs:
        text = doc.read_text()
        assert render.render_blocks(text, blocks) == text, f"{doc.name}: run python reproduce.py render"
    assert (render.RESULTS / "report.md").read_text() == render.report(results, specs, "paper") + "\n"
    assert set(results) == set(specs), "every experiment has its committed paper-tier result"


@pytest.mark.slow  # two evaluate.py subprocesses: about 40 s
def test_reproduce_runs_an_experiment_and_resumes(run_script, tmp_path) -> None:
    out = tmp_path / "res"
    args = ["reproduce.py", "experiment=hierarchy", "experiment.episodes.quick=3", f"results_dir={out}",
            f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    first = run_script(*args)
    assert first.returncode == 0, first.stderr
    data = json.loads((out / "hierarchy.json").read_text())
    assert data["tier"] == "quick" and data["config"]["episodes"] == 3
    assert set(data["runs"]["seed_0"]["controllers"]) == {"mappo", "p2p", "lama", "mappo_scratch"}
    assert data["machine"]["cpu"] and len(data["commit"]) == 40
    assert "# Benchmark suite report: tier=quick" in (out / "report.md").read_text()
    assert "[hierarchy] started" in first.stdout
    again = run_script(*args)  # a finished experiment is not rerun
    assert again.returncode == 0 and "[hierarchy] finished already" in again.stdout


@pytest.mark.parametrize("controller", ["p2p", "shepherd/pretrained/selection_mappo_set.pt"])
def test_controller_is_the_suites_own_key_beside_the_controller_presets(run_script, controller: str) -> None:
    """``python reproduce.py controller=<name or policy.pt>`` composes although conf/controller/ (the
    presets' group, which evaluate.py composes) exists: reproduce.py reads conf/suite/ only."""
    proc = run_script("reproduce.py", f"controller={controller}", "experiment=hierarchy", "--cfg", "job", timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"controller: {controller}" in proc.stdout


def test_a_result_made_with_another_preset_or_policy_file_is_stale(tmp_path: Path, monkeypatch) -> None:
    """``finished``: the same config is not enough when a controller's preset values or one of its
    policy files changed since the result was written (a new default must be measured again); a
    result written without that record is judged on its config alone."""
    from shepherd.suite.job import load_specs

    exp = load_specs(["hierarchy"])["hierarchy"]
    inputs = runner.controller_inputs(exp, None)
    assert set(inputs) == {"mappo", "p2p", "lama", "mappo_scratch"}
    assert {"selection_mappo", "driving_herd_velocity", "driving_herd_goal"} <= set(inputs["mappo"]["policies"])
    result = tmp_path / "hierarchy.json"

    def write(**extra) -> None:
        result.write_text(json.dumps({"status": "reproduced", "config": runner.config_key(exp, "quick", None), **extra}))

    write(inputs=inputs)
    assert runner.finished(result, exp, "quick", None)
    write()  # no record of its inputs
    assert runner.finished(result, exp, "quick", None)
    changed = json.loads(json.dumps(inputs))
    changed["mappo"]["preset"]["herder_separation"] = 2.0
    write(inputs=changed)
    assert not runner.finished(result, exp, "quick", None)
    changed = json.loads(json.dumps(inputs))
    changed["mappo"]["policies"]["selection_mappo"] = "0" * 64  # another file under the same name
    write(inputs=changed)
    assert not runner.finished(result, exp, "quick", None)
    # a user's policy file is hashed in the place of the preset's own
    mine = runner.controller_inputs(exp, str(REPO / "shepherd" / "pretrained" / "selection_mappo_set.pt"))
    assert str((REPO / "shepherd" / "pretrained" / "selection_mappo_set.pt").resolve()) in mine["mappo"]["policies"]


def test_throughput_table_shares_of_the_compiled_physics_and_the_rollout_ratio() -> None:
    rows = [["raw physics, compiled", 4000.0, "env-steps/s"], ["evaluator, p2p", 600.0, "env-steps/s"],
            ["PPO driving training", 50.0, "frames/s"], ["rollout wall time, mappo / p2p, 2 worker(s)", 1.375, "ratio"]]
    data = {"runs": {"seed_0": {"controllers": {"headline": {"rows": rows, "parts_1000": {"driver": 0.5}}}}}}
    table = render._throughput_table(data).splitlines()
    assert "| raw physics, compiled | 4,000 env-steps/s | 1.000 |" in table
    assert "| evaluator, p2p | 600 env-steps/s | 0.150 |" in table  # 600 / 4000
    assert "| PPO driving training | 50 frames/s |  |" in table  # no share: not env-steps
    assert "| rollout wall time, mappo / p2p, 2 worker(s) | 1.38 | |" in table  # a ratio, not a rate
    assert "| driver | 0.50 |" in table
