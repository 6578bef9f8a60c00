"""Reference values of OpenSim's SimmSpline on random knots.

Development script (needs ``pip install opensim``). Builds SimmSplines with 2
to 17 random knots, evaluates value and first derivative with OpenSim on a
grid that extends past both ends (to cover extrapolation), and writes
``tests/fixtures/opensim_simmspline.json`` for ``tests/test_osim_functions.py``.

Run from the repository root::

    python tests/reference/make_opensim_spline_reference.py
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import opensim as osim

OUT = Path(__file__).resolve().parents[1] / "fixtures" / "opensim_simmspline.json"


def main() -> None:
    rng = np.random.default_rng(20261213)
    cases = []
    for n in (2, 3, 4, 5, 7, 12, 17):
        x = np.sort(rng.uniform(-2.0, 2.0, n))
        y = rng.normal(size=n)
        spline = osim.SimmSpline()
        for xi, yi in zip(x, y):
            spline.addPoint(float(xi), float(yi))
        grid = np.linspace(x[0] - 0.5, x[-1] + 0.5, 97)
        arg = osim.Vector(1, 0.0)
        values, slopes = [], []
        for g in grid:
            arg.set(0, float(g))
            values.append(spline.calcValue(arg))
            slopes.append(spline.calcDerivative(osim.StdVectorInt([0]), arg))
        cases.append({"x": x.tolist(), "y": y.tolist(), "grid": grid.tolist(),
                      "value": values, "derivative": slopes})
    data = {
        "source": "OpenSim SimmSpline.calcValue / calcDerivative",
        "opensim_version": osim.__version__,
        "python": platform.python_version(),
        "script": "tests/reference/make_opensim_spline_reference.py",
        "cases": cases,
    }
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
