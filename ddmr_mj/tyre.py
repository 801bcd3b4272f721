"""``python -m ddmr_mj.tyre``, the same as ``ddmr-mj tyre`` (:mod:`ddmr_mj.model.tyre`)."""

import sys

from ddmr_mj.model.tyre import main

if __name__ == "__main__":
    sys.exit(main())
