"""TAWE IO-RAC without wrist kinematic identification (see iorac_mj.studies.tawe).
Run: python -m experiments.tawe_no_wki --help"""

import sys

from iorac_mj.scenarios.registry import study_for
from iorac_mj.studies.base import study_main

main = study_main(study_for("tawe_no_wki"))

if __name__ == "__main__":
    sys.exit(main())
