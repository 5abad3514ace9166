"""``python -m hatopt`` runs the command line (same as the ``hatopt`` script)."""

from hatopt.cli import main

main()
