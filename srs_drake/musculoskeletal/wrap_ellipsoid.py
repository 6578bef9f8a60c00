"""OpenSim 4.6's ``WrapEllipsoid``: whether a path segment wraps, its tangent points, its length.

For one ellipsoid and the two path points next to it, ``P`` and ``S`` (in the
ellipsoid's own frame, as for :mod:`srs_drake.musculoskeletal.wrapping`),
:func:`wrap_ellipsoid` reproduces ``WrapEllipsoid::wrapLine``
(``OpenSim/Simulation/Wrap/WrapEllipsoid.cpp``, OpenSim 4.6), re-implemented
here from reading it, vectorized over leading axes and for ``float`` or
``object`` arrays of pydrake ``AutoDiffXd`` (decisions on the values, the
arithmetic carries the derivatives; the iterations below are differentiated
as they run, so the derivative is that of the length OpenSim computes).
That derivative is not OpenSim's moment arm or lengthening speed, which hold
the tangent points fixed on the wrap object: :func:`length_with_fixed_wrap_points`
gives those (for this non-geodesic path they differ by millimetres, by
centimetres near its jumps).

OpenSim's algorithm is not a geodesic. In outline, with all coordinates first
scaled by ``f = 3 / (a + b + c)`` (``a, b, c`` the semi-axes, the
``dimensions`` property):

1. No wrap unless the straight segment crosses the ellipsoid: ``P`` or ``S``
   inside (``sum((x_i / a_i)^2) - 1 < -1e-4``: ``INSIDE_RADIUS``), ``P`` and
   ``S`` in the same direction from the centre (``p_hat . s_hat > 1 - 1e-4``),
   or the line's two intersections ``r1, r2 = S + l (P - S)`` not both with
   ``0 < l < 1``: ``NO_WRAP``. Otherwise the wrap is mandatory
   (``MANDATORY_WRAP``).
2. A point ``c1`` on the surface fixes the side of the wrap, by ``method``
   (``PathWrap``'s property): ``midpoint``, the surface point closest to the
   middle of ``r1 r2``; ``axial`` ("Frans"), the surface point closest (in the
   coordinate plane ``x_k = 0``) to where ``r1 r2`` crosses that plane, ``k``
   the axis most parallel to the segment; ``hybrid``, the axial point when
   ``mu = |u_k| > 0.9`` (``u`` the segment's direction), the mean direction of
   298 "fan" vectors (from points of ``r1 r2`` to their closest surface points)
   when ``mu <= 0.7073``, a blend between (and the axial weight faded out when
   the crossing is near either end of ``r1 r2``). The closest points are Eberly's
   Newton iteration on ``(t + a^2)^2 (t + b^2)^2 (t + c^2)^2 - ... = 0`` (64
   steps at most, stopped at ``|F| < 1e-9``; ``findClosestPoint``,
   ``closestPointToEllipse``), with its 2-d special cases near the coordinate
   planes.
3. With a quadrant (``+x``, ``-y``, ...), ``c1`` on the wrong side is mirrored
   to the active one (and, for a fan-weighted ``c1``, moved part way back
   towards the plane and projected onto the surface again).
4. The wrap lies in the plane through ``P``, ``S`` and ``c1``:
   ``n = unit((P - S) x (P - c1))``, ``n . x + d = 0``. Each tangent point
   solves, from ``c1``, the four equations ``n . r + d = 0`` (in the plane),
   ``sum((r_i / a_i)^2) = 1`` (on the surface), ``g . r + e = 0`` and
   ``g . p + e = 0`` with ``g = 2 r / a^2`` (the tangent plane at ``r``
   contains ``p``), by OpenSim's damped Gauss-Newton (``calcTangentPoint``:
   Marquardt damping, step scaled by ``(1 - cos^100) / 16`` and a doubling
   line search), stopped when the squared residual is below ``1e-8`` (50
   outer steps at most). A point on the surface (``|e_p| < 1e-4``) is its own
   tangent point.
5. The wrap length is that of a polyline (``CalcDistanceOnEllipsoid``): with
   ``N = min(floor(|r1 - r2| / 0.001 m), 499)`` segments, the interior points
   are where rays from ``a0`` (the plane's intersection with the coordinate
   axis most normal to it) at angles ``phi_i = i phi_0 / N`` from ``r1`` in the
   plane meet the surface; ``phi_0`` the angle ``r1 a0 r2`` (``-(2 pi - phi_0)``
   for the far side). For ``|r1 - r2| < 0.001 m`` the length is ``|r1 - r2|``.
   With a quadrant, if the first or last polyline segment turns back (its dot
   product with the direction to ``P``, ``S`` is positive), the far side is
   taken instead.
   Where ``a0`` is outside the ellipsoid some rays can miss the surface: then
   OpenSim's wrap length (and the path's length) is NaN, and so is this one's
   (arm26's ``TRIlonghh`` has such poses with quadrants other than its own).

The wrapped segment's length is then ``|P Q| + arc + |T S|``
(:func:`srs_drake.musculoskeletal.wrapping.segment_length`), as in
``GeometryPath::calcLengthAfterPathComputation``. Because of the 1-mm polyline
and the loose tolerance of step 4, OpenSim's length is piecewise smooth in the
points: small steps where the segment count ``N`` or an iteration count
changes; this function has the same steps.

State: ``WrapEllipsoid::wrapLine`` copies ``r1``, ``r2``, ``c1`` and ``sv`` of
the previous wrap of the same ``PathWrap`` into its result, but overwrites
every one of them before use, except where a closest-point Newton iteration
fails to converge in 64 steps (OpenSim then keeps whatever the output held).
Those fallbacks are reproduced where the held value is from the same call
(the previous fan sample, the axial solution); where it would be the previous
call's ``c1`` (midpoint method, or the fan's final projection when no axial
point was computed), this function gives NaN. Otherwise the result depends on
``P`` and ``S`` only.
"""

