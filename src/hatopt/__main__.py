"""``python -m hatopt`` runs the command line (same as the ``hatopt`` script, see ``hatopt.entry``)."""

from hatopt.entry import main

main()
