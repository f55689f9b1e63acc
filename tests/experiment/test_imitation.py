"""The imitation command (``python -m shepherd.experiment.imitation``) writes only where it is told:
``--out`` is required, and shepherd/pretrained is refused without ``--overwrite-shipped``."""

from __future__ import annotations

import pytest

from shepherd.experiment.imitation import make_herd_driver


def test_imitation_cli_requires_out_and_writes_nothing(pretrained_listing, capsys) -> None:
    from shepherd.experiment.imitation import main

    before = pretrained_listing()
    with pytest.raises(SystemExit) as exit_:
        main([])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1, err
    assert err.startswith("argument error: the following arguments are required: --out: allowed "
                          "python -m shepherd.experiment.imitation [-h] --out OUT"), err
    assert pretrained_listing() == before


def test_make_herd_driver_refuses_shipped_paths(shipped_probe, pretrained_listing) -> None:
    from shepherd.policy_io import ShippedWriteError

    before = pretrained_listing()
    with pytest.raises(ShippedWriteError, match=r"test_probe\.pt' is under shepherd/pretrained.*allowed"):
        make_herd_driver(str(shipped_probe), steps=1, episodes=1, samples=1000)
    assert pretrained_listing() == before
