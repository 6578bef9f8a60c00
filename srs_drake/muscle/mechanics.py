"""Vectorized muscle-tendon mechanics of N muscles: the one muscle kernel.

Given the normalized tendon force ``F~T``, the MTU length ``lMT`` and velocity
``vMT``, and the activation ``a`` of N muscles (SPEC sections 2.2-2.4)::

    lT~   = fT^-1(F~T)                              tendon length (curves)
    lM    = sqrt((lMT - lTs lT~)^2 + h^2)          constant thickness h = lM0 sin(alpha0)
    cos a = (lMT - lTs lT~) / lM
    F~T   = (a_CE fL(lM~) fV(vM~) + fPE(lM~) + F~SRS) cos a           force balance
    vMT   = vT + vM / cos a,   vT = lTs dlT~/dt,   dF~T/dt = fT'(lT~) dlT~/dt

with ``F~SRS = gamma a_b fL(lM~) s(dl~)``, ``dl~ = (lM - lM_ref)/lM0`` (module
``srs``). The pieces each live in one function here: ``geometry`` (tendon
inverse, fiber length and pennation, with their guards), ``fiber_elements``
(fL, fPE and the SRS force at a fiber length). The formulations built on them:

``explicit_dynamics``
    ``dF~T/dt`` from ``F~T``: the force balance is solved for ``fV``, the
    force-velocity curve inverted for ``vM`` (the state-space form of the
    Drake system and forward simulations).
``implicit_residual``
    The force-balance residual given ``F~T`` and ``dF~T/dt`` (De Groote et al.
    2016, formulation 3; the activation problem). With ``dF~T/dt = 0`` and
    ``vMT = 0`` the fiber is isometric (``fV(0) = 1``), which gives
    ``static_equilibrium``.

Activation going to zero. The explicit force balance divides by ``a_CE fL``.
The contractile element uses ``a_CE = max(a, a_min)`` with a per-muscle minimum
activation ``a_min`` (default 0.01, the ``minimum_activation`` of the
gait10dof18musc muscles in OpenSim). Below ``a_min`` the active force is that
of ``a_min``; the SRS element uses the onset activation ``a_b`` itself and so
vanishes with it. The explicit dynamics are therefore finite for every
``a`` in [0, 1].

Numerical guards, active only outside the physical domain (where an
error-controlled integrator rejects the step): ``F~T + offset`` is floored at
``1e-4`` (the tendon curve's inverse is a log), the fiber's length along the
tendon is floored at ``0.01 lM0``, and ``(fV - d4)/d1`` is clipped to
``[-6, 6]`` (|v~| below about 25), so the derivatives stay finite. Where a
guard is active its slope is zero.

A muscle never pushes: every fiber element is non-negative for the curve set
``degroote2016`` (SPEC 2.1), so static equilibria have ``F~T >= 0``, and
``F~T = 0`` repels the explicit dynamics (at ``F~T = 0`` the fiber shortens at
``vmax``, stretching the tendon) unless the MTU shortens faster than that.

Parameters are a ``MuscleParameters`` (arrays of shape (N,) or anything that
broadcasts against the inputs). Functions work on float arrays and, without
the ``partials``/``slopes`` options, on arrays of ``AutoDiffXd`` or
``Expression``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle import curves
from srs_drake.muscle._ops import clip, is_float, maximum
from srs_drake.muscle.srs import srs_stretch, srs_stretch_and_derivative

TENDON_FORCE_OFFSET_FLOOR = 1e-4
FIBER_PROJECTION_FLOOR = 0.01
FV_ARGUMENT_LIMIT = 6.0
# fV range over which the inverse is evaluated: (fV - d4)/d1 within +-FV_ARGUMENT_LIMIT.
_FV_RANGE = sorted((curves.FV_D4 - FV_ARGUMENT_LIMIT * curves.FV_D1,
                    curves.FV_D4 + FV_ARGUMENT_LIMIT * curves.FV_D1))


class Geometry(NamedTuple):
    """Tendon and fiber geometry at a tendon force (arrays (N,)); slopes None unless asked."""

    tendon_length: np.ndarray  # m
    fiber_length: np.ndarray  # m
    cos_pennation: np.ndarray
    sin_pennation: np.ndarray
    tendon_force_offset_sum: np.ndarray  # F~T + offset (floored) = fT'(lT~) / kT
    dlT_dF: np.ndarray | None = None  # noqa: N815 (m)
    dalong_dF: np.ndarray | None = None  # noqa: N815 (d(lM cos a)/dF~T, m)
    dalong_dlMT: np.ndarray | None = None  # noqa: N815 (1, or 0 where the floor acts)
    dcos_dalong: np.ndarray | None = None  # 1/m
    tendon_live: np.ndarray | None = None  # the log's floor inactive


def fiber_thickness(p) -> np.ndarray:
    """Constant fiber "thickness" ``h = lM0 sin(alpha0)`` [m]."""
    return p.optimal_fiber_length * np.sin(p.pennation_angle_at_optimal)


def tendon_length(normalized_tendon_force, p):
    """``(lT, q)``: tendon length ``lT = lTs fT^-1(F~T) = lTs (c2 + log(q / c1) / kT)`` [m]
    and ``q = F~T + offset`` floored at ``TENDON_FORCE_OFFSET_FLOOR`` (the curve's
    slope over kT)."""
    cs = curves.get_curve_set(p.curve_set)
    q = maximum(normalized_tendon_force + curves.tendon_force_offset(p.tendon_stiffness, cs),
                TENDON_FORCE_OFFSET_FLOOR)
    return p.tendon_slack_length * (cs.tendon_c2 + np.log(q / cs.tendon_c1)
                                    / p.tendon_stiffness), q


def tendon_force_rate(normalized_tendon_force, tendon_velocity, p, q=None):
    """``(dF~T/dt, d(dF~T/dt)/dvT)``: the tendon curve's slope times its stretch rate,
    ``dF~T/dt = fT'(lT~) vT / lTs = kT q vT / lTs`` with ``q = F~T + offset`` (``vT`` in
    m/s); ``q`` as ``tendon_length`` returns it, computed here if not given."""
    if q is None:
        q = tendon_length(normalized_tendon_force, p)[1]
    k = p.tendon_stiffness * q / p.tendon_slack_length
    return k * tendon_velocity, k


def geometry(normalized_tendon_force, mtu_length, p, slopes: bool = False) -> Geometry:
    """Tendon length ``lT = lTs fT^-1(F~T)``, then fiber length and pennation from
    ``lM cos(alpha) = lMT - lT`` and ``lM sin(alpha) = h`` (guards: module doc).

    ``slopes`` (floats): also the partials the formulations' Jacobians need.
    """
    F = normalized_tendon_force
    lM0, lTs, kT = p.optimal_fiber_length, p.tendon_slack_length, p.tendon_stiffness
    lT, q = tendon_length(F, p)
    h = fiber_thickness(p)
    floor = FIBER_PROJECTION_FLOOR * lM0
    along_raw = mtu_length - lT
    along = maximum(along_raw, floor)
    lM = np.sqrt(along * along + h * h)
    cos_a, sin_a = along / lM, h / lM
    if not slopes:
        return Geometry(lT, lM, cos_a, sin_a, q)
    q_live = q > TENDON_FORCE_OFFSET_FLOOR
    live = along_raw > floor
    dlT_dF = np.where(q_live, lTs / (kT * q), 0.0)
    return Geometry(lT, lM, cos_a, sin_a, q, dlT_dF, np.where(live, -dlT_dF, 0.0),
                    live.astype(float), h * h / (lM * lM * lM), q_live)


class FiberElements(NamedTuple):
    """The fiber's force multipliers at a length (normalized, along the fiber)."""

    active_force_length: np.ndarray  # fL(lM~)
    passive_force: np.ndarray  # fPE(lM~)
    srs_force: np.ndarray  # F_SRS / F0
    d_active_force_length: np.ndarray | None = None  # per m of fiber length
    d_passive_force: np.ndarray | None = None  # per m
    d_srs_force: np.ndarray | None = None  # per m, at fixed reference
    srs_stretch: np.ndarray | None = None  # s(dl~)
    d_srs_stretch: np.ndarray | None = None  # ds/dlM, per m (dl~ = (lM - lM_ref)/lM0)