from __future__ import annotations

import math

import numpy as np

from srs_drake.musculoskeletal.wrapping import (
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    NO_WRAP,
    WrapSegment,
    _cross,
    _dot,
    _dsign,
    _flat,
    _norm,
    _normalize_or_zero,
    _select,
    _value,
    quadrant_axis_sign,
    segment_length,
)

__all__ = ["ELLIPSOID_METHODS", "wrap_ellipsoid", "length_with_fixed_wrap_points"]

#: ``PathWrap``'s ``method`` names (OpenSim also accepts Capitalized and UPPER case)
ELLIPSOID_METHODS = ("hybrid", "midpoint", "axial")

_ROUNDOFF_ERROR = 2e-13  # SimmMacros.h, EQUAL_WITHIN_ERROR
_TINY = 1e-8  # WrapEllipsoid.cpp ELLIPSOID_TINY
_MU_BLEND_MIN = 0.7073
_MU_BLEND_MAX = 0.9
_NUM_FAN_SAMPLES = 300
_SV_BOUNDARY_BLEND = 0.3
_SEGMENT_LENGTH = 0.001  # m, CalcDistanceOnEllipsoid's desiredSegLength
_MAX_SEGMENTS = 499
_NEWTON_STEPS = 64
_MAX_OUTER = 50
_MAX_INNER = 1000
_COINCIDENT = 1e-12  # m: a tangent point this close to its path point is that point


def wrap_ellipsoid(
    P, S, dimensions, quadrant: str = "all", method: str = "hybrid"
) -> WrapSegment:
    """Wrap of segment P-S over OpenSim's ``WrapEllipsoid`` (``WrapEllipsoid::wrapLine``,
    OpenSim 4.6; the algorithm is summarized in this module's docstring).

    ``P``, ``S``: points ``(..., 3)`` in the ellipsoid's frame (centre at the
    origin, semi-axes along x, y, z), float or object arrays of ``AutoDiffXd``.
    ``dimensions``: the three semi-axes (m). ``quadrant``: ``all`` or ``+x``,
    ``-y``, ... (``WrapObject``'s property). ``method``: ``hybrid``,
    ``midpoint`` or ``axial`` (the ``PathWrap``'s property; also spelled
    Capitalized or UPPER case, and ``Unassigned`` for ``hybrid``, as
    ``PathWrap::extendFinalizeFromProperties`` reads it).

    Returns a :class:`~srs_drake.musculoskeletal.wrapping.WrapSegment`: ``code``
    ``INSIDE_RADIUS``, ``NO_WRAP`` or ``MANDATORY_WRAP`` (an ellipsoid never
    returns ``WRAPPED``), ``wraps`` where the code is ``MANDATORY_WRAP``, ``q``
    and ``t`` OpenSim's ``r1`` (P's side) and ``r2``, ``arc`` its
    ``wrap_path_length`` (the polyline's length; 0 where it does not wrap).
    """
    dims = tuple(float(d) for d in np.asarray(dimensions, dtype=float).reshape(-1))
    if len(dims) != 3 or not all(d > 0.0 for d in dims):
        raise ValueError(f"ellipsoid dimensions must be three positive semi-axes, got {dims}")
    name = str(method).strip()
    if name == "Unassigned":  # PathWrap: "not specified", the default
        name = "hybrid"
    if name.lower() not in ELLIPSOID_METHODS or name not in (
        name.lower(),
        name.capitalize(),
        name.upper(),
    ):
        raise ValueError(f"unknown wrap method {method!r} (hybrid, midpoint or axial)")
    quadrant_axis_sign(quadrant)  # validates the name
    return _flat(_ellipsoid, P, S, dims, quadrant, name.lower())


def length_with_fixed_wrap_points(P, S, result: WrapSegment):
    """``|P Q| + arc + |T S|`` with ``Q``, ``T`` and ``arc`` of ``result`` held fixed:
    its derivative is the one OpenSim's moment arms and lengthening speeds use.

    The value is :func:`~srs_drake.musculoskeletal.wrapping.segment_length`'s.
    Its derivative with respect to ``P`` and ``S`` (``AutoDiffXd`` arrays, in the
    wrap object's frame; ``result`` may be the float evaluation at the same
    values) treats the tangent points as points fixed in the wrap object's
    frame, as OpenSim does: ``GeometryPath::computeMomentArm`` (its
    ``MomentArmSolver`` applies the path's tension along the straight segments,
    the wrap points attached to the wrap object's frame) and
    ``GeometryPath::computeLengtheningSpeed`` (``Point::calcSpeedBetween`` summed
    along the current path, the wrap points moving with the wrap object's frame,
    so that the ``Q``-``T`` chord adds nothing). For a wrap whose length is
    stationary in its tangent points (a geodesic) this is the derivative of the
    length; OpenSim's ellipsoid path is not, and the derivative of
    :func:`wrap_ellipsoid`'s length differs from OpenSim's moment arm by
    millimetres to centimetres. Moment arm about a coordinate ``q``:
    ``-d/dq`` of this length. Where a tangent point is its path point (within
    1e-12 m: ``P`` or ``S`` on the surface, ``|e_p| < 1e-4``) the straight
    segment has no direction and OpenSim's moment arm is NaN; so is this
    derivative there.
    """
    P, S = _promote(*_as_arrays(P, S))
    wraps = np.asarray(result.wraps)
    q, t = _value(result.q), _value(result.t)
    fixed = WrapSegment(wraps=wraps, code=np.asarray(result.code), q=q, t=t,
                        arc=_value(result.arc))
    with np.errstate(divide="ignore", invalid="ignore"):  # zero-length segments: below
        out = segment_length(P, S, fixed)
    if P.dtype != object:
        return out
    with np.errstate(invalid="ignore"):
        coincide = wraps & (
            (np.linalg.norm(q - _value(P), axis=-1) <= _COINCIDENT)
            | (np.linalg.norm(t - _value(S), axis=-1) <= _COINCIDENT)
        )
    if np.any(coincide):
        from pydrake.autodiffutils import AutoDiffXd

        flat = np.asarray(out, dtype=object).reshape(-1)
        for i in np.nonzero(coincide.reshape(-1))[0]:
            v = flat[i]
            flat[i] = AutoDiffXd(v.value(), np.full(v.derivatives().shape[0], np.nan))
        out = flat.reshape(np.shape(out))
        out = out[()] if out.ndim == 0 else out
    return out


