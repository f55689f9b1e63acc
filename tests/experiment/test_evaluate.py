"""Tests of the evaluation protocol (``evaluate.py`` and :mod:`shepherd.experiment`).

Short runs only: a few episodes of a few seconds each. The command line (``evaluate.py``'s
``__main__``, Hydra's parsing and ``run_job``) is exercised for each controller and for
``compare=`` in this process, and once as a subprocess (slow tier); the rest calls the job
in-process with a config composed exactly as ``evaluate.py`` composes it. Metrics written to ``episodes.csv`` are
recomputed independently, with plain numpy, from the positions in ``trajectories.npz``.
"""

from __future__ import annotations

import contextlib
import io
import math
import runpy
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from shepherd.config import build_scenario
from shepherd.controllers import make_controller
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.physics.initial import episode_initial_conditions

METRICS = ("gathering_time", "settling_time", "path_length_gathering", "path_length_final",
           "cooperation_gathering", "cooperation_final")
METRICS_JSON_KEYS = {"episodes", "success_rate", "wall_time_s", *METRICS, "jumps"}
CSV_COLUMNS = ["episode", "success", "length", *METRICS, "jumps"]

# A driving scenario in which episodes end within a few seconds: the goal (radius 20 m) covers
# 64 % of the start disk (radius 25 m), so the target often starts inside; a 0.5 s containment
# time then ends the episode after 10 steps of dt = 0.05 s. The others are driven in or time out.
QUICK_DRIVING = ["level=driving", "env=training", "env.goal.radius=20", "level.containment_time=0.5",
                 "level.horizon=5"]
QUIET = ["progress=false", "video=false", "plots=false"]


# --------------------------------------------------------------------------- helpers


def _single(overrides) -> list[str]:
    """evaluate.py compares with P2P by default; these tests evaluate one controller unless they
    ask for a comparison."""
    if any(o.startswith(("compare=", "baseline=")) for o in overrides):
        return list(overrides)
    return ["baseline=null", *overrides]


@pytest.fixture(scope="session")
def compose(compose):
    """``compose(*overrides)``: the ``evaluate`` config of one controller (unless a comparison is asked for)."""
    return lambda *overrides: compose("evaluate", _single(overrides))


@pytest.fixture(scope="session")
def run_job(compose):
    """``run_job(out, *overrides) -> out``: ``evaluate.py``'s job in-process, config composed from ``overrides``."""
    from shepherd.experiment.evaluate_job import run

    def job(out: Path, *overrides: str) -> Path:
        run(compose(*overrides), out)
        return out

    return job


@pytest.fixture(scope="session")
def run_cli(run_script, repo_root):
    """``run_cli(*overrides, subprocess=False) -> (returncode, stderr)``: ``evaluate.py`` from its
    ``__main__`` in this process (``runpy``; Hydra's own logging off), or in a fresh interpreter."""
    def run(*args: str, subprocess: bool = False) -> SimpleNamespace:
        if subprocess:
            proc = run_script("evaluate.py", *_single(args))
            return SimpleNamespace(returncode=proc.returncode, stderr=proc.stderr)
        quiet = ["hydra/job_logging=disabled", "hydra/hydra_logging=disabled"]
        code, err = 0, io.StringIO()
        with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stderr(err):
            mp.setattr(sys, "argv", [str(repo_root / "evaluate.py"), *_single(args), *quiet])
            try:
                runpy.run_path(str(repo_root / "evaluate.py"), run_name="__main__")
            except SystemExit as exit_:
                code = exit_.code if isinstance(exit_.code, int) else 1
        return SimpleNamespace(returncode=code, stderr=err.getvalue())

    return run


