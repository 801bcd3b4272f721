"""``python -m ddmr_mj.montecarlo``, the same command as ``ddmr-mj montecarlo``."""

import sys

from ddmr_mj.study.montecarlo import main

if __name__ == "__main__":
    sys.exit(main())
