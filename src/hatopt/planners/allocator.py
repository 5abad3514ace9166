"""Keep the memory a solve frees inside the process instead of handing it back at every iteration.

MUMPS (Ipopt's linear solver) allocates its factorisation workspace, several MB, at every
numerical factorisation and frees it afterwards. glibc's malloc serves blocks that large with
mmap (above its dynamic threshold) or trims them off the heap's top once freed, so every
factorisation paid the kernel again for fresh zeroed pages: 15-20 % of an Ipopt solve was system
time (0.3 s of a 1.7 s solve on the harder 3R variant at 200 intervals, 0.7 s of 3.7 s on
Talos's arm at 50). With the thresholds below the freed blocks stay in the heap and the next
factorisation reuses them: system time about zero, the solves 15-25 % shorter, peak memory
+5-35 MB (docs/measurements.md, "Freed memory kept in the process"; scripts/allocator_ab.py).

Only glibc (Linux) has these knobs; elsewhere, or with ``HATOPT_KEEP_FREED_MEMORY=0``, nothing
changes. The settings are process-wide and inherited by forked workers.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3  # glibc's malloc.h
SETTINGS = {  # (parameter, bytes): blocks under 64 MB from the heap, up to 256 MB free kept on top
    "mmap_threshold": (M_MMAP_THRESHOLD, 64 << 20),
    "trim_threshold": (M_TRIM_THRESHOLD, 256 << 20),
    "top_pad": (M_TOP_PAD, 16 << 20),
}
ENVIRONMENT = "HATOPT_KEEP_FREED_MEMORY"

_applied: bool | None = None  # None: not tried yet in this process


def keep_freed_memory() -> bool:
    """Apply :data:`SETTINGS` once per process (later calls only report); True when they hold."""
    global _applied
    if _applied is None:
        _applied = _apply()
    return _applied


def _apply() -> bool:
    if os.environ.get(ENVIRONMENT, "1") == "0" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return all(mallopt(parameter, value) == 1 for parameter, value in SETTINGS.values())
