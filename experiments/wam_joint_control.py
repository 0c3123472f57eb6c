"""Barrett WAM joint-space control study (see iorac_mj.studies.wam).
Run: python -m experiments.wam_joint_control --help"""

import sys

from iorac_mj.cli import run_main
from iorac_mj.studies.wam import main

if __name__ == "__main__":
    sys.exit(run_main(main))
