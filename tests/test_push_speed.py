"""benchmarks/push_speed.py against a hand-made trajectory."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "push_speed.py"


def _module():
    spec = importlib.util.spec_from_file_location("benchmarks_push_speed", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_push_speed_on_a_hand_made_trajectory(tmp_path):
    """One herder 1 m behind target 0, which moves in from 6 m at 2 m/s (0.02 m per 0.01 s step) and
    crosses rho_G = 5 m; target 1 sits far away. Steps past the episode's length are padding."""
    dt, steps, length = 0.01, 80, 60
    x = 6.0 - 2.0 * dt * np.arange(steps + 1)
    targets = np.zeros((1, steps + 1, 2, 2))
    targets[0, :, 0, 0] = x
    targets[0, :, 1] = [20.0, 0.0]
    targets[0, length + 1:, 0, 0] = 0.0  # padding that would count as a fast push if it were read
    herders = np.zeros((1, steps + 1, 1, 2))
    herders[0, :, 0, 0] = x + 1.0
    np.savez(tmp_path / "t.npz", herders=herders, targets=targets, goal_center=np.zeros((1, steps + 1, 2)),
             selected=np.zeros((1, steps, 1), dtype=np.int64), lengths=np.array([length]), dt=np.array(dt))
    s = _module().push_stats(tmp_path / "t.npz", near=3.0)
    assert s["radial_speed_near"] == pytest.approx(-2.0, rel=1e-6)
    assert s["entries_per_episode"] == 1 and s["exits_per_episode"] == 0 and s["episodes"] == 1
