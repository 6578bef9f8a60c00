"""OpenSim's ``WrapTorus``: whether a path segment wraps over a torus, its tangent points, its arc.

The same contract as :mod:`srs_drake.musculoskeletal.wrapping` (read its module
docstring): ``P`` and ``S`` in the wrap object's frame, arrays ``(..., 3)`` of
``float`` or of ``object`` holding pydrake ``AutoDiffXd``, branch decisions on
the values, arithmetic carrying the derivatives; the result is a
:class:`~srs_drake.musculoskeletal.wrapping.WrapSegment` and the wrapped length is
``|PQ| + arc + |TS|`` (:func:`~srs_drake.musculoskeletal.wrapping.segment_length`).

Geometry (OpenSim 4.6, ``OpenSim/Simulation/Wrap/WrapTorus.cpp``): the torus'
axis is the z axis of its frame; ``outer_radius`` is the radius of the circle
through the centres of the tube's cross-sections (in the plane z = 0) and
``inner_radius`` is the radius of the tube (the torus' surface is the points at
``inner_radius`` from that circle; ``DecorativeTorus(outer_radius,
inner_radius)``). OpenSim requires ``0 < inner_radius < outer_radius``.

What OpenSim computes is *not* the torus' geodesic: ``WrapTorus::wrapLine``

1. finds a point ``C`` on the central circle near the line PS
   (``findClosestPoint``, below), or returns ``noWrap``;
2. puts a ``WrapCylinder`` of radius ``inner_radius`` and length 10000 on the
   tangent to the circle at ``C`` (the cylinder's x axis points from ``C`` to the
   torus' centre, its y axis is the torus' -z, its z axis ``x cross y``), with
   quadrant ``+x`` (the side facing the torus' hole), and wraps the segment
   over that cylinder with ``WrapCylinder::wrapLine``
   (:func:`~srs_drake.musculoskeletal.wrapping.wrap_cylinder`'s algorithm, on
   the points expressed in the cylinder's frame, ``single_wrap`` passed on);
3. returns ``wrapped`` whatever the cylinder decided: the path wraps only if the
   cylinder produced a wrap (OpenSim's ``GeometryPath`` then finds wrap points),
   so here ``wraps`` is the cylinder's decision and ``code`` is the torus'
   return code (``WRAPPED``, or ``NO_WRAP`` when step 1 fails). Q, T and ``arc``
   (``wrap_path_length``, the helix on the cylinder) come from the cylinder,
   mapped back to the torus frame.

``findClosestPoint`` minimizes, over the line parameter ``u`` (metres from the
start point along the unit direction), with MINPACK's Levenberg-Marquardt
``lmdif`` (``OpenSim/Common/Lmdif.cpp``; ``ftol = xtol = 1e-4``, ``gtol = 0``,
500 evaluations, initial step factor 0.2, forward-difference Jacobian with a
fixed step of 1e-5, start ``u = 0``), the single residual (``calcCircleResids``)::

    r(u) = 2 p.n + 2 u - 2 R (2 c4 u + 2 c3) / sqrt(c4 u^2 + 2 c3 u + c5)

with ``p`` the start point, ``n`` the unit direction, ``R = outer_radius``,
``c3 = px nx + py ny``, ``c4 = nx^2 + ny^2``, ``c5 = px^2 + py^2``. This is the
derivative of ``|x(u)|^2 - 4 R rho(u)`` (``rho`` the distance of ``x(u) = p + u n``
from the z axis), i.e. of the squared distance to a circle of radius ``2 R``
(OpenSim's residual has a factor 2 too many; reproduced as it is). It is run
twice, from P towards S and from S towards P, giving line points ``a1``, ``a2``;
of the two, OpenSim keeps the one nearer the central circle (distance
``sqrt(|a|^2 + R^2 - 2 R rho(a))``, ties to ``a2``) or, with a quadrant, the one
whose coordinate on the quadrant's axis has the quadrant's sign (``DSIGN``, 0
counting as +), the nearer if both do, none (``noWrap``) if neither does.
``C = R (a_x, a_y, 0) / rho(a)``.

The minimization is reproduced step by step (the same Levenberg-Marquardt
iteration, specialized to one residual and one unknown, with OpenSim's
arithmetic and its termination tests), so ``u`` is OpenSim's to rounding. It is
not always a root of ``r``: on the reference motions' poses
(``tests/fixtures/opensim_wrap_torus.json``) 87 % of the runs stop on the
``xtol`` test (trust radius ``<= 1e-4 |u|`` in the Jacobian's scaling), 99 % of
them within 1e-10 m (a Newton step) of a root; the others stop on the ``ftol``
test (relative reduction of ``r^2`` below 1e-4) where the iteration stalls away
from any root (``|r|`` up to 0.25), and there OpenSim's result depends on every
detail of the iteration (its step bound, its Jacobian's step: changing the
initial step factor from 0.2 to 0.1 changes some such lengths by more than 1 m).
On the reference motions the kept pass is always a converged one; on random
segments about 3 % of the wrapping ones keep a stalled pass, with tangent
points far from the torus. For ``AutoDiffXd`` input the iteration itself runs
on AutoDiffXd (the decisions on values), so the derivatives are those of the
last iterate, the function OpenSim computes; where it converged they are the
root's (implicit function theorem: ``du = -(dr/dp) dp / (dr/du)``) to within the
convergence error.

Not reproduced: P = S, and an iterate on the torus' axis (``rho = 0``), where
OpenSim divides by zero (NaN or inf here). The tangent points go
through the cylinder's own degenerate cases (see ``wrap_cylinder``).
"""

