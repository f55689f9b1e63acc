"""The imitation command (``python -m shepherd.experiment.imitation``) writes only where it is told:
``--out`` is required, and shepherd/pretrained is refused without ``--overwrite-shipped``."""

from __future__ import annotations

import pytest

from shepherd.experiment.imitation import make_herd_driver


def test_imitation_cli_requires_out_and_writes_nothing(run_script, pretrained_listing) -> None:
    before = pretrained_listing()
    proc = run_script("-m", "shepherd.experiment.imitation", timeout=120)
    assert proc.returncode != 0
    assert "--out" in proc.stderr, proc.stderr
    assert pretrained_listing() == before


def test_make_herd_driver_refuses_shipped_paths(shipped_probe, pretrained_listing) -> None:
    before = pretrained_listing()
    with pytest.raises(PermissionError, match="shepherd/pretrained"):
        make_herd_driver(str(shipped_probe), steps=1, episodes=1)
    assert pretrained_listing() == before
