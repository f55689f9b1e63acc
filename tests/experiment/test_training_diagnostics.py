"""Training diagnostics in progress.csv (issue 13: why from-scratch selection stays at 0%)."""

from __future__ import annotations

import csv
import math

import pytest
import torch
from tensordict import TensorDict

from shepherd.algorithms.base import GROUP
from shepherd.algorithms.ppo import ClipPPOLearner

G = torch.tensor([1.0, 2.0, 3.0, 6.0]).reshape(1, 4, 1, 1)  # value targets: Var = 14/3 (unbiased)


def _ev(target: torch.Tensor, value: torch.Tensor) -> float:
    batch = TensorDict({"value_target": target, GROUP: TensorDict({"state_value": value}, [1, 4, 1])}, [1, 4])
    return ClipPPOLearner._batch_stats(None, batch)["explained_variance"]


def test_explained_variance_against_hand_computed_values() -> None:
    assert _ev(G, G.clone()) == pytest.approx(1.0)
    assert _ev(G, torch.full_like(G, 3.0)) == pytest.approx(0.0)  # the mean of G
    residual = torch.tensor([1.0, -1.0, 1.0, -1.0]).reshape(1, 4, 1, 1)  # Var = 4/3
    assert _ev(G, G - residual) == pytest.approx(1 - 4 / 14)
    assert math.isnan(_ev(torch.ones_like(G), G))  # returns that do not vary explain nothing


@pytest.mark.slow  # a training run in a subprocess
def test_untrained_mappo_switches_like_a_uniform_choice(tmp_path, run_script) -> None:
    """From scratch, MAPPO's softmax starts near uniform over the M = 5 targets, so a herder's
    next choice differs from its last with probability close to 1 - 1/5 = 0.8 (counted within
    episodes only; 64 envs x 7 pairs x 2 herders give a standard error of about 0.02)."""
    out = tmp_path / "diag"
    proc = run_script("train.py", "level=selection", "algo=mappo", "algo.warm_start=null", "algo.num_envs=64",
                      "algo.rollout_steps=8", "algo.total_frames=512", "validation.episodes=2",
                      "validation.final_episodes=2", "validation.every_frames=100000000", "level.horizon=3",
                      "progress=false", f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader(open(out / "progress.csv")))
    assert float(rows[0]["switch_rate"]) == pytest.approx(0.8, abs=0.08)
    # two herders choosing uniformly among 5 targets pick the same one with probability 1/5
    assert float(rows[0]["duplicate_rate"]) == pytest.approx(0.2, abs=0.06)
    for r in rows:
        assert 0.0 <= float(r["chi_one_rate"]) < 0.05  # 3-second episodes from the start disk: no gathering
        assert float(r["explained_variance"]) <= 1.0
