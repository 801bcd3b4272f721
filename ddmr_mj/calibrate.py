"""``python -m ddmr_mj.calibrate``, the same command as ``ddmr-mj calibrate``."""

import sys

from ddmr_mj.study.calibrate import main

if __name__ == "__main__":
    sys.exit(main())
