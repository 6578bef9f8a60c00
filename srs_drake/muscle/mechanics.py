"""Vectorized muscle-tendon mechanics: explicit dynamics and static equilibrium.

Given the normalized tendon force ``F~T`` (the state), the MTU length ``lMT``
and velocity ``vMT``, and the activation ``a`` of N muscles, SPEC section 2.4::

    lT~   = fT^-1(F~T)                              tendon length (curves)
    lM    = sqrt((lMT - lTs lT~)^2 + h^2)          constant thickness h = lM0 sin(alpha0)
    cos a = (lMT - lTs lT~) / lM
    fV    = (F~T / cos a - fPE(lM~) - F~SRS) / (a_CE fL(lM~))     force balance
    vM    = vmax lM0 fV^-1(fV)
    dF~T/dt = fT'(lT~) (vMT - vM / cos a) / lTs = kT (F~T + c3) (vMT - vM / cos a) / lTs

with ``F~SRS = gamma a_b fL(lM~) s(dl~)``, ``dl~ = (lM - lM_ref)/lM0`` (module
``srs``).

Activation going to zero. The force balance divides by ``a_CE fL``. The
contractile element uses ``a_CE = max(a, a_min)`` with a per-muscle minimum
activation ``a_min`` (default 0.01, the ``minimum_activation`` of the
gait10dof18musc muscles in OpenSim). Below ``a_min`` the active force is that
of ``a_min``; the SRS element uses the onset activation ``a_b`` itself and so
vanishes with it. The explicit dynamics are therefore finite for every
``a`` in [0, 1].

Numerical guards, active only outside the physical domain (where an
error-controlled integrator rejects the step): ``F~T + c3`` is floored at
``1e-4`` (the tendon curve's inverse is a log), the fiber's length along the
tendon is floored at ``0.01 lM0``, and ``(fV - d4)/d1`` is clipped to
``[-6, 6]`` (|v~| below about 25), so the derivatives stay finite.

Functions take parameters as any object with the attributes of
``MuscleParameters`` (arrays of shape (N,)); they work on float arrays and,
except for the ``partials`` option and ``static_equilibrium``, on arrays of
``AutoDiffXd`` or ``Expression``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from srs_drake.muscle import curves
from srs_drake.muscle._ops import clip, maximum
from srs_drake.muscle.srs import (
    srs_stretch,
    srs_stretch_and_derivative,
    srs_stretch_derivative,
)

TENDON_FORCE_OFFSET_FLOOR = 1e-4
FIBER_PROJECTION_FLOOR = 0.01
FV_ARGUMENT_LIMIT = 6.0


class MuscleSolution(NamedTuple):
    """Everything the explicit dynamics compute, per muscle (arrays (N,))."""

    normalized_tendon_force: np.ndarray
    tendon_length: np.ndarray  # m
    fiber_length: np.ndarray  # m
    cos_pennation: np.ndarray
    sin_pennation: np.ndarray
    active_force_length: np.ndarray  # fL(lM~)
    passive_force: np.ndarray  # fPE(lM~), normalized
    srs_force: np.ndarray  # F_SRS / F0
    force_velocity: np.ndarray  # fV
    contractile_activation: np.ndarray  # a_CE
    fiber_velocity: np.ndarray  # m/s, + lengthening
    tendon_velocity: np.ndarray  # m/s
    normalized_tendon_force_derivative: np.ndarray  # dF~T/dt, 1/s


class DynamicsPartials(NamedTuple):
    """Diagonal partials of dF~T/dt with respect to each muscle's own inputs."""

    d_tendon_force: np.ndarray  # d(dF~T/dt)/dF~T, 1/s
    d_mtu_length: np.ndarray  # 1/(m s)
    d_mtu_velocity: np.ndarray  # 1/m
    d_activation: np.ndarray  # 1/s


def fiber_thickness(p) -> np.ndarray:
    """Constant fiber "thickness" ``h = lM0 sin(alpha0)`` [m]."""
    return p.optimal_fiber_length * np.sin(p.pennation_angle_at_optimal)


def tendon_length_from_force(normalized_tendon_force, p):
    """``lT = lTs fT^-1(F~T)`` [m], with the log's argument floored (module doc)."""
    q = maximum(normalized_tendon_force + curves.TENDON_C3, TENDON_FORCE_OFFSET_FLOOR)
    return p.tendon_slack_length * (
        curves.TENDON_C2 + np.log(q / curves.TENDON_C1) / p.tendon_stiffness
    )


