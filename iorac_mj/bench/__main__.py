"""``python -m iorac_mj.bench``: the benchmark command (:mod:`iorac_mj.bench.benchmark`)."""

import sys

from iorac_mj.bench.benchmark import main

if __name__ == "__main__":
    sys.exit(main())
