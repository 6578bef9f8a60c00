"""Forward perturbation grid: {no SRS, SRS} x {tendon stiffness x1, x2} x {forward, backward}.

Writes ``perturbation_grid.png`` (joint-angle changes), ``perturbation_grid.md`` (the
table: angle changes at 50/100 ms, COP range, SRS shares, ankle stiffness) and
``perturbation_grid.json``::

    python analysis/forward_perturbation.py --out results/perturbation_grid
"""

import sys

from srs_drake.perturbation.grid import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
