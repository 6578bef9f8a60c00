"""Reference values of the De Groote et al. (2016) curves from OpenSim.

Development script: it needs the ``opensim`` package (``pip install opensim``),
which the package and its default tests do not. It evaluates the curve methods
of OpenSim's ``DeGrooteFregly2016Muscle`` (default properties) on fixed grids
and writes them to ``tests/fixtures/opensim_degroote2016_curves.json``, which
``tests/test_opensim_reference.py`` compares against ``srs_drake.muscle.curves``.

Run from the repository root::

    python tests/reference/make_opensim_curve_reference.py
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path

import numpy as np
import opensim as osim

OUT = Path(__file__).resolve().parents[1] / "fixtures" / "opensim_degroote2016_curves.json"


def main() -> None:
    muscle = osim.DeGrooteFregly2016Muscle()
    # OpenSim builds its internal tendon and passive constants when the
    # properties are finalized.
    muscle.finalizeFromProperties()

    fiber_lengths = np.linspace(0.2, 1.8, 81)
    velocities = np.linspace(-1.0, 1.0, 81)
    fv_values = np.linspace(0.05, 1.75, 69)
    tendon_lengths = np.linspace(0.99, 1.06, 71)
    tendon_forces = np.linspace(0.0, 2.0, 41)

    strain_tendon = muscle.get_tendon_strain_at_one_norm_force()
    strain_passive = muscle.get_passive_fiber_strain_at_one_norm_force()
    c1, c2, c3 = 0.2, 0.995, 0.25
    kT_opensim = math.log((1.0 + c3) / c1) / (1.0 + strain_tendon - c2)

    data = {
        "source": "OpenSim DeGrooteFregly2016Muscle, default properties",
        "opensim_version": osim.__version__,
        "python": platform.python_version(),
        "script": "tests/reference/make_opensim_curve_reference.py",
        "properties": {
            "tendon_strain_at_one_norm_force": strain_tendon,
            "passive_fiber_strain_at_one_norm_force": strain_passive,
            "active_force_width_scale": muscle.get_active_force_width_scale(),
            "implied_tendon_stiffness_kT": kT_opensim,
        },
        "active_force_length": {
            "normalized_fiber_length": fiber_lengths.tolist(),
            "value": [muscle.calcActiveForceLengthMultiplier(x) for x in fiber_lengths],
            "derivative": [
                muscle.calcActiveForceLengthMultiplierDerivative(x) for x in fiber_lengths
            ],
        },
        "passive_force_length": {
            "normalized_fiber_length": fiber_lengths.tolist(),
            "value": [muscle.calcPassiveForceMultiplier(x) for x in fiber_lengths],
            "derivative": [muscle.calcPassiveForceMultiplierDerivative(x) for x in fiber_lengths],
        },
        "force_velocity": {
            "normalized_fiber_velocity": velocities.tolist(),
            "value": [muscle.calcForceVelocityMultiplier(v) for v in velocities],
        },
        "force_velocity_inverse": {
            "force_velocity_multiplier": fv_values.tolist(),
            "value": [muscle.calcForceVelocityInverseCurve(f) for f in fv_values],
        },
        "tendon_force_length": {
            "normalized_tendon_length": tendon_lengths.tolist(),
            "value": [muscle.calcTendonForceMultiplier(x) for x in tendon_lengths],
            "derivative": [muscle.calcTendonForceMultiplierDerivative(x) for x in tendon_lengths],
        },
        "tendon_force_length_inverse": {
            "normalized_tendon_force": tendon_forces.tolist(),
            "value": [muscle.calcTendonForceLengthInverseCurve(f) for f in tendon_forces],
        },
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
