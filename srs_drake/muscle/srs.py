"""Short-range stiffness (SRS) element: the law and its constants.

The SRS element acts in parallel with the contractile and passive elements
(SPEC section 2.3). With ``dl~ = (lM - lM_ref) / lM0`` the normalized fiber
stretch since the reference length and ``a_b`` the activation at onset::

    F_SRS / F0 = gamma * a_b * fL(lM~) * s(dl~)
    s(dl~)     = 0        if dl~ <= 0
               = dl~      if 0 < dl~ < delta
               = delta    if dl~ >= delta

``s`` is the *stretch function* here. The constants follow from single-fiber
measurements (Getz, Cooke, Lehman 1998, Biophys J 75:2971): a normalized force
change of 0.208 per nm of stretch of a half-sarcomere, a critical stretch of
7.7 nm per half-sarcomere, and an optimal sarcomere length of 2.7 um, that is
a 1350 nm half-sarcomere. Normalizing by the half-sarcomere length gives
``gamma = 0.208 * 1350 = 280.8`` and ``delta = 7.7 / 1350 = 5.70e-3``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from srs_drake.errors import SrsDrakeError, shown
from srs_drake.muscle._ops import clip, is_float

GETZ_FORCE_PER_NM = 0.208
"""Normalized force change per nm of half-sarcomere stretch (Getz et al. 1998)."""
GETZ_CRITICAL_STRETCH_NM = 7.7
"""Half-sarcomere stretch at which cross-bridges start to slip, nm (Getz et al. 1998)."""
OPTIMAL_SARCOMERE_LENGTH_UM = 2.7
"""Optimal sarcomere length, um."""


class SrsConstants(NamedTuple):
    gamma: float
    """SRS constant: normalized force per unit normalized fiber stretch."""
    delta: float
    """Critical normalized fiber stretch."""


def srs_constants(
    force_per_nm: float = GETZ_FORCE_PER_NM,
    critical_stretch_nm: float = GETZ_CRITICAL_STRETCH_NM,
    optimal_sarcomere_length_um: float = OPTIMAL_SARCOMERE_LENGTH_UM,
) -> SrsConstants:
    """Derive ``gamma`` and ``delta`` from single-fiber numbers.

    A stretch of ``x`` nm per half-sarcomere is a normalized stretch of
    ``x / L_half`` with ``L_half = 1000 * optimal_sarcomere_length_um / 2`` nm, so
    ``gamma = force_per_nm * L_half`` and ``delta = critical_stretch_nm / L_half``.
    """
    for name, value in (
        ("force_per_nm", force_per_nm),
        ("critical_stretch_nm", critical_stretch_nm),
        ("optimal_sarcomere_length_um", optimal_sarcomere_length_um),
    ):
        if not (math.isfinite(value) and value > 0):
            raise SrsDrakeError(f"srs_constants: {name} must be positive and finite, got "
                                f"{shown(value)}")
    half_sarcomere_nm = 1000.0 * optimal_sarcomere_length_um / 2.0
    return SrsConstants(
        gamma=force_per_nm * half_sarcomere_nm,
        delta=critical_stretch_nm / half_sarcomere_nm,
    )


SRS_GAMMA, SRS_DELTA = srs_constants()


def srs_stretch_piecewise(stretch, delta=SRS_DELTA):
    """Exact stretch function ``s(dl~) = min(max(dl~, 0), delta)``."""
    return clip(stretch, 0.0, delta)


def _softplus(x, width):
    """``width * log(1 + exp(x / width))``, evaluated without overflow.

    Written as ``(x + |x|)/2 + width * log(1 + exp(-|x| / width))``, whose
    first derivative is exactly 1/2 at ``x = 0`` whatever ``d|x|/dx`` an
    autodiff type returns there.
    """
    if is_float(x):
        return width * np.logaddexp(0.0, np.asarray(x, dtype=float) / width)
    # numpy reads the floating-point flags after object loops, and pydrake's
    # symbolic arithmetic leaves the "invalid" flag set without a NaN result.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        ax = np.abs(x)
        return 0.5 * (x + ax) + width * np.log(1.0 + np.exp(-ax / width))


def _logistic(z):
    """``1 / (1 + exp(-z))`` without overflow."""
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def srs_stretch_smooth(stretch, delta=SRS_DELTA, width=1e-4):
    """Smooth stretch function ``s_w(dl~) = sp_w(dl~) - sp_w(dl~ - delta)``.

    ``sp_w(x) = w log(1 + exp(x / w))`` is the softplus of width ``w``; it
    replaces the ramp ``max(x, 0)`` at both kinks. ``s_w`` is infinitely
    differentiable, increasing, and bounded by ``[0, delta]``. Its error
    against the piecewise law is largest at the kinks (``w ln 2`` at
    ``dl~ = 0``) and at a distance ``d`` from the nearest kink is at most
    ``2 w exp(-d / w)``, so it converges to the piecewise law as ``w -> 0``.
    """
    return _softplus(stretch, width) - _softplus(stretch - delta, width)


def srs_stretch(stretch, delta=SRS_DELTA, width=0.0):
    """Stretch function: piecewise when ``width == 0``, smooth otherwise.

    ``width`` must be a float (it selects the law); ``stretch`` and ``delta``
    may be any supported scalar type.
    """
    if width == 0.0:
        return srs_stretch_piecewise(stretch, delta)
    return srs_stretch_smooth(stretch, delta, width)



def srs_stretch_and_derivative(stretch, delta=SRS_DELTA, width=0.0):
    """``(s, ds/d(dl~))`` for floats, sharing the exponentials of the smooth law."""
    stretch = np.asarray(stretch, dtype=float)
    if width == 0.0:
        inside = (stretch >= 0.0) & (stretch < delta)
        return np.clip(stretch, 0.0, delta), inside.astype(float)
    u0, u1 = stretch / width, (stretch - delta) / width
    value = width * (np.logaddexp(0.0, u0) - np.logaddexp(0.0, u1))
    return value, _logistic(u0) - _logistic(u1)


