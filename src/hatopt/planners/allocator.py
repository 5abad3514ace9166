"""Keep the memory a solve frees inside the process while it solves, instead of handing it back
at every iteration.

MUMPS (Ipopt's linear solver) allocates its factorisation workspace, several MB, at every
numerical factorisation and frees it afterwards. glibc's malloc serves blocks that large with
mmap (above its dynamic threshold) or trims them off the heap's top once freed, so every
factorisation paid the kernel again for fresh zeroed pages: 15-20 % of an Ipopt solve was system
time (0.3 s of a 2 s solve on the harder 3R variant at 200 intervals, 0.7 s of 3.5 s on Talos's
arm at 50). With the thresholds below the freed blocks stay in the heap and the next
factorisation reuses them: no system time left on those two (1.2 s of 2 s left with Talos's body,
whose largest blocks are bigger), the same iterations 4-36 % shorter in A/B runs as noisy as the
machine, peak memory the same (docs/measurements.md, "Freed memory kept in the process";
scripts/allocator_ab.py). After each solve :func:`release_freed_memory` hands the free memory
back, so a long-lived process (a sweep's worker) does not keep a solve's peak.

Only glibc (Linux) has these knobs; elsewhere, with ``HATOPT_KEEP_FREED_MEMORY=0``, or when the
environment already tunes glibc's malloc (``MALLOC_*_``, ``GLIBC_TUNABLES``: a Dask nanny sets
its trim threshold on purpose), nothing changes. The settings are process-wide and inherited by
forked workers.
"""

from __future__ import annotations

import ctypes
import functools
import os
import platform

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3  # glibc's malloc.h
MMAP_THRESHOLDS = (64 << 20, 32 << 20)  # blocks under this from the heap; glibc < 2.35 refuses > 32 MB
TRIM_THRESHOLD = 256 << 20  # free memory kept on the heap's top during a solve
TOP_PAD = 16 << 20
ENVIRONMENT = "HATOPT_KEEP_FREED_MEMORY"
TUNED_BY = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_", "GLIBC_TUNABLES")

_applied: dict | None = None  # the settings that hold in this process (empty: none); None: not tried


def keep_freed_memory() -> bool:
    """Apply the settings once per process (later calls only report); True when the mmap and trim
    thresholds hold (:func:`settings` says which values)."""
    global _applied
    if _applied is None:
        _applied = _apply()
    return {"mmap_threshold", "trim_threshold"} <= _applied.keys()


def settings() -> dict:
    """The values this process set (bytes by name), empty when none."""
    return dict(_applied or {})


def release_freed_memory() -> None:
    """Hand the heap's free memory back to the kernel (glibc's malloc_trim), once a solve is over;
    nothing where the settings were not applied."""
    if keep_freed_memory():
        _libc().malloc_trim(0)


@functools.cache  # one handle for the process: release_freed_memory runs after every solve
def _libc():
    libc = ctypes.CDLL(None)  # the C library this process runs on
    libc.mallopt.argtypes, libc.mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    libc.malloc_trim.argtypes, libc.malloc_trim.restype = (ctypes.c_size_t,), ctypes.c_int
    return libc


def _apply() -> dict:
    if os.environ.get(ENVIRONMENT, "1") == "0" or platform.libc_ver()[0] != "glibc" \
            or any(name in os.environ for name in TUNED_BY):
        return {}
    try:
        libc = _libc()
    except (OSError, AttributeError):
        return {}
    held = {}
    mmap = next((value for value in MMAP_THRESHOLDS if libc.mallopt(M_MMAP_THRESHOLD, value) == 1), None)
    if mmap is not None:
        held["mmap_threshold"] = mmap
    for name, parameter, value in (("trim_threshold", M_TRIM_THRESHOLD, TRIM_THRESHOLD),
                                   ("top_pad", M_TOP_PAD, TOP_PAD)):
        if libc.mallopt(parameter, value) == 1:
            held[name] = value
    return held