def fiber_elements(fiber_length, p, reference=None, onset=None,
                   slopes: bool = False) -> FiberElements:
    """``fL``, ``fPE`` and ``F~SRS = gamma a_b fL s((lM - lM_ref)/lM0)`` at ``lM``.

    ``reference`` and ``onset`` default to the parameters' SRS reference fiber
    length and onset activation; ``reference="captured"`` takes the fiber length
    itself (zero stretch: the state at perturbation onset). ``slopes`` (floats):
    derivatives with respect to the fiber length, the reference held.
    """
    cs = curves.get_curve_set(p.curve_set)
    lM0 = p.optimal_fiber_length
    x = fiber_length / lM0
    onset = p.onset_activation if onset is None else onset
    captured = isinstance(reference, str)
    if captured and reference != "captured":
        raise SrsDrakeError(f"reference must be a length or 'captured', got {reference!r}")
    if captured:
        stretch = 0.0 * x
    else:
        ref = p.srs_reference_fiber_length if reference is None else reference
        stretch = (fiber_length - ref) / lM0
    k_srs = p.srs_gamma * onset
    if not slopes:
        fl = curves.active_force_length(x)
        s = srs_stretch(stretch, p.srs_delta, p.srs_smoothing_width)
        return FiberElements(fl, curves.passive_force_length(x, cs), k_srs * fl * s)
    fl, dfl = curves.active_force_length_and_derivative(x)
    dfl = dfl / lM0
    s, ds = srs_stretch_and_derivative(stretch, p.srs_delta, p.srs_smoothing_width)
    ds = 0.0 * ds if captured else ds / lM0
    return FiberElements(fl, curves.passive_force_length(x, cs), k_srs * fl * s, dfl,
                         curves.passive_force_length_derivative(x, cs) / lM0,
                         k_srs * (dfl * s + fl * ds), s, ds)