def _as_arrays(P, S):
    P, S = np.broadcast_arrays(np.asarray(P), np.asarray(S))
    return (P if P.dtype == object else P.astype(float),
            S if S.dtype == object else S.astype(float))


# ---------------------------------------------------------------------------
# Closest points on the ellipse / ellipsoid (Eberly, Graphics Gems IV, as in OpenSim)


def _ellipse_closest(a: float, b: float, u, v):
    """``WrapEllipsoid::closestPointToEllipse``: the point (x, y) of the ellipse
    ``(x/a)^2 + (y/b)^2 = 1`` closest to (u, v), arrays ``(n,)``.

    Near the axes (``|u|`` or ``|v|`` within 2e-13 of 0) the closed forms; else
    Newton on ``F(t) = (t+a^2)^2 (t+b^2)^2 - a^2 u^2 (t+b^2)^2 - b^2 v^2 (t+a^2)^2``
    from ``t = 0`` (inside) or ``max(a, b) |(u, v)|``, at most 64 steps, stopped
    at ``|F| < 1e-9``; then ``x = a^2 u / (t+a^2)``, ``y = b^2 v / (t+b^2)``.
    """
    a2, b2 = a * a, b * b
    uv, vv = _value(u), _value(v)
    near_x = np.abs(uv) <= _ROUNDOFF_ERROR
    near_y = np.abs(vv) <= _ROUNDOFF_ERROR
    zero = 0.0 * u
    x = zero + 0.0
    y = zero + 0.0

    both = near_x & near_y
    if a < b:
        x = np.where(both, np.where(uv < 0.0, -a, a) + zero, x)
        y = np.where(both, v, y)
    else:
        x = np.where(both, u, x)
        y = np.where(both, np.where(vv < 0.0, -b, b) + zero, y)

    with np.errstate(invalid="ignore", divide="ignore"):
        only_x = near_x & ~near_y
        if np.any(only_x):
            rim = (a >= b) | (np.abs(vv) >= b - a2 / b)
            yi = b2 * v / (b2 - a2)
            ydb = yi / b
            xi = a * np.sqrt(np.abs(1.0 - ydb * ydb))
            x = np.where(only_x, np.where(rim, u, xi), x)
            y = np.where(only_x, np.where(rim, np.where(vv >= 0, b, -b) + zero, yi), y)
        only_y = near_y & ~near_x
        if np.any(only_y):
            rim = (b >= a) | (np.abs(uv) >= a - b2 / a)
            xi = a2 * u / (a2 - b2)
            xda = xi / a
            yi = b * np.sqrt(np.abs(1.0 - xda * xda))
            x = np.where(only_y, np.where(rim, np.where(uv >= 0, a, -a) + zero, xi), x)
            y = np.where(only_y, np.where(rim, v, yi), y)

        general = ~near_x & ~near_y
        idx = np.nonzero(general)[0]
        if idx.size:
            ug, vg = u[idx], v[idx]
            a2u2 = a2 * (ug * ug)
            b2v2 = b2 * (vg * vg)
            ugv, vgv = uv[idx], vv[idx]
            inside = (ugv / a) * (ugv / a) + (vgv / b) * (vgv / b) < 1.0
            t = np.where(inside, 0.0 * ug, max(a, b) * np.sqrt(ug * ug + vg * vg))
            Pk = t + a2
            Qk = t + b2
            active = np.arange(idx.size)
            for _ in range(_NEWTON_STEPS):
                tt = t[active]
                p_ = tt + a2
                q_ = tt + b2
                Pk[active], Qk[active] = p_, q_
                p2, q2 = p_ * p_, q_ * q_
                au, bv = a2u2[active], b2v2[active]
                f = p2 * q2 - au * q2 - bv * p2
                go = np.abs(_value(f)) >= 1e-9
                active, p_, q_, f, au, bv, tt = (
                    active[go], p_[go], q_[go], f[go], au[go], bv[go], tt[go]
                )
                if active.size == 0:
                    break
                fp = 2.0 * (p_ * q_ * (p_ + q_) - au * q_ - bv * p_)
                t[active] = tt - f / fp
            x[idx] = a2 * ug / Pk
            y[idx] = b2 * vg / Qk
    return x, y


def _special_axis(dims: tuple, pts) -> np.ndarray:
    """``findClosestPoint``'s choice for a point near coordinate planes: the axis
    ``i`` with ``|x_i| <= 2e-13`` whose cross-section has the smallest sum of the
    other two (unscaled) dimensions; -1 for none."""
    pv = _value(pts)
    axis = np.full(pv.shape[:-1], -1, dtype=int)
    best = np.full(pv.shape[:-1], np.inf)
    for i in range(3):
        radii = sum(dims[j] for j in range(3) if j != i)
        near = np.abs(pv[..., i]) <= _ROUNDOFF_ERROR
        take = near & (best > radii)
        axis = np.where(take, i, axis)
        best = np.where(take, radii, best)
    return axis


