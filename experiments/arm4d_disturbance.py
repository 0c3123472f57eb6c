"""Arm4D IO-RAC experiment 'disturbance' (see iorac_mj.studies.arm4d). Run: python -m experiments.arm4d_disturbance --help"""

import sys

from iorac_mj.scenarios.registry import study_for
from iorac_mj.studies.base import study_main

main = study_main(study_for("arm4d_disturbance"))

if __name__ == "__main__":
    sys.exit(main())