def contractile_activation(activation, p):
    """``a_CE = max(a, a_min)`` (module doc)."""
    return maximum(activation, p.min_activation)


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


def explicit_dynamics(normalized_tendon_force, mtu_length, mtu_velocity, activation, p,
                      partials: bool = False):
    """Explicit muscle-tendon dynamics (module doc) for any supported scalar type::

        fV = (F~T / cos a - fPE - F~SRS) / (a_CE fL),   vM = vmax lM0 fV^-1(fV)
        dF~T/dt = kT (F~T + offset) (vMT - vM / cos a) / lTs

    Returns a ``MuscleSolution``; with ``partials`` (floats) also the
    ``DynamicsPartials`` (each muscle's derivative depends only on its own state
    and inputs, so the Jacobian is diagonal in each argument).
    """
    F = normalized_tendon_force
    g = geometry(F, mtu_length, p, slopes=partials)
    el = fiber_elements(g.fiber_length, p, slopes=partials)
    cos_a = g.cos_pennation
    a_ce = contractile_activation(activation, p)
    den = a_ce * el.active_force_length
    fv = (F / cos_a - el.passive_force - el.srs_force) / den
    fv_used = clip(fv, *_FV_RANGE)
    vmax_l = p.max_contraction_velocity * p.optimal_fiber_length
    vM = vmax_l * curves.force_velocity_inverse(fv_used)
    vT = mtu_velocity - vM / cos_a
    dF, kq_l = tendon_force_rate(F, vT, p, q=g.tendon_force_offset_sum)
    sol = MuscleSolution(F, g.tendon_length, g.fiber_length, cos_a, g.sin_pennation,
                         el.active_force_length, el.passive_force, el.srs_force, fv, a_ce, vM,
                         vT, dF)
    if not partials:
        return sol
    if not is_float(F, mtu_length, mtu_velocity, activation):
        raise TypeError("explicit_dynamics: partials need float inputs")
    fv_live = (fv > _FV_RANGE[0]) & (fv < _FV_RANGE[1])
    dvM_dfv = np.where(fv_live, vmax_l * curves.force_velocity_inverse_derivative(fv_used), 0.0)
    dfiber_dlM = el.d_passive_force + el.d_srs_force  # the terms opposite to fV's numerator

    def d_fdot(dalong, d_num_direct, dq):
        """Chain rule for one argument, given its change of the along-tendon length."""
        dlM = cos_a * dalong
        dcos = g.dcos_dalong * dalong
        dnum = d_num_direct - F / (cos_a * cos_a) * dcos - dfiber_dlM * dlM
        dden = a_ce * el.d_active_force_length * dlM
        dfv = (dnum - fv * dden) / den
        dvT = -(dvM_dfv * dfv) / cos_a + vM / (cos_a * cos_a) * dcos
        return p.tendon_stiffness / p.tendon_slack_length * (dq * vT) + kq_l * dvT

    d_F = d_fdot(g.dalong_dF, 1.0 / cos_a, g.tendon_live.astype(float))
    d_l = d_fdot(g.dalong_dlMT, 0.0, 0.0)
    d_v = np.broadcast_to(kq_l, np.shape(F)).astype(float)
    a_live = np.asarray(activation) >= p.min_activation  # right-hand slope at a_min
    dfv_da = -fv * np.where(a_live, el.active_force_length, 0.0) / den
    d_a = kq_l * (-(dvM_dfv * dfv_da) / cos_a)
    return sol, DynamicsPartials(d_F, d_l, d_v, d_a)