from __future__ import annotations

import math

import numpy as np

from srs_drake.musculoskeletal.wrapping import (
    NO_WRAP,
    WRAPPED,
    WrapSegment,
    _cross,
    _cylinder,
    _dot,
    _dsign,
    _flat,
    _normalize_or_zero,
    _value,
    quadrant_axis_sign,
)

__all__ = ["wrap_torus", "closest_circle_point", "CYLINDER_LENGTH"]

CYLINDER_LENGTH = 10000.0  #: WrapTorus.cpp's CYL_LENGTH, the length of the cylinder it wraps over

# lmdif's settings in WrapTorus::findClosestPoint, and MINPACK's constants (Lmdif.cpp/.h)
_FTOL = 1e-4
_XTOL = 1e-4
_GTOL = 0.0
_MAXFEV = 500
_FACTOR = 0.2
_JAC_STEP = 1e-5  # fdjac2: a fixed forward-difference step
_MACHEP = 1.2e-16
_DWARF = 1.0e-38


def wrap_torus(
    P,
    S,
    inner_radius: float,
    outer_radius: float,
    quadrant: str = "all",
    single_wrap: bool = True,
) -> WrapSegment:
    """Wrap of segment P-S over OpenSim's ``WrapTorus`` (``WrapTorus::wrapLine``, OpenSim 4.6).

    ``inner_radius``: the tube's radius; ``outer_radius``: the radius of the tube's
    central circle (z = 0, about the z axis), as OpenSim's properties. ``quadrant``:
    OpenSim's ``quadrant`` (only the choice of the circle point depends on it; the
    cylinder is always wrapped on its ``+x`` side, facing the hole).
    ``single_wrap``: the path has this one wrap object (passed to the cylinder
    wrap, see ``wrap_cylinder``).

    Returns a ``WrapSegment``: ``wraps`` where the cylinder placed on the circle's
    tangent wraps (OpenSim's path then has the two wrap points); ``code``
    ``WRAPPED`` wherever a circle point was found (OpenSim returns it even when the
    cylinder does not wrap), ``NO_WRAP`` elsewhere; ``q``, ``t`` (OpenSim's ``r1``,
    ``r2``) and ``arc`` (``wrap_path_length``) where ``wraps``. Where ``code`` is
    ``WRAPPED`` but the segment does not wrap, ``q`` and ``t`` are NaN and ``arc``
    0, as OpenSim's: the cylinder returns before setting ``r1``, ``r2``, which keep
    ``previousWrap.r1 * previousWrap.factor``, NaN for a cylinder (``WrapResult``'s
    ``factor`` is NaN unless an ellipsoid sets it), so ``GeometryPath``'s length
    change for that segment is NaN and it is never taken as the best wrap of a
    path with several candidate segments. (Not reproduced: a cylinder "beyond its
    length" return, both tangent points more than 5000 from C along the tangent,
    where OpenSim's ``r1``, ``r2`` are finite.) See the module docstring for the
    algorithm and what is reproduced.
    """
    ri, ro = float(inner_radius), float(outer_radius)
    if not (ri > 0.0 and ro > 0.0 and ro > ri):
        raise ValueError(
            f"WrapTorus needs 0 < inner_radius < outer_radius (got {ri!r}, {ro!r})"
        )
    quadrant_axis_sign(quadrant)  # validate the name early
    return _flat(_torus, P, S, ri, ro, quadrant, bool(single_wrap))


