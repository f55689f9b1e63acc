"""What a run prints: ``train.py`` writes one line of stdout per validation and nothing else (log
records go to stderr, Hydra's ``job_logging`` console handler is pointed there in conf/train.yaml);
the tqdm bar (stderr) shows frames/s and the ETA; ``progress=false`` silences the bars of
``train.py`` and ``evaluate.py``."""

from __future__ import annotations

import re
from pathlib import Path

from shepherd.experiment.train_job import run

BAR = re.compile(r"\d+%\|")  # a tqdm bar with a known total: " 50%|#####     | 128/256 [...]"
TINY_TRAIN = ["validation.episodes=4", "validation.final_episodes=4", "validation.every_frames=1", "level.horizon=3",
              "eval_env.physics.dt=0.05", "checkpoint_every_s=0", "algo.num_envs=16", "algo.rollout_steps=8",
              "algo.minibatch_size=64"]


def test_train_stdout_is_one_line_per_validation(tmp_path: Path, run_script, read_csv) -> None:
    out = run_script("train.py", "progress=false", "validation.at_start=true", "algo.total_frames=256", *TINY_TRAIN,
                     f"hydra.run.dir={tmp_path}")
    assert out.returncode == 0, out.stderr[-3000:]
    rows = read_csv(tmp_path / "validation.csv")
    assert [int(r["frames"]) for r in rows] == [0, 128, 256]  # at start, then after each iteration
    lines = out.stdout.splitlines()
    assert len(lines) == len(rows), out.stdout
    for line, row in zip(lines, rows):
        assert line.startswith(f"validation @ {int(row['frames']):,} frames ("), line
        assert f"of {row['episodes']} episodes" in line
    assert not BAR.search(out.stderr) and "frame/s" not in out.stderr, "progress=false: no bar"
    assert "'stop_reason': 'total_frames'" in out.stderr, "the run's summary is logged, to stderr"


def test_train_bar_shows_frames_per_second_and_eta(tmp_path: Path, train_cfg, capsys) -> None:
    run(train_cfg("ppo", "progress=true"), tmp_path)
    out, err = capsys.readouterr()
    assert "frame/s" in err, err
    assert re.search(r"\[\d\d:\d\d<\d\d:\d\d", err), f"elapsed<remaining (the ETA): {err!r}"
    assert BAR.search(err)
    assert out.count("validation @ ") == 2 and not BAR.search(out)


def test_evaluate_progress_false_silences_its_bars(tmp_path: Path, compose, capsys) -> None:
    from shepherd.experiment.evaluate_job import run as evaluate

    quick = ["baseline=null", "controller=p2p", "level=driving", "env=training", "level.horizon=2", "episodes=4",
             "video=false", "plots=false"]
    evaluate(compose("evaluate", [*quick, "progress=true"]), tmp_path / "loud")
    assert BAR.search(capsys.readouterr().err), "progress=true shows the rollout bar"
    evaluate(compose("evaluate", [*quick, "progress=false"]), tmp_path / "quiet")
    assert not BAR.search(capsys.readouterr().err)
