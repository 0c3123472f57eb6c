"""Barrett WAM joint-space control study (see iorac_mj.studies.wam).
Run: python -m experiments.wam_joint_control --help"""

import sys

from iorac_mj.scenarios.registry import study_for
from iorac_mj.studies.base import study_main

main = study_main(study_for("wam_joint_control"))

if __name__ == "__main__":
    sys.exit(main())
