"""``python -m ddmr_mj.reproduce``, the same command as ``ddmr-mj reproduce``."""

import sys

from ddmr_mj.study.reproduce import main

if __name__ == "__main__":
    sys.exit(main())
