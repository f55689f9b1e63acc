"""``python -m shepherd.experiment.pair``: one hierarchy file from a selector and another driver.
The file holds exactly the selector's weights and the driver's, its record validates the pair
and names both parts, and heuristic-free holds only when both parts were."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from shepherd.experiment import pair
from shepherd.policy_io import load_hierarchy, load_torch, shipped_policy_path


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow  # four validations whose episodes run to the 150 s horizon (~30 s)
def test_pair_writes_the_selector_over_the_other_driver_and_records_both(tmp_path: Path, capsys) -> None:
    out = tmp_path / "paired.pt"
    pair.main(["--selector", "selection_mappo_scratch", "--driver", "driving_herd_robust", "--out", str(out),
               "--episodes", "2"])
    assert "validation_robust: " in capsys.readouterr().out
    selector, driver = load_hierarchy(out)
    want_selector, _ = load_hierarchy(shipped_policy_path("selection_mappo_scratch"))
    assert _same(selector.state_dict(), want_selector.state_dict())
    assert _same(load_torch(out)["driver"]["state_dict"], load_torch(shipped_policy_path("driving_herd_robust"))["state_dict"])
    assert selector.commit  # the selector's own arch travels with it
    meta = json.loads(out.with_suffix(".json").read_text())
    # a re-paired file names the selector it holds (not itself) and its training, not the pair it replaces
    source = json.loads(shipped_policy_path("selection_mappo_scratch").with_suffix(".json").read_text())
    assert (meta["selector"], meta["driver"]) == (source["selector"], "driving_herd_robust")
    assert meta["selector"].endswith("sel_free/policy.pt")
    assert meta["made_by"][:-1] == [c for c in source["made_by"] if "shepherd.experiment.pair" not in c]
    assert meta["made_by"][0].startswith("python train.py level=selection algo=mappo_scratch")
    assert meta["selector_training"]["driver"] == "driving_herd_scratch"
    assert meta["validation"]["episodes"] == meta["validation_robust"]["episodes"] == 2
    assert meta["validation_robust"]["perturbation"]  # the robust validation drew per-episode physics
    assert meta["made_by"][-1].startswith("python -m shepherd.experiment.pair --selector selection_mappo_scratch")
    # a heuristic-free selector over a driver trained with P2P's choices is not heuristic-free
    assert meta["heuristic_free"] is False
    both = tmp_path / "scratch.pt"
    pair.main(["--selector", "selection_mappo_scratch", "--driver", "driving_herd_scratch", "--out", str(both),
               "--episodes", "1"])
    assert json.loads(both.with_suffix(".json").read_text())["heuristic_free"] is True
