"""Geometry of OpenSim's wrap surfaces: whether a path segment wraps, its tangent points, its arc.

For one wrap object and the two path points adjacent to it, ``P`` and ``S``
(expressed in the wrap object's own frame: the frame of its body shifted by
the object's ``translation`` and rotated by its ``xyz_body_rotation``), each
function decides, as OpenSim 4.6's ``WrapObject::wrapLine`` does, whether the
segment ``PS`` wraps over the surface and, if it does, returns the tangent
points ``Q`` (OpenSim's ``r1``, the one on P's side) and ``T`` (``r2``) and the
length of the path on the surface between them (``wrap_path_length``), so that
the wrapped segment's length is::

    |PQ| + arc(Q, T) + |TS|            (``segment_length``)

which is what ``GeometryPath::calcLengthAfterPathComputation`` adds up.

The algorithms are OpenSim's (read from ``OpenSim/Simulation/Wrap/`` and
``WrapMath``), re-implemented here: not the shortest path in general, but the
same decisions (quadrant rule, "no wrap" cases, points inside the surface,
the cylinder's length limit) and the same tangent points, so lengths agree
with OpenSim's ``GeometryPath::getLength`` to rounding.

Everything is vectorized over leading axes: ``P`` and ``S`` are arrays of
shape ``(..., 3)`` (``(3,)`` for one segment), of ``float`` or of ``object``
holding pydrake ``AutoDiffXd`` (the branch decisions are taken on the values;
the arithmetic carries the derivatives). The wrap object's parameters are
plain floats (one object per call).

Implemented: ``WrapCylinder`` (``wrap_cylinder``; ``single_wrap=False`` for
a path with several wrap objects, where OpenSim iterates the tangent points)
and ``WrapSphere`` (``wrap_sphere``). ``WrapEllipsoid`` and ``WrapTorus`` are
not. Which path points a wrap applies between, the order of several wraps,
and moment arms and speeds are the caller's (``MusclePaths``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "NO_WRAP",
    "INSIDE_RADIUS",
    "WRAPPED",
    "MANDATORY_WRAP",
    "WrapSegment",
    "quadrant_axis_sign",
    "wrap_cylinder",
    "wrap_cylinders",
    "wrap_sphere",
    "segment_length",
]

# OpenSim's ``WrapObject::WrapAction`` return codes (same order as in WrapObject.h).
NO_WRAP = 0  #: the straight segment does not touch the (active part of the) surface
INSIDE_RADIUS = 1  #: P or S is inside the surface: no wrap
WRAPPED = 2  #: the segment wraps
MANDATORY_WRAP = 3  #: the straight segment crosses the surface: it must wrap

_EPS = np.finfo(float).eps  # SimTK::Eps, NormalizeOrZero's threshold
_LINE_EPSILON = 1e-5  # WrapMath.cpp
_ROUNDOFF_ERROR = 2e-13  # SimmMacros.h, EQUAL_WITHIN_ERROR
_TANGENCY_THRESHOLD = 0.1 * math.pi / 180.0  # WrapCylinder.cpp
_MAX_ITERATIONS = 100  # WrapCylinder.cpp


@dataclass(frozen=True)
class WrapSegment:
    """Result of one wrap test, arrays over the leading axes of ``P``/``S``.

    ``wraps``: bool, the segment wraps (OpenSim's return code ``wrapped`` or
    ``mandatoryWrap`` with the path's flag set). ``code``: int, OpenSim's
    return code (``NO_WRAP``, ``INSIDE_RADIUS``, ``WRAPPED``,
    ``MANDATORY_WRAP``). ``q``, ``t``: tangent points ``(..., 3)`` (P's side,
    S's side), meaningful only where ``wraps``. ``arc``: length on the surface
    from ``q`` to ``t`` where ``wraps`` (0 elsewhere).
    """

    wraps: np.ndarray
    code: np.ndarray
    q: np.ndarray
    t: np.ndarray
    arc: np.ndarray


# ---------------------------------------------------------------------------
# Small vector helpers, valid for float and object (AutoDiffXd) arrays.


def _value(x):
    """Float values of ``x`` (the branch decisions are taken on these)."""
    x = np.asarray(x)
    if x.dtype == object:
        return np.vectorize(
            lambda a: a.value() if hasattr(a, "value") else float(a), otypes=[float]
        )(x)
    return x


def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a, b):
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _norm(a):
    return np.sqrt(_dot(a, a))


def _normalize_or_zero(a):
    """``WrapMath::NormalizeOrZero``: (a/|a| or 0 when |a| < eps, |a|)."""
    mag = _norm(a)
    ok = _value(mag) >= _EPS
    safe = np.where(ok, mag, 1.0)
    unit = np.where(ok[..., None], a * (1.0 / safe)[..., None], 0.0 * a)
    return unit, mag


def _select(cond, a, b):
    """Element-wise choice between vectors ``(..., 3)`` with a condition ``(...)``."""
    return np.where(np.asarray(cond)[..., None], a, b)


def _dsign(x):
    """OpenSim's ``DSIGN``: +1 for x >= 0 (and -1 for NaN), -1 otherwise."""
    return np.where(_value(x) >= 0.0, 1, -1)


def _closest_point_on_line(pt, line_pt, line):
    """``WrapMath::GetClosestPointOnLineToPoint``: closest point to ``pt`` on the
    line through ``line_pt`` with direction ``line`` (not necessarily unit)."""
    v1, mag = _normalize_or_zero(pt - line_pt)
    v2, _ = _normalize_or_zero(line)
    t = _dot(v1, v2) * mag
    return line_pt + t[..., None] * v2


def _det_rows(a, b, c):
    return _dot(a, _cross(b, c))


def _intersect_lines(p1, p2, p3, p4):
    """``WrapMath::IntersectLines``: closest points of lines p1p2 and p3p4.

    Returns ``(pInt1, s, pInt2, t)`` with ``s``, ``t`` the parameters along
    p1->p2 and p3->p4 (0 at the first point, 1 at the second); NaN for
    parallel lines (OpenSim leaves the points undefined there: NaN here).
    """
    vec1, mag1 = _normalize_or_zero(p2 - p1)
    vec2, mag2 = _normalize_or_zero(p4 - p3)
    cp = _cross(vec1, vec2)
    denom = _dot(cp, cp)
    parallel = np.abs(_value(denom)) <= _ROUNDOFF_ERROR
    denom_safe = np.where(parallel, 1.0, denom)
    d31 = p3 - p1
    t = _det_rows(d31, vec1, cp) / denom_safe
    p_int2 = p3 + t[..., None] * vec2
    s = _det_rows(d31, vec2, cp) / denom_safe
    p_int1 = p1 + s[..., None] * vec1
    s = np.where(parallel, np.nan, s / mag1)
    t = np.where(parallel, np.nan, t / mag2)
    p_int1 = _select(parallel, np.full_like(p_int1, np.nan), p_int1)
    p_int2 = _select(parallel, np.full_like(p_int2, np.nan), p_int2)
    return p_int1, s, p_int2, t


def _intersect_segment_plane(pt1, pt2, normal, d):
    """``WrapMath::IntersectLineSegPlane``: (hit, point) of segment pt1-pt2 with the
    plane ``normal . x + d = 0``, with OpenSim's tolerance ``LINE_EPSILON``."""
    vec = pt2 - pt1
    dotprod = _dot(vec, normal)
    dv = _value(dotprod)
    ok = np.abs(dv) >= _LINE_EPSILON
    safe = np.where(ok, dotprod, 1.0)
    t = (-d - _dot(normal, pt1)) / safe
    tv = _value(t)
    ok = ok & (tv >= -_LINE_EPSILON) & (tv <= 1.0 + _LINE_EPSILON)
    return ok, pt1 + t[..., None] * vec


def quadrant_axis_sign(quadrant: str) -> tuple[int, int]:
    """OpenSim's ``WrapObject`` quadrant name -> (wrap axis 0/1/2, sign -1/0/+1).

    ``all`` (or ``Unassigned``) gives sign 0 (unconstrained); ``+x``/``x``/``X``
    gives (0, +1), ``-y`` gives (1, -1), and so on, as
    ``WrapObject::extendFinalizeFromProperties``.
    """
    q = quadrant.strip()
    if q.lower() in ("all", "unassigned"):
        return 0, 0
    sign = -1 if q.startswith("-") else 1
    name = q.lstrip("+-").lower()
    if name not in ("x", "y", "z") or len(q) > 2 or (len(q) == 2 and q[0] not in "+-"):
        raise ValueError(f"unknown wrap quadrant {quadrant!r}")
    return "xyz".index(name), sign


def _as_points(P, S):
    P = np.asarray(P)
    S = np.asarray(S)
    if P.shape[-1:] != (3,) or S.shape[-1:] != (3,):
        raise ValueError("P and S must have shape (..., 3)")
    P, S = np.broadcast_arrays(P, S)
    if P.dtype != object:
        P = P.astype(float)
    if S.dtype != object:
        S = S.astype(float)
    return P, S


def _flat(fn, P, S, *args):
    """Run ``fn`` on points flattened to ``(n, 3)`` (numpy turns 0-d object
    results into bare scalars) and give the results the leading shape back."""
    P, S = _as_points(P, S)
    lead = P.shape[:-1]
    res = fn(P.reshape(-1, 3), S.reshape(-1, 3), *args)
    return WrapSegment(
        wraps=res.wraps.reshape(lead),
        code=res.code.reshape(lead),
        q=res.q.reshape(lead + (3,)),
        t=res.t.reshape(lead + (3,)),
        arc=res.arc.reshape(lead),
    )


def segment_length(P, S, result: WrapSegment):
    """Length of the segment P-S with its wrap: ``|PQ| + arc + |TS|`` where it
    wraps, ``|PS|`` elsewhere (``GeometryPath::calcLengthAfterPathComputation``
    for a path of the two points and one wrap object)."""
    P, S = _as_points(P, S)
    lead = P.shape[:-1]
    P, S = P.reshape(-1, 3), S.reshape(-1, 3)
    wraps = np.asarray(result.wraps).reshape(-1)
    straight = _norm(S - P)
    q = _select(wraps, np.asarray(result.q).reshape(-1, 3), P + 1.0)  # unused branch finite
    t = _select(wraps, np.asarray(result.t).reshape(-1, 3), S + 1.0)
    wrapped = _norm(q - P) + np.asarray(result.arc).reshape(-1) + _norm(S - t)
    out = np.where(wraps, wrapped, straight).reshape(lead)
    return out[()] if out.dtype == object and out.ndim == 0 else out


# ---------------------------------------------------------------------------
# WrapCylinder



def _most_aligned_pair(u1a, u1b, u2a, u2b):
    """Which candidate at each end to keep, as OpenSim picks them (WrapCylinder::wrapLine,
    WrapSphere::wrapLine): of the four pairs of unit directions (u1, u2), the one with the
    largest dot product, ties to the later pair in the order (a, a), (a, b), (b, a),
    (b, b). Returns (first end takes ``a``, second end takes ``a``)."""
    d1, d2 = _value(_dot(u1a, u2a)), _value(_dot(u1a, u2b))
    d3, d4 = _value(_dot(u1b, u2a)), _value(_dot(u1b, u2b))
    c1 = (d1 > d2) & (d1 > d3) & (d1 > d4)
    c2 = ~c1 & (d2 > d3) & (d2 > d4)
    c3 = ~c1 & ~c2 & (d3 > d4)
    return c1 | c2, c1 | c3

def wrap_cylinder(
    P, S, radius: float, length: float, quadrant: str = "all", single_wrap: bool = True
) -> WrapSegment:
    """Wrap of segment P-S over OpenSim's ``WrapCylinder`` (``WrapCylinder::wrapLine``
    and ``_make_spiral_path``, OpenSim 4.6).

    Geometry: a cylinder of ``radius`` about the z axis of its frame, centred at
    the origin, ``length`` long (z in [-length/2, length/2]). The path on the
    surface from Q to T is a helix, of length ``sqrt((radius*theta)^2 + dz^2)``
    with ``theta`` the angle about the axis from Q to T (``2 pi - theta`` for a
    "long" wrap) and ``dz`` their axial distance.

    OpenSim's decisions, reproduced:

    * P or S closer to the axis than ``radius`` (infinite cylinder): no wrap
      (``INSIDE_RADIUS``).
    * quadrant ``all``: wraps (``MANDATORY_WRAP``) only when the straight
      segment comes closer than ``radius`` to the axis segment
      z in [-length/2, length/2] at a point strictly between P and S (closest
      points of the two lines); otherwise no wrap.
    * a quadrant (``+x``, ``-y``, ...: the half-space where the path may
      touch): if P or S is on the active side (sign of its coordinate, 0
      counting as +), it wraps if the segment crosses the cylinder as above
      (``MANDATORY_WRAP``), or if P and S are on opposite sides and the
      segment's closest point to the axis is not on the active side
      (``WRAPPED``); otherwise no wrap. If neither point is on the active side
      the wrap is computed (``WRAPPED``). The tangent points are then chosen
      among the four candidates by their side, as OpenSim does, possibly the
      long way round.
    * the candidate tangent points (tangents from P and S in planes
      perpendicular to the axis) are slid along the axis to the plane through
      P, S and an "apex" point of the cylinder, as OpenSim does (not the exact
      geodesic);
    * both Q and T beyond the cylinder's ends (|z| > length/2): no wrap.

    ``single_wrap``: the path's ``PathWrapSet`` has this one object (OpenSim's
    ``WrapResult::singleWrap``): the helix joins the tangent points above. With
    ``single_wrap=False`` (two or more wrap objects on the path, e.g. the
    gastrocnemii of gait models) OpenSim slides Q and T along the axis until
    the helix leaves them tangent to PQ and TS within 0.1 deg
    (``_adjust_tangent_point``, at most 100 times), and so does this function.
    Degenerate cases (segment parallel to the axis, P or
    S exactly on the axis plane through the other) give NaN or the value of
    the branch OpenSim's comparisons take with NaN.
    """
    return _flat(_cylinder, P, S, float(radius), float(length), quadrant, bool(single_wrap))


def _helix(q, t, r, long_wrap, p0, dn):
    """Axial distance, angle and length of the helix from q to t (``_make_spiral_path``)."""
    q_foot = _closest_point_on_line(q, p0, dn)
    t_foot = _closest_point_on_line(t, p0, dn)
    axial = _dot(t_foot - q_foot, dn)
    uu = q - q_foot
    vv = t - t_foot
    theta = np.arctan2(_dot(_cross(uu, vv), dn), _dot(uu, vv))
    theta = np.where(long_wrap, 2.0 * math.pi - theta, theta)
    x = r * theta
    return axial, theta, np.sqrt(x * x + axial * axial)


def _adjust_tangent_point(point, r1, w1, dn):
    """``WrapCylinder::_adjust_tangent_point``: (adjusted?, new r1). If the angles to
    the axis of point->r1 and r1->w1 differ by more than 0.1 deg, r1 moves 1.5
    times towards the intersection of line point-w1 with the generator through r1."""
    pr, _ = _normalize_or_zero(r1 - point)
    rw, _ = _normalize_or_zero(w1 - r1)
    alpha = np.arccos(_value(pr[..., 2]))
    omega = np.arccos(_value(rw[..., 2]))
    adjust = np.abs(alpha - omega) > _TANGENCY_THRESHOLD
    p1a = _closest_point_on_line(point, r1, dn)
    w1a = _closest_point_on_line(w1, r1, dn)
    _, _, on_generator, _ = _intersect_lines(point, w1, p1a, w1a)
    return adjust, r1 + 1.5 * (on_generator - r1)


def _spiral_path(P, S, q, t, r, long_wrap, p0, dn, adjust_mask):
    """The helix from q to t and its length (``WrapCylinder::_make_spiral_path``).

    With ``adjust_mask`` (paths with two or more wrap objects; elements where it
    is true), OpenSim's tangency iteration: while the first 0.002-m segment of
    the helix (from either end) is not tangent to P->Q (S->T) within 0.1 deg,
    Q (T) slides along its generator (``_adjust_tangent_point``) and the helix
    is made again, at most 100 times; only helices of at least two 0.002-m
    segments are adjusted. T's test point is the helix point at ``1 - 1/n`` from
    the Q just adjusted (with the helix's previous angle and axial distance), as
    in OpenSim.
    """
    axial, theta, arc = _helix(q, t, r, long_wrap, p0, dn)
    if adjust_mask is None:
        return q, t, arc
    if q.dtype != object and P.dtype != object:
        return _spiral_path_float(P, S, q, t, r, long_wrap, p0, dn, adjust_mask, axial,
                                  theta, arc)
    q, t = np.array(q), np.array(t)
    axial, theta, arc = np.array(axial), np.array(theta), np.array(arc)
    sense = np.where(long_wrap, -1.0, 1.0)
    iterations = np.zeros(np.shape(long_wrap), dtype=int)
    active = np.array(adjust_mask, dtype=bool)

    def spiral(start, frac, theta, axial, sense):
        ang = sense * frac * theta
        c, s_ = np.cos(ang), np.sin(ang)
        x = c * start[..., 0] - s_ * start[..., 1]
        y = s_ * start[..., 0] + c * start[..., 1]
        return np.stack([x, y, start[..., 2] + frac * axial], axis=-1)

    while True:
        n_seg = np.maximum(np.floor(_value(arc) / 0.002), 1.0)
        active &= (n_seg >= 2) & (iterations < _MAX_ITERATIONS)
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            return q, t, arc
        # only the segments still iterating
        qs, ts, th, ax, sn = q[idx], t[idx], theta[idx], axial[idx], sense[idx]
        frac = 1.0 / n_seg[idx]
        dn_s = dn[idx]
        adj1, q_new = _adjust_tangent_point(P[idx], qs, spiral(qs, frac, th, ax, sn), dn_s)
        qs = _select(adj1, q_new, qs)
        # OpenSim makes T's helix point from the Q just adjusted (the old angle and axial
        # distance), as its lambda reads the updated r1
        adj2, t_new = _adjust_tangent_point(S[idx], ts, spiral(qs, 1.0 - frac, th, ax, sn), dn_s)
        ts = _select(adj2, t_new, ts)
        moved = adj1 | adj2
        q[idx], t[idx] = qs, ts
        axial[idx], theta[idx], arc[idx] = _helix(qs, ts, r[idx], long_wrap[idx], p0[idx],
                                                  dn_s)
        active[idx] = moved
        iterations[idx] += moved


def _spiral_path_float(P, S, q, t, r, long_wrap, p0, dn, adjust_mask, axial, theta, arc):
    """``_spiral_path``'s tangency iteration for float arrays, one row at a time in plain
    Python floats: the iteration runs up to 100 times on a few rows, where numpy's
    per-call cost dominates (the same operations in the same order as the array code)."""
    q, t = np.array(q, dtype=float), np.array(t, dtype=float)
    arc = np.array(arc, dtype=float)
    for i in np.flatnonzero(np.asarray(adjust_mask, dtype=bool)):
        qi, ti, ai = _spiral_row(tuple(P[i]), tuple(S[i]), tuple(q[i]), tuple(t[i]),
                                 float(r[i]),
                                 bool(long_wrap[i]), tuple(p0[i]), tuple(dn[i]),
                                 float(axial[i]), float(theta[i]), float(arc[i]))
        q[i], t[i], arc[i] = qi, ti, ai
    return q, t, arc


def _spiral_row(P, S, q, t, r, long_wrap, p0, dn, axial, theta, arc):
    """One row of the tangency iteration (``_spiral_path``) in plain floats: the same
    operations in the same order as the array code (``_normalize_or_zero``,
    ``_closest_point_on_line``, ``_adjust_tangent_point``, ``_intersect_lines``,
    ``_helix``), written out so that each of the up to 100 iterations costs microseconds."""
    sqrt, acos = math.sqrt, math.acos
    eps, roundoff, threshold = _EPS, _ROUNDOFF_ERROR, _TANGENCY_THRESHOLD
    px, py, pz = P
    sx, sy, sz = S
    qx, qy, qz = q
    tx, ty, tz = t
    ox, oy, oz = p0
    nx, ny, nz = dn
    m = sqrt(nx * nx + ny * ny + nz * nz)
    if m >= eps:
        inv = 1.0 / m
        ux, uy, uz = nx * inv, ny * inv, nz * inv
    else:
        ux = uy = uz = 0.0
    sense = -1.0 if long_wrap else 1.0

    def closest(ax, ay, az, lx, ly, lz):
        dx, dy, dz = ax - lx, ay - ly, az - lz
        mag = sqrt(dx * dx + dy * dy + dz * dz)
        if mag >= eps:
            inv = 1.0 / mag
            k = (dx * inv * ux + dy * inv * uy + dz * inv * uz) * mag
        else:
            k = 0.0 * mag
        return lx + k * ux, ly + k * uy, lz + k * uz

    def unit(dx, dy, dz):
        mag = sqrt(dx * dx + dy * dy + dz * dz)
        if mag >= eps:
            inv = 1.0 / mag
            return dx * inv, dy * inv, dz * inv
        return 0.0, 0.0, 0.0

    def adjust(ax, ay, az, rx, ry, rz, wx, wy, wz):
        """(adjusted?, new r) for end point a, tangent point r, helix point w."""
        prz = unit(rx - ax, ry - ay, rz - az)[2]
        rwz = unit(wx - rx, wy - ry, wz - rz)[2]
        moved = abs(acos(prz) - acos(rwz)) > threshold
        bx, by, bz = closest(ax, ay, az, rx, ry, rz)
        cx, cy, cz = closest(wx, wy, wz, rx, ry, rz)
        v1x, v1y, v1z = unit(wx - ax, wy - ay, wz - az)
        v2x, v2y, v2z = unit(cx - bx, cy - by, cz - bz)
        kx, ky, kz = v1y * v2z - v1z * v2y, v1z * v2x - v1x * v2z, v1x * v2y - v1y * v2x
        denom = kx * kx + ky * ky + kz * kz
        if abs(denom) <= roundoff:
            return moved, (math.nan, math.nan, math.nan)
        ex, ey, ez = v1y * kz - v1z * ky, v1z * kx - v1x * kz, v1x * ky - v1y * kx
        k = ((bx - ax) * ex + (by - ay) * ey + (bz - az) * ez) / denom
        onx, ony, onz = bx + k * v2x, by + k * v2y, bz + k * v2z
        return moved, (rx + 1.5 * (onx - rx), ry + 1.5 * (ony - ry), rz + 1.5 * (onz - rz))

    iterations = 0
    while True:
        n_seg = max(math.floor(arc / 0.002), 1.0)
        if not (n_seg >= 2 and iterations < _MAX_ITERATIONS):
            return (qx, qy, qz), (tx, ty, tz), arc
        frac = 1.0 / n_seg
        ang = sense * frac * theta
        c, s_ = math.cos(ang), math.sin(ang)
        adj1, q_new = adjust(px, py, pz, qx, qy, qz, c * qx - s_ * qy, s_ * qx + c * qy,
                             qz + frac * axial)
        if adj1:
            qx, qy, qz = q_new
        ang = sense * (1.0 - frac) * theta
        c, s_ = math.cos(ang), math.sin(ang)
        adj2, t_new = adjust(sx, sy, sz, tx, ty, tz, c * qx - s_ * qy, s_ * qx + c * qy,
                             qz + (1.0 - frac) * axial)
        if adj2:
            tx, ty, tz = t_new
        # _helix
        fqx, fqy, fqz = closest(qx, qy, qz, ox, oy, oz)
        ftx, fty, ftz = closest(tx, ty, tz, ox, oy, oz)
        axial = (ftx - fqx) * nx + (fty - fqy) * ny + (ftz - fqz) * nz
        aux, auy, auz = qx - fqx, qy - fqy, qz - fqz
        avx, avy, avz = tx - ftx, ty - fty, tz - ftz
        cross_n = ((auy * avz - auz * avy) * nx + (auz * avx - aux * avz) * ny
                   + (aux * avy - auy * avx) * nz)
        theta = math.atan2(cross_n, aux * avx + auy * avy + auz * avz)
        if long_wrap:
            theta = 2.0 * math.pi - theta
        x = r * theta
        arc = sqrt(x * x + axial * axial)
        if not (adj1 or adj2):
            return (qx, qy, qz), (tx, ty, tz), arc
        iterations += 1


def wrap_cylinders(P, S, radius, length, quadrant: str = "all",
                   single_wrap: bool = True) -> WrapSegment:
    """``wrap_cylinder`` for segments ``(n, 3)`` over ``n`` cylinders of one quadrant rule:
    ``radius`` and ``length`` per segment ``(n,)`` (one call for all the cylinders a path
    evaluation tests at a step: numpy's per-call cost is paid once)."""
    P, S = _as_points(P, S)
    n = P.shape[0]
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
    length = np.broadcast_to(np.asarray(length, dtype=float), (n,))
    return _cylinder(P, S, radius, length, quadrant, bool(single_wrap))


def _cylinder(P, S, radius, length, quadrant, single_wrap, float_rows: bool = True):
    """The cylinder wrap of rows ``(n, 3)`` (``wrap_cylinder``'s doc); float rows go to
    ``wrap_cylinder_rows`` (the same steps in plain floats) unless ``float_rows`` is False,
    AutoDiffXd rows through the array code below."""
    axis, sign = quadrant_axis_sign(quadrant)
    shape = P.shape[:-1]
    r = np.broadcast_to(np.asarray(radius, dtype=float), shape)
    half = 0.5 * np.broadcast_to(np.asarray(length, dtype=float), shape)
    if float_rows and P.dtype != object and S.dtype != object and P.ndim == 2:
        from srs_drake.musculoskeletal.wrap_cylinder_rows import cylinder_rows

        return cylinder_rows(P, S, r, half, axis, sign, single_wrap)
    r2 = r * r
    zero = 0.0 * P[..., 0]
    one = zero + 1.0
    p0 = np.stack([zero, zero, zero - 1.0], axis=-1)
    dn = np.stack([zero, zero, one], axis=-1)

    with np.errstate(invalid="ignore", divide="ignore"):
        Pv, Sv = _value(P), _value(S)
        inside = (Pv[..., 0] ** 2 + Pv[..., 1] ** 2 < r2) | (Sv[..., 0] ** 2 + Sv[..., 1] ** 2 < r2)

        cyl_start = np.stack([zero, zero, zero - half], axis=-1)
        cyl_end = np.stack([zero, zero, zero + half], axis=-1)
        near12, t12, near00, _ = _intersect_lines(P, S, cyl_start, cyl_end)
        t12v = _value(t12)
        crosses = (
            (_value(_dot(near12 - near00, near12 - near00)) < r2) & (t12v > 0.0) & (t12v < 1.0)
        )

        code = np.full(shape, WRAPPED, dtype=int)
        if sign == 0:
            proceed = crosses
            code = np.where(crosses, MANDATORY_WRAP, NO_WRAP)
        else:
            s1 = _dsign(P[..., axis])
            s2 = _dsign(S[..., axis])
            either = (s1 == sign) | (s2 == sign)
            loose = (s1 != s2) & (_dsign(near12[..., axis]) != sign)
            code = np.where(
                either,
                np.where(crosses, MANDATORY_WRAP, np.where(loose, WRAPPED, NO_WRAP)),
                WRAPPED,
            )
            proceed = code != NO_WRAP

        # Closest points on the axis and the candidate tangent points.
        p11 = _closest_point_on_line(P, p0, dn)
        p22 = _closest_point_on_line(S, p0, dn)

        def candidates(point, foot):
            vv, dist_axis = _normalize_or_zero(point - foot)
            sin_theta = r / dist_axis
            dist = r * sin_theta
            pp = foot + dist[..., None] * vv
            dist = np.sqrt(r2 - dist * dist)
            uu = _cross(dn, vv)
            return pp + dist[..., None] * uu, pp - dist[..., None] * uu, dist_axis

        r1a, r1b, p11_dist = candidates(P, p11)
        r2a, r2b, p22_dist = candidates(S, p22)

        if sign != 0:
            r1am, r1bm = r1a - p11, r1b - p11
            r2am, r2bm = r2a - p22, r2b - p22
            alpha = np.arccos(
                _value(_dot(r1am, r2bm)) / (_value(_norm(r1am)) * _value(_norm(r2bm)))
            )
            beta = np.arccos(_value(_dot(r1bm, r2am)) / (_value(_norm(r1bm)) * _value(_norm(r2am))))
            g = alpha > beta
            on1a = _dsign(r1a[..., axis]) == sign
            on1b = _dsign(r1b[..., axis]) == sign
            on2a = _dsign(r2a[..., axis]) == sign
            on2b = _dsign(r2b[..., axis]) == sign
            # choice A = (r1a, r2b), far side if alpha > beta;
            # choice B = (r1b, r2a), far side if alpha <= beta.
            choose_a = np.where(
                on1a & on1b,
                ~on2a,
                np.where(
                    on1a,
                    True,
                    np.where(on1b, False, np.where(on2a, False, np.where(on2b, True, g))),
                ),
            )
            none_on = ~on1a & ~on1b & ~on2a & ~on2b
            far_side = np.where(none_on, True, np.where(choose_a, g, ~g))
            q = _select(choose_a, r1a, r1b)
            t = _select(choose_a, r2b, r2a)
            sum_musc = (q - P) + (t - S)
            sum_r = (q - p11) + (t - p22)
            long_wrap = _value(_dot(sum_r, sum_musc)) < 0.0
        else:
            u1a, _ = _normalize_or_zero(r1a - p11)
            u1b, _ = _normalize_or_zero(r1b - p11)
            u2a, _ = _normalize_or_zero(r2a - p22)
            u2b, _ = _normalize_or_zero(r2b - p22)
            first_a, second_a = _most_aligned_pair(u1a, u1b, u2a, u2b)
            q = _select(first_a, r1a, r1b)
            t = _select(second_a, r2a, r2b)
            far_side = np.zeros(shape, dtype=bool)
            long_wrap = np.zeros(shape, dtype=bool)

        # The apex: a point of the cylinder in the plane of P, S and the axis
        # point below the segment's point at the ratio of the axial distances.
        tt = p11_dist / (p11_dist + p22_dist)
        mpt = P + tt[..., None] * (S - P)
        axispt = _closest_point_on_line(mpt, p0, dn)
        l1, _ = _normalize_or_zero(P - axispt)
        l2, _ = _normalize_or_zero(S - axispt)
        pn = _cross(l1, l2)
        pn = pn / _norm(pn)[..., None]  # UnitVec3
        pn, _ = _normalize_or_zero(pn)
        vert1, _ = _normalize_or_zero(_cross(dn, pn))
        vert2, _ = _normalize_or_zero(_cross(pn, dn))
        apex1 = axispt + r[..., None] * vert1
        apex2 = axispt + r[..., None] * vert2
        dist1 = _value(_dot(mpt - apex1, mpt - apex1))
        dist2 = _value(_dot(mpt - apex2, mpt - apex2))
        first_closer = dist1 < dist2
        apex = _select(np.where(far_side, ~first_closer, first_closer), apex1, apex2)

        # Slide the tangent points along the axis to the plane (P, S, apex).
        uu, _ = _normalize_or_zero(P - apex)
        vv, _ = _normalize_or_zero(S - apex)
        pn = _cross(uu, vv)
        pn = pn / _norm(pn)[..., None]  # UnitVec3
        d = -(P[..., 0] * pn[..., 0]) - P[..., 1] * pn[..., 1] - P[..., 2] * pn[..., 2]
        hit1, r1p = _intersect_segment_plane(q - 10.0 * dn, q + 10.0 * dn, pn, d)
        hit2, r2p = _intersect_segment_plane(t - 10.0 * dn, t + 10.0 * dn, pn, d)
        foot1 = _closest_point_on_line(r1p, p11, p22)
        foot2 = _closest_point_on_line(r2p, p11, p22)
        d_p11_p22 = _value(_dot(p11 - p22, p11 - p22))
        move1 = hit1 & (_value(_dot(foot1 - p22, foot1 - p22)) < d_p11_p22)
        move2 = hit2 & (_value(_dot(foot2 - p11, foot2 - p11)) < d_p11_p22)
        q = _select(move1, r1p, q)
        t = _select(move2, r2p, t)

        # Both tangent points beyond the cylinder's ends: no wrap.
        qz, tz = _value(q[..., 2]), _value(t[..., 2])
        beyond = ((qz < -half) | (qz > half)) & ((tz < -half) | (tz > half))

        wraps = ~inside & proceed & ~beyond
        q, t, arc = _spiral_path(
            P, S, q, t, r, long_wrap, p0, dn, wraps if not single_wrap else None
        )

    code = np.where(inside, INSIDE_RADIUS, np.where(wraps, code, NO_WRAP))
    arc = np.where(wraps, arc, 0.0 * zero)
    return WrapSegment(wraps=np.asarray(wraps), code=np.asarray(code), q=q, t=t, arc=arc)


# ---------------------------------------------------------------------------
# WrapSphere


def wrap_sphere(P, S, radius: float, quadrant: str = "all") -> WrapSegment:
    """Wrap of segment P-S over OpenSim's ``WrapSphere`` (``WrapSphere::wrapLine``,
    OpenSim 4.6).

    Geometry: a sphere of ``radius`` centred at the origin of its frame. Q and
    T are the points where the tangents from P and S touch the great circle in
    the plane of P, S and the centre; the arc is ``radius * angle(Q, T)``.

    OpenSim's decisions, reproduced:

    * P or S inside the sphere: no wrap (``INSIDE_RADIUS``);
    * whatever the quadrant, the straight segment must cross the sphere (both
      intersections of the line strictly between P and S), else no wrap;
    * quadrant ``all``: of the four tangent-point pairs, the one with the
      smallest angle between Q and T;
    * a quadrant: if P or S is on the active side the wrap is mandatory when the
      segment crosses the sphere (always, given the previous rule); if P or S
      is off the active side, Q and T are chosen facing the centre from the
      points' mean and flipped to the other pair if their mean direction from
      P and S points away from the active side; a "far side" choice then gives
      OpenSim's arc ``-radius * (2 pi - angle)`` (negative, as OpenSim has it).

    Not reproduced: a segment passing within 1e-5 (normalized) of the centre,
    where OpenSim reuses the tangent points of its previous wrap (state this
    function has not): those elements are NaN. Where rounding puts the cosine
    of the angle between Q and T past +-1 (Q and T all but equal, at the edge
    of wrapping), the cosine is clamped, where OpenSim's ``acos`` gives NaN.
    """
    return _flat(_sphere, P, S, float(radius), quadrant)


def _sphere(P, S, radius, quadrant):
    axis, sign = quadrant_axis_sign(quadrant)
    r = radius
    shape = P.shape[:-1]
    zero = 0.0 * P[..., 0]

    with np.errstate(invalid="ignore", divide="ignore"):
        p1_norm = _norm(P)
        p2_norm = _norm(S)
        inside = (_value(p1_norm) < r) | (_value(p2_norm) < r)

        ri = P - S
        mp = -S
        a = _value(_dot(ri, ri))
        b = -2.0 * _value(_dot(mp, ri))
        c = _value(_dot(mp, mp)) - r * r
        disc = b * b - 4.0 * a * c
        sq = np.sqrt(np.where(disc >= 0.0, disc, 0.0))
        l1 = (-b + sq) / (2.0 * a)
        l2 = (-b - sq) / (2.0 * a)
        crosses = (disc >= 0.0) & (0.0 < l1) & (l1 < 1.0) & (0.0 < l2) & (l2 < 1.0) & ~(l1 < l2)

        p1p2, _ = _normalize_or_zero(P - S)
        np2, _ = _normalize_or_zero(S)
        hp2 = _cross(p1p2, np2)
        degenerate = _value(_norm(hp2)) < 1e-5
        n, _ = _normalize_or_zero(hp2)

        def candidates(point, dist):
            y, _ = _normalize_or_zero(-point)
            z = _cross(n, y)
            ang = np.arcsin(r / dist)
            ca, sa = np.cos(ang), np.sin(ang)
            scale = (dist * ca)[..., None]
            # column 1 of [n y z] * ~Rx(+-ang): y cos(ang) -+ z sin(ang)
            ya = y * ca[..., None] - z * sa[..., None]
            yb = y * ca[..., None] + z * sa[..., None]
            return point + ya * scale, point + yb * scale

        r1a, r1b = candidates(P, p1_norm)
        r2a, r2b = candidates(S, p2_norm)
        u1a, _ = _normalize_or_zero(r1a)
        u1b, _ = _normalize_or_zero(r1b)
        u2a, _ = _normalize_or_zero(r2a)
        u2b, _ = _normalize_or_zero(r2b)
        first_a, second_a = _most_aligned_pair(u1a, u1b, u2a, u2b)
        code = np.where(crosses, WRAPPED, NO_WRAP)
        far_side = np.zeros(shape, dtype=bool)

        if sign != 0:
            s1 = _dsign(P[..., axis])
            s2 = _dsign(S[..., axis])
            either = (s1 == sign) | (s2 == sign)
            # mm: closest point to the centre on the line P-S; tt: the distance from P
            # to mm towards S, in model units, which OpenSim compares with 1 (sic)
            mm = _closest_point_on_line(np.zeros_like(_value(P)), _value(P), _value(p1p2))
            v1, mag = _normalize_or_zero(-_value(P))
            v2, mag2 = _normalize_or_zero(_value(p1p2))
            tt = -(_dot(v1, v2) * mag) / mag2
            mand = (_dot(mm, mm) < r * r) & (tt > 0.0) & (tt < 1.0)
            loose = (s1 != s2) & (_dsign(mm[..., axis]) != sign)
            code = np.where(
                crosses & either,
                np.where(mand, MANDATORY_WRAP, np.where(loose, WRAPPED, NO_WRAP)),
                code,
            )
            refine = (s1 != sign) | (s2 != sign)
            wrapaxis = np.zeros(3)
            wrapaxis[axis] = float(sign)
            sum_musc, _ = _normalize_or_zero(-_value(P) - _value(S))
            pick1a = _dot(_value(u1a), sum_musc) > _dot(_value(u1b), sum_musc)
            pick2a = _dot(_value(u2a), sum_musc) > _dot(_value(u2b), sum_musc)
            q = _select(pick1a, r1a, r1b)
            t = _select(pick2a, r2a, r2b)
            q_other = _select(pick1a, r1b, r1a)
            t_other = _select(pick2a, r2b, r2a)
            sm, _ = _normalize_or_zero(_value(q) - _value(P) + _value(t) - _value(S))
            flip = _dot(sm, wrapaxis) < 0.0
            q_ref = _select(flip, q_other, q)
            t_ref = _select(flip, t_other, t)
            sum_m = (_value(q_ref) - _value(P)) + (_value(t_ref) - _value(S))
            sum_r = _value(q_ref) + _value(t_ref)
            far_ref = _dot(sum_r, sum_m) < 0.0
            q = _select(refine, q_ref, _select(first_a, r1a, r1b))
            t = _select(refine, t_ref, _select(second_a, r2a, r2b))
            far_side = refine & far_ref
        else:
            q = _select(first_a, r1a, r1b)
            t = _select(second_a, r2a, r2b)

        r1n, _ = _normalize_or_zero(q)
        r2n, _ = _normalize_or_zero(t)
        cos_angle = _dot(r1n, r2n)
        cv = _value(cos_angle)
        # OpenSim's acos gives NaN when rounding puts the cosine past +-1: clamp
        cos_angle = np.where(
            cv > 1.0, 1.0 + 0.0 * cos_angle, np.where(cv < -1.0, -1.0 + 0.0 * cos_angle, cos_angle)
        )
        angle = np.arccos(cos_angle)
        angle = np.where(far_side, -(2.0 * math.pi - angle), angle)
        arc = r * angle

    proceed = code != NO_WRAP
    wraps = ~inside & proceed
    code = np.where(inside, INSIDE_RADIUS, np.where(wraps, code, NO_WRAP))
    nan = zero + np.nan
    arc = np.where(wraps, np.where(degenerate, nan, arc), 0.0 * zero)
    q = _select(wraps & degenerate, np.stack([nan] * 3, axis=-1), q)
    t = _select(wraps & degenerate, np.stack([nan] * 3, axis=-1), t)
    return WrapSegment(wraps=np.asarray(wraps), code=np.asarray(code), q=q, t=t, arc=arc)
