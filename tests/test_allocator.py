"""planners.allocator: freed blocks stay in the process (no fresh pages for the next one), only
where asked; counted in page faults, not timed. Each case runs in its own interpreter, since the
settings are process-wide."""

import os
import platform
import subprocess
import sys

import pytest

PROBE = """
import resource
from hatopt.planners.allocator import keep_freed_memory
applied = keep_freed_memory()
block = bytearray(48 << 20); del block  # the first one may fault either way
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(4):
    block = bytearray(48 << 20); del block  # as MUMPS's workspace, allocated and freed every factorisation
print(applied, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 4)
"""

BLOCK_PAGES = (48 << 20) // os.sysconf("SC_PAGE_SIZE")


def probe(keep: str) -> tuple[bool, float]:
    env = {**os.environ, "HATOPT_KEEP_FREED_MEMORY": keep}
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, check=True)
    applied, faults = out.stdout.split()
    return applied == "True", float(faults)


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's")
def test_freed_blocks_are_reused_without_new_pages():
    applied, faults = probe("1")
    assert applied
    assert faults < 0.01 * BLOCK_PAGES  # 0 measured

    applied, faults = probe("0")  # glibc's defaults: a 48 MB block is mmapped and unmapped every time
    assert not applied
    assert faults > 0.9 * BLOCK_PAGES  # 12 289 of 12 288 pages measured


def test_every_solve_applies_the_settings_once(monkeypatch):
    """solve_nlp applies them before solving, and only the first call in a process does the work."""
    from types import SimpleNamespace

    from hatopt.planners import allocator, backends

    calls = []
    monkeypatch.setattr(allocator, "_applied", None)
    monkeypatch.setattr(allocator, "_apply", lambda: calls.append("apply") or True)
    monkeypatch.setattr(backends, "_solve_nlp_once",
                        lambda *args: calls.append("solve") or SimpleNamespace(success=True))
    for _ in range(2):
        backends.solve_nlp(None, "ipopt", 10, {})
    assert calls == ["apply", "solve", "solve"]
