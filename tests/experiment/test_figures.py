"""The driver velocity-field figure (``python -m shepherd.experiment.figures field``)."""

from __future__ import annotations

import pytest

from shepherd.experiment.figures import driving_fields
from shepherd.policy_io import shipped_policy_path


def test_driving_fields_writes_a_png_from_a_name_and_a_path(tmp_path):
    path = driving_fields(tmp_path, ["driving_ppo", str(shipped_policy_path("driving_herd"))], points=5)
    assert path == tmp_path / "driving_fields.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_driving_fields_names_a_missing_policy(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"--policies='nope'"):
        driving_fields(tmp_path, ["nope"], points=5)