class ImplicitResidual(NamedTuple):
    """Force-balance residual of the implicit formulation and its diagonal partials."""

    residual: np.ndarray  # (a_CE fL fV + fPE + F~SRS) cos(alpha) - F~T
    d_tendon_force: np.ndarray
    d_tendon_force_rate: np.ndarray
    d_mtu_length: np.ndarray  # 1/m
    d_mtu_velocity: np.ndarray  # s/m
    d_activation: np.ndarray  # through the contractile element (and a captured onset)
    d_reference: np.ndarray  # d r / d lM_ref, 1/m
    d_onset_activation: np.ndarray  # d r / d a_b
    fiber_length: np.ndarray  # m
    fiber_velocity: np.ndarray  # m/s
    d_srs_gamma: np.ndarray | None = None  # d r / d gamma = a_b fL s cos(alpha)


def implicit_residual(normalized_tendon_force, normalized_tendon_force_rate, mtu_length,
                      mtu_velocity, activation, p, slope_only: bool = False,
                      reference=None) -> ImplicitResidual:
    """Residual of the implicit formulation (De Groote et al. 2016, formulation 3), floats.

    With the tendon-force rate ``dF~T/dt`` given (a control in an optimal control
    problem), the fiber velocity follows without dividing by activation::

        vT = lTs dF~T/dt / fT'(lT~) = lTs dF~T/dt / (kT (F~T + offset))
        vM = (vMT - vT) cos(alpha)
        r  = (a_CE fL(lM~) fV(vM / (vmax lM0)) + fPE(lM~) + F~SRS) cos(alpha) - F~T

    ``r = 0`` is the force balance of SPEC 2.2. The partials are the diagonal
    Jacobian blocks (each muscle's residual depends only on its own values).
    ``slope_only`` computes just ``r`` and its partials in ``F~T`` and ``dF~T/dt``
    (the others are None), for Newton iterations. ``reference="captured"``: the
    SRS reference is the current fiber length and the onset activation is
    ``activation`` (the state at onset; ``d_activation`` then includes the
    onset's share, and ``d_reference``, ``d_onset_activation`` are zero).
    """
    F = np.asarray(normalized_tendon_force, dtype=float)
    dF = np.asarray(normalized_tendon_force_rate, dtype=float)
    a = np.asarray(activation, dtype=float)
    captured = reference is not None
    g = geometry(F, np.asarray(mtu_length, dtype=float), p, slopes=True)
    el = fiber_elements(g.fiber_length, p, reference=reference,
                        onset=a if captured else None, slopes=True)
    cos_a, q = g.cos_pennation, g.tendon_force_offset_sum
    vmax_l = p.max_contraction_velocity * p.optimal_fiber_length

    dvT_drate = 1.0 / tendon_force_rate(F, 1.0, p, q=q)[1]
    vT = dF * dvT_drate
    dvT_dF = np.where(g.tendon_live, -vT / q, 0.0)
    rel = np.asarray(mtu_velocity, dtype=float) - vT
    vM = rel * cos_a
    fv, dfv = curves.force_velocity_and_derivative(vM / vmax_l)
    dfv = dfv / vmax_l
    a_live = a >= p.min_activation  # right-hand slope at a_min (the feasible side)
    a_ce = np.where(a_live, a, p.min_activation)
    act = a_ce * el.active_force_length
    fiber = act * fv + el.passive_force + el.srs_force
    r = fiber * cos_a - F
    # d(fiber)/d(lM) at fixed fiber velocity, and d(fiber)/d(vM).
    dfiber_dlM = a_ce * el.d_active_force_length * fv + el.d_passive_force + el.d_srs_force
    dfiber_dvM = act * dfv

    def total(dalong, dvT, dvMT):
        """d r for a change of along-tendon length, tendon velocity, MTU velocity."""
        dcos = g.dcos_dalong * dalong
        dvM = (dvMT - dvT) * cos_a + rel * dcos
        return (dfiber_dlM * cos_a * dalong + dfiber_dvM * dvM) * cos_a + fiber * dcos

    d_F = total(g.dalong_dF, dvT_dF, 0.0) - 1.0
    d_rate = -dfiber_dvM * dvT_drate * cos_a * cos_a
    if slope_only:
        return ImplicitResidual(r, d_F, d_rate, None, None, None, None, None,
                                g.fiber_length, vM)
    d_l = total(g.dalong_dlMT, 0.0, 0.0)
    d_v = dfiber_dvM * cos_a * cos_a
    unit_srs = el.active_force_length * el.srs_stretch * cos_a  # d r / d(gamma a_b)
    d_onset = p.srs_gamma * unit_srs
    d_a = np.where(a_live, el.active_force_length * fv, 0.0) * cos_a
    if captured:
        d_a, d_onset, d_ref = d_a + d_onset, 0.0 * d_onset, 0.0 * d_onset
        d_gamma = a * unit_srs
    else:
        d_ref = -p.srs_gamma * p.onset_activation * el.active_force_length * el.d_srs_stretch \
            * cos_a
        d_gamma = p.onset_activation * unit_srs
    return ImplicitResidual(r, d_F, d_rate, d_l, d_v, d_a, d_ref, d_onset, g.fiber_length, vM,
                            d_gamma)