def fiber_geometry(mtu_length, tendon_length, p):
    """Fiber length and pennation from ``lM cos(alpha) = lMT - lT``, ``lM sin(alpha) = h``.

    Returns ``(lM, cos(alpha), sin(alpha))``.
    """
    h = fiber_thickness(p)
    along = maximum(mtu_length - tendon_length, FIBER_PROJECTION_FLOOR * p.optimal_fiber_length)
    lM = np.sqrt(along * along + h * h)
    return lM, along / lM, h / lM


def solve(normalized_tendon_force, mtu_length, mtu_velocity, activation, p) -> MuscleSolution:
    """Explicit muscle-tendon dynamics (module doc) for any supported scalar type."""
    F = normalized_tendon_force
    lT = tendon_length_from_force(F, p)
    lM, cos_a, sin_a = fiber_geometry(mtu_length, lT, p)
    lM0 = p.optimal_fiber_length
    x = lM / lM0
    fl = curves.active_force_length(x)
    fpe = curves.passive_force_length(x)
    stretch = (lM - p.srs_reference_fiber_length) / lM0
    fsrs = p.srs_gamma * p.onset_activation * fl * srs_stretch(
        stretch, p.srs_delta, p.srs_smoothing_width
    )
    a_ce = maximum(activation, p.min_activation)
    fv = (F / cos_a - fpe - fsrs) / (a_ce * fl)
    y = clip((fv - curves.FV_D4) / curves.FV_D1, -FV_ARGUMENT_LIMIT, FV_ARGUMENT_LIMIT)
    v_norm = (np.sinh(y) - curves.FV_D3) / curves.FV_D2
    vM = v_norm * p.max_contraction_velocity * lM0
    vT = mtu_velocity - vM / cos_a
    q = maximum(F + curves.TENDON_C3, TENDON_FORCE_OFFSET_FLOOR)
    dF = p.tendon_stiffness * q * vT / p.tendon_slack_length
    return MuscleSolution(F, lT, lM, cos_a, sin_a, fl, fpe, fsrs, fv, a_ce, vM, vT, dF)


