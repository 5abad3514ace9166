"""The ``hatopt`` console script and ``python -m hatopt``: signals guarded before the heavy imports.

Importing the command line takes a second or more (CasADi, Pinocchio, rich); a Ctrl-C or
SIGTERM in that time would otherwise be a ``KeyboardInterrupt`` traceback or death by signal.
So the handlers of :mod:`hatopt.signals` go in first, and only then is ``hatopt.cli`` imported.
"""

from __future__ import annotations


def main() -> None:
    """Run the command line (see :mod:`hatopt.cli`)."""
    from hatopt import signals

    signals.guard_startup()
    from hatopt.cli import run

    signals.raise_on_signals()
    run()
