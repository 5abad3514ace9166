"""SIGINT and SIGTERM for the command line: one line and exit code 130 or 143, at any moment.

Two regimes, because Python's imports take a second or more (CasADi, Pinocchio, matplotlib)
and a ``KeyboardInterrupt`` raised inside an import is a traceback:

* :func:`guard_startup`, called first thing by the entry point (``hatopt.entry``), before
  the heavy imports: a signal then prints one line and ends the process at once
  (``os._exit``): nothing has been written yet, so there is nothing to clean up;
* :func:`raise_on_signals`, once the command line is loaded: SIGINT raises
  ``KeyboardInterrupt`` (Python's default) and SIGTERM raises :class:`Terminated`, a
  ``KeyboardInterrupt`` too, so every ``except KeyboardInterrupt`` that cleans up (the solver
  stopping at its next iteration, the staged result folder being removed) handles both; the
  command line turns them into its one line and :func:`exit_code`.

This module imports only the standard library, so that it is loaded in milliseconds.
"""

from __future__ import annotations

import os
import signal

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + the signal's number, the shell's convention
NAMES = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)"}


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: handled like Ctrl-C, but the exit code is 143."""


def exit_code(interruption: BaseException) -> int:
    """130 for Ctrl-C (SIGINT), 143 for SIGTERM."""
    return EXIT_CODES[signal.SIGTERM if isinstance(interruption, Terminated) else signal.SIGINT]


def interruption_for(signum: int) -> KeyboardInterrupt:
    """The exception a signal becomes: ``KeyboardInterrupt`` for SIGINT, :class:`Terminated` for SIGTERM."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def what(interruption: BaseException) -> str:
    """"interrupted" (Ctrl-C) or "terminated (SIGTERM)", the start of the one line."""
    return NAMES[signal.SIGTERM if isinstance(interruption, Terminated) else signal.SIGINT]


def _exit_at_once(signum, frame):
    os.write(2, f"{NAMES[signum]} while starting: nothing written\n".encode())
    os._exit(EXIT_CODES[signum])


def guard_startup() -> None:
    """Until :func:`raise_on_signals`: SIGINT or SIGTERM ends the process with one line and its exit code."""
    for signum in EXIT_CODES:
        signal.signal(signum, _exit_at_once)


def _raise(signum, frame):
    raise interruption_for(signum)


def raise_on_signals() -> None:
    """From now on SIGINT raises ``KeyboardInterrupt`` and SIGTERM :class:`Terminated`."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise)
