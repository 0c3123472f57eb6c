"""Arm4D IO-RAC experiment 'disturbance' (see iorac_mj.studies.arm4d). Run: python -m experiments.arm4d_disturbance --help"""

import sys

from iorac_mj.cli import run_main
from iorac_mj.studies.arm4d import run_experiment


def main(argv=None) -> int:
    return run_experiment("disturbance", argv)


if __name__ == "__main__":
    sys.exit(run_main(main))