# ---------------------------------------------------------------------------
# findClosestPoint: the residual and OpenSim's Levenberg-Marquardt iteration


def _line_coefficients(p1, p2):
    """Unit direction from p1 to p2 and ``calcCircleResids``' constants (c2, c3, c4, c5)."""
    d0 = p2[..., 0] - p1[..., 0]
    d1 = p2[..., 1] - p1[..., 1]
    d2 = p2[..., 2] - p1[..., 2]
    mag = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    nx, ny, nz = d0 / mag, d1 / mag, d2 / mag
    c2 = 2.0 * (p1[..., 0] * nx + p1[..., 1] * ny + p1[..., 2] * nz)
    c3 = p1[..., 0] * nx + p1[..., 1] * ny
    c4 = nx * nx + ny * ny
    c5 = p1[..., 0] * p1[..., 0] + p1[..., 1] * p1[..., 1]
    return (nx, ny, nz), (c2, c3, c4, c5)


def _residual(u, coef, radius):
    """``WrapTorus::calcCircleResids``, with its evaluation order."""
    c2, c3, c4, c5 = coef
    return c2 + 2.0 * u - 2.0 * radius * (2.0 * c4 * u + 2.0 * c3) / np.sqrt(
        u * u * c4 + 2.0 * c3 * u + c5
    )


def _residual_du(u, coef, radius):
    """d r / d u (analytic): ``2 - 2 R (2 c4 h - g^2 / 2) / h^(3/2)``, g = 2 c4 u + 2 c3,
    h = c4 u^2 + 2 c3 u + c5."""
    c2, c3, c4, c5 = coef
    g = 2.0 * c4 * u + 2.0 * c3
    h = u * u * c4 + 2.0 * c3 * u + c5
    return 2.0 - 2.0 * radius * (2.0 * c4 * h - 0.5 * g * g) / (h * np.sqrt(h))


def _dmax1(a, b):
    """MINPACK's ``dmax1``: ``a`` if ``a >= b`` else ``b`` (compared on values)."""
    return np.where(_value(a) >= _value(b), a, b)


def _dmin1(a, b):
    """MINPACK's ``dmin1``: ``a`` if ``a <= b`` else ``b`` (compared on values)."""
    return np.where(_value(a) <= _value(b), a, b)


def _sqrt(x):
    """sqrt of float arrays, or of object arrays mixing AutoDiffXd and float elements."""
    x = np.asarray(x)
    if x.dtype == object:
        return np.vectorize(
            lambda v: v.sqrt() if hasattr(v, "sqrt") else math.sqrt(v), otypes=[object]
        )(x)
    return np.sqrt(x)


def _sqrt0(x):
    """sqrt, with zero derivatives (not infinite ones) where the value is 0."""
    pos = _value(x) > 0.0
    return np.where(pos, _sqrt(np.where(pos, x, 1.0)), 0.0 * x)