def _ellipsoid_closest(a, dims, pts, axis=None, fallback=None):
    """``WrapEllipsoid::findClosestPoint``: the point of the ellipsoid with semi-axes
    ``a`` (scaled) closest to each of ``pts`` ``(n, 3)``.

    ``axis``: OpenSim's ``specialCaseAxis`` (an int for all points: the 2-d
    problem in the plane ``x_axis = const``, keeping that coordinate), or None
    to choose it per point (:func:`_special_axis`). The 3-d case is Newton on
    ``F(t) = P^2 Q^2 R^2 - a^2 u^2 Q^2 R^2 - b^2 v^2 P^2 R^2 - c^2 w^2 P^2 Q^2``
    (``P = t + a^2``, ...), at most 64 steps, stopped at ``|F| < 1e-9``, then
    ``x = a^2 u / P``, ...; where it does not converge OpenSim leaves its
    output unchanged: ``fallback`` (n, 3) (NaN if None). Returns
    ``(points, converged)``.
    """
    n = pts.shape[0]
    out = 0.0 * pts
    converged = np.ones(n, dtype=bool)
    if axis is None:
        axes = _special_axis(dims, pts)
    else:
        axes = np.full(n, int(axis), dtype=int)
    pairs = {0: (1, 2), 1: (2, 0), 2: (0, 1)}
    for k, (i, j) in pairs.items():
        sel = np.nonzero(axes == k)[0]
        if sel.size == 0:
            continue
        xi, xj = _ellipse_closest(a[i], a[j], pts[sel, i], pts[sel, j])
        out[sel, k] = pts[sel, k]
        out[sel, i] = xi
        out[sel, j] = xj
    gen = np.nonzero(axes < 0)[0]
    if gen.size:
        ab, bb, cb = a
        a2, b2, c2 = ab * ab, bb * bb, cb * cb
        u, v, w = pts[gen, 0], pts[gen, 1], pts[gen, 2]
        a2u2, b2v2, c2w2 = a2 * (u * u), b2 * (v * v), c2 * (w * w)
        uv, vv, wv = _value(u), _value(v), _value(w)
        with np.errstate(invalid="ignore", divide="ignore"):
            inside = (uv / ab) * (uv / ab) + (vv / bb) * (vv / bb) + (wv / cb) * (wv / cb) < 1.0
            t = np.where(inside, 0.0 * u, max(ab, bb, cb) * np.sqrt(u * u + v * v + w * w))
            res = np.full((gen.size, 3), np.nan, dtype=out.dtype)
            done = np.zeros(gen.size, dtype=bool)
            active = np.arange(gen.size)
            for _ in range(_NEWTON_STEPS):
                tt = t[active]
                p_, q_, r_ = tt + a2, tt + b2, tt + c2
                p2, q2, r2 = p_ * p_, q_ * q_, r_ * r_
                au, bv, cw = a2u2[active], b2v2[active], c2w2[active]
                f = p2 * q2 * r2 - au * q2 * r2 - bv * p2 * r2 - cw * p2 * q2
                stop = np.abs(_value(f)) < 1e-9
                if np.any(stop):
                    hit = active[stop]
                    res[hit, 0] = a2 * u[hit] / p_[stop]
                    res[hit, 1] = b2 * v[hit] / q_[stop]
                    res[hit, 2] = c2 * w[hit] / r_[stop]
                    done[hit] = True
                go = ~stop
                active, tt, f = active[go], tt[go], f[go]
                if active.size == 0:
                    break
                p_, q_, r_, au, bv, cw = p_[go], q_[go], r_[go], au[go], bv[go], cw[go]
                pq, pr, qr = p_ * q_, p_ * r_, q_ * r_
                pqr = p_ * q_ * r_
                fp = 2.0 * (
                    pqr * (qr + pr + pq)
                    - au * qr * (q_ + r_)
                    - bv * pr * (p_ + r_)
                    - cw * pq * (p_ + q_)
                )
                t[active] = tt - f / fp
        if not np.all(done):
            miss = ~done
            if fallback is not None:
                res[miss] = fallback[gen[miss]]
            converged[gen[miss]] = False
        out[gen] = res
    return out, converged


# ---------------------------------------------------------------------------
# Tangent points (calcTangentPoint)


def _residuals(r, d1, p, a, vs, vs4):
    """The four equations of ``calcTangentPoint`` and their sum of squares."""
    nr = np.stack([2.0 * r[:, i] / (a[i] * a[i]) for i in range(3)], axis=-1)
    e0 = _dot(vs, r) + vs4
    e1 = -1.0 + (r[:, 0] / a[0]) ** 2
    e1 = e1 + (r[:, 1] / a[1]) ** 2
    e1 = e1 + (r[:, 2] / a[2]) ** 2
    e2 = _dot(nr, r) + d1
    e3 = _dot(nr, p) + d1
    ee = np.stack([e0, e1, e2, e3], axis=-1)
    ssq = e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3
    return ee, ssq


def _inverse4(M):
    """Inverses of ``(n, 4, 4)`` matrices (Gauss-Jordan with partial pivoting on
    the values; float or object arrays). OpenSim inverts with SimTK's
    ``Mat44::invert``: the same matrix to rounding."""
    n = M.shape[0]
    A = np.concatenate([M, np.broadcast_to(np.eye(4), (n, 4, 4)) + 0.0 * M], axis=2)
    rows = np.arange(n)
    for col in range(4):
        piv = col + np.argmax(np.abs(_value(A[:, col:, col])), axis=1)
        swap = piv != col
        if np.any(swap):
            r_s = rows[swap]
            tmp = A[r_s, col].copy()
            A[r_s, col] = A[r_s, piv[swap]]
            A[r_s, piv[swap]] = tmp
        pivot_row = A[:, col] / A[:, col, col][:, None]
        A[:, col] = pivot_row
        for r in range(4):
            if r != col:
                A[:, r] = A[:, r] - A[:, r, col][:, None] * pivot_row
    return A[:, :, 4:]


