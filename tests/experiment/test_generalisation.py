"""The paper's generalisation experiments through evaluate.py: env=robust and level=tracking."""

from __future__ import annotations

import numpy as np
import pytest

from shepherd.config import ConfigError
from shepherd.experiment.evaluate_job import run

QUIET = ["video=false", "plots=false", "progress=false"]


def test_robust_draws_are_the_same_for_every_batch_size_and_controller(compose, tmp_path, read_csv, read_json):
    base = ["env=robust", "compare=[p2p,lama]", "episodes=5", "level.horizon=3", *QUIET]
    run(compose("evaluate", base), tmp_path / "all")
    run(compose("evaluate", [*base, "batch_size=2"]), tmp_path / "pairs")
    cols = ("sigma", "zeta", "beta")
    rows = {d: {c: [r[k] for r in read_csv(tmp_path / d / c / "episodes.csv") for k in cols]
                for c in ("p2p", "lama")} for d in ("all", "pairs")}
    assert rows["all"]["p2p"] == rows["all"]["lama"] == rows["pairs"]["p2p"]
    assert len(set(rows["all"]["p2p"][::3])) == 5  # every episode has its own sigma
    meta = read_json(tmp_path / "all" / "p2p" / "metrics.json")["perturbation"]
    assert meta["scale"] == 0.2 and meta["floored_draws"] == 0


def test_nominal_runs_have_no_perturbation_columns(compose, tmp_path, read_csv):
    run(compose("evaluate", ["controller=p2p", "baseline=null", "episodes=2", "level.horizon=2", *QUIET]), tmp_path)
    assert "sigma" not in read_csv(tmp_path / "episodes.csv")[0]


def test_tracking_level_runs_to_its_horizon_and_reports_tracking_metrics(compose, tmp_path, read_csv, read_json):
    cfg = compose("evaluate", ["level=tracking", "env.goal.corner=3", "env.goal.speed=0.6", "level.horizon=25",
                               "episodes=3",
                               "controller=p2p", "baseline=null", "video=false", "progress=false"])
    assert cfg.env.goal.trajectory == "tracking" and not cfg.level.terminate_on_containment
    (res,) = run(cfg, tmp_path)
    rows = read_csv(tmp_path / "episodes.csv")
    assert {float(r["length"]) for r in rows} == {25.0}  # no early stop at containment
    assert {"chi_after_gathering", "centroid_within_fraction", "tracked"} <= set(rows[0])
    tracking = read_json(tmp_path / "metrics.json")["tracking"]
    assert tracking["gathered_rate"] > 0 and 0.0 < tracking["chi_after_gathering"]["mean"] <= 1.0
    assert (tmp_path / "tracking.png").stat().st_size > 10_000


@pytest.mark.parametrize("overrides, key", [
    (["level=tracking", "env.goal.corner=16"], "env.goal.corner"),
    (["level=tracking", "level.horizon=100"], "level.horizon"),
    (["level=tracking", "env.goal.speed=0"], "env.goal.speed"),
    (["env=robust", "env.perturbation.scale=-0.1"], "env.perturbation.scale"),
    (["env=robust", "env.perturbation.floor=0"], "env.perturbation.floor"),
    (["env=robust", "env.perturbation.params=[sigma,alpha]"], "env.perturbation.params"),
])
def test_bad_generalisation_settings_name_the_key(compose, tmp_path, overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run(compose("evaluate", [*overrides, "episodes=1", *QUIET]), tmp_path)


def test_scaling_level_runs_the_two_by_five_hierarchy_at_five_by_fifty(compose, tmp_path, read_csv, read_json):
    cfg = compose("evaluate", ["level=scaling", "episodes=2", "level.horizon=2", "video=false", "progress=false"])
    assert (cfg.level.n_herders, cfg.level.n_targets, cfg.level.sensed_targets) == (5, 50, 5)
    results = run(cfg, tmp_path)
    assert [r.name for r in results] == ["mappo", "p2p"]
    scaling = read_json(tmp_path / "mappo" / "metrics.json")["scaling"]
    assert set(scaling) == {"chi_reached_one_rate", "criterion_rate", "chi_after_first_minute"}
    assert "chi_after_first_minute" in read_csv(tmp_path / "p2p" / "episodes.csv")[0]
    assert (tmp_path / "mappo" / "scaling.png").exists()
    # chi once a second per episode (2 s horizon: t = 0, 1, 2), and one figure of both controllers
    chi = np.load(tmp_path / "p2p" / "chi_t.npz")
    assert chi["t"].tolist() == [0.0, 1.0, 2.0] and chi["chi"].shape == (2, 3)
    assert ((0 <= chi["chi"]) & (chi["chi"] <= 1)).all()
    assert (tmp_path / "chi_t.png").exists()


def test_scaling_presets_compose(compose):
    cfg = compose("evaluate", ["level=scaling_10x100"])
    assert (cfg.level.n_herders, cfg.level.n_targets, cfg.env.start_radius, cfg.env.goal.radius) == (10, 100, 35.36,
                                                                                                    14.14)


@pytest.mark.parametrize("overrides, key", [
    (["level=scaling", "level.n_targets=4"], "level.n_targets"),
    (["level=scaling", "level.n_herders=1"], "level.n_herders"),
])
def test_bad_scaling_settings_name_the_key(compose, tmp_path, overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run(compose("evaluate", [*overrides, "episodes=1", *QUIET]), tmp_path)


def test_robust_draws_are_saved_with_the_trajectories(compose, tmp_path, read_csv):
    import numpy as np

    run(compose("evaluate", ["env=robust", "controller=p2p", "baseline=null", "episodes=3", "level.horizon=1",
                             "save_trajectories=true", *QUIET]), tmp_path)
    saved = np.load(tmp_path / "trajectories.npz")
    rows = read_csv(tmp_path / "episodes.csv")
    for k in ("sigma", "zeta", "beta"):
        assert saved[k].shape == (3,)
        assert [f"{v:.6g}" for v in saved[k].astype(float)] == [r[k] for r in rows]