def _lmpar(r, diag, qtb, delta, par):
    """MINPACK ``lmpar`` for one unknown (``r``: the 1x1 R factor of the Jacobian,
    ``qtb``: Q^T f, ``diag``: the scaling, ``delta``: the trust radius, ``par``: the
    previous Levenberg-Marquardt parameter), with ``qrsolv`` for one unknown (a
    Givens rotation eliminating ``sqrt(par) diag``). Arrays over the elements, float
    or AutoDiffXd (decisions on values). Returns (step x, new par)."""
    V = _value
    zero = 0.0
    nonsing = V(r) != zero
    x = np.where(nonsing, qtb / np.where(nonsing, r, 1.0), 0.0 * qtb)  # Gauss-Newton
    wa2 = diag * x
    dxnorm = np.abs(wa2)
    fp = dxnorm - delta
    iterating = ~(V(fp) <= V(0.1 * delta))
    par_out = np.where(iterating, par, 0.0 * par)
    if not np.any(iterating):
        return x, par_out
    # lower bound parl (Newton step on the secular equation), upper bound paru
    wa1 = diag * (wa2 / dxnorm)
    wa1 = (wa1 - 0.0) / r
    temp = np.abs(wa1)
    parl = np.where(nonsing, ((fp / delta) / temp) / temp, 0.0 * temp)
    wa1 = (r * qtb) / diag
    gnorm = np.abs(wa1)
    paru = gnorm / delta
    paru = np.where(V(paru) == zero, _DWARF / _dmin1(delta, 0.1), paru)
    p = _dmin1(_dmax1(par, parl), paru)
    p = np.where(V(p) == zero, gnorm / dxnorm, p)
    it = np.zeros(np.shape(V(x)), dtype=int)
    while np.any(iterating):
        it = it + iterating
        p = np.where(iterating & (V(p) == zero), _dmax1(_DWARF, 0.001 * paru), p)
        sd = _sqrt0(p) * diag
        # qrsolv: a Givens rotation eliminates sqrt(par) diag from [r; sd]
        use_cot = np.abs(V(r)) < np.abs(V(sd))
        cotan = r / np.where(use_cot, sd, 1.0)
        sin_c = 0.5 / _sqrt(0.25 + 0.25 * cotan * cotan)
        cos_c = sin_c * cotan
        tan = sd / np.where(use_cot, 1.0, r)
        cos_t = 0.5 / _sqrt(0.25 + 0.25 * tan * tan)
        sin_t = cos_t * tan
        cs = np.where(use_cot, cos_c, cos_t)
        sn = np.where(use_cot, sin_c, sin_t)
        elim = V(sd) != zero
        sdiag = np.where(elim, cs * r + sn * sd, r)
        wa = np.where(elim, cs * qtb + sn * 0.0, qtb)
        xs = np.where(V(sdiag) != zero, (wa - 0.0) / sdiag, 0.0 * wa)
        wa2 = diag * xs
        dxn = np.abs(wa2)
        fp_old = fp
        fp_new = dxn - delta
        stop = (
            (np.abs(V(fp_new)) <= V(0.1 * delta))
            | ((V(parl) == zero) & (V(fp_new) <= V(fp_old)) & (V(fp_old) < zero))
            | (it == 10)
        )
        wa1 = diag * (wa2 / dxn)
        wa1 = wa1 / sdiag
        temp = np.abs(wa1)
        parc = ((fp_new / delta) / temp) / temp
        parl_new = np.where(V(fp_new) > zero, _dmax1(parl, p), parl)
        paru_new = np.where(V(fp_new) < zero, _dmin1(paru, p), paru)
        p_new = _dmax1(parl_new, p + parc)
        x = np.where(iterating, xs, x)
        fp = np.where(iterating, fp_new, fp)
        par_out = np.where(iterating & stop, p, par_out)
        cont = iterating & ~stop
        parl = np.where(cont, parl_new, parl)
        paru = np.where(cont, paru_new, paru)
        p = np.where(cont, p_new, p)
        iterating = cont
    return x, par_out