def _tangent_point(pe, r, p, a, vs, vs4):
    """``WrapEllipsoid::calcTangentPoint``: from ``r`` (n, 3), the tangent point of
    the line from ``p`` in the plane ``vs . x + vs4 = 0`` (all scaled).

    Unknowns ``(r, d1)``, equations ``e`` (:func:`_residuals`), Jacobian ``J``
    (rows: unknowns). Each outer step (while ``|e|^2 > 1e-8``, at most 50):
    ``dd = 1 - cos^100`` (``cos`` between ``p - r`` and ``p``; 1 if
    ``cos <= 0.1``), then repeatedly ``step = dd (J J^T + alpha diag)^-1 (-J e) / 16``
    added to the unknowns with ``alpha`` quadrupled each time, until ``|e|^2``
    falls; ``alpha /= 8``; then the step is added again with factors 1, 2, 4, ...
    until ``|e|^2`` rises, and the last addition undone. ``|pe| < 1e-4`` (``p``
    on the surface): ``r = p``.
    """
    r = np.array(r)
    on_surface = np.abs(_value(pe)) < 1e-4
    r[on_surface] = p[on_surface]
    idx_all = np.nonzero(~on_surface)[0]
    if idx_all.size == 0:
        return r
    a2 = [a[0] * a[0], a[1] * a[1], a[2] * a[2]]
    # work on the points that iterate
    R = r[idx_all]
    Pp = p[idx_all]
    VS = vs[idx_all]
    VS4 = vs4[idx_all]
    m = idx_all.size
    nr = np.stack([2.0 * R[:, i] / a2[i] for i in range(3)], axis=-1)
    D1 = -_dot(nr, R)
    ee, ssq = _residuals(R, D1, Pp, a, VS, VS4)
    ssq_v = _value(ssq)
    ssqo_v = ssq_v.copy()
    alpha = np.full(m, 0.01)
    nit = np.zeros(m, dtype=int)
    p_hat, _ = _normalize_or_zero(Pp)
    zero = 0.0 * D1

    def evaluate(sub):
        return _residuals(R[sub], D1[sub], Pp[sub], a, VS[sub], VS4[sub])

    while True:
        act = np.nonzero((ssq_v > _TINY) & (nit < _MAX_OUTER))[0]
        if act.size == 0:
            break
        nit[act] += 1
        Ra, Pa = R[act], Pp[act]
        za = zero[act]
        # dedth[i][j]: d e_j / d unknown_i
        J = np.empty((act.size, 4, 4), dtype=R.dtype)
        for i in range(3):
            J[:, i, 0] = VS[act, i]
            J[:, i, 1] = 2.0 * Ra[:, i] / a2[i]
            J[:, i, 2] = 2.0 * (2.0 * Ra[:, i]) / a2[i]
            J[:, i, 3] = 2.0 * Pa[:, i] / a2[i]
        J[:, 3, 0] = za
        J[:, 3, 1] = za
        J[:, 3, 2] = za + 1.0
        J[:, 3, 3] = za + 1.0
        pr_hat, _ = _normalize_or_zero(Pa - Ra)
        pcos = _dot(pr_hat, p_hat[act])
        dd = np.where(_value(pcos) > 0.1, 1.0 - pcos**100, za + 1.0)
        ea = ee[act]
        v = (((0.0 - J[:, :, 0] * ea[:, 0:1]) - J[:, :, 1] * ea[:, 1:2])
             - J[:, :, 2] * ea[:, 2:3]) - J[:, :, 3] * ea[:, 3:4]
        M = _gram(J)
        diag = np.stack([M[:, i, i] for i in range(4)], axis=-1)
        vt = np.zeros((act.size, 4), dtype=R.dtype) + za[:, None]

        # first loop: damped steps, accumulated, until the residual falls
        nit2 = np.zeros(act.size, dtype=int)
        loc = np.nonzero((ssq_v[act] >= ssqo_v[act]) & (nit2 < _MAX_INNER))[0]
        while loc.size:
            g = act[loc]
            Md = M[loc].copy()
            for i in range(4):
                Md[:, i, i] = diag[loc, i] * (1.0 + alpha[g])
            inv = _inverse4(Md)
            ddl = dd[loc]
            vl = v[loc]
            step = []
            for i in range(4):
                acc = 0.0 * ddl
                for j in range(4):
                    acc = acc + ddl * inv[:, i, j] * vl[:, j] / 16.0
                step.append(acc)
            step = np.stack(step, axis=-1)
            vt[loc] = step
            R[g] = R[g] + step[:, :3]
            D1[g] = D1[g] + step[:, 3]
            e_new, s_new = evaluate(g)
            ee[g] = e_new
            ssqo_v[g] = ssq_v[g]
            ssq[g] = s_new
            ssq_v[g] = _value(s_new)
            alpha[g] *= 4.0
            nit2[loc] += 1
            loc = loc[(ssq_v[g] >= ssqo_v[g]) & (nit2[loc] < _MAX_INNER)]
        alpha[act] /= 8.0

        # second loop: the step again, doubled each time, until the residual rises
        fakt = np.full(act.size, 0.5)
        nit2 = np.zeros(act.size, dtype=int)
        loc = np.nonzero((ssq_v[act] <= ssqo_v[act]) & (nit2 < _MAX_INNER))[0]
        while loc.size:
            g = act[loc]
            fakt[loc] *= 2.0
            R[g] = R[g] + vt[loc, :3] * fakt[loc][:, None]
            D1[g] = D1[g] + vt[loc, 3] * fakt[loc]
            e_new, s_new = evaluate(g)
            ee[g] = e_new
            ssqo_v[g] = ssq_v[g]
            ssq[g] = s_new
            ssq_v[g] = _value(s_new)
            nit2[loc] += 1
            loc = loc[(ssq_v[g] <= ssqo_v[g]) & (nit2[loc] < _MAX_INNER)]
        R[act] = R[act] - vt[:, :3] * fakt[:, None]
        D1[act] = D1[act] - vt[:, 3] * fakt
        e_new, s_new = evaluate(act)
        ee[act] = e_new
        ssq[act] = s_new
        ssq_v[act] = _value(s_new)
        ssqo_v[act] = ssq_v[act]
    r[idx_all] = R
    return r


