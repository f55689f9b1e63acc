"""The driver velocity-field figure (``python -m shepherd.experiment.figures field``)."""

from __future__ import annotations

import pytest

from shepherd.config import ConfigError
from shepherd.experiment.figures import driving_fields
from shepherd.policy_io import shipped_policy_path


def test_driving_fields_writes_a_png_from_a_name_and_a_path(tmp_path):
    # driving_herd_goal reads the goal radius: the figure passes it (a missing one is a ValueError)
    path = driving_fields(tmp_path, ["driving_ppo", str(shipped_policy_path("driving_herd")), "driving_herd_goal"],
                          points=5)
    assert path == tmp_path / "driving_fields.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_driving_fields_names_a_missing_policy(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"--policies='nope' is neither a file nor a shipped policy: "
                                                r"allowed a path or one of \['driving_dqn'"):
        driving_fields(tmp_path, ["nope"], points=5)


def test_chi_figure_draws_every_run_and_names_a_missing_one(tmp_path: Path) -> None:
    import numpy as np

    from shepherd.experiment.figures import chi_figure

    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        np.savez_compressed(tmp_path / name / "chi_t.npz", t=np.arange(4.0), chi=np.full((3, 4), 0.5))
    out = chi_figure([tmp_path / "a", tmp_path / "b"], tmp_path / "chi.png", ["A", "B"])
    assert out.exists() and out.stat().st_size > 0
    with pytest.raises(ConfigError, match=r"missing.chi_t\.npz does not exist: allowed the output directory of an "
                                          r"evaluate\.py level=scaling run"):
        chi_figure([tmp_path / "missing"], tmp_path / "x.png")
    with pytest.raises(ConfigError, match="--labels: 1 given for 2 directories: allowed one per directory"):
        chi_figure([tmp_path / "a", tmp_path / "b"], tmp_path / "x.png", ["A"])
