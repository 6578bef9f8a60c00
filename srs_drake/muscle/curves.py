"""The muscle-tendon curves of De Groote et al. (2016), with derivatives and inverses.

De Groote F, Kinney AL, Rao AV, Fregly BJ (2016). Evaluation of direct
collocation optimal control problem formulations for solving the muscle
redundancy problem. Ann Biomed Eng 44:2922-2936, supplementary material.

All lengths, velocities and forces here are normalized (SPEC section 2):
fiber length by the optimal fiber length ``lM0``, tendon length by the tendon
slack length ``lTs``, fiber velocity by ``vmax * lM0`` and forces by the
maximum isometric force ``F0``. Positive fiber velocity is lengthening.

Every function is elementwise and accepts floats, numpy arrays, and arrays of
pydrake ``AutoDiffXd`` or symbolic ``Expression``; it uses only operations
that dispatch on those types. This module is the one place where a curve is
written: the muscle mechanics, the Drake system, the equilibria and the
activation problem all call these functions.

Curve sets. The tendon and passive fiber curves come in named sets
(``CURVE_SETS``), selected per model by ``MuscleParameters.curve_set``:

``degroote2016`` (the default, SPEC 2.1)
    Tendon ``fT = c1 exp(kT (lT~ - c2)) - c3 + shift(kT)`` with the published
    ``c1, c2, c3``; ``shift(35) = 0`` and for another stiffness the curve is
    shifted so that ``fT(1)`` keeps its kT = 35 value (De Groote's
    muscle-redundancy code, ``getShift``). Passive
    ``fPE = (exp(kPE (l - 1)/e0) - p0) / (exp(kPE) - 1)``, ``p0 = exp(kPE (0.2 - 1)/e0)``:
    zero at ``l = 0.2``, never negative above (its ``Fpparam``).
``degroote2016_printed``
    The forms printed in the 2016 paper: no tendon shift, and the passive curve
    with ``- 1`` instead of ``- p0``, which is negative below ``l = 1`` (a slack
    muscle then pushes). Kept to reproduce the paper's equations literally.
``opensim4.6``
    The tendon and passive curves of OpenSim 4.6's ``DeGrooteFregly2016Muscle``:
    ``fT = 0.2 (exp(kT (lT~ - 1)) - 1)`` (zero at slack length; OpenSim derives
    ``kT = ln 6 / strain`` from its ``tendon_strain_at_one_norm_force``, 0.049 by
    default, that is kT = 36.57) and the passive curve with denominator
    ``exp(kPE) - p0``. For measuring how much of a difference with OpenSim is
    the curves' (``tests/test_opensim_standing.py``).

All sets share the active force-length and force-velocity curves:

- Active force-length (``b``): as published; it peaks at 0.9994 near
  ``lM~ = 1`` and agrees with OpenSim's re-fitted curve to 6e-4.
- Force-velocity: ``d2`` and ``d3`` as published. The published ``d1 = -0.318``
  and ``d4 = 0.886`` are rounded so that ``fV(0) = 1.0023`` and
  ``fV(-1) = 0.0116``; here ``d1`` and ``d4`` are solved from ``fV(0) = 1`` and
  ``fV(-1) = 0`` (``d1 = -0.32113``, ``d4 = 0.88253``), which is also what
  OpenSim uses. An isometric fiber then produces exactly ``a * fL``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle._ops import asinh

DEFAULT_TENDON_STIFFNESS = 35.0  # kT of De Groote et al. (2016)

# Active force-length: three Gaussian-like terms (b1, b2, b3, b4) per row.
ACTIVE_FL_B = np.array(
    [
        [0.814483478343008, 1.055033428970575, 0.162384573599574, 0.063303448465465],
        [0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188],
        [0.1, 1.0, 0.5 * math.sqrt(0.5), 0.0],
    ]
)

# Passive fiber force-length shape.
PASSIVE_KPE = 4.0
PASSIVE_E0 = 0.6
PASSIVE_ZERO_LENGTH = 0.2  # lM~ where the SPEC 2.1 and OpenSim curves are zero

# Force-velocity, fV(v~) = d1 * asinh(d2 * v~ + d3) + d4.
FV_D2 = -8.149
FV_D3 = -0.374
# Solve d1 * asinh(d3) + d4 = 1 and d1 * asinh(d3 - d2) + d4 = 0.
FV_D1 = 1.0 / (math.asinh(FV_D3) - math.asinh(FV_D3 - FV_D2))
FV_D4 = 1.0 - FV_D1 * math.asinh(FV_D3)
PUBLISHED_FV_D1 = -0.318
PUBLISHED_FV_D4 = 0.886


class CurveSet(NamedTuple):
    """Constants of one set of tendon and passive fiber curves (module doc).

    Tendon: ``fT(lT~) = c1 exp(kT (lT~ - c2)) - c3 + shift(kT)`` with
    ``shift(kT) = c1 (exp(k_ref (1 - c2)) - exp(kT (1 - c2)))`` when
    ``shift_reference_stiffness`` ``k_ref`` is set (so ``fT(1)`` does not depend
    on ``kT``) and 0 otherwise. Passive:
    ``fPE(l) = (exp(kPE (l - 1)/e0) - passive_offset) / passive_denominator``.
    """

    name: str
    tendon_c1: float
    tendon_c2: float
    tendon_c3: float
    shift_reference_stiffness: float | None
    passive_offset: float
    passive_denominator: float
    description: str


_P0 = math.exp(PASSIVE_KPE * (PASSIVE_ZERO_LENGTH - 1.0) / PASSIVE_E0)

CURVE_SETS: dict[str, CurveSet] = {
    cs.name: cs
    for cs in (
        CurveSet("degroote2016", 0.2, 0.995, 0.25, DEFAULT_TENDON_STIFFNESS, _P0,
                 math.exp(PASSIVE_KPE) - 1.0,
                 "De Groote et al. 2016 with their code's corrections (SPEC 2.1): tendon "
                 "curve shifted for kT != 35, passive curve zero at lM~ = 0.2"),
        CurveSet("degroote2016_printed", 0.2, 0.995, 0.25, None, 1.0,
                 math.exp(PASSIVE_KPE) - 1.0,
                 "De Groote et al. 2016 as printed: no tendon shift, passive curve zero at "
                 "lM~ = 1 and negative below"),
        CurveSet("opensim4.6", 0.2, 1.0, 0.2, None, _P0, math.exp(PASSIVE_KPE) - _P0,
                 "OpenSim 4.6 DeGrooteFregly2016Muscle tendon and passive curves"),
    )
}
CURVE_SET_NAMES: tuple[str, ...] = tuple(CURVE_SETS)
DEFAULT_CURVE_SET = "degroote2016"


def get_curve_set(name: str | CurveSet) -> CurveSet:
    """The curve set of that name (``ValueError`` listing the known ones)."""
    if isinstance(name, CurveSet):
        return name
    try:
        return CURVE_SETS[name]
    except (KeyError, TypeError):
        raise SrsDrakeError(f"unknown curve set {name!r}; known: "
                            f"{', '.join(CURVE_SET_NAMES)}") from None


_DEFAULT = CURVE_SETS[DEFAULT_CURVE_SET]


# -- tendon ---------------------------------------------------------------------------------

def tendon_force_offset(kT=DEFAULT_TENDON_STIFFNESS, cs: CurveSet = _DEFAULT):
    """``c3 - shift(kT)``: the tendon curve is ``fT = c1 exp(kT (lT~ - c2)) - offset``.

    ``F~T + offset`` is then ``fT'(lT~) / kT``, the quantity the tendon's inverse
    takes the log of.
    """
    if cs.shift_reference_stiffness is None:
        return cs.tendon_c3
    one = 1.0 - cs.tendon_c2
    shift = cs.tendon_c1 * (math.exp(cs.shift_reference_stiffness * one) - np.exp(kT * one))
    return cs.tendon_c3 - shift


def tendon_force_length(lT_norm, kT=DEFAULT_TENDON_STIFFNESS, cs: CurveSet = _DEFAULT):
    """Tendon force ``fT(lT~) = c1 exp(kT (lT~ - c2)) - c3 + shift(kT)``."""
    return cs.tendon_c1 * np.exp(kT * (lT_norm - cs.tendon_c2)) - tendon_force_offset(kT, cs)


def tendon_force_length_derivative(lT_norm, kT=DEFAULT_TENDON_STIFFNESS,
                                   cs: CurveSet = _DEFAULT):
    """``dfT/dlT~ = c1 kT exp(kT (lT~ - c2))``, which equals ``kT (fT + offset)``."""
    return cs.tendon_c1 * kT * np.exp(kT * (lT_norm - cs.tendon_c2))


def tendon_force_length_inverse(fT, kT=DEFAULT_TENDON_STIFFNESS, cs: CurveSet = _DEFAULT):
    """Tendon length for a force: ``lT~ = c2 + log((fT + offset) / c1) / kT``."""
    return cs.tendon_c2 + np.log((fT + tendon_force_offset(kT, cs)) / cs.tendon_c1) / kT


# -- passive fiber --------------------------------------------------------------------------

def passive_force_length(lM_norm, cs: CurveSet = _DEFAULT):
    """Passive fiber force ``fPE(l) = (exp(kPE (l - 1) / e0) - p0) / D`` (curve set's p0, D).

    For the default set zero at ``l = 0.2`` and positive above.
    """
    return (np.exp(PASSIVE_KPE * (lM_norm - 1.0) / PASSIVE_E0) - cs.passive_offset) \
        / cs.passive_denominator


def passive_force_length_derivative(lM_norm, cs: CurveSet = _DEFAULT):
    """``dfPE/dl = kPE / e0 * exp(kPE (l - 1) / e0) / D``."""
    return (PASSIVE_KPE / PASSIVE_E0) * np.exp(PASSIVE_KPE * (lM_norm - 1.0) / PASSIVE_E0) \
        / cs.passive_denominator


def passive_force_length_inverse(fPE, cs: CurveSet = _DEFAULT):
    """Fiber length for a passive force: ``l = 1 + e0 / kPE * log(p0 + fPE D)``."""
    return 1.0 + (PASSIVE_E0 / PASSIVE_KPE) * np.log(cs.passive_offset
                                                     + fPE * cs.passive_denominator)


# -- active fiber ---------------------------------------------------------------------------

_B_COLUMNS = {ndim: tuple(ACTIVE_FL_B[:, j].reshape((3,) + (1,) * ndim) for j in range(4))
              for ndim in range(3)}


def _gaussian_terms(lM_norm):
    """Per-term values ``g_i`` and ``u_i = (l - b2) / (b3 + b4 l)``, shape (3, ...)."""
    lM_norm = np.asarray(lM_norm)
    b1, b2, b3, b4 = _B_COLUMNS.get(lM_norm.ndim) or tuple(
        ACTIVE_FL_B[:, j].reshape((3,) + (1,) * lM_norm.ndim) for j in range(4))
    width = b3 + b4 * lM_norm
    u = (lM_norm - b2) / width
    return b1 * np.exp(-0.5 * u * u), u, width, b4


def active_force_length(lM_norm):
    """Active force-length multiplier ``fL(l) = sum_i b1i exp(-(l - b2i)^2 / (2 (b3i + b4i l)^2))``.

    Not invertible (it rises and falls), so it has no inverse here.
    """
    g, _, _, _ = _gaussian_terms(lM_norm)
    return g.sum(axis=0)


def active_force_length_derivative(lM_norm):
    """``dfL/dl = -sum_i g_i u_i (1 - b4i u_i) / (b3i + b4i l)`` with ``u_i`` as above."""
    return active_force_length_and_derivative(lM_norm)[1]


def active_force_length_and_derivative(lM_norm):
    """``(fL, dfL/dl)`` from one evaluation of the Gaussian terms."""
    g, u, width, b4 = _gaussian_terms(lM_norm)
    return g.sum(axis=0), (-g * u * (1.0 - b4 * u) / width).sum(axis=0)


# -- force-velocity -------------------------------------------------------------------------

def force_velocity(v_norm):
    """Force-velocity multiplier ``fV(v~) = d1 asinh(d2 v~ + d3) + d4``."""
    return FV_D1 * asinh(FV_D2 * v_norm + FV_D3) + FV_D4


def force_velocity_derivative(v_norm):
    """``dfV/dv~ = d1 d2 / sqrt((d2 v~ + d3)^2 + 1)``."""
    return force_velocity_and_derivative(v_norm)[1]


def force_velocity_and_derivative(v_norm):
    """``(fV, dfV/dv~)`` sharing one square root."""
    z = FV_D2 * v_norm + FV_D3
    return FV_D1 * asinh(z) + FV_D4, FV_D1 * FV_D2 / np.sqrt(z * z + 1.0)


def force_velocity_inverse(fV):
    """Fiber velocity for a multiplier: ``v~ = (sinh((fV - d4) / d1) - d3) / d2``."""
    return (np.sinh((fV - FV_D4) / FV_D1) - FV_D3) / FV_D2


def force_velocity_inverse_derivative(fV):
    """``dv~/dfV = cosh((fV - d4) / d1) / (d1 d2)``."""
    return np.cosh((fV - FV_D4) / FV_D1) / (FV_D1 * FV_D2)
