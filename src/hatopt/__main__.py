"""``python -m hatopt`` runs the command line (same as the ``hatopt`` script)."""

from .cli import main

main()
