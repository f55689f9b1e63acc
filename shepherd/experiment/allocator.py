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
import platform

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
# bytes: blocks up to 32 MiB come from the heap (glibc caps the mmap threshold there on 64-bit
# systems), and up to 1 GiB of free heap top is kept rather than trimmed
_MMAP_BELOW, _TRIM_ABOVE = 32 << 20, 1 << 30
_state: bool | None = None  # None: not tried yet in this process; then whether the thresholds are set


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds once per process (forked workers inherit them);
    True if both are set, False where the C library is not glibc (macOS, Windows, musl), which
    is then not asked again."""
    global _state
    if _state is None:
        _state = False
        if platform.system() == "Linux" and platform.libc_ver()[0] == "glibc":
            try:
                mallopt = ctypes.CDLL(None).mallopt  # the process's own C library: no lookup subprocess
            except (OSError, AttributeError):
                return False
            mmap_set = bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_BELOW))
            trim_set = bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_ABOVE))
            _state = mmap_set and trim_set
    return _state