def _gram(J):
    """``J J^T`` for ``(n, 4, 4)`` arrays, float or object (sums in OpenSim's order)."""
    n = J.shape[0]
    M = np.empty((n, 4, 4), dtype=object)
    for i in range(4):
        for j in range(4):
            acc = 0.0 * J[:, 0, 0]
            for k in range(4):
                acc = acc + J[:, i, k] * J[:, j, k]
            M[:, i, j] = acc
    return M


# ---------------------------------------------------------------------------
# The polyline on the surface (CalcDistanceOnEllipsoid)


def _surface_polyline(r1, r2, a, vs, vs4, factor, far_side):
    """``WrapEllipsoid::CalcDistanceOnEllipsoid`` (scaled coordinates): the polyline
    from ``r1`` to ``r2`` on the surface and its length.

    Returns ``(length, n_segments, first_interior, last_interior)``; where the
    polyline has no interior point those two are ``r2`` and ``r1``.
    """
    dr = r1 - r2
    seg_len = _norm(dr) / factor  # model units (m)
    sl = _value(seg_len)
    short = sl < _SEGMENT_LENGTH
    with np.errstate(invalid="ignore"):
        nseg = np.where(short, 1, np.minimum(np.floor(sl / _SEGMENT_LENGTH), _MAX_SEGMENTS))
    nseg = np.where(np.isfinite(nseg), nseg, 1).astype(int)
    length = (seg_len * factor) + 0.0  # the short case
    first = r2.copy()
    last = r1.copy()
    long_ = np.nonzero(~short)[0]
    if long_.size == 0:
        return length, nseg, first, last
    R1, R2, VS, VS4 = r1[long_], r2[long_], vs[long_], vs4[long_]
    ns = nseg[long_]
    vsv = np.abs(_value(VS))
    imax = np.zeros(long_.size, dtype=int)
    for i in (1, 2):
        imax = np.where(vsv[:, i] > vsv[np.arange(long_.size), imax], i, imax)
    vs_i = VS[np.arange(long_.size), imax]
    mu = (-0.0 - VS4) / vs_i
    zero = 0.0 * mu
    a0 = np.stack([np.where(imax == k, mu, zero) for k in range(3)], axis=-1)
    ar1, _ = _normalize_or_zero(R1 - a0)
    ar2, _ = _normalize_or_zero(R2 - a0)
    with np.errstate(invalid="ignore"):
        phi0 = np.arccos(_dot(ar1, ar2))
    fs = np.asarray(far_side)[long_]
    dphi = np.where(fs, -(2.0 * math.pi - phi0) / ns, phi0 / ns)
    vsz, _ = _normalize_or_zero(_cross(ar1, ar2))
    vsy = _cross(vsz, ar1)
    f2 = a0 / np.asarray(a)
    cc = _dot(f2, f2) - 1.0
    kmax = int(ns.max())
    m = long_.size
    rows = np.arange(m)
    # the interior points i = 0 .. ns - 2, at phi = (i + 1) dphi, for all rows at once
    phi = np.arange(1, kmax)[None, :] * dphi[:, None]  # (m, kmax - 1)
    ray = ar1[:, None, :] * np.cos(phi)[..., None] + vsy[:, None, :] * np.sin(phi)[..., None]
    f1 = ray / np.asarray(a)
    aa = _dot(f1, f1)
    bb = 2.0 * _dot(f1, f2[:, None, :])
    with np.errstate(invalid="ignore"):
        mu3 = (-bb + np.sqrt(bb * bb - 4.0 * aa * cc[:, None])) / (2.0 * aa)
    surf = a0[:, None, :] + mu3[..., None] * ray
    # the polyline r1, s_0 .. s_{ns-2}, r2 (padded with r2 after its end)
    pts = np.concatenate([R1[:, None, :], surf, R2[:, None, :]], axis=1)  # (m, kmax + 1, 3)
    after = np.arange(kmax + 1)[None, :] >= ns[:, None]
    pts = np.where(after[..., None], R2[:, None, :], pts)
    seg = _norm(pts[:, 1:] - pts[:, :-1])  # (m, kmax); zero after the end
    # (a clean zero after the end: there the AutoDiffXd norm of a zero vector has NaN
    # derivatives)
    seg = np.where(np.arange(kmax)[None, :] < ns[:, None], seg, zero[:, None] * np.ones(kmax))
    total = np.cumsum(seg, axis=1)[:, -1]  # summed in order, as OpenSim
    has_interior = ns >= 2
    first_l = _select(has_interior, pts[:, 1], R2)
    last_l = _select(has_interior, pts[rows, np.maximum(ns - 1, 0)], R1)
    length[long_] = total
    first[long_] = first_l
    last[long_] = last_l
    return length, nseg, first, last


# ---------------------------------------------------------------------------
# WrapEllipsoid::wrapLine


def _promote(P, S):
    """Object arrays of ``AutoDiffXd`` throughout where either holds some (a float
    becomes a constant with zero derivatives): numpy's ``sqrt`` and the like need
    every element of an object array to have the method."""
    if P.dtype != object and S.dtype != object:
        return P, S
    from pydrake.autodiffutils import AutoDiffXd

    first = next((v for v in (*P.ravel(), *S.ravel()) if isinstance(v, AutoDiffXd)), None)
    if first is None:
        return P.astype(float), S.astype(float)
    zeros = np.zeros(first.derivatives().shape[0])

    def lift(v):
        return v if isinstance(v, AutoDiffXd) else AutoDiffXd(float(v), zeros)

    lift_all = np.vectorize(lift, otypes=[object])
    return lift_all(P), lift_all(S)


