"""keep_freed_memory: glibc's thresholds raised once per process (the evaluator's numbers do not
depend on it: benchmarks/fingerprint.py checks every episodes.csv byte for byte)."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_thresholds_are_raised_once_per_process() -> None:
    code = ("from shepherd.experiment import allocator as a; before = a._done; first = a.keep_freed_memory(); "
            "print(before, first, a._done, a.keep_freed_memory())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True", "True"]
