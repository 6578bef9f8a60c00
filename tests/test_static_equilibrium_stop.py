"""``static_equilibrium`` stops each muscle where it has converged.

The case is the one that stopped ``srs-drake study --quick`` on 2026-12-25: the ankle
stiffness measure (0.1 deg dorsiflexion, SRS reference held at the posture) of a fitted SRS
pick on the opensim-backward trial, standing2d, smooth SRS law (width 1e-4). Iterating every
muscle until all had converged let rounding-size residuals of one sign walk gastroc_r (#6)
away from its root, and the solve reported no convergence. The check is independent of the
solver: at the returned forces every muscle's isometric residual is at rounding level."""

from __future__ import annotations

import numpy as np

from srs_drake.muscle import mechanics
from srs_drake.musculoskeletal.model_files import load_model_description

MTU_LENGTH = [0.41512267522372154, 0.24434389876245285, 0.2069145753434517,
              0.2627168859007285, 0.41652910783422314, 0.18615577659610527,
              0.45519239505956954, 0.29750339358608824, 0.2974779019504263]
ACTIVATION = [0.01, 0.01, 0.02669989394779507, 0.052453988741025886, 0.10051682837847864,
              0.01, 0.047878513810546086, 0.01, 0.01]
REFERENCE = [0.0881756254059935, 0.1690886065798332, 0.07968645285955836,
             0.10225776284850288, 0.10344580644046801, 0.05012804551765191,
             0.0641214668193051, 0.05090839665429264, 0.07445464159883951]


def test_each_muscle_stops_at_its_root():
    p = load_model_description("standing2d").muscle_parameters.replace(
        srs_smoothing_width=1e-4, srs_reference_fiber_length=np.array(REFERENCE),
        onset_activation=np.array(ACTIVATION))
    lMT, a = np.array(MTU_LENGTH), np.array(ACTIVATION)
    F = mechanics.static_equilibrium(lMT, a, p, names=p.names, capture_reference=False)
    r = mechanics.isometric_residual(F, lMT, a, p, capture_reference=False).residual
    assert np.all(np.abs(r) < 1e-13), dict(zip(p.names, r))
    assert np.all((F > 0) & (F < 5))
