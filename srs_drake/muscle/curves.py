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
that dispatch on those types.

Constants and their provenance:

- Tendon (``c1, c2, c3``) and passive fiber (``kPE, e0``) curves: as published.
  OpenSim 4.6's ``DeGrooteFregly2016Muscle`` changed both (its tendon curve
  passes through (1, 0) and reaches 1 at 4.9 % strain; its passive curve is
  shifted to be zero at ``lM~ = 0.2``); ``tests/test_opensim_reference.py``
  measures and documents the differences.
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

import numpy as np

from srs_drake.muscle._ops import asinh

# Tendon force-length, fT(lT~) = c1 * exp(kT * (lT~ - c2)) - c3.
TENDON_C1 = 0.2
TENDON_C2 = 0.995
TENDON_C3 = 0.25
DEFAULT_TENDON_STIFFNESS = 35.0  # kT

# Active force-length: three Gaussian-like terms (b1, b2, b3, b4) per row.
ACTIVE_FL_B = np.array(
    [
        [0.814483478343008, 1.055033428970575, 0.162384573599574, 0.063303448465465],
        [0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188],
        [0.1, 1.0, 0.5 * math.sqrt(0.5), 0.0],
    ]
)

# Passive fiber force-length.
PASSIVE_KPE = 4.0
PASSIVE_E0 = 0.6

# Force-velocity, fV(v~) = d1 * asinh(d2 * v~ + d3) + d4.
FV_D2 = -8.149
FV_D3 = -0.374
# Solve d1 * asinh(d3) + d4 = 1 and d1 * asinh(d3 - d2) + d4 = 0.
FV_D1 = 1.0 / (math.asinh(FV_D3) - math.asinh(FV_D3 - FV_D2))
FV_D4 = 1.0 - FV_D1 * math.asinh(FV_D3)
PUBLISHED_FV_D1 = -0.318
PUBLISHED_FV_D4 = 0.886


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
    g, u, width, b4 = _gaussian_terms(lM_norm)
    return (-g * u * (1.0 - b4 * u) / width).sum(axis=0)


def active_force_length_and_derivative(lM_norm):
    """``(fL, dfL/dl)`` from one evaluation of the Gaussian terms (floats)."""
    g, u, width, b4 = _gaussian_terms(lM_norm)
    return g.sum(axis=0), (-g * u * (1.0 - b4 * u) / width).sum(axis=0)


_PASSIVE_DENOM = math.exp(PASSIVE_KPE) - 1.0


def passive_force_length(lM_norm):
    """Passive fiber force ``fPE(l) = (exp(kPE (l - 1) / e0) - 1) / (exp(kPE) - 1)``.

    Zero at ``l = 1``; slightly negative (down to -0.0187) for shorter fibers,
    as published.
    """
    return (np.exp(PASSIVE_KPE * (lM_norm - 1.0) / PASSIVE_E0) - 1.0) / _PASSIVE_DENOM


def passive_force_length_derivative(lM_norm):
    """``dfPE/dl = kPE / e0 * exp(kPE (l - 1) / e0) / (exp(kPE) - 1)``."""
    return (
        (PASSIVE_KPE / PASSIVE_E0)
        * np.exp(PASSIVE_KPE * (lM_norm - 1.0) / PASSIVE_E0)
        / _PASSIVE_DENOM
    )


def passive_force_length_inverse(fPE):
    """Fiber length for a passive force: ``l = 1 + e0 / kPE * log(1 + fPE (exp(kPE) - 1))``.

    Defined for ``fPE > -1 / (exp(kPE) - 1)``.
    """
    return 1.0 + (PASSIVE_E0 / PASSIVE_KPE) * np.log(1.0 + fPE * _PASSIVE_DENOM)


def tendon_force_length(lT_norm, kT=DEFAULT_TENDON_STIFFNESS):
    """Tendon force ``fT(lT~) = c1 exp(kT (lT~ - c2)) - c3``."""
    return TENDON_C1 * np.exp(kT * (lT_norm - TENDON_C2)) - TENDON_C3


def tendon_force_length_derivative(lT_norm, kT=DEFAULT_TENDON_STIFFNESS):
    """``dfT/dlT~ = c1 kT exp(kT (lT~ - c2))``, which equals ``kT (fT + c3)``."""
    return TENDON_C1 * kT * np.exp(kT * (lT_norm - TENDON_C2))


def tendon_force_length_inverse(fT, kT=DEFAULT_TENDON_STIFFNESS):
    """Tendon length for a force: ``lT~ = c2 + log((fT + c3) / c1) / kT``, for ``fT > -c3``."""
    return TENDON_C2 + np.log((fT + TENDON_C3) / TENDON_C1) / kT


def force_velocity(v_norm):
    """Force-velocity multiplier ``fV(v~) = d1 asinh(d2 v~ + d3) + d4``."""
    return FV_D1 * asinh(FV_D2 * v_norm + FV_D3) + FV_D4


def force_velocity_derivative(v_norm):
    """``dfV/dv~ = d1 d2 / sqrt((d2 v~ + d3)^2 + 1)``."""
    z = FV_D2 * v_norm + FV_D3
    return FV_D1 * FV_D2 / np.sqrt(z * z + 1.0)


def force_velocity_and_derivative(v_norm):
    """``(fV, dfV/dv~)`` sharing one square root (floats)."""
    z = FV_D2 * v_norm + FV_D3
    root = np.sqrt(z * z + 1.0)
    return FV_D1 * np.log(z + root) + FV_D4, FV_D1 * FV_D2 / root


def force_velocity_inverse(fV):
    """Fiber velocity for a multiplier: ``v~ = (sinh((fV - d4) / d1) - d3) / d2``."""
    return (np.sinh((fV - FV_D4) / FV_D1) - FV_D3) / FV_D2


def force_velocity_inverse_derivative(fV):
    """``dv~/dfV = cosh((fV - d4) / d1) / (d1 d2)``."""
    return np.cosh((fV - FV_D4) / FV_D1) / (FV_D1 * FV_D2)
