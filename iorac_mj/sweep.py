"""``python -m iorac_mj.sweep``: an experiment over seeds and a grid of its options
(:mod:`iorac_mj.bench.sweep`, where the sweep lives beside the benchmark)."""

import sys

from iorac_mj.bench.sweep import main

if __name__ == "__main__":
    sys.exit(main())
