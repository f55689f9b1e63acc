"""Policy files (shepherd/policy_io.py): shipped names, the formats, round trips, and the guard
that keeps anything from writing under shepherd/pretrained by accident."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from shepherd.policy_io import (DRIVING_FORMAT, PRETRAINED, PolicyFileError, ShippedWriteError, driving_blob,
                                driving_from_blob, load_driving_policy, load_torch, read_blob, resolve_policy,
                                save_driving_policy, save_torch, shipped_names, shipped_policy_path, write_json)


def test_shipped_names_and_resolution(tmp_path: Path) -> None:
    assert {"selection_dqn_ps", "selection_dqn_ps_paper", "selection_mappo", "driving_ppo"} <= set(shipped_names())
    assert "selection_dqn" not in shipped_names() and "selection_dqn_paper" not in shipped_names()
    assert shipped_names("driving_") == sorted(n for n in shipped_names() if n.startswith("driving_"))
    assert resolve_policy("driving_ppo") == shipped_policy_path("driving_ppo") == PRETRAINED / "driving_ppo.pt"
    own = save_torch({"x": 1}, tmp_path / "own.pt")
    assert resolve_policy(own) == own
    with pytest.raises(FileNotFoundError, match=r"algo\.driver='nope'.*driving_ppo") as info:
        resolve_policy("nope", key="algo.driver", prefix="driving_")
    assert "selection_mappo" not in str(info.value)


def test_driving_policy_round_trip_and_format_check(tmp_path: Path, shipped_driver) -> None:
    policy = shipped_driver("driving_ppo")
    blob = load_torch(shipped_policy_path("driving_ppo"))
    assert blob["format"] == DRIVING_FORMAT and driving_blob(policy, blob["arch"]).keys() == blob.keys()
    path = save_driving_policy(driving_from_blob(blob), blob["arch"], tmp_path / "copy.pt")
    h, t = torch.randn(9, 2) * 10, torch.randn(9, 2) * 10
    torch.testing.assert_close(load_driving_policy(path)(h, t), policy(h, t))
    save_torch({"format": "something.else"}, tmp_path / "other.pt")
    with pytest.raises(PolicyFileError, match="other.pt") as info:
        read_blob(tmp_path / "other.pt", DRIVING_FORMAT)
    assert isinstance(info.value, ValueError) and "something.else" in str(info.value)
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_torch(tmp_path / "missing.pt")


@pytest.mark.parametrize("relative", [False, True])
def test_nothing_is_written_under_pretrained_unless_asked(relative: bool, shipped_probe: Path,
                                                          pretrained_listing, monkeypatch: pytest.MonkeyPatch) -> None:
    probe = shipped_probe
    if relative:  # the guard looks at the resolved path, not at how it is spelled
        package = shipped_probe.parent.parent  # the copy's shepherd/
        (package / "models").mkdir()
        monkeypatch.chdir(package)
        probe = Path("models/../pretrained") / probe.name
    before = pretrained_listing()
    with pytest.raises(ShippedWriteError, match=r"under shepherd/pretrained.*allowed a path outside it.*"
                                                 r"overwrite_shipped"):
        save_torch({"a": torch.ones(1)}, probe)
    with pytest.raises(ShippedWriteError, match=r"under shepherd/pretrained.*allowed a path outside it"):
        write_json(probe.with_suffix(".json"), {"a": 1})
    assert pretrained_listing() == before
    assert not shipped_probe.exists() and not shipped_probe.with_suffix(".json").exists()


def test_write_json_refuses_nan_and_keeps_the_old_file(tmp_path: Path, read_json) -> None:
    from shepherd.experiment import report

    assert report.write_json is write_json  # the one atomic JSON writer, re-exported
    path = write_json(tmp_path / "m.json", {"a": 1.5})
    with pytest.raises(ValueError):
        write_json(path, {"a": math.nan})
    assert read_json(path) == {"a": 1.5}
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"], "no temp files left behind"