def solve_with_partials(
    normalized_tendon_force: np.ndarray,
    mtu_length: np.ndarray,
    mtu_velocity: np.ndarray,
    activation: np.ndarray,
    p,
) -> tuple[MuscleSolution, DynamicsPartials]:
    """``solve`` for floats, plus the analytic partials of ``dF~T/dt``.

    Each muscle's derivative depends only on its own state and inputs, so the
    Jacobian is diagonal in each argument; the partials are its diagonals.
    The guards of the module doc have zero slope where they are active.
    """
    F = np.asarray(normalized_tendon_force, dtype=float)
    lMT = np.asarray(mtu_length, dtype=float)
    vMT = np.asarray(mtu_velocity, dtype=float)
    a = np.asarray(activation, dtype=float)
    lM0 = p.optimal_fiber_length
    lTs = p.tendon_slack_length
    kT = p.tendon_stiffness
    vmax_l = p.max_contraction_velocity * lM0

    q_raw = F + curves.TENDON_C3
    q_live = q_raw > TENDON_FORCE_OFFSET_FLOOR
    q = np.where(q_live, q_raw, TENDON_FORCE_OFFSET_FLOOR)
    lT = lTs * (curves.TENDON_C2 + np.log(q / curves.TENDON_C1) / kT)
    dlT_dF = np.where(q_live, lTs / (kT * q), 0.0)

    h = fiber_thickness(p)
    along_raw = lMT - lT
    along_floor = FIBER_PROJECTION_FLOOR * lM0
    along_live = along_raw > along_floor
    along = np.where(along_live, along_raw, along_floor)
    lM = np.sqrt(along * along + h * h)
    cos_a = along / lM
    sin_a = h / lM
    # d(along)/dF = -dlT/dF and d(along)/dlMT = 1 where the floor is inactive.
    dw_dF = np.where(along_live, -dlT_dF, 0.0)
    dw_dl = along_live.astype(float)
    dcos_dw = h * h / (lM * lM * lM)

    x = lM / lM0
    fl = curves.active_force_length(x)
    dfl_dlM = curves.active_force_length_derivative(x) / lM0
    fpe = curves.passive_force_length(x)
    dfpe_dlM = curves.passive_force_length_derivative(x) / lM0
    stretch = (lM - p.srs_reference_fiber_length) / lM0
    width = p.srs_smoothing_width
    s = srs_stretch(stretch, p.srs_delta, width)
    ds_dlM = srs_stretch_derivative(stretch, p.srs_delta, width) / lM0
    k_srs = p.srs_gamma * p.onset_activation
    fsrs = k_srs * fl * s
    dfsrs_dlM = k_srs * (dfl_dlM * s + fl * ds_dlM)

    a_live = a >= p.min_activation  # right-hand slope at a_min (the feasible side)
    a_ce = np.where(a_live, a, p.min_activation)
    num = F / cos_a - fpe - fsrs
    den = a_ce * fl
    fv = num / den

    y_raw = (fv - curves.FV_D4) / curves.FV_D1
    y_live = np.abs(y_raw) < FV_ARGUMENT_LIMIT
    y = np.clip(y_raw, -FV_ARGUMENT_LIMIT, FV_ARGUMENT_LIMIT)
    v_norm = (np.sinh(y) - curves.FV_D3) / curves.FV_D2
    dvM_dfv = np.where(y_live, vmax_l * np.cosh(y) / (curves.FV_D1 * curves.FV_D2), 0.0)
    vM = v_norm * vmax_l
    vT = vMT - vM / cos_a
    dF = kT * q * vT / lTs
    sol = MuscleSolution(F, lT, lM, cos_a, sin_a, fl, fpe, fsrs, fv, a_ce, vM, vT, dF)

    def d_fdot(dw, d_num_extra, d_den_extra, dq):
        """Chain rule for one argument, given d(along), extra direct partials."""
        dlM = cos_a * dw
        dcos = dcos_dw * dw
        dnum = d_num_extra - F / (cos_a * cos_a) * dcos - (dfpe_dlM + dfsrs_dlM) * dlM
        dden = d_den_extra + a_ce * dfl_dlM * dlM
        dfv = (dnum - fv * dden) / den
        dvT = -(dvM_dfv * dfv) / cos_a + vM / (cos_a * cos_a) * dcos
        return kT / lTs * (dq * vT + q * dvT)

    zero = np.zeros_like(F)
    d_F = d_fdot(dw_dF, 1.0 / cos_a, zero, q_live.astype(float))
    d_l = d_fdot(dw_dl, zero, zero, zero)
    d_v = kT * q / lTs
    dfv_da = -fv * np.where(a_live, fl, 0.0) / den
    d_a = kT / lTs * q * (-(dvM_dfv * dfv_da) / cos_a)
    return sol, DynamicsPartials(d_F, d_l, np.broadcast_to(d_v, F.shape).copy(), d_a)


def isometric_fiber_force_along_tendon(normalized_tendon_force, mtu_length, activation, p,
                                       capture_reference: bool = True):
    """``(a_CE fL + fPE + F~SRS) cos(alpha)`` at zero fiber velocity (``fV(0) = 1``).

    With ``capture_reference`` the SRS reference is the current fiber length
    (and the onset activation ``activation``), as at perturbation onset;
    otherwise ``p``'s reference and onset activation are used. Static
    equilibrium is the root of this minus ``F~T``. Returns
    ``(fiber force along tendon, fiber length)``.
    """
    lT = tendon_length_from_force(normalized_tendon_force, p)
    lM, cos_a, _ = fiber_geometry(mtu_length, lT, p)
    x = lM / p.optimal_fiber_length
    fl = curves.active_force_length(x)
    if capture_reference:
        stretch, onset = np.zeros_like(lM), activation
    else:
        stretch = (lM - p.srs_reference_fiber_length) / p.optimal_fiber_length
        onset = p.onset_activation
    fsrs = p.srs_gamma * onset * fl * srs_stretch(stretch, p.srs_delta, p.srs_smoothing_width)
    a_ce = maximum(activation, p.min_activation)
    return (a_ce * fl + curves.passive_force_length(x) + fsrs) * cos_a, lM


EQUILIBRIUM_FORCE_BRACKET = (-0.2, 5.0)