def _lmdif_circle(coef, radius):
    """OpenSim's ``lmdif_C`` run of ``findClosestPoint`` (one residual, one unknown,
    start 0), vectorized over the elements; float or AutoDiffXd coefficients (the
    iteration's decisions on values, its arithmetic carrying the derivatives).
    Returns (u, info, nfev): the final iterate, MINPACK's termination code (1, 2 or 3
    in practice: relative reduction below ``ftol``, trust radius below ``xtol``
    relative, both), the number of residual evaluations."""
    V = _value
    zero = 0.0
    shape = np.shape(V(coef[0]))
    x = 0.0 * coef[0]
    fvec = _residual(x, coef, radius)
    nfev = np.ones(shape, dtype=int)
    fnorm = np.abs(fvec)
    par = 0.0 * x
    it = np.ones(shape, dtype=int)
    diag = 0.0 * x
    delta = 0.0 * x
    xnorm = 0.0 * x
    r = 0.0 * x
    qtf = 0.0 * x
    gnorm = np.zeros(shape)
    info = np.zeros(shape, dtype=int)
    # per element: True = at the top of the outer loop (new Jacobian), False = inner loop
    outer = np.ones(shape, dtype=bool)
    active = np.ones(shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        while np.any(active):
            o = active & outer
            if np.any(o):
                # fdjac2: forward difference with a fixed step
                jac = (_residual(x + _JAC_STEP, coef, radius) - fvec) / _JAC_STEP
                # qrfac of the 1x1 Jacobian (Householder): acnorm = |J|, R = -sign(J)|J|
                acnorm = np.abs(jac)
                ajnorm = np.where(V(jac) < zero, -acnorm, acnorm)
                singular = V(acnorm) == zero
                house = np.where(singular, jac, jac / np.where(singular, 1.0, ajnorm) + 1.0)
                rdiag = -ajnorm
                first = o & (it == 1)
                diag = np.where(first, np.where(singular, 1.0 + 0.0 * acnorm, acnorm), diag)
                xn = np.abs(diag * x)
                dl = _FACTOR * xn
                dl = np.where(np.abs(V(dl)) <= 1e-4, _FACTOR + 0.0 * dl, dl)
                xnorm = np.where(first, xn, xnorm)
                delta = np.where(first, dl, delta)
                # Q^T f
                hz = V(house) == zero
                hs = np.where(hz, 1.0, house)
                wa4 = np.where(hz, fvec, fvec + house * (-(house * fvec) / hs))
                r = np.where(o, rdiag, r)
                qtf = np.where(o, wa4, qtf)
                g = np.where(
                    (V(fnorm) != zero) & ~singular,
                    np.abs(V((rdiag * (wa4 / fnorm)) / acnorm)),
                    zero,
                )
                gnorm = np.where(o, g, gnorm)
                stop4 = o & (g <= _GTOL)
                info = np.where(stop4, 4, info)
                active = active & ~stop4
                o = o & ~stop4
                diag = np.where(o, _dmax1(diag, acnorm), diag)
                outer = outer & ~o
            a = active
            if not np.any(a):
                break
            # inner loop: the step for the current trust radius
            step, par_new = _lmpar(r, diag, qtf, delta, par)
            par = np.where(a, par_new, par)
            p = -step
            trial = x + p
            pnorm = np.abs(diag * p)
            delta = np.where(a & (it == 1), _dmin1(delta, pnorm), delta)
            f1 = _residual(trial, coef, radius)
            nfev = nfev + a
            fnorm1 = np.abs(f1)
            ratio_f = fnorm1 / fnorm
            actred = np.where(V(0.1 * fnorm1) < V(fnorm), 1.0 - ratio_f * ratio_f, -1.0)
            temp1 = np.abs(r * p) / fnorm
            temp2 = (_sqrt0(par) * pnorm) / fnorm
            prered = temp1 * temp1 + (temp2 * temp2) / 0.5
            dirder = -(temp1 * temp1 + temp2 * temp2)
            pv = V(prered)
            ratio = np.where(pv != zero, actred / np.where(pv != zero, prered, 1.0), zero)
            rv, av = V(ratio), V(actred)
            # trust-radius update
            shrink = rv <= 0.25
            tmp = np.where(av >= zero, 0.5, 0.5 * dirder / (dirder + 0.5 * actred))
            tmp = np.where((V(0.1 * fnorm1) >= V(fnorm)) | (V(tmp) < 0.1), 0.1, tmp)
            delta_s = tmp * _dmin1(delta, pnorm / 0.1)
            par_s = par / tmp
            grow = ~shrink & ((V(par) == zero) | (rv >= 0.75))
            delta = np.where(a & shrink, delta_s, np.where(a & grow, pnorm / 0.5, delta))
            par = np.where(a & shrink, par_s, np.where(a & grow, 0.5 * par, par))
            ok = a & (rv >= 1e-4)
            x = np.where(ok, trial, x)
            fvec = np.where(ok, f1, fvec)
            xnorm = np.where(ok, np.abs(diag * trial), xnorm)
            fnorm = np.where(ok, fnorm1, fnorm)
            it = it + ok
            # convergence tests
            dv, xv = V(delta), V(xnorm)
            ftol_ok = (np.abs(av) <= _FTOL) & (pv <= _FTOL) & (0.5 * rv <= 1.0)
            inf = np.where(ftol_ok, 1, 0)
            inf = np.where(dv <= _XTOL * xv, 2, inf)
            inf = np.where(ftol_ok & (inf == 2), 3, inf)
            more = inf == 0
            inf = np.where(more & (nfev >= _MAXFEV), 5, inf)
            machep = (np.abs(av) <= _MACHEP) & (pv <= _MACHEP) & (0.5 * rv <= 1.0)
            inf = np.where(more & machep, 6, inf)
            inf = np.where(more & (dv <= _MACHEP * xv), 7, inf)
            inf = np.where(more & (gnorm <= _MACHEP), 8, inf)
            info = np.where(a, inf, info)
            active = a & (inf == 0)
            outer = np.where(active, rv >= 1e-4, outer)  # unsuccessful: stay inside
    return x, info, nfev


def closest_circle_point(P, S, outer_radius: float, quadrant: str = "all"):
    """``WrapTorus::findClosestPoint``: the line point OpenSim takes as nearest to the
    torus' central circle (``P``, ``S`` of shape ``(n, 3)``, float or AutoDiffXd).

    Returns ``(found, a, u1, u2, info1, info2, which)``: ``found`` False where a
    quadrant rejects both candidates (OpenSim's ``noWrap``); ``a`` the line point
    kept, ``(n, 3)``; ``u1``, ``u2`` the results of the pass from P
    (``a1 = P + u1 (S - P)/|S - P|``) and from S (``a2 = S + u2 (P - S)/|S - P|``);
    ``info1``, ``info2`` lmdif's termination codes; ``which`` 0 where ``a = a1``,
    1 where ``a = a2``.
    """
    axis, sign = quadrant_axis_sign(quadrant)
    radius = float(outer_radius)
    (n1, coef1), (n2, coef2) = _line_coefficients(P, S), _line_coefficients(S, P)
    u1, info1, _ = _lmdif_circle(coef1, radius)
    u2, info2, _ = _lmdif_circle(coef2, radius)
    with np.errstate(invalid="ignore", divide="ignore"):
        # (OpenSim recomputes the direction from S - P after each pass: the same numbers,
        # negated for the second)
        a1 = P + u1[..., None] * np.stack(n1, axis=-1)
        a2 = S + u2[..., None] * np.stack(n2, axis=-1)

        def distance(a):
            x, y, z = (_value(a[..., k]) for k in range(3))
            return np.sqrt(
                x * x + y * y + z * z + radius * radius - 2.0 * radius * np.sqrt(x * x + y * y)
            )

        closer1 = distance(a1) < distance(a2)
        if sign == 0:
            found = np.ones(closer1.shape, dtype=bool)
            which = np.where(closer1, 0, 1)
        else:
            on1 = _dsign(a1[..., axis]) == sign
            on2 = _dsign(a2[..., axis]) == sign
            found = on1 | on2
            which = np.where(on1 & on2, np.where(closer1, 0, 1), np.where(on1, 0, 1))
    a = np.where((which == 0)[..., None], a1, a2)
    return found, a, u1, u2, info1, info2, which


def _torus(P, S, ri, ro, quadrant, single_wrap):
    found, a, *_ = closest_circle_point(P, S, ro, quadrant)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.sqrt(a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1])
        zero = 0.0 * a[..., 0]
        # C = R (a_x, a_y, 0) / rho, negated (as OpenSim does): the cylinder's x axis
        # points from C to the torus' centre
        c = np.stack([-(a[..., 0] * ro / rho), -(a[..., 1] * ro / rho), -zero], axis=-1)
        ex, _ = _normalize_or_zero(c)
        ey = np.stack([zero, zero, zero - 1.0], axis=-1)
        ez = _cross(ex, ey)
        # torus -> cylinder frame: p_cyl = R p + R(-C), R's rows ex, ey, ez
        # (SimTK::Transform::shiftFrameStationToBase); back: R^T (p_cyl - R(-C))
        shift = np.stack([_dot(ex, c), _dot(ey, c), _dot(ez, c)], axis=-1)

        def to_cyl(p):
            return np.stack([_dot(ex, p), _dot(ey, p), _dot(ez, p)], axis=-1) + shift

        def to_torus(p):
            v = p - shift
            return (ex * v[..., 0, None] + ey * v[..., 1, None]) + ez * v[..., 2, None]

        cyl = _cylinder(to_cyl(P), to_cyl(S), ri, CYLINDER_LENGTH, "+x", single_wrap)
        q = to_torus(cyl.q)
        t = to_torus(cyl.t)
    wraps = found & np.asarray(cyl.wraps, dtype=bool)
    code = np.where(found, WRAPPED, NO_WRAP)
    arc = np.where(wraps, cyl.arc, 0.0 * zero)
    # no wrap: OpenSim's r1, r2 are NaN (see wrap_torus)
    q = np.where(wraps[..., None], q, np.nan)
    t = np.where(wraps[..., None], t, np.nan)
    return WrapSegment(wraps=wraps, code=code, q=q, t=t, arc=arc)
