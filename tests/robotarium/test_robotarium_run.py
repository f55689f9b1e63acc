"""Short runs of the transfer in the real Robotarium simulator (``rps``, installed by CI's
``.[test,robotarium]``) and the command line ``python -m shepherd.robotarium``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shepherd.robotarium.__main__ import main
from shepherd.robotarium.setup import PRESETS, start_layout, with_overrides
from shepherd.robotarium.transfer import run_transfer

SHORT = with_overrides(PRESETS["paper"], horizon=10.0)  # 303 simulator steps


@pytest.fixture(scope="module")
def short_run():
    return run_transfer(SHORT, seed=0)


def test_a_short_run_moves_the_robots_within_the_gritsbot_limits(short_run):
    s, m = short_run.series, short_run.metrics
    steps = round(10.0 / 0.033)
    assert m["steps"] == steps and s["poses"].shape == (steps + 1, 3, 7)
    poses = s["poses"].astype(np.float64)
    np.testing.assert_allclose(poses[0], start_layout(SHORT, 0), atol=1e-6)  # it started where the layout says
    path = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1).sum(axis=0)  # [7] metres driven
    assert (path[:2] > 1.0).all(), path  # the herders drove (0.2 m/s at most: 2 m in 10 s)
    assert (path[2:] > 1e-3).all(), path  # every target was pushed
    # the certified commands respect the simulator's limits
    lim = m["limits"]
    cmd = s["commands"].astype(np.float64)
    assert np.abs(cmd[:, 0]).max() <= lim["linear"]
    assert np.abs(cmd[:, 1]).max() <= lim["angular"]
    assert m["max_wheel_velocity"] <= lim["wheel"]
    # ... and the robots' motion is what those commands give (v along the heading, at most 0.2 m/s)
    speed = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) / 0.033
    assert speed.max() <= lim["linear"] + 1e-5
    # no boundary, collision or actuator error, by the simulator's count and ours
    assert m["simulator_violations"] == {"boundary": 0, "collision": 0, "actuator": 0}
    assert m["violations"] == m["simulator_violations"]
    assert "No errors in your simulation!" in short_run.simulator_report
    assert m["min_robot_distance"] > 0.11
    assert set(np.unique(s["selected"])) <= set(range(5))


def test_the_hierarchy_chooses_and_drives_in_the_policy_frame(short_run):
    """The herders' commands point where the hierarchy's velocities (scaled back) point, up to the
    barrier: at the first step, far from every robot, the certificate leaves them be."""
    from shepherd.robotarium.transfer import PolicyFrameController

    policy = PolicyFrameController(SHORT)
    x = start_layout(SHORT, 0)
    u, sel = policy(x[:2, :2].T, x[:2, 2:].T, np.zeros((5, 2)))  # the targets start at rest, as in the run
    assert u.shape == (2, 2) and sel.shape == (2,)
    np.testing.assert_array_equal(sel, short_run.series["selected"][0])
    nominal = short_run.series["nominal"][0, :, :2].T.astype(np.float64)
    np.testing.assert_allclose(nominal, u, rtol=1e-5, atol=1e-7)
    assert (np.abs(u) <= 1.2 + 1e-9).all()  # the driver's 12 m/s per component in the policy frame, / 10


def test_the_command_line_writes_a_run_directory(tmp_path, capsys):
    out = tmp_path / "rob"
    main(["--seeds", "2", "--first-seed", "5", "--horizon", "2", "--out", str(out), "--no-progress",
          "--figures", "first"])
    printed = capsys.readouterr().out
    assert "| 5 |" in printed and "| 6 |" in printed and "wrote" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 2 and summary["seeds"] == [5, 6]
    assert summary["simulator_violations"] == {"boundary": 0, "collision": 0, "actuator": 0}
    info = json.loads((out / "run_info.json").read_text())
    assert info["git_commit"] and info["config"]["seeds"] == [5, 6] and info["config"]["preset"] == "paper"
    assert info["config"]["params"]["targets"] == {"zeta": 60.0, "sigma": 0.0, "beta": 0.1}
    assert "robotarium_python_simulator" in info["versions"]
    assert info["command"].startswith("python -m shepherd.robotarium --seeds 2 --first-seed 5")
    for seed in (5, 6):
        m = json.loads((out / "runs" / f"seed_{seed}" / "metrics.json").read_text())
        assert m["seed"] == seed and m["steps"] == 61 and m["wall_time_s"] > 0
        assert (out / "runs" / f"seed_{seed}" / "trajectory.npz").exists()
    assert (out / "runs" / "seed_5" / "robotarium.png").read_bytes()[:4] == b"\x89PNG"
    assert not (out / "runs" / "seed_6" / "robotarium.png").exists()
    assert (out / "table.md").read_text().count("\n") == 4  # header, rule, two runs


@pytest.mark.parametrize("argv, needle", [
    (["--seeds", "0"], "--seeds=0"),
    (["--horizon", "-1"], "--horizon=-1.0"),
    (["--zeta", "0"], "--zeta=0.0"),
    (["--herder-corner", "1.7", "0.8"], "herder 0 at (1.700, 0.800) m is outside the arena"),
    (["--target-radius", "1.8", "2.0"], "--target-radius=[1.8, 2.0]"),
    (["--barrier", "qp"], "--barrier: invalid choice"),
    (["--seeds", "two"], "--seeds: invalid int value"),
    (["--controller", "nope"], "'nope' is unknown"),
])
def test_bad_arguments_are_one_line_and_exit_2(argv, needle, tmp_path, capsys):
    extra = [] if "--horizon" in argv else ["--horizon", "1"]
    with pytest.raises(SystemExit) as exit_:
        main([*argv, *extra, "--no-progress", "--out", str(tmp_path)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "allowed" in err, err
    assert not list(tmp_path.iterdir())  # nothing written