def static_equilibrium(mtu_length, activation, p, *, names=None,
                       capture_reference: bool = True) -> np.ndarray:
    """Normalized tendon force at static equilibrium (zero fiber velocity).

    Solves ``(a_CE fL + fPE + F~SRS) cos(alpha) = F~T`` for each muscle by
    bisection on ``F~T`` in [-0.2, 5]. By default the SRS reference is the
    fiber length found and the onset activation is ``activation`` (the
    reference is captured there, so the exact law contributes nothing and the
    smooth law its small offset ``s_w(0)``); with ``capture_reference=False``
    the reference and onset activation of ``p`` hold, as for a muscle held
    stretched after onset. Floats only.

    Raises ``ValueError`` naming the muscle when the bracket has no sign
    change (an MTU so long that the passive force alone exceeds 5 F0).
    """
    lMT = np.asarray(mtu_length, dtype=float)
    a = np.asarray(activation, dtype=float)

    def residual(F):
        return isometric_fiber_force_along_tendon(F, lMT, a, p, capture_reference)[0] - F

    lo = np.full(lMT.shape, EQUILIBRIUM_FORCE_BRACKET[0])
    hi = np.full(lMT.shape, EQUILIBRIUM_FORCE_BRACKET[1])
    f_hi = residual(hi)
    if np.any(f_hi > 0):
        i = int(np.flatnonzero(f_hi > 0)[0])
        name = names[i] if names is not None else f"#{i}"
        raise ValueError(
            f"muscle {name!r}: no static equilibrium below 5 F0 at mtu_length "
            f"{lMT[i]:.6g} m (passive fiber force too large)"
        )
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        positive = residual(mid) > 0
        lo = np.where(positive, mid, lo)
        hi = np.where(positive, hi, mid)
    return 0.5 * (lo + hi)


class ImplicitResidual(NamedTuple):
    """Force-balance residual of the implicit formulation and its diagonal partials."""

    residual: np.ndarray  # (a_CE fL fV + fPE + F~SRS) cos(alpha) - F~T
    d_tendon_force: np.ndarray
    d_tendon_force_rate: np.ndarray
    d_mtu_length: np.ndarray  # 1/m
    d_mtu_velocity: np.ndarray  # s/m
    d_activation: np.ndarray  # through the contractile element only
    d_reference: np.ndarray  # d r / d lM_ref, 1/m
    d_onset_activation: np.ndarray  # d r / d a_b
    fiber_length: np.ndarray  # m
    fiber_velocity: np.ndarray  # m/s