def isometric_residual(normalized_tendon_force, mtu_length, activation, p,
                       capture_reference: bool = True) -> ImplicitResidual:
    """``implicit_residual`` of an isometric fiber in a still MTU (``dF~T/dt = 0``,
    ``vMT = 0``, so ``vM = 0`` and ``fV = 1``): ``(a_CE fL + fPE + F~SRS) cos a - F~T``.

    With ``capture_reference`` the SRS reference is the fiber length itself and
    the onset activation ``activation`` (the state at perturbation onset);
    otherwise ``p``'s reference and onset activation hold.
    """
    F = np.asarray(normalized_tendon_force, dtype=float)
    zero = np.zeros(np.broadcast_shapes(F.shape, np.shape(mtu_length)))
    return implicit_residual(F, zero, mtu_length, zero, activation, p,
                             reference="captured" if capture_reference else None)


EQUILIBRIUM_FORCE_BRACKET = (0.0, 5.0)


def static_equilibrium(mtu_length, activation, p, *, names=None,
                       capture_reference: bool = True) -> np.ndarray:
    """Normalized tendon force at static equilibrium (zero fiber velocity).

    Solves ``isometric_residual(F~T) = 0`` for each muscle on ``F~T`` in [0, 5]
    (a muscle never pushes) by Newton's method safeguarded by bisection: the
    residual decreases through its root, each step keeps a bracket, and a Newton
    step that leaves it is replaced by the bracket's midpoint; each muscle stops where its
    step (or its bracket) falls below 1e-14. By default the SRS
    reference is the fiber length found and the onset activation is
    ``activation`` (so the exact law contributes nothing and the smooth law its
    small offset ``s_w(0)``); with ``capture_reference=False`` the reference and
    onset activation of ``p`` hold, as for a muscle held stretched after onset.
    Floats only.

    Raises ``ValueError`` naming the muscle when the bracket has no sign
    change: an MTU so long that the passive force alone exceeds 5 F0, or (with
    the printed curve set) a fiber force that is negative at zero tendon force.
    """
    lMT = np.asarray(mtu_length, dtype=float)
    a = np.asarray(activation, dtype=float)
    shape = np.broadcast_shapes(lMT.shape, a.shape)

    def balance(F):
        return isometric_residual(F, lMT, a, p, capture_reference)

    lo = np.full(shape, EQUILIBRIUM_FORCE_BRACKET[0])
    hi = np.full(shape, EQUILIBRIUM_FORCE_BRACKET[1])
    r_lo, r_hi = balance(lo).residual, balance(hi).residual
    for r, bad_sign, why in ((r_hi, 1.0, "the passive fiber force exceeds 5 F0"),
                             (r_lo, -1.0, "the fiber pushes at zero tendon force")):
        bad = bad_sign * r > 0
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            name = names[i] if names is not None else f"#{i}"
            raise SrsDrakeError(f"muscle {name!r}: no static equilibrium with 0 <= F~T <= 5 "
                                f"at mtu_length {float(np.broadcast_to(lMT, shape)[i]):.6g} m "
                                f"({why})")
    # Start where the residual's linear interpolation across the bracket is zero.
    F = np.clip(r_lo / np.maximum(r_lo - r_hi, 1e-300) * hi, lo, hi)
    converged = np.zeros(shape, dtype=bool)
    for _ in range(60):
        r = balance(F)
        positive = r.residual > 0
        lo = np.where(positive, F, lo)
        hi = np.where(positive, hi, F)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = F - r.residual / r.d_tendon_force
        inside = np.isfinite(newton) & (newton > lo) & (newton < hi)
        F_new = np.where(inside, newton, 0.5 * (lo + hi))
        # A muscle is done when its step is below 1e-14 (or its bracket is), and then
        # stays where it is: rounding-size residuals of one sign would otherwise walk it
        # on while another muscle converges.
        converged |= (np.abs(F_new - F) < 1e-14) | (hi - lo < 1e-14)
        F = np.where(converged, F, F_new)
        if np.all(converged):
            return F
    worst = int(np.argmax(hi - lo))
    name = names[worst] if names is not None else f"#{worst}"
    raise SrsDrakeError(f"muscle {name!r}: static equilibrium did not converge")


def static_equilibrium_slope(normalized_tendon_force, mtu_length, activation, p,
                             capture_reference: bool = True) -> np.ndarray:
    """``dF~T/da`` along static equilibria, by the implicit-function theorem on
    ``isometric_residual``: ``-(dr/da) / (dr/dF~T)`` at an equilibrium ``F~T``.

    The slope is the right-hand one at ``a = a_min`` (the contractile element's
    activation floor, module doc), which is the feasible side for bounded
    activations.
    """
    r = isometric_residual(normalized_tendon_force, mtu_length, activation, p,
                           capture_reference)
    return -r.d_activation / r.d_tendon_force


def fiber_length_with_partials(normalized_tendon_force, mtu_length, p):
    """Fiber length [m] from ``geometry``, with ``dlM/dF~T`` and ``dlM/dlMT`` (floats)."""
    g = geometry(np.asarray(normalized_tendon_force, dtype=float),
                 np.asarray(mtu_length, dtype=float), p, slopes=True)
    return g.fiber_length, g.cos_pennation * g.dalong_dF, g.cos_pennation * g.dalong_dlMT
