"""Arm4D IO-RAC experiment 'link34' (see iorac_mj.studies.arm4d). Run: python -m experiments.arm4d_link34 --help"""

import sys

from iorac_mj.cli import run_main
from iorac_mj.studies.arm4d import run_experiment


def main(argv=None) -> int:
    return run_experiment("link34", argv)


if __name__ == "__main__":
    sys.exit(run_main(main))