def implicit_residual(normalized_tendon_force, normalized_tendon_force_rate, mtu_length,
                      mtu_velocity, activation, p, slope_only: bool = False) -> ImplicitResidual:
    """Residual of the implicit formulation (De Groote et al. 2016, formulation 3), floats.

    With the tendon-force rate ``dF~T/dt`` given (a control in an optimal control
    problem), the fiber velocity follows without dividing by activation::

        vT = lTs dF~T/dt / fT'(lT~) = lTs dF~T/dt / (kT (F~T + c3))
        vM = (vMT - vT) cos(alpha)
        r  = (a_CE fL(lM~) fV(vM / (vmax lM0)) + fPE(lM~) + F~SRS) cos(alpha) - F~T

    ``r = 0`` is the force balance of SPEC 2.2. The partials are the diagonal
    Jacobian blocks (each muscle's residual depends only on its own values).
    ``slope_only`` computes just ``r`` and its partials in ``F~T`` and ``dF~T/dt``
    (the others are None), for Newton iterations.
    """
    F = np.asarray(normalized_tendon_force, dtype=float)
    dF = np.asarray(normalized_tendon_force_rate, dtype=float)
    lMT = np.asarray(mtu_length, dtype=float)
    vMT = np.asarray(mtu_velocity, dtype=float)
    a = np.asarray(activation, dtype=float)
    lM0, lTs, kT = p.optimal_fiber_length, p.tendon_slack_length, p.tendon_stiffness
    vmax_l = p.max_contraction_velocity * lM0

    # The guards of the module doc cost array operations; skip them when inactive.
    q = F + curves.TENDON_C3
    q_live = True
    if q.min() <= TENDON_FORCE_OFFSET_FLOOR:
        q_live = q > TENDON_FORCE_OFFSET_FLOOR
        q = np.where(q_live, q, TENDON_FORCE_OFFSET_FLOOR)
    lT = lTs * (curves.TENDON_C2 + np.log(q / curves.TENDON_C1) / kT)
    dvT_drate = lTs / (kT * q)  # also dlT/dF
    dlT_dF = dvT_drate if q_live is True else np.where(q_live, dvT_drate, 0.0)
    h = fiber_thickness(p)
    along = lMT - lT
    along_floor = FIBER_PROJECTION_FLOOR * lM0
    live = True
    if np.any(along <= along_floor):
        live = along > along_floor
        along = np.where(live, along, along_floor)
    h2 = h * h
    lM = np.sqrt(along * along + h2)
    cos_a = along / lM
    dw_dF = -dlT_dF if live is True else np.where(live, -dlT_dF, 0.0)
    dcos_dw = h2 / (lM * lM * lM)

    # Tendon and fiber velocities.
    vT = dF * dvT_drate
    dvT_dF = -vT / q if q_live is True else np.where(q_live, -vT / q, 0.0)
    rel = vMT - vT
    vM = rel * cos_a
    fl, dfl = curves.active_force_length_and_derivative(lM / lM0)
    dfl = dfl / lM0
    fpe = curves.passive_force_length(lM / lM0)
    dfpe = curves.passive_force_length_derivative(lM / lM0) / lM0
    fv, dfv = curves.force_velocity_and_derivative(vM / vmax_l)
    dfv = dfv / vmax_l
    stretch = (lM - p.srs_reference_fiber_length) / lM0
    s, ds = srs_stretch_and_derivative(stretch, p.srs_delta, p.srs_smoothing_width)
    ds = ds / lM0
    k_srs = p.srs_gamma * p.onset_activation
    fsrs = k_srs * fl * s
    dfsrs = k_srs * (dfl * s + fl * ds)
    a_min = p.min_activation
    if np.all(a >= a_min):
        a_live, a_ce = True, a  # right-hand slope at a_min (the feasible side)
    else:
        a_live = a >= a_min
        a_ce = np.where(a_live, a, a_min)
    act = a_ce * fl
    fiber = act * fv + fpe + fsrs
    r = fiber * cos_a - F
    # d(fiber)/d(lM) at fixed fiber velocity, and d(fiber)/d(vM).
    dfiber_dlM = a_ce * dfl * fv + dfpe + dfsrs
    dfiber_dvM = act * dfv

    def total(dw, dvT, dvMT):
        """d r for a change of along-tendon length dw, tendon velocity dvT, vMT dvMT."""
        dcos = dcos_dw * dw
        dvM = (dvMT - dvT) * cos_a + rel * dcos
        return (dfiber_dlM * cos_a * dw + dfiber_dvM * dvM) * cos_a + fiber * dcos

    d_F = total(dw_dF, dvT_dF, 0.0) - 1.0
    d_rate = -dfiber_dvM * dvT_drate * cos_a * cos_a
    if slope_only:
        return ImplicitResidual(r, d_F, d_rate, None, None, None, None, None, lM, vM)
    d_l = total(1.0 if live is True else live.astype(float), 0.0, 0.0)
    d_v = dfiber_dvM * cos_a * cos_a
    d_a = (fl * fv if a_live is True else np.where(a_live, fl * fv, 0.0)) * cos_a
    d_ref = -k_srs * fl * ds * cos_a
    d_onset = p.srs_gamma * fl * s * cos_a
    return ImplicitResidual(r, d_F, d_rate, d_l, d_v, d_a, d_ref, d_onset, lM, vM)


def fiber_length_with_partials(normalized_tendon_force, mtu_length, p):
    """Fiber length [m] from geometry, with ``dlM/dF~T`` and ``dlM/dlMT`` (floats)."""
    F = np.asarray(normalized_tendon_force, dtype=float)
    lMT = np.asarray(mtu_length, dtype=float)
    lTs, kT, lM0 = p.tendon_slack_length, p.tendon_stiffness, p.optimal_fiber_length
    q_raw = F + curves.TENDON_C3
    q_live = q_raw > TENDON_FORCE_OFFSET_FLOOR
    q = np.where(q_live, q_raw, TENDON_FORCE_OFFSET_FLOOR)
    lT = lTs * (curves.TENDON_C2 + np.log(q / curves.TENDON_C1) / kT)
    along_raw = lMT - lT
    live = along_raw > FIBER_PROJECTION_FLOOR * lM0
    along = np.where(live, along_raw, FIBER_PROJECTION_FLOOR * lM0)
    h = fiber_thickness(p)
    lM = np.sqrt(along * along + h * h)
    cos_a = along / lM
    d_F = np.where(live & q_live, -cos_a * lTs / (kT * q), 0.0)
    d_l = np.where(live, cos_a, 0.0)
    return lM, d_F, d_l
