"""Keep freed memory in the process heap (glibc), so that a gradient step's tensors reuse it.

A PEARL step allocates and frees a few hundred tensors of 256 KB to 2 MB. glibc serves such sizes with
mmap, or returns them to the system when the heap's top is freed, so every step faulted its pages in
again: 1,200 to 2,900 page faults and 2 to 6 ms of system time a step on the 2-core box. The thresholds
below keep those blocks in the heap. Floats are unaffected; only where the memory comes from changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3  # glibc's mallopt parameters (malloc.h)
MMAP_THRESHOLD = 32 << 20  # glibc's maximum: blocks below it come from the heap
TRIM_THRESHOLD = 256 << 20  # free heap top kept before it is given back
TOP_PAD = 16 << 20

_done = False


def keep_freed_memory() -> bool:
    """Set glibc's thresholds once per process; False where there is no glibc or HHRC_KEEP_HEAP=0."""
    global _done
    if _done:
        return True
    if os.environ.get("HHRC_KEEP_HEAP", "1") == "0":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (macOS, musl without mallopt)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    _done = all(mallopt(p, v) == 1 for p, v in ((M_MMAP_THRESHOLD, MMAP_THRESHOLD),
                                                 (M_TRIM_THRESHOLD, TRIM_THRESHOLD), (M_TOP_PAD, TOP_PAD)))
    return _done
