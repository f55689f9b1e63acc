"""``python -m shepherd.experiment.export RUN_DIR --out PATH``: a policy file re-created from a
``train.py`` run directory loads, acts as the run's learner, and records how it was made."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from shepherd.experiment import checkpoint
from shepherd.experiment.builders import build_training
from shepherd.experiment.export import export_run
from shepherd.experiment.train_job import run
from shepherd.policy_io import load_driving_policy, load_hierarchy, load_torch


@pytest.fixture(scope="module", params=["ppo", "mappo"])
def trained(request, tmp_path_factory, train_cfg) -> tuple[str, Path]:
    """A tiny finished training run of a driving (ppo) and a selection (mappo) learner."""
    run_dir = tmp_path_factory.mktemp(f"run_{request.param}")
    run(train_cfg(request.param), run_dir)
    return request.param, run_dir


def final_learner(run_dir: Path):
    """The run's learner as it was at the end of training (its checkpoint)."""
    setup = build_training(checkpoint.resume_config(str(run_dir), {}))
    setup.learner.load_state_dict(checkpoint.load(run_dir / checkpoint.NAME)["algo"])
    return setup.learner.deployment_policy()


@pytest.mark.parametrize("how", ["in-process", pytest.param("subprocess", marks=pytest.mark.slow)])
def test_export_final_acts_as_the_runs_final_learner(how: str, trained, tmp_path: Path, run_script, read_json,
                                                     capsys: pytest.CaptureFixture) -> None:
    from shepherd.experiment.export import main

    algo, run_dir = trained
    out = tmp_path / "exported.pt"
    argv = [str(run_dir), "--out", str(out), "--which", "final", "--episodes", "4"]
    if how == "subprocess":
        proc = run_script("-m", "shepherd.experiment.export", *argv)
        assert proc.returncode == 0, proc.stderr[-3000:]
        stdout = proc.stdout
    else:
        main(argv)
        stdout = capsys.readouterr().out
    assert f"wrote {out}" in stdout
    meta = read_json(out.with_suffix(".json"))
    assert meta["algo"] == algo and meta["validation"]["episodes"] == 4
    assert meta["training_command"] == read_json(run_dir / "run_info.json")["command"]
    assert meta["frames"] == read_json(run_dir / "train_summary.json")["frames"]
    final = final_learner(run_dir)
    g = torch.Generator().manual_seed(0)
    if algo == "mappo":
        selector, driver = load_hierarchy(out)
        obs = torch.randn(16, 2, 14, generator=g) * 10
        assert torch.equal(selector(obs), final(obs))
        _, run_driver = load_hierarchy(run_dir / "policy.pt")  # the same frozen driver as the run's own export
        h, t = torch.randn(16, 2, generator=g) * 10, torch.randn(16, 2, generator=g) * 10
        torch.testing.assert_close(driver(h, t), run_driver(h, t))
    else:
        policy = load_driving_policy(out)
        h, t = torch.randn(16, 2, generator=g) * 10, torch.randn(16, 2, generator=g) * 10
        torch.testing.assert_close(policy(h, t), final(h, t))


def test_export_best_copies_the_runs_policy(trained, tmp_path: Path, read_json) -> None:
    _, run_dir = trained
    out = tmp_path / "best.pt"
    meta = export_run(run_dir, out, which="best")
    saved, copied = load_torch(run_dir / "policy.pt"), load_torch(out)
    assert saved.keys() == copied.keys() and saved["format"] == copied["format"]
    for key, value in saved["state_dict"].items():
        assert torch.equal(value, copied["state_dict"][key]), key
    assert meta == read_json(out.with_suffix(".json"))
    assert meta["training_command"] == read_json(run_dir / "run_info.json")["command"]
    assert meta["validation"] == read_json(run_dir / "policy.json")["validation"]


def test_export_refuses_shipped_paths_and_unknown_choices(trained, tmp_path: Path, shipped_probe,
                                                          pretrained_listing) -> None:
    from shepherd.config import ConfigError
    from shepherd.policy_io import ShippedWriteError

    _, run_dir = trained
    before = pretrained_listing()
    with pytest.raises(ShippedWriteError, match=r"test_probe\.pt' is under shepherd/pretrained.*allowed a path"):
        export_run(run_dir, shipped_probe, which="best")
    assert pretrained_listing() == before
    with pytest.raises(ConfigError, match=r"--which='latest' is unknown: allowed 'final' or 'best'"):
        export_run(run_dir, tmp_path / "x.pt", which="latest")
    assert not (tmp_path / "x.pt").exists()
