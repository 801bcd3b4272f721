"""Reproduce the paper's uncertainty study (Figs. 9-19): ``ddmr-mj reproduce``, kept here
for the experiments directory's one-script-per-study layout (see :mod:`ddmr_mj.study.reproduce`).
"""

import sys

from ddmr_mj.study.reproduce import main

if __name__ == "__main__":
    sys.exit(main())