def _ellipsoid(P, S, dims, quadrant, method):
    P, S = _promote(P, S)
    axis, sign = quadrant_axis_sign(quadrant)
    n = P.shape[0]
    factor = 3.0 / (dims[0] + dims[1] + dims[2])
    a = (dims[0] * factor, dims[1] * factor, dims[2] * factor)
    aa_ = np.asarray(a)
    zero = 0.0 * P[:, 0]
    code = np.full(n, NO_WRAP, dtype=int)
    q_out = 0.0 * P
    t_out = 0.0 * P
    arc_out = zero + 0.0

    with np.errstate(invalid="ignore", divide="ignore"):
        p1 = P * factor
        p2 = S * factor
        p1e = (((-1.0 + (p1[:, 0] / a[0]) ** 2) + (p1[:, 1] / a[1]) ** 2)
               + (p1[:, 2] / a[2]) ** 2)
        p2e = (((-1.0 + (p2[:, 0] / a[0]) ** 2) + (p2[:, 1] / a[1]) ** 2)
               + (p2[:, 2] / a[2]) ** 2)
        inside = (_value(p1e) < -0.0001) | (_value(p2e) < -0.0001)
        p1p2 = p1 - p2
        p1m, _ = _normalize_or_zero(p1)
        p2m, _ = _normalize_or_zero(p2)
        ppm = _value(_dot(p1m, p2m)) - 1.0
        collinear = np.abs(ppm) < 0.0001
        f1 = p1p2 / aa_
        f2 = p2 / aa_
        qa = _dot(f1, f1)
        qb = 2.0 * _dot(f1, f2)
        qc = _dot(f2, f2) - 1.0
        disc = qb * qb - 4.0 * qa * qc
        dv = _value(disc)
        sq = np.sqrt(np.where(dv >= 0.0, disc, 0.0 * disc + 1.0))
        l1 = (-qb + sq) / (2.0 * qa)
        l2 = (-qb - sq) / (2.0 * qa)
        l1v, l2v = _value(l1), _value(l2)
        crosses = (dv >= 0.0) & (0.0 < l1v) & (l1v < 1.0) & (0.0 < l2v) & (l2v < 1.0)
        wraps = ~inside & ~collinear & crosses
        code = np.where(inside, INSIDE_RADIUS, np.where(wraps, MANDATORY_WRAP, NO_WRAP))
        idx = np.nonzero(wraps)[0]
        if idx.size:
            q, t, arc = _wrap(
                p1[idx], p2[idx], p1e[idx], p2e[idx], p1p2[idx], l1[idx], l2[idx],
                a, dims, factor, axis, sign, method,
            )
            q_out[idx] = q
            t_out[idx] = t
            arc_out[idx] = arc
    return WrapSegment(wraps=wraps, code=code, q=q_out, t=t_out, arc=arc_out)


