"""A result folder replaced as a set: prepared beside its target, swapped in with one rename.

``hatopt solve`` writes a dozen files into ``OUT/NAME/``; replacing them one by one (even each
atomically) leaves a mix of old and new files when the run dies in between (a full disk, Ctrl-C,
SIGTERM, SIGKILL). Here the whole set is written into a sibling folder ``OUT/.NAME.new-PID``
first; only when it is complete does it take the place of ``OUT/NAME``:

* on Linux with one ``renameat2(RENAME_EXCHANGE)``, which swaps the two folders atomically
  (the old set is then in the sibling folder, and is deleted);
* elsewhere (or on a file system without it) with two renames: ``NAME`` aside to
  ``.NAME.old-PID``, then the new set to ``NAME``. A run killed between the two leaves no
  ``NAME``; :func:`recover` (called by every later :func:`staged`) puts the complete new set
  in place, since a ``.new`` folder is only ever renamed once it is complete.

Files in ``OUT/NAME/`` that the run does not write (``hatopt pareto``'s, ``hatopt export``'s,
figures kept by ``--no-plots``) are carried over into the new set by hard links (copies where
links fail), so a solve replaces its own files and keeps the others.

Leftover sibling folders of runs that were killed (their process is gone) are removed by the
next run on the same folder. :data:`state` tells the command line which set is in place when a
run is interrupted (``phase``: ``"preparing"``: the old set is intact; ``"published"``: the new
set is complete in place).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import os
import re
import shutil
import signal
import threading
from dataclasses import dataclass
from pathlib import Path

_RENAME_EXCHANGE = 2  # linux/fs.h
_AT_FDCWD = -100


@dataclass
class PublishState:
    """Where the run being published stands: the folder, and ``phase`` (None, "preparing", "published")."""

    folder: Path | None = None
    phase: str | None = None


state = PublishState()


class OutputError(ValueError):
    """A result folder that cannot be written (found before anything is written); the message
    names the path and the reason."""


def check_writable(path: str | Path, option: str = "--out", file: bool = False) -> None:
    """Raise :class:`OutputError` unless ``path`` (``OUT/NAME``, a result folder; with ``file``,
    a file such as ``OUT/comparison.md``) can be written: nothing of the other kind at ``path``,
    no regular file on the way to it, and the nearest existing folder above it writable (a new
    set is prepared beside ``OUT/NAME``). Creates nothing."""
    path = Path(path)
    if file and path.is_dir():
        raise OutputError(f"{option} {path.parent}: {path} is a folder, not a file")
    if not file and os.path.lexists(path) and not path.is_dir():
        raise OutputError(f"{option} {path.parent}: {path} is a file, not a result folder")
    existing = path.parent
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{option} {path.parent}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path.parent}: {existing} is not writable (permission denied)")


def _sibling(folder: Path, kind: str, pid: int | None = None) -> Path:
    return folder.parent / f".{folder.name}.{kind}-{os.getpid() if pid is None else pid}"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a folder of a live run is not stale)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _leftovers(folder: Path) -> list[tuple[str, int, Path]]:
    """(kind, pid, path) of the sibling folders ``.NAME.new-PID`` / ``.NAME.old-PID`` of ``folder``."""
    pattern = re.compile(rf"^\.{re.escape(folder.name)}\.(new|old)-(\d+)$")
    found = []
    try:
        entries = list(os.scandir(folder.parent))
    except OSError:
        return []
    for entry in entries:
        match = pattern.match(entry.name)
        if match:
            found.append((match.group(1), int(match.group(2)), Path(entry.path)))
    return found


def recover(folder: str | Path) -> None:
    """Finish or undo what a killed run left beside ``folder``: when ``folder`` is missing and a
    dead run had put the old set aside, its new set (complete, or it would not have been moved)
    goes in place, else the old set goes back; then every dead run's sibling folder is removed."""
    folder = Path(folder)
    dead = [(kind, pid, path) for kind, pid, path in _leftovers(folder) if not _alive(pid)]
    if not os.path.lexists(folder):
        for kind, pid, path in dead:
            if kind == "old":
                newer = _sibling(folder, "new", pid)
                os.rename(newer if newer.is_dir() else path, folder)
                break
    for _, _, path in _leftovers(folder):
        if path.exists() and not _alive(int(path.name.rsplit("-", 1)[1])):
            shutil.rmtree(path, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where that is unavailable."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _carry_over(old: Path, new: Path, owned) -> None:
    """Link (else copy) into ``new`` every entry of ``old`` that the new set does not have and
    does not own (``owned(name)``: a file of the set, even when this run does not write it)."""
    for entry in os.scandir(old):
        target = new / entry.name
        if os.path.lexists(target) or entry.name.startswith(".") or owned(entry.name):
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.copytree(entry.path, target, symlinks=True)
            continue
        try:
            os.link(entry.path, target, follow_symlinks=False)
        except OSError:
            shutil.copy2(entry.path, target, follow_symlinks=False)


def _publish(staging: Path, folder: Path, owned) -> None:
    """Put the complete set ``staging`` in the place of ``folder`` (see the module's docstring)."""
    if not os.path.lexists(folder):
        os.rename(staging, folder)
        state.phase = "published"
        return
    _carry_over(folder, staging, owned)
    if _exchange(staging, folder):
        state.phase = "published"
        shutil.rmtree(staging, ignore_errors=True)  # now the old set
        return
    aside = _sibling(folder, "old")
    os.rename(folder, aside)
    os.rename(staging, folder)
    state.phase = "published"
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM (delivered right after the block) while the set is being swapped,
    so that :data:`state` always says which set is in place when the interruption arrives."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def staged(folder: str | Path, owned=lambda name: False):
    """Yield an empty sibling folder to write a whole result set into; on leaving the block
    normally it replaces ``folder`` as one set (see the module's docstring); on any exception
    (a write failing, Ctrl-C) it is removed and ``folder`` is exactly as it was.

    ``owned(name)``: whether a file of the old folder belongs to the set (it then goes with the
    old set even when the new one lacks it); the others are carried over."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    recover(folder)
    if os.path.lexists(folder) and not folder.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "is a file, not a result folder", str(folder))
    staging = _sibling(folder, "new")
    shutil.rmtree(staging, ignore_errors=True)
    state.folder, state.phase = folder, "preparing"
    try:
        staging.mkdir()
        yield staging
        with _signals_held():
            _publish(staging, folder, owned)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
