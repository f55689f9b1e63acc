"""What a run prints: ``train.py`` writes one line of stdout per validation and nothing else (log
records go to stderr, Hydra's ``job_logging`` console handler is pointed there in conf/train.yaml);
the tqdm bar (stderr) shows frames/s and the ETA; ``progress=false`` silences the bars of
``train.py`` and ``evaluate.py``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from shepherd.experiment.train_job import run

BAR = re.compile(r"\d+%\|")  # a tqdm bar with a known total: " 50%|#####     | 128/256 [...]"
TINY_TRAIN = ["validation.episodes=4", "validation.final_episodes=4", "validation.every_frames=1", "level.horizon=3",
              "eval_env.physics.dt=0.05", "checkpoint_every_s=0", "algo.num_envs=16", "algo.rollout_steps=8",
              "algo.minibatch_size=64"]


@pytest.mark.slow  # train.py in a subprocess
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
    """The bar's postfix: the training rate and the ETA at that rate, and a dash for the return and
    success while no training episode has ended (3 s episodes, 2 x 8 steps of 0.05 s: none ends)."""
    run(train_cfg("ppo", "progress=true"), tmp_path)
    out, err = capsys.readouterr()
    assert re.search(r"train=[\d.]+k?frame/s, eta=\d\d:\d\d", err), err
    assert "ret=-, succ=-" in err and "nan" not in err, err
    assert BAR.search(err)
    assert out.count("validation @ ") == 2 and not BAR.search(out)


def test_progress_postfix_shows_a_dash_until_there_is_a_value_and_the_eta_of_training_alone() -> None:
    from shepherd.experiment.train_job import progress_postfix

    assert progress_postfix({}, 1000, 0, 0.0) == {"ret": "-", "succ": "-", "train": "-", "eta": "-"}
    # 2,000 frames in 4 s of training (whatever validation took besides): 500 frame/s, 6,000 frames left
    shown = progress_postfix({"episode_return": -41.6, "train_success": 0.25}, 6000, 2000, 4.0)
    assert shown == {"ret": "-42", "succ": "0.25", "train": "500frame/s", "eta": "00:12"}
    assert progress_postfix({"train_success": 1.0}, 0, 10, 1.0)["eta"] == "00:00"


def test_the_eta_leaves_validation_time_out(tmp_path: Path, train_cfg, monkeypatch) -> None:
    """The bar's rate and ETA count training time only: a validation that sleeps 1.5 s between the
    two iterations is not in the training seconds the postfix is computed from."""
    import time

    from shepherd.experiment import train_job
    from shepherd.experiment.validation import Validator

    check, postfix, seen = Validator.check, train_job.progress_postfix, []

    def slow_check(self, *args, **kwargs):
        if len(seen) == 2:  # the validation after the first iteration
            time.sleep(1.5)
        return check(self, *args, **kwargs)

    def record(latest, frames_left, frames_trained, train_s):
        seen.append((frames_trained, train_s))
        return postfix(latest, frames_left, frames_trained, train_s)

    monkeypatch.setattr(Validator, "check", slow_check)
    monkeypatch.setattr(train_job, "progress_postfix", record)
    run(train_cfg("ppo", "progress=true", "algo.total_frames=256"), tmp_path)
    assert [frames for frames, _ in seen] == [0, 128, 256]
    assert 0 < seen[-1][1] < 1.0, seen  # 1.5 s more if the validation after the first iteration counted



def test_evaluate_progress_false_silences_its_bars(tmp_path: Path, compose, capsys) -> None:
    from shepherd.experiment.evaluate_job import run as evaluate

    quick = ["baseline=null", "controller=p2p", "level=driving", "env=training", "level.horizon=2", "episodes=4",
             "video=false", "plots=false"]
    evaluate(compose("evaluate", [*quick, "progress=true"]), tmp_path / "loud")
    assert BAR.search(capsys.readouterr().err), "progress=true shows the rollout bar"
    evaluate(compose("evaluate", [*quick, "progress=false"]), tmp_path / "quiet")
    assert not BAR.search(capsys.readouterr().err)
