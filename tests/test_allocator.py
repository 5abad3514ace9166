"""planners.allocator: freed blocks stay in the process during a solve (no fresh pages for the
next one) and go back to the kernel after it, only where asked; counted in page faults and
resident memory, not timed. Each case runs in its own interpreter, since the settings are
process-wide, without the environment's own malloc tuning."""

import json
import os
import platform
import subprocess
import sys

import pytest

PROBE = """
import json, resource, sys
from hatopt.planners import allocator
applied = allocator.keep_freed_memory()

def resident_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20

block = bytearray(48 << 20); del block  # the first one may fault either way
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(4):
    block = bytearray(48 << 20); del block  # as MUMPS's workspace, allocated and freed every factorisation
faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 4
kept = [bytearray(30 << 20) for _ in range(4)]; del kept  # 120 MB freed at the end of a "solve"
held = resident_mb()
allocator.release_freed_memory()
print(json.dumps({"applied": applied, "settings": allocator.settings(), "faults": faults,
                  "held_mb": held, "released_mb": resident_mb()}))
"""

def probe(**env) -> dict:
    from hatopt.planners.allocator import TUNED_BY

    base = {k: v for k, v in os.environ.items() if k not in TUNED_BY}
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env={**base, **env},
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's")
def test_freed_blocks_are_reused_during_a_solve_and_released_after_it():
    default = probe(HATOPT_KEEP_FREED_MEMORY="0")
    assert not default["applied"] and default["settings"] == {}
    if default["faults"] < 0.5 * ((48 << 20) // os.sysconf("SC_PAGE_SIZE")):
        pytest.skip("the freed block is not re-faulted page by page here (transparent huge pages?)")
    kept = probe(HATOPT_KEEP_FREED_MEMORY="1")
    assert kept["applied"] and kept["settings"]["trim_threshold"] == 256 << 20
    assert kept["faults"] < 0.01 * default["faults"]  # measured: 0 against 12 289 a cycle
    assert kept["held_mb"] > default["held_mb"] + 100  # the 120 MB freed stay in the process ...
    assert kept["released_mb"] < default["held_mb"] + 10  # ... until release_freed_memory


def test_the_environments_own_malloc_tuning_is_left_alone():
    """A process told how to tune glibc's malloc (a Dask nanny sets MALLOC_TRIM_THRESHOLD_) keeps it."""
    tuned = probe(MALLOC_TRIM_THRESHOLD_="65536")
    assert not tuned["applied"] and tuned["settings"] == {}


def test_every_solve_applies_the_settings_once_and_releases_after_each(monkeypatch):
    """solve_nlp applies them before solving (only the first call in a process does the work) and
    hands the free memory back after every solve, a failed one too."""
    from types import SimpleNamespace

    from hatopt.planners import allocator, backends

    calls = []
    monkeypatch.setattr(allocator, "_applied", None)
    monkeypatch.setattr(allocator, "_apply", lambda: calls.append("apply") or
                        {"mmap_threshold": 1, "trim_threshold": 1})
    monkeypatch.setattr(allocator, "_libc", lambda: SimpleNamespace(malloc_trim=lambda pad: calls.append("trim")))
    monkeypatch.setattr(backends, "_solve_nlp_once",
                        lambda *args: calls.append("solve") or SimpleNamespace(success=True))
    for _ in range(2):
        backends.solve_nlp(None, "ipopt", 10, {})

    def fails(*args):
        calls.append("solve")
        raise RuntimeError("a solve that raises")

    monkeypatch.setattr(backends, "_solve_nlp_once", fails)
    with pytest.raises(RuntimeError):
        backends.solve_nlp(None, "ipopt", 10, {})
    assert calls == ["apply", "solve", "trim", "solve", "trim", "solve", "trim"]
