"""Learning: a short training run raises validation success far above the untrained policy's.

Each run is ``train.py``'s job in-process with ``validation.at_start=true``, so ``validation.csv``
holds the untrained policy's validation (frames 0) and the trained one's (the final row), on the same
50 held-out episodes (validation seed 1000, validation physics dt = 0.01 s, the level's horizon).
Over 50 episodes a success rate has a standard deviation of at most 0.07; the runs must gain at
least 0.6, more than eight of those.

- **PPO at the driving level** (1H1T), the fast preset from scratch, 2.1M frames (about 30 s of training
  on one core). Untrained: 8% at seed 0 (the episodes whose target starts inside the goal); trained:
  100% (90% to 100% at seeds 1 to 3).
- **MAPPO at the selection level**, from scratch (no P2P warm start: that would be imitation, not
  RL), over the shipped driver, with N = 2 herders and M = 2 targets, lr 1e-3, 131k decisions (about
  12 s). Untrained: 6% at seed 0, 4% to 6% at seeds 1 and 2;
  trained: 100% (seeds 1 and 2 reach it by 65k decisions). At M = 5, from scratch, one to two
  minutes left validation at 0%: 1M decisions with commitment (lr 3e-4, 73 s), 524k without (lr 1e-3),
  and the mean chi after the first minute did not rise either (0.22 -> 0.20 after 786k decisions);
  docs/selection.md needs 1M decisions and 4 minutes for 60%. So the assignment problem is kept at
  its smallest size, where it still fails untrained.

With ``algo.lr=1e-12`` (``algo_config`` refuses 0) the same budgets end where they started (checked
by hand: see ``LR_ZERO``): PPO 8% -> 8%, MAPPO 6% -> 6%.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from shepherd.experiment.train_job import run

COMMON = ["progress=false", "checkpoint_every_s=0", "seed=0", "level.stop_on_target=false",
          "validation.at_start=true", "validation.every_frames=1000000000000",  # only at the start and the end
          "validation.episodes=50", "validation.final_episodes=50", "validation.workers=1"]
PPO = ["level=driving", "algo=ppo", "algo.total_frames=2097152"]
MAPPO = ["level=selection", "level.n_targets=2", "algo=mappo", "algo.warm_start=null",
         "algo.critic_warmup_iterations=0", "algo.lr=1e-3", "algo.entropy_coeff=0.01", "algo.total_frames=131072"]
LR_ZERO = "algo.lr=1e-12"  # the by-hand control: appended to either run, the final success stays at the start's


def untrained_and_trained(compose, read_csv, run_dir: Path, overrides: list[str]) -> tuple[float, float]:
    cfg = compose("train", [*overrides, *COMMON])
    summary = run(cfg, run_dir)
    assert summary["frames"] == cfg.algo.total_frames
    rows = read_csv(run_dir / "validation.csv")
    assert [int(r["episodes"]) for r in rows] == [50, 50]
    assert int(rows[0]["frames"]) == 0 and int(rows[-1]["frames"]) == cfg.algo.total_frames
    return float(rows[0]["success_rate"]), float(rows[-1]["success_rate"])


@pytest.mark.slow  # about 45 s of training and validation
def test_ppo_learns_to_drive(compose, read_csv, tmp_path: Path) -> None:
    before, after = untrained_and_trained(compose, read_csv, tmp_path, PPO)
    assert before <= 0.2, f"the untrained driver succeeded in {before:.0%}: the baseline is not untrained"
    assert after >= 0.9 and after - before >= 0.6, f"PPO: {before:.0%} -> {after:.0%} of 50 validation episodes"


@pytest.mark.slow  # about 20 s of training and validation
def test_mappo_learns_to_select(compose, read_csv, tmp_path: Path) -> None:
    before, after = untrained_and_trained(compose, read_csv, tmp_path, MAPPO)
    assert before <= 0.2, f"the untrained selector succeeded in {before:.0%}: the baseline is not untrained"
    assert after >= 0.9 and after - before >= 0.6, f"MAPPO: {before:.0%} -> {after:.0%} of 50 validation episodes"
