"""The main job, ``python evaluate.py`` (the shipped MAPPO hierarchy against P2P, N=2, M=5), run as from a
shell (``evaluate.py``'s ``__main__`` in-process: Hydra, ``run_job``, forked workers, plots, GIF) on
20 of its episodes, reaches the documented ordering.

The documented 1000-episode run (results/paper/hierarchy.json, rendered into docs/results.md): both
succeed in every episode, and the hierarchy's t*, t_g and d_f medians are below P2P's at p < 0.001.
The medians are recomputed here from each controller's ``episodes.csv``, not read from the summaries.
Checked by hand that it fails when the hierarchy is broken or slowed: with the selector's weights
shuffled (tests/experiment/test_shipped_policies.py's ``scrambled_copy``) no episode succeeds; over the
distilled driver before its APG tuning (``controller.driver=driving_herd_bc``) t* is 21.4 s against
24.2 s, above the 0.75 bar; deciding once a second (``controller.decision_interval=1.0``) the medians
keep their order but p rises above 0.01.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

EPISODES = 20


@pytest.mark.slow  # about 25 s: 20 episodes of each controller, plots and the GIF
def test_the_main_job_puts_the_shipped_hierarchy_ahead_of_p2p(cli, tmp_path: Path, read_csv, read_json) -> None:
    code, err = cli("evaluate.py", f"episodes={EPISODES}", "progress=false", f"hydra.run.dir={tmp_path}")
    assert code == 0, err[-2000:]
    check_the_documented_ordering(tmp_path, read_csv, read_json)


def check_the_documented_ordering(run_dir: Path, read_csv, read_json) -> None:
    comparison = read_json(run_dir / "comparison.json")
    assert comparison["controllers"] == ["mappo", "p2p"] and comparison["episodes"] == EPISODES

    def column(name: str, key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in read_csv(run_dir / name / "episodes.csv")])

    for name in ("mappo", "p2p"):  # the documented 100% success of both
        success = column(name, "success")
        assert success.shape == (EPISODES,) and success.all(), f"{name}: {int(success.sum())} of {EPISODES}"
    for key in ("settling_time", "gathering_time", "path_length_final"):  # every one documented lower for MAPPO
        mappo, p2p = np.median(column("mappo", key)), np.median(column("p2p", key))
        assert mappo < p2p, f"{key}: median {mappo:.2f} for the hierarchy against {p2p:.2f} for P2P"
        # episodes.csv writes 6 significant digits (report.py, ``:.6g``): each value within 5e-6 of itself
        assert comparison["summaries"]["mappo"][key]["median"] == pytest.approx(mappo, rel=5e-6)
    # t*: the documented gap (well under 0.75 of P2P's median), not a tie broken by noise
    t_mappo, t_p2p = np.median(column("mappo", "settling_time")), np.median(column("p2p", "settling_time"))
    assert t_mappo <= 0.75 * t_p2p, f"t* median {t_mappo:.2f} s against P2P's {t_p2p:.2f} s"
    p = comparison["mann_whitney_p"]["mappo_vs_p2p"]["settling_time"]
    assert p < 0.01, f"t*: Mann-Whitney p = {p:.2g} over {EPISODES} episodes each"
    assert (run_dir / "comparison.png").exists() and (run_dir / "mappo" / "episode.gif").exists()


@pytest.mark.slow  # a fresh interpreter: about 10 s
def test_the_main_job_imports_neither_torchrl_nor_dynamo(run_script, tmp_path: Path) -> None:
    """``python evaluate.py`` steps the simulator itself, so importing TorchRL, tensordict or
    ``torch._dynamo`` (together about 3 s of every run) is a regression; ``env.compile=true`` and
    ``train.py`` still import them."""
    code = ("import runpy, sys; sys.argv = ['evaluate.py', 'episodes=2', 'level.horizon=2', 'progress=false', "
            f"'video=false', 'plots=false', 'workers=1', 'hydra.run.dir={tmp_path}']\n"
            "try:\n    runpy.run_path('evaluate.py', run_name='__main__')\nexcept SystemExit as e:\n    assert not e.code\n"
            "print('LOADED', sorted(m for m in ('torchrl', 'tensordict', 'torch._dynamo') if m in sys.modules))")
    proc = run_script("-c", code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "LOADED []" in proc.stdout, proc.stdout[-500:]
    assert (tmp_path / "comparison.json").exists()
