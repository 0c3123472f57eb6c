"""Arm4D IO-RAC experiment 'link4' (see iorac_mj.studies.arm4d). Run: python -m experiments.arm4d_link4 --help"""

import sys

from iorac_mj.scenarios.registry import study_for
from iorac_mj.studies.base import study_main

main = study_main(study_for("arm4d_link4"))

if __name__ == "__main__":
    sys.exit(main())
