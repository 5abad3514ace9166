"""The benchmark as a script: ``python benchmarks/bench.py [--short] [--repeats K] [--out PATH]``."""
import sys

from hatopt.bench import main

sys.exit(main())