@pytest.fixture(scope="session")
def columns(read_csv):
    """``columns(path) -> (header, {column: float array})``; empty cells are NaN."""
    def read(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
        rows = read_csv(path)
        header = list(rows[0])
        return header, {h: np.array([float(r[h]) if r[h] != "" else math.nan for r in rows]) for h in header}

    return read


@pytest.fixture(scope="session")
def check_metrics_json(read_json):
    return lambda path, episodes: _check_metrics(read_json(path), episodes)


@pytest.fixture(scope="session")
def check_episodes_csv(columns):
    return lambda path, episodes: _check_episodes(*columns(path), episodes)


def _check_metrics(data: dict, episodes: int) -> dict:
    assert set(data) == METRICS_JSON_KEYS, sorted(data)
    assert data["episodes"] == episodes and isinstance(data["episodes"], int)
    assert isinstance(data["success_rate"], float) and 0.0 <= data["success_rate"] <= 1.0
    assert isinstance(data["wall_time_s"], float) and data["wall_time_s"] >= 0.0
    for name in METRICS:
        stat = data[name]
        assert isinstance(stat, dict) and set(stat) == {"mean", "std", "median"}, (name, stat)
        for key, value in stat.items():
            assert value is None or (isinstance(value, float) and math.isfinite(value)), (name, key, value)
        assert (stat["mean"] is None) == (stat["std"] is None) == (stat["median"] is None), (name, stat)
    return data


def _check_episodes(header: list[str], cols: dict[str, np.ndarray], episodes: int) -> dict[str, np.ndarray]:
    assert header == CSV_COLUMNS
    assert len(cols["episode"]) == episodes
    np.testing.assert_array_equal(cols["episode"], np.arange(episodes))
    assert set(np.unique(cols["success"])) <= {0.0, 1.0}
    assert np.all(cols["length"] > 0)
    return cols


def check_png(path: Path) -> None:
    assert path.is_file(), path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path


def load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


# --------------------------------------------------------------------------- command line runs


@pytest.fixture(scope="module", params=["p2p", "lama", pytest.param("p2p-subprocess", marks=pytest.mark.slow)])
def cli_run(request, tmp_path_factory, run_cli):
    name = request.param.removesuffix("-subprocess")
    out = tmp_path_factory.mktemp(f"cli_{request.param}")
    proc = run_cli(f"controller={name}", "episodes=4", "level.horizon=4", "level.containment_time=1",
                   f"hydra.run.dir={out}", "progress=false", "video=false", subprocess=request.param != name)
    return name, out, proc


def test_cli_run_writes_metrics_csv_and_plots(cli_run, check_metrics_json, check_episodes_csv, read_json):
    name, out, proc = cli_run
    assert proc.returncode == 0, f"evaluate.py controller={name} failed:\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr
    data = check_metrics_json(out / "metrics.json", 4)
    cols = check_episodes_csv(out / "episodes.csv", 4)
    assert data["success_rate"] == pytest.approx(cols["success"].mean())
    # a 4 s horizon with the validation dt: every episode is 4 s long unless it terminated
    assert np.all(cols["length"] <= 4.0 + 1e-9)
    check_png(out / "boxplots.png")
    check_png(out / "trajectory.png")
    assert not (out / "episode.gif").exists()  # video=false
    assert not (out / "trajectories.npz").exists()  # save_trajectories defaults to false
    info = read_json(out / "run_info.json")
    assert info["config"]["controller"]["name"] == name
    assert info["seed"] == 0


def test_video_writes_gif(tmp_path, run_job):
    from PIL import Image

    out = run_job(tmp_path / "video", "controller=p2p", "env=training", "episodes=2", "level.horizon=2",
                  "level.containment_time=1", "progress=false", "video=true", "plots=false")
    gif = out / "episode.gif"
    assert gif.is_file()
    assert gif.read_bytes()[:4] == b"GIF8"
    with Image.open(gif) as im:
        assert im.n_frames > 1


@pytest.fixture(scope="module")
def compare_run(tmp_path_factory, run_cli):
    out = tmp_path_factory.mktemp("compare")
    proc = run_cli("compare=[p2p,lama,ppo]", *QUICK_DRIVING, "episodes=6", "save_trajectories=true",
                   f"hydra.run.dir={out}", "progress=false", "video=false")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_compare_writes_comparison_and_per_controller_results(compare_run, read_json, check_metrics_json,
                                                              check_episodes_csv):
    out = compare_run
    comp = read_json(out / "comparison.json")
    assert comp["controllers"] == ["p2p", "lama", "ppo"]
    assert comp["episodes"] == 6 and comp["seed"] == 0
    assert set(comp["mann_whitney_p"]) == {"p2p_vs_lama", "p2p_vs_ppo", "lama_vs_ppo"}  # every pair
    p_values = comp["mann_whitney_p"]["p2p_vs_lama"]
    assert set(p_values) == set(METRICS)
    for metric, p in p_values.items():
        assert p is None or (isinstance(p, float) and 0.0 <= p <= 1.0), (metric, p)
    # N = 1: the cooperation index is undefined, so is its test
    assert p_values["cooperation_gathering"] is None and p_values["cooperation_final"] is None
    # both controllers succeed in this scenario, with varying final path lengths: a real test
    assert p_values["path_length_final"] is not None
    for name in ("p2p", "lama", "ppo"):
        sub = out / name
        data = check_metrics_json(sub / "metrics.json", 6)
        check_episodes_csv(sub / "episodes.csv", 6)
        check_png(sub / "boxplots.png")
        check_png(sub / "trajectory.png")
        assert (sub / "trajectories.npz").is_file()
        summary = dict(comp["summaries"][name])
        summary.pop("wall_time_s")
        data.pop("wall_time_s")
        assert summary == data
    check_png(out / "comparison.png")
    assert not (out / "metrics.json").exists()


@pytest.mark.parametrize("a, b", [("p2p", "lama"), ("lama", "ppo")])  # the first pair and one without the first
def test_compare_p_values_match_scipy(compare_run, read_json, columns, a: str, b: str):
    from scipy.stats import mannwhitneyu

    comp = read_json(compare_run / "comparison.json")["mann_whitney_p"][f"{a}_vs_{b}"]
    _, x = columns(compare_run / a / "episodes.csv")
    _, y = columns(compare_run / b / "episodes.csv")
    x = x["path_length_final"][x["success"] == 1]
    y = y["path_length_final"][y["success"] == 1]
    expected = mannwhitneyu(x, y, alternative="two-sided").pvalue
    assert comp["path_length_final"] == pytest.approx(expected, abs=0.05)  # csv rounds to 6 digits


def test_same_initial_conditions_for_every_controller(compare_run):
    p2p = load_npz(compare_run / "p2p" / "trajectories.npz")
    lama = load_npz(compare_run / "lama" / "trajectories.npz")
    for key in ("herders", "targets", "goal_center"):
        np.testing.assert_array_equal(p2p[key][:, 0], lama[key][:, 0])
    herders0, targets0 = episode_initial_conditions(0, torch.arange(6), 1, 1, 25.0)
    np.testing.assert_allclose(p2p["herders"][:, 0], herders0.numpy(), atol=1e-6)
    np.testing.assert_allclose(p2p["targets"][:, 0], targets0.numpy(), atol=1e-6)
    # the controllers really are different: after step 0 the herders move differently
    assert not np.array_equal(p2p["herders"][:, 1:3], lama["herders"][:, 1:3])


# --------------------------------------------------------------------------- in-process runs


@pytest.fixture(scope="module")
def driving_runs(tmp_path_factory, run_job):
    """The quick driving scenario: seed 0 twice, seed 1 once, and seed 0 in batches of 2."""
    base = tmp_path_factory.mktemp("driving")
    common = [*QUICK_DRIVING, "controller=p2p", "episodes=8", "save_trajectories=true", *QUIET]
    return {
        "a": run_job(base / "a", *common, "seed=0"),
        "b": run_job(base / "b", *common, "seed=0"),
        "seed1": run_job(base / "seed1", *common, "seed=1"),
        "batch2": run_job(base / "batch2", *common, "seed=0", "batch_size=2"),
    }


def test_same_seed_is_deterministic(driving_runs, read_json):
    a, b = driving_runs["a"], driving_runs["b"]
    ma, mb = read_json(a / "metrics.json"), read_json(b / "metrics.json")
    ma.pop("wall_time_s"), mb.pop("wall_time_s")
    assert ma == mb
    assert (a / "episodes.csv").read_text() == (b / "episodes.csv").read_text()
    ta, tb = load_npz(a / "trajectories.npz"), load_npz(b / "trajectories.npz")
    assert set(ta) == set(tb)
    for key in ta:
        np.testing.assert_array_equal(ta[key], tb[key], err_msg=key)


def test_different_seed_gives_different_episodes(driving_runs):
    t0 = load_npz(driving_runs["a"] / "trajectories.npz")
    t1 = load_npz(driving_runs["seed1"] / "trajectories.npz")
    assert not np.allclose(t0["herders"][:, 0], t1["herders"][:, 0])
    assert not np.allclose(t0["targets"][:, 0], t1["targets"][:, 0])
    assert (driving_runs["a"] / "episodes.csv").read_text() != (driving_runs["seed1"] / "episodes.csv").read_text()


def test_initial_conditions_do_not_depend_on_batch_size(driving_runs, check_metrics_json, check_episodes_csv):
    full = load_npz(driving_runs["a"] / "trajectories.npz")
    batched = load_npz(driving_runs["batch2"] / "trajectories.npz")
    for key in ("herders", "targets", "goal_center"):
        assert full[key].shape[0] == batched[key].shape[0] == 8
        np.testing.assert_array_equal(full[key][:, 0], batched[key][:, 0], err_msg=key)
    assert batched["lengths"].shape == (8,)
    check_metrics_json(driving_runs["batch2"] / "metrics.json", 8)
    check_episodes_csv(driving_runs["batch2"] / "episodes.csv", 8)


def test_initial_conditions_do_not_depend_on_batch_size_selection(tmp_path, run_job):
    """Same check with N = 2 herders and M = 5 targets, and against the documented sampler."""
    common = ["level=selection", "env=training", "level.horizon=1", "episodes=5", "save_trajectories=true", *QUIET]
    full = load_npz(run_job(tmp_path / "full", *common, "seed=3") / "trajectories.npz")
    batched = load_npz(run_job(tmp_path / "b2", *common, "seed=3", "batch_size=2") / "trajectories.npz")
    for key in ("herders", "targets"):
        np.testing.assert_array_equal(full[key][:, 0], batched[key][:, 0], err_msg=key)
    herders0, targets0 = episode_initial_conditions(3, torch.arange(5), 2, 5, 25.0)
    np.testing.assert_allclose(full["herders"][:, 0], herders0.numpy(), atol=1e-6)
    np.testing.assert_allclose(full["targets"][:, 0], targets0.numpy(), atol=1e-6)
    assert full["herders"].shape == (5, 21, 2, 2)
    assert full["targets"].shape == (5, 21, 5, 2)
    assert full["selected"].shape == (5, 20, 2)


# --------------------------------------------------------------------------- independent recomputation


def _recompute_episode(herders, targets, centers, length, radius, chi_star, c_steps, h_steps):
    """Plain-numpy metrics of one episode from its positions (states 0..length)."""
    L = int(length)
    tg = targets[: L + 1].astype(np.float64)
    cg = centers[: L + 1].astype(np.float64)
    chi = (np.linalg.norm(tg - cg[:, None, :], axis=-1) <= radius).mean(axis=-1)
    inside = chi >= chi_star
    k_g = next((k for k in range(L + 1) if inside[k]), None)
    k_s = None
    for k in range(L + 1):
        t_f = min(k + c_steps, h_steps)
        if t_f <= L and inside[k: t_f + 1].all():
            k_s = k
            break
    h = herders[: L + 1].astype(np.float64)
    steps = np.linalg.norm(h[1:] - h[:-1], axis=-1).mean(axis=-1)  # mean over herders
    dist = np.concatenate([[0.0], np.cumsum(steps)])
    return {"inside": inside, "k_g": k_g, "k_s": k_s, "d_final": dist[L],
            "d_gather": dist[k_g] if k_g is not None else math.nan}


def _expected_length(inside_full: np.ndarray, c_steps: int, h_steps: int) -> int:
    """Termination rule: the first step at which the last ``c_steps + 1`` states were all inside."""
    for k in range(c_steps, min(len(inside_full), h_steps + 1)):
        if inside_full[k - c_steps: k + 1].all():
            return k
    return h_steps


def test_recompute_metrics_from_trajectories(driving_runs, compose, columns, read_json):
    out = driving_runs["a"]
    traj = load_npz(out / "trajectories.npz")
    _, csv_cols = columns(out / "episodes.csv")
    cfg = compose(*QUICK_DRIVING)
    dt = float(traj["dt"])
    assert dt == pytest.approx(0.05)
    radius, chi_star = float(cfg.env.goal.radius), float(cfg.level.chi_star)
    h_steps = round(cfg.level.horizon / dt)
    c_steps = round(cfg.level.containment_time / dt)
    e, k1 = traj["herders"].shape[:2]
    assert traj["herders"].shape == (e, k1, 1, 2)
    assert traj["targets"].shape == (e, k1, 1, 2)
    assert traj["goal_center"].shape == (e, k1, 2)
    assert traj["selected"].shape == (e, k1 - 1, 1)
    assert traj["lengths"].shape == (e,) and e == 8
    assert k1 - 1 <= h_steps

    success, lengths = [], []
    for i in range(e):
        L = int(traj["lengths"][i])
        assert 1 <= L <= h_steps
        lengths.append(L)
        r = _recompute_episode(traj["herders"][i], traj["targets"][i], traj["goal_center"][i], L,
                               radius, chi_star, c_steps, h_steps)
        # the recorded length follows the termination rule applied to chi
        chi_all = (np.linalg.norm(traj["targets"][i, : L + 1].astype(np.float64)
                                  - traj["goal_center"][i, : L + 1, None].astype(np.float64), axis=-1)
                   <= radius).mean(axis=-1) >= chi_star
        assert L == _expected_length(chi_all, c_steps, h_steps), i
        assert csv_cols["length"][i] == pytest.approx(L * dt, abs=1e-4)
        ok = r["k_s"] is not None
        success.append(ok)
        assert csv_cols["success"][i] == float(ok), i
        if r["k_g"] is None:
            assert math.isnan(csv_cols["gathering_time"][i]), i
            assert math.isnan(csv_cols["path_length_gathering"][i]), i
        else:
            assert csv_cols["gathering_time"][i] == pytest.approx(r["k_g"] * dt, abs=1e-4), i
            assert csv_cols["path_length_gathering"][i] == pytest.approx(r["d_gather"], rel=1e-4, abs=1e-4), i
        if ok:
            assert csv_cols["settling_time"][i] == pytest.approx(r["k_s"] * dt, abs=1e-4), i
            # a terminated episode settled containment_time before it ended
            if L < h_steps:
                assert r["k_s"] == L - c_steps, i
        else:
            assert math.isnan(csv_cols["settling_time"][i]), i
        assert csv_cols["path_length_final"][i] == pytest.approx(r["d_final"], rel=1e-4, abs=1e-4), i
        assert math.isnan(csv_cols["cooperation_gathering"][i]) and math.isnan(csv_cols["cooperation_final"][i])

    success = np.array(success)
    # the scenario is meant to exercise both outcomes and early termination
    assert success.any(), "no episode succeeded: the recomputation would check nothing"
    assert min(lengths) < h_steps, "no episode terminated early"

    # metrics.json summarises the successful episodes of episodes.csv
    m = read_json(out / "metrics.json")
    assert m["success_rate"] == pytest.approx(success.mean())
    for name in METRICS:
        v = csv_cols[name][success]
        v = v[~np.isnan(v)]
        if len(v) == 0:
            assert m[name] == {"mean": None, "std": None, "median": None}, name
            continue
        assert m[name]["mean"] == pytest.approx(v.mean(), rel=1e-4, abs=1e-4), name
        assert m[name]["median"] == pytest.approx(np.median(v), rel=1e-4, abs=1e-4), name
        assert m[name]["std"] == pytest.approx(v.std(), rel=1e-4, abs=1e-4), name


def test_recompute_cooperation_and_path_length_with_two_herders(tmp_path, run_job, columns):
    out = run_job(tmp_path / "coop", "level=selection", "env=training", "level.horizon=2", "controller=p2p",
                  "episodes=4", "save_trajectories=true", *QUIET)
    traj = load_npz(out / "trajectories.npz")
    _, cols = columns(out / "episodes.csv")
    n = traj["herders"].shape[2]
    assert n == 2
    for i in range(4):
        L = int(traj["lengths"][i])
        sel = traj["selected"][i, :L]
        assert sel.min() >= -1 and sel.max() < 5
        coop = np.array([max(len({int(s) for s in row if s >= 0}) - 1, 0) / (n - 1) for row in sel])
        assert cols["cooperation_final"][i] == pytest.approx(coop.mean(), abs=1e-4), i
        h = traj["herders"][i, : L + 1].astype(np.float64)
        d = np.linalg.norm(h[1:] - h[:-1], axis=-1).mean(axis=-1).sum()
        assert cols["path_length_final"][i] == pytest.approx(d, rel=1e-4, abs=1e-4), i


# --------------------------------------------------------------------------- Python API


def test_evaluate_controller_api(compose):
    cfg = compose("level.horizon=1", "env=training", "level.containment_time=0.5")
    scenario = build_scenario(cfg.level, cfg.env)
    res = evaluate_controller(make_controller("p2p", scenario), scenario, episodes=6, seed=0, batch_size=4,
                              progress=False)
    for key in ("success", "length", *METRICS):
        assert key in res.per_episode, key
        assert isinstance(res.per_episode[key], torch.Tensor)
        assert res.per_episode[key].shape == (6,), key
    assert res.per_episode["success"].dtype == torch.bool
    assert 0.0 <= res.summary["success_rate"] <= 1.0
    assert res.summary["episodes"] == 6
    assert res.wall_time_s >= 0
    assert torch.all(res.per_episode["length"] <= 1.0 + 1e-6)
    for name in METRICS:
        stat = res.summary[name]
        assert set(stat) == {"mean", "std", "median"}
        assert all(v is None or math.isfinite(v) for v in stat.values())
    assert res.trajectories is None  # not asked for
    assert set(res.example) >= {"herders", "targets", "centers", "selected", "dt"}


def test_evaluate_controller_initial_conditions_across_batch_sizes(compose):
    cfg = compose("level.horizon=0.5", "env=training")
    scenario = build_scenario(cfg.level, cfg.env)
    kw = dict(episodes=5, seed=2, progress=False, save_trajectories=True)
    a = evaluate_controller(make_controller("lama", scenario), scenario, batch_size=None, **kw)
    b = evaluate_controller(make_controller("lama", scenario), scenario, batch_size=3, **kw)
    np.testing.assert_array_equal(a.trajectories["herders"][:, 0], b.trajectories["herders"][:, 0])
    np.testing.assert_array_equal(a.trajectories["targets"][:, 0], b.trajectories["targets"][:, 0])


def test_evaluate_controller_rejects_bad_counts(compose):
    scenario = build_scenario(*(lambda c: (c.level, c.env))(compose("level.horizon=0.5", "env=training")))
    ctrl = make_controller("p2p", scenario)
    with pytest.raises(ValueError):
        evaluate_controller(ctrl, scenario, episodes=0, progress=False)
    with pytest.raises(ValueError):
        evaluate_controller(ctrl, scenario, episodes=2, batch_size=0, progress=False)


# --------------------------------------------------------------------------- infinite config values


@pytest.mark.parametrize("overrides", [
    ["controller=lama"],  # LamaParams.sensing_radius defaults to inf
    ["controller=p2p", "env.physics.force_cap=inf"],  # ".inf" on the command line, documented in PhysicsParams
], ids=["lama_sensing_radius_inf", "force_cap_inf"])
def test_infinite_config_values_do_not_break_the_run(tmp_path, overrides, run_job, check_metrics_json,
                                                      check_episodes_csv, read_json):
    """``.inf`` is a documented value; the run must still write its results (and a strict-JSON run_info)."""
    out = tmp_path / "run"
    run_job(out, *overrides, "env=training", "episodes=2", "level.horizon=0.5", *QUIET)
    check_metrics_json(out / "metrics.json", 2)
    check_episodes_csv(out / "episodes.csv", 2)
    info = read_json(out / "run_info.json")
    assert info["config"]["controller"]["name"] == overrides[0].split("=")[1]


def test_recompute_jumps_from_trajectories(tmp_path, run_job, columns, read_json):
    """A jump is a herder step longer than sqrt(2) v_H dt (its bounded control's reach): count them
    from the saved positions and compare with episodes.csv and metrics.json. The learned herders
    of seed 4, without the shipped hierarchy's herder separation, make some (herder-herder contacts
    within r_c, pushed by the capped repulsion)."""
    out = run_job(tmp_path / "jumps", "level=selection", "controller=mappo", "controller.herder_separation=0",
                  "level.horizon=20", "episodes=8", "seed=4", "save_trajectories=true", *QUIET)
    traj = load_npz(out / "trajectories.npz")
    _, cols = columns(out / "episodes.csv")
    dt, v_h = float(traj["dt"]), 12.0
    expected = []
    for i in range(8):
        L = int(traj["lengths"][i])
        h = traj["herders"][i, : L + 1].astype(np.float64)
        step = np.linalg.norm(h[1:] - h[:-1], axis=-1)  # [L, N]
        expected.append(int((step > math.sqrt(2) * v_h * dt * (1 + 1e-3)).sum()))
    assert list(cols["jumps"].astype(int)) == expected
    assert sum(expected) > 0, "no jump in these episodes: the check would compare zeros"
    m = read_json(out / "metrics.json")["jumps"]
    assert m == {"total": sum(expected), "per_episode_mean": pytest.approx(sum(expected) / 8),
                 "episodes_with_jumps": sum(x > 0 for x in expected)}


def test_diagnostics_recomputed_from_trajectories(tmp_path, run_job, columns, read_json, read_csv):
    """``diagnostics=true`` adds, per episode, the jumps split by what the herder had within r_c
    before the step (another herder, and of those one that pursued the same target; else a target;
    else neither) and the number of times a target left the goal disk. Recompute all four from the saved positions with plain numpy; the other
    columns must be those of the same run without diagnostics. The shipped hierarchy runs without
    its herder separation, so that its herders meet."""
    common = ("level=selection", "controller=mappo", "controller.herder_separation=0", "level.horizon=12",
              "episodes=8", "seed=4", *QUIET)
    out = run_job(tmp_path / "diag", *common, "save_trajectories=true", "diagnostics=true")
    plain = run_job(tmp_path / "plain", *common)
    traj = load_npz(out / "trajectories.npz")
    header, cols = columns(out / "episodes.csv")
    dt, v_h, r_c, rho_g = float(traj["dt"]), 12.0, 0.1, 5.0
    names = ("jumps_herder_contact", "jumps_same_target", "jumps_target_contact", "jumps_no_contact", "target_exits")
    expected = {k: [] for k in names}
    for i in range(8):
        L = int(traj["lengths"][i])
        h = traj["herders"][i, : L + 1].astype(np.float64)  # [L+1, N, 2]
        t = traj["targets"][i, : L + 1].astype(np.float64)  # [L+1, M, 2]
        c = traj["goal_center"][i, : L + 1].astype(np.float64)  # [L+1, 2]
        sel = traj["selected"][i, :L]  # [L, N]: the choice each step's control followed
        jumped = np.linalg.norm(h[1:] - h[:-1], axis=-1) > math.sqrt(2) * v_h * dt * (1 + 1e-3)  # [L, N]
        counts = [0, 0, 0, 0]
        for k, j in zip(*np.nonzero(jumped)):
            near = [o for o in range(h.shape[1]) if o != j and np.linalg.norm(h[k, o] - h[k, j]) <= r_c]
            if near:
                counts[0] += 1
                counts[1] += any(sel[k, o] == sel[k, j] >= 0 for o in near)
            elif (np.linalg.norm(t[k] - h[k, j], axis=-1) <= r_c).any():
                counts[2] += 1
            else:
                counts[3] += 1
        inside = np.linalg.norm(t - c[:, None], axis=-1) <= rho_g  # [L+1, M]
        for key, v in zip(names, (*counts, int((inside[:-1] & ~inside[1:]).sum()))):
            expected[key].append(v)
    for key, values in expected.items():
        assert list(cols[key].astype(int)) == values, key
    assert sum(expected["jumps_herder_contact"]) > 0, "no herder-herder jump: the split would compare zeros"
    assert sum(expected["target_exits"]) > 0, "no target left the goal: the count would compare zeros"
    assert expected["jumps_no_contact"] == [0] * 8  # only the short-range term moves a herder past its bound
    assert list(cols["jumps"].astype(int)) == [sum(x) for x in zip(*(expected[k] for k in (
        "jumps_herder_contact", "jumps_target_contact", "jumps_no_contact")))]
    d = read_json(out / "metrics.json")["diagnostics"]
    assert {k: d[k] for k in expected} == {k: pytest.approx(sum(v) / 8) for k, v in expected.items()}
    # diagnostics only add columns (the flings are checked under no bound, below)
    plain_rows, diag_rows = read_csv(plain / "episodes.csv"), read_csv(out / "episodes.csv")
    flings = ["flings_target_contact", "flings_no_target_contact"]
    assert [k for k in header if k not in plain_rows[0]] == list(expected) + flings
    assert [{k: r[k] for k in plain_rows[0]} for r in diag_rows] == plain_rows


def test_target_flings_recomputed_from_trajectories_under_no_bound(tmp_path, run_job, columns, read_json):
    """``diagnostics=true`` counts flings: steps that changed a target's velocity by more than a
    herder's top speed (the jump threshold over dt), split by whether another target was within r_c
    before the step. Explicit Euler moves a target by its previous velocity, so
    ``v_k = (T_{k+1} - T_k) / dt`` recovers every velocity but the last from the saved positions;
    recompute the counts with plain numpy from those, with a band of 0.5 m/s for float32 positions.
    20 episodes of 10 s in one worker, so the batch shrinks under the counts. Under the default bound no
    step gives such a kick; with none (``env.physics.force_cap=inf``) two targets that meet get one."""
    from shepherd.metrics import jump_threshold
    from shepherd.physics.dynamics import PhysicsParams

    p = PhysicsParams()
    limit = jump_threshold(p) / p.dt  # m/s
    names = ("flings_target_contact", "flings_no_target_contact")
    episodes = 20
    common = ("level=selection", "controller=mappo", "level.horizon=10", f"episodes={episodes}", "workers=1",
              "seed=11", *QUIET)
    bounded = run_job(tmp_path / "bounded", *common, "diagnostics=true")
    _, cols = columns(bounded / "episodes.csv")
    assert sum(int(cols[k].astype(int).sum()) for k in names) == 0, "a bounded contact gave a fling"
    out = run_job(tmp_path / "diag", *common, "env.physics.force_cap=inf", "save_trajectories=true",
                  "diagnostics=true")
    traj = load_npz(out / "trajectories.npz")
    _, cols = columns(out / "episodes.csv")
    sure, maybe = np.zeros((2, episodes), dtype=int), np.zeros((2, episodes), dtype=int)
    for i in range(episodes):
        L = int(traj["lengths"][i])
        t = traj["targets"][i, : L + 1].astype(np.float64)  # [L+1, M, 2]
        v = (t[1:] - t[:-1]) / p.dt  # [L, M, 2]: v_k for k < L
        kick = np.linalg.norm(v[1:] - v[:-1], axis=-1)  # [L-1, M]: the step k -> k+1
        for band, into in ((0.5, sure), (-0.5, maybe)):
            for k, j in zip(*np.nonzero(kick > limit + band)):
                near = (np.linalg.norm(np.delete(t[k], j, axis=0) - t[k, j], axis=-1) <= p.r_c).any()
                into[0 if near else 1, i] += 1
    got = np.array([cols[k].astype(int) for k in names])  # [2, episodes]
    m = traj["targets"].shape[2]
    # the last step's kick is in no saved position: up to M more per episode, from that step only
    assert (got >= sure).all() and (got.sum(axis=0) <= maybe.sum(axis=0) + m).all(), (got, sure, maybe)
    assert (got - maybe).clip(min=0).sum() <= 2, (got, maybe)
    # a kick at a target contact is far above the threshold (a pair within r_c), so none is borderline
    assert (maybe[0] == sure[0]).all() and (got[0] - sure[0]).sum() <= 2, (got[0], sure[0], maybe[0])
    assert sure[0].sum() >= 10, "few target-target flings: the count would compare zeros"
    d = read_json(out / "metrics.json")["diagnostics"]
    assert {k: d[k] for k in names} == {k: pytest.approx(float(g.mean())) for k, g in zip(names, got)}


def test_a_diagnostics_table_written_before_the_flings_reads_back(tmp_path, run_job):
    """An ``episodes.csv`` of ``diagnostics=true`` without the fling columns (written before they
    existed) reads back and prints: its diagnostics are the columns it has, with no fling row."""
    import csv

    from shepherd.experiment.report import format_table, read_episode_table

    out = run_job(tmp_path / "diag", "level=selection", "controller=p2p", "level.horizon=5", "episodes=4",
                  "diagnostics=true", *QUIET)
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    old = tmp_path / "old" / "episodes.csv"
    old.parent.mkdir()
    keep = [k for k in rows[0] if not k.startswith("flings_")]
    with open(old, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keep, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    result = read_episode_table(old)
    assert set(result.summary["diagnostics"]) == {"jumps_herder_contact", "jumps_same_target", "jumps_target_contact",
                                                  "jumps_no_contact", "target_exits"}
    table = format_table([result])
    assert "target exits" in table and "flings" not in table
    assert "flings: target / other" in format_table([read_episode_table(out)])


def test_flings_by_kind_on_a_hand_made_step():
    """``_flings`` on one step (a kick of more than 17 m/s, a herder's top speed at the defaults):
    targets 0 and 1 are 0.05 m apart and each kicked by 49 m/s (two with a target contact);
    target 2 kicked by 29 m/s and target 3 by 18 m/s, each far from every other target (two
    without); target 4 already at 40 m/s changed by 5 m/s only, target 5 (0.09 m from target 4) by
    15 m/s: neither counts. The contact is read at the state before the step."""
    from shepherd.experiment.evaluation import _flings

    targets = torch.tensor([[[0.0, 0.0], [0.05, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0], [30.09, 0.0]]])
    before = torch.tensor([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [40.0, 0.0], [1.0, 0.0]]])
    after = torch.tensor([[[50.0, 0.0], [-50.0, 0.0], [0.0, 30.0], [19.0, 0.0], [45.0, 0.0], [16.0, 0.0]]])
    assert _flings(targets, before, after, 0.1, 17.0).tolist() == [[2, 2]]
    # at r_c = 0.04 m targets 0 and 1 are no longer in contact
    assert _flings(targets, before, after, 0.04, 17.0).tolist() == [[0, 4]]
    # no change, no kick, however fast the targets fly
    assert _flings(targets, after, after, 0.1, 17.0).tolist() == [[0, 0]]


def test_contacts_by_kind_on_a_hand_made_state():
    """``_contacts`` on one state: herders 0 and 1 are 0.05 m apart chasing different targets,
    herders 2 and 3 are 0.09 m apart chasing the same one,
    herder 4 is 0.08 m from a target and far from every herder, herder 5 has no choice (-1) and
    is alone."""
    from shepherd.experiment.evaluation import _contacts

    herders = torch.tensor([[[0.0, 0.0], [0.05, 0.0], [10.0, 0.0], [10.0, 0.09], [20.0, 0.0], [30.0, 0.0]]])
    targets = torch.tensor([[[20.0, 0.08], [-5.0, -5.0]]])
    selected = torch.tensor([[0, 1, 1, 1, 0, -1]])
    near_herder, same_target, near_target = _contacts(herders, targets, 0.1, selected)
    assert near_herder.tolist() == [[True, True, True, True, False, False]]
    assert same_target.tolist() == [[False, False, True, True, False, False]]
    assert near_target.tolist() == [[False, False, False, False, True, False]]
    _, same_none, _ = _contacts(herders, targets, 0.1, None)
    assert not same_none.any()
