"""TAWE IO-RAC without wrist kinematic identification (see iorac_mj.studies.tawe).
Run: python -m experiments.tawe_no_wki --help"""

import sys

from iorac_mj.cli import run_main
from iorac_mj.studies.tawe import run_experiment


def main(argv=None) -> int:
    return run_experiment(argv)


if __name__ == "__main__":
    sys.exit(run_main(main))
