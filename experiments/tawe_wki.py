"""TAWE with wrist kinematics identification and tremor suppression: the three 120 s
cases of Fig. 6 (see iorac_mj.studies.tawe_wki). Run: python -m experiments.tawe_wki --help"""

import sys

from iorac_mj.scenarios.registry import study_for
from iorac_mj.studies.base import study_main

main = study_main(study_for("tawe_wki"))

if __name__ == "__main__":
    sys.exit(main())
