"""The ``hatopt`` console script and ``python -m hatopt``: signals guarded before the heavy imports.

Importing the command line takes a second or more (CasADi, Pinocchio, rich); a Ctrl-C or
SIGTERM in that time would otherwise be a ``KeyboardInterrupt`` traceback or death by signal.
So the handlers of :mod:`hatopt.signals` go in first, and only then is ``hatopt.cli`` imported.

Before any of them, OpenBLAS (CasADi's, under MUMPS; numpy's) gets one thread per process
unless the environment says otherwise: hatopt runs its own processes side by side (the
multi-start's starts, a lazy round's race, the two plans' checks), and BLAS threads on top of
them spin on the same cores (docs/measurements.md: Talos's solves 14.1 s with OpenBLAS's
default threads, 11.3 s with one; hat_3r end to end 6.7-7.1 s against 6.3-6.4 s).
"""

from __future__ import annotations

import os

BLAS_THREADS = {"OPENBLAS_NUM_THREADS": "1"}  # set unless already set, before the libraries load


def main() -> None:
    """Run the command line (see :mod:`hatopt.cli`)."""
    for name, value in BLAS_THREADS.items():
        os.environ.setdefault(name, value)
    from hatopt import signals

    signals.guard_startup()
    from hatopt.cli import run

    signals.raise_on_signals()
    run()
