"""Torque-fit comparison table (SPEC 5) on the synthetic trials.

No SRS / SRS x tendon stiffness x1 / x2, at the trade-off pick and with w = 0, for
the synthetic forward and backward trials and 50 and 100 ms windows::

    python analysis/torque_fit.py --out results/torque_fit
"""

import sys

from srs_drake.fit.table import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
