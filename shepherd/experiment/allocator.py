"""Keep the memory of freed tensors in the process instead of handing it back to the OS.

PyTorch's CPU tensors come from glibc's ``malloc``. A block above glibc's mmap threshold (128 KB
at start, raised as such blocks are freed) is mapped fresh and unmapped on free, and the top of
the heap is trimmed back to the OS; either way the next step's tensor of the same size faults in
new pages, a few microseconds per 4 KB page. An evaluator step at B = 500 allocates a dozen
tensors of about 1 MB (the set selector's [5000, 64] activations), and the page faults were about
a quarter of the selector's time. Raising both thresholds keeps the pages: the values computed
are the same to the bit, only the process holds its peak memory until it exits.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
_KEEP = 1 << 30  # bytes: blocks up to 1 GiB come from the heap, which is never trimmed below 1 GiB of free top
_done = False


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds once per process (forked workers inherit them);
    True if they are set, False where the C library is not glibc (macOS, Windows, musl)."""
    global _done
    if _done:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    _done = bool(mallopt(_M_MMAP_THRESHOLD, _KEEP)) and bool(mallopt(_M_TRIM_THRESHOLD, _KEEP))
    return _done
