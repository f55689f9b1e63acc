"""keep_freed_memory: glibc's thresholds raised once per process, with an effect on where a
large block comes from (the evaluator's numbers do not depend on it: benchmarks/fingerprint.py
checks every episodes.csv byte for byte)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

# in a fresh process: a 16 MiB block is mapped on its own (the heap's end stays put) until the
# thresholds are raised, and then comes from the heap (its end moves by at least the block)
PROBE = """
import ctypes
from shepherd.experiment import allocator as a
libc = ctypes.CDLL(None)
libc.sbrk.restype = libc.malloc.restype = ctypes.c_void_p
libc.sbrk.argtypes, libc.malloc.argtypes = [ctypes.c_long], [ctypes.c_size_t]
def heap_growth():
    end = libc.sbrk(0)
    libc.malloc(16 << 20)
    return libc.sbrk(0) - end
before = heap_growth()
first, again = a.keep_freed_memory(), a.keep_freed_memory()
print(first, again, before >= 16 << 20, heap_growth() >= 16 << 20)
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's mallopt")
def test_thresholds_are_raised_once_and_large_blocks_then_come_from_the_heap() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "True", "False", "True"]