def _wrap(p1, p2, p1e, p2e, p1p2, l1, l2, a, dims, factor, axis, sign, method):
    """The wrapping part of ``wrapLine`` for segments that cross the ellipsoid
    (scaled coordinates in, model units out): (r1, r2, wrap length)."""
    n = p1.shape[0]
    rows = np.arange(n)
    r1 = p2 + l1[:, None] * p1p2
    r2 = p2 + l2[:, None] * p1p2
    r1r2 = r2 - r1
    zero = 0.0 * l1

    # ---- the wrapping plane: c1 (and sv) by the method
    mu_vec, _ = _normalize_or_zero(p1p2)
    mu_all = np.abs(mu_vec)
    t_axis = [(0.0 - r1[:, i]) / r1r2[:, i] for i in range(3)]
    t_sv = [r1 + t_axis[i][:, None] * r1r2 for i in range(3)]
    t_c1 = [_ellipsoid_closest(a, dims, t_sv[i], axis=i)[0] for i in range(3)]
    muv = _value(mu_all)
    best = np.zeros(n, dtype=int)
    for i in (1, 2):
        best = np.where(muv[:, i] > muv[rows, best], i, best)
    mu_b = mu_all[rows, best]
    t_b = np.stack(t_axis, axis=-1)[rows, best]
    tbv = _value(t_b)
    frans_c1 = np.stack(t_c1, axis=0)[best, rows]
    frans_sv = np.stack(t_sv, axis=0)[best, rows]
    fan_weight = zero - np.inf  # OpenSim's fanWeight: -inf unless the fan ran
    nan3 = np.full((n, 3), np.nan) + 0.0 * r1
    c1 = nan3.copy()  # the previous call's c1: not known here
    sv = nan3.copy()

    if method in ("hybrid", "axial"):
        if method == "hybrid":
            blend = _value(mu_b) > _MU_BLEND_MIN
            s = np.where(
                (tbv < 0.0) | (tbv > 1.0),
                0.0 * t_b,
                np.where(
                    tbv < _SV_BOUNDARY_BLEND,
                    t_b / _SV_BOUNDARY_BLEND,
                    np.where(
                        tbv > 1.0 - _SV_BOUNDARY_BLEND,
                        (1.0 - t_b) / _SV_BOUNDARY_BLEND,
                        0.0 * t_b + 1.0,
                    ),
                ),
            )
            fade = blend & (_value(s) < 1.0)
            mu_b = np.where(fade, _MU_BLEND_MIN + s * (mu_b - _MU_BLEND_MIN), mu_b)
        mbv = _value(mu_b)
        use_frans = np.full(n, method == "axial") | (mbv > _MU_BLEND_MIN)
        c1 = _select(use_frans, frans_c1, c1)
        sv = _select(use_frans, frans_sv, sv)
        if method == "hybrid":
            fan = np.nonzero(mbv < _MU_BLEND_MAX)[0]
            if fan.size:
                c1f, svf, fwf = _fan(
                    r1[fan], r1r2[fan], mu_b[fan], c1[fan], sv[fan], t_c1[0][fan],
                    t_c1[1][fan], a, dims,
                )
                c1[fan] = c1f
                sv[fan] = svf
                fan_weight[fan] = fwf
    else:  # midpoint
        sv = r1 + 0.5 * (r2 - r1)
        c1, _ = _ellipsoid_closest(a, dims, sv, axis=None, fallback=nan3)

    # r1 and r2 start at c1 (for axial only when the axial crossing is inside r1 r2)
    if method == "axial":
        use_c1 = (tbv > 0.0) & (tbv < 1.0)
    else:
        use_c1 = np.ones(n, dtype=bool)
    r1 = _select(use_c1, c1, r1)
    r2 = _select(use_c1, c1, r2)

    # ---- a quadrant: mirror c1 to the active side
    if sign != 0:
        flip = _dsign(c1[:, axis]) != sign
        fl = np.nonzero(flip)[0]
        if fl.size:
            orig = c1[fl]
            c1f = orig.copy()
            c1f[:, axis] = -orig[:, axis]
            r1[fl] = c1f
            r2[fl] = c1f
            # (EQUAL_WITHIN_ERROR(fanWeight, -Infinity) is never true: -inf - -inf is NaN;
            # fanWeight is at most 1 here)
            fw = fan_weight[fl]
            pos = np.nonzero(_value(fw) > 0.0)[0]
            if pos.size:
                w = fw[pos]
                bis = (orig[pos, axis] + c1f[pos, axis]) / 2.0
                c1f[pos, axis] = c1f[pos, axis] + w * (bis - c1f[pos, axis])
                tc1 = c1f[pos].copy()
                proj, _ = _ellipsoid_closest(a, dims, tc1, axis=None, fallback=tc1)
                c1f[pos] = proj
            c1[fl] = c1f

    # ---- the plane through p1, p2, c1 and the tangent points in it
    vs, _ = _normalize_or_zero(_cross(p1p2, p1 - c1))
    vs4 = -_dot(vs, c1)
    r1 = _tangent_point(p1e, r1, p1, a, vs, vs4)
    r2 = _tangent_point(p2e, r2, p2, a, vs, vs4)

    far = np.zeros(n, dtype=bool)
    length, nseg, w1, w2 = _surface_polyline(r1, r2, a, vs, vs4, factor, far)
    if sign != 0:
        u1, _ = _normalize_or_zero(p1 - r1)
        v1, _ = _normalize_or_zero(w1 - r1)
        u2, _ = _normalize_or_zero(p2 - r2)
        v2, _ = _normalize_or_zero(w2 - r2)
        back = (nseg + 1 > 2) & (
            (_value(_dot(u1, v1)) > 0.0) | (_value(_dot(u2, v2)) > 0.0)
        )
        redo = np.nonzero(back)[0]
        if redo.size:
            far[redo] = True
            length_f, _, _, _ = _surface_polyline(
                r1[redo], r2[redo], a, vs[redo], vs4[redo], factor, far[redo]
            )
            length[redo] = length_f
    return r1 / factor, r2 / factor, length / factor


def _fan(r1, r1r2, mu_b, c1, sv, frans_c1_x, frans_c1_y, a, dims):
    """The hybrid method's fan (``wrapLine``, ``mu < 0.9``): (c1, sv, fan weight)."""
    n = r1.shape[0]
    k = np.arange(1, _NUM_FAN_SAMPLES - 1)
    tt = k / _NUM_FAN_SAMPLES
    pts = r1[:, None, :] + tt[None, :, None] * r1r2[:, None, :]  # (n, 298, 3)
    flat = pts.reshape(-1, 3)
    near, ok = _ellipsoid_closest(a, dims, flat, axis=None, fallback=None)
    near = near.reshape(n, -1, 3)
    ok = ok.reshape(n, -1)
    if not np.all(ok):  # OpenSim keeps the previous sample's point (the first: axial, x)
        for j in range(near.shape[1]):
            bad = ~ok[:, j]
            if np.any(bad):
                near[bad, j] = frans_c1_x[bad] if j == 0 else near[bad, j - 1]
    blades, _ = _normalize_or_zero(near - pts)
    v_sum = 0.0 * r1
    for j in range(blades.shape[1]):
        v_sum = v_sum + blades[:, j]
    v_sum, _ = _normalize_or_zero(v_sum)
    sv_mid = r1 + 0.5 * r1r2
    tip = sv_mid + v_sum
    mbv = _value(mu_b)
    pure = mbv <= _MU_BLEND_MIN
    c1_out = c1.copy()
    sv_out = sv.copy()
    fw = 0.0 * mu_b + 1.0
    # mu <= MU_BLEND_MIN: all fan (the output keeps the previous call's c1 on failure)
    ip = np.nonzero(pure)[0]
    if ip.size:
        cp, _ = _ellipsoid_closest(a, dims, tip[ip], axis=None, fallback=c1[ip])
        c1_out[ip] = cp
        sv_out[ip] = sv_mid[ip]
    ib = np.nonzero(~pure)[0]
    if ib.size:
        w = (mu_b[ib] - _MU_BLEND_MIN) / (_MU_BLEND_MAX - _MU_BLEND_MIN)
        om = 1.0 - w
        c_fan, _ = _ellipsoid_closest(a, dims, tip[ib], axis=None, fallback=frans_c1_y[ib])
        mix = w[:, None] * c1[ib] + om[:, None] * c_fan
        sv_out[ib] = w[:, None] * sv[ib] + om[:, None] * sv_mid[ib]
        cb, _ = _ellipsoid_closest(a, dims, mix, axis=None, fallback=c1[ib])
        c1_out[ib] = cb
        fw[ib] = om
    return c1_out, sv_out, fw
