"""OpenSim's ``WrapCylinder`` wrap of float segments, one row at a time in plain floats.

The same decisions and the same arithmetic, in the same order, as the array code of
``wrapping._cylinder`` (which carries AutoDiffXd; its docstring and ``wrap_cylinder``'s say
what OpenSim 4.6's ``WrapCylinder::wrapLine`` decides). A muscle-path evaluation tests a few
dozen segments per step; for so few rows numpy's per-operation cost is most of the time,
so float rows take this path (``tests/test_wrapping.py`` checks both paths against
OpenSim and against each other). Where numpy returns NaN or infinity with its warnings
silenced (a segment through the axis, a zero length), the helpers below return the same.
"""

from __future__ import annotations

import math

import numpy as np

from srs_drake.musculoskeletal.wrapping import (
    _EPS,
    _LINE_EPSILON,
    _ROUNDOFF_ERROR,
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    NO_WRAP,
    WRAPPED,
    WrapSegment,
    _spiral_row,
)

_NAN3 = (math.nan, math.nan, math.nan)


def _div(a: float, b: float) -> float:
    """``a / b`` as numpy gives it (inf or NaN for b = 0)."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0.0 else math.nan


def _acos(x: float) -> float:
    return math.acos(x) if -1.0 <= x <= 1.0 else math.nan


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _scale(k, a):
    return (k * a[0], k * a[1], k * a[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a) -> float:
    return _sqrt(_dot(a, a))


def _unit(a):
    """``_normalize_or_zero``: (a / |a| or 0 a, |a|)."""
    mag = _norm(a)
    if mag >= _EPS:
        inv = 1.0 / mag
        return (a[0] * inv, a[1] * inv, a[2] * inv), mag
    return (0.0 * a[0], 0.0 * a[1], 0.0 * a[2]), mag


def _unitvec(a):
    """SimTK's ``UnitVec3`` of ``a``: ``a / |a|`` (NaN for a zero vector)."""
    n = _norm(a)
    return (_div(a[0], n), _div(a[1], n), _div(a[2], n))


def _closest(pt, line_pt, line):
    v1, mag = _unit(_sub(pt, line_pt))
    v2, _ = _unit(line)
    return _add(line_pt, _scale(_dot(v1, v2) * mag, v2))


def _dsign(x: float) -> int:
    return 1 if x >= 0.0 else -1


def _intersect_lines(p1, p2, p3, p4):
    vec1, mag1 = _unit(_sub(p2, p1))
    vec2, mag2 = _unit(_sub(p4, p3))
    cp = _cross(vec1, vec2)
    denom = _dot(cp, cp)
    if abs(denom) <= _ROUNDOFF_ERROR or denom != denom:
        return _NAN3, math.nan, _NAN3, math.nan
    d31 = _sub(p3, p1)
    t = _dot(d31, _cross(vec1, cp)) / denom
    p_int2 = _add(p3, _scale(t, vec2))
    s = _dot(d31, _cross(vec2, cp)) / denom
    p_int1 = _add(p1, _scale(s, vec1))
    return p_int1, _div(s, mag1), p_int2, _div(t, mag2)


def _intersect_segment_plane(pt1, pt2, normal, d):
    vec = _sub(pt2, pt1)
    dotprod = _dot(vec, normal)
    ok = abs(dotprod) >= _LINE_EPSILON
    t = (-d - _dot(normal, pt1)) / (dotprod if ok else 1.0)
    ok = ok and -_LINE_EPSILON <= t <= 1.0 + _LINE_EPSILON
    return ok, _add(pt1, _scale(t, vec))


def _most_aligned_pair(u1a, u1b, u2a, u2b):
    d1, d2 = _dot(u1a, u2a), _dot(u1a, u2b)
    d3, d4 = _dot(u1b, u2a), _dot(u1b, u2b)
    c1 = d1 > d2 and d1 > d3 and d1 > d4
    c2 = not c1 and d2 > d3 and d2 > d4
    c3 = not c1 and not c2 and d3 > d4
    return c1 or c2, c1 or c3


def _helix_arc(q, t, r, long_wrap, p0, dn) -> tuple[float, float, float]:
    qf = _closest(q, p0, dn)
    tf = _closest(t, p0, dn)
    axial = _dot(_sub(tf, qf), dn)
    uu, vv = _sub(q, qf), _sub(t, tf)
    theta = math.atan2(_dot(_cross(uu, vv), dn), _dot(uu, vv))
    if long_wrap:
        theta = 2.0 * math.pi - theta
    x = r * theta
    return axial, theta, _sqrt(x * x + axial * axial)


def cylinder_row(P, S, r: float, half: float, axis: int, sign: int, single_wrap: bool):
    """(wraps, code, Q, T, arc) of one segment (module doc; ``wrapping._cylinder``)."""
    r2 = r * r
    p0, dn = (0.0, 0.0, -1.0), (0.0, 0.0, 1.0)
    inside = (P[0] ** 2 + P[1] ** 2 < r2) or (S[0] ** 2 + S[1] ** 2 < r2)
    near12, t12, near00, _ = _intersect_lines(P, S, (0.0, 0.0, -half), (0.0, 0.0, half))
    gap = _sub(near12, near00)
    crosses = _dot(gap, gap) < r2 and 0.0 < t12 < 1.0
    if sign == 0:
        proceed = crosses
        code = MANDATORY_WRAP if crosses else NO_WRAP
    else:
        s1, s2 = _dsign(P[axis]), _dsign(S[axis])
        if s1 == sign or s2 == sign:
            loose = s1 != s2 and _dsign(near12[axis]) != sign
            code = MANDATORY_WRAP if crosses else (WRAPPED if loose else NO_WRAP)
        else:
            code = WRAPPED
        proceed = code != NO_WRAP

    p11 = _closest(P, p0, dn)
    p22 = _closest(S, p0, dn)

    def candidates(point, foot):
        vv, dist_axis = _unit(_sub(point, foot))
        sin_theta = _div(r, dist_axis)
        dist = r * sin_theta
        pp = _add(foot, _scale(dist, vv))
        dist = _sqrt(r2 - dist * dist)
        uu = _cross(dn, vv)
        return _add(pp, _scale(dist, uu)), _sub(pp, _scale(dist, uu)), dist_axis

    r1a, r1b, p11_dist = candidates(P, p11)
    r2a, r2b, p22_dist = candidates(S, p22)

    if sign != 0:
        r1am, r1bm = _sub(r1a, p11), _sub(r1b, p11)
        r2am, r2bm = _sub(r2a, p22), _sub(r2b, p22)
        alpha = _acos(_div(_dot(r1am, r2bm), _norm(r1am) * _norm(r2bm)))
        beta = _acos(_div(_dot(r1bm, r2am), _norm(r1bm) * _norm(r2am)))
        g = alpha > beta
        on1a, on1b = _dsign(r1a[axis]) == sign, _dsign(r1b[axis]) == sign
        on2a, on2b = _dsign(r2a[axis]) == sign, _dsign(r2b[axis]) == sign
        if on1a and on1b:
            choose_a = not on2a
        elif on1a:
            choose_a = True
        elif on1b:
            choose_a = False
        elif on2a:
            choose_a = False
        elif on2b:
            choose_a = True
        else:
            choose_a = g
        none_on = not (on1a or on1b or on2a or on2b)
        far_side = True if none_on else (g if choose_a else not g)
        q = r1a if choose_a else r1b
        t = r2b if choose_a else r2a
        sum_musc = _add(_sub(q, P), _sub(t, S))
        sum_r = _add(_sub(q, p11), _sub(t, p22))
        long_wrap = _dot(sum_r, sum_musc) < 0.0
    else:
        u1a, _ = _unit(_sub(r1a, p11))
        u1b, _ = _unit(_sub(r1b, p11))
        u2a, _ = _unit(_sub(r2a, p22))
        u2b, _ = _unit(_sub(r2b, p22))
        first_a, second_a = _most_aligned_pair(u1a, u1b, u2a, u2b)
        q = r1a if first_a else r1b
        t = r2a if second_a else r2b
        far_side = long_wrap = False

    # the apex, and the tangent points slid along the axis to the plane (P, S, apex)
    tt = _div(p11_dist, p11_dist + p22_dist)
    mpt = _add(P, _scale(tt, _sub(S, P)))
    axispt = _closest(mpt, p0, dn)
    l1, _ = _unit(_sub(P, axispt))
    l2, _ = _unit(_sub(S, axispt))
    pn, _ = _unit(_unitvec(_cross(l1, l2)))
    vert1, _ = _unit(_cross(dn, pn))
    vert2, _ = _unit(_cross(pn, dn))
    apex1 = _add(axispt, _scale(r, vert1))
    apex2 = _add(axispt, _scale(r, vert2))
    g1, g2 = _sub(mpt, apex1), _sub(mpt, apex2)
    first_closer = _dot(g1, g1) < _dot(g2, g2)
    apex = apex1 if ((not first_closer) if far_side else first_closer) else apex2
    uu, _ = _unit(_sub(P, apex))
    vv, _ = _unit(_sub(S, apex))
    pn = _unitvec(_cross(uu, vv))
    d = -(P[0] * pn[0]) - P[1] * pn[1] - P[2] * pn[2]
    ten = _scale(10.0, dn)
    hit1, r1p = _intersect_segment_plane(_sub(q, ten), _add(q, ten), pn, d)
    hit2, r2p = _intersect_segment_plane(_sub(t, ten), _add(t, ten), pn, d)
    foot1 = _closest(r1p, p11, p22)
    foot2 = _closest(r2p, p11, p22)
    d12 = _sub(p11, p22)
    d_p11_p22 = _dot(d12, d12)
    f1, f2 = _sub(foot1, p22), _sub(foot2, p11)
    if hit1 and _dot(f1, f1) < d_p11_p22:
        q = r1p
    if hit2 and _dot(f2, f2) < d_p11_p22:
        t = r2p

    beyond = ((q[2] < -half) or (q[2] > half)) and ((t[2] < -half) or (t[2] > half))
    wraps = (not inside) and proceed and not beyond
    axial, theta, arc = _helix_arc(q, t, r, long_wrap, p0, dn)
    if wraps and not single_wrap:
        q, t, arc = _spiral_row(P, S, q, t, r, long_wrap, p0, dn, axial, theta, arc)
    code = INSIDE_RADIUS if inside else (code if wraps else NO_WRAP)
    return wraps, code, q, t, (arc if wraps else 0.0)


def cylinder_rows(P: np.ndarray, S: np.ndarray, radius: np.ndarray, half: np.ndarray,
                  axis: int, sign: int, single_wrap: bool) -> WrapSegment:
    """``wrapping._cylinder`` for float arrays ``(n, 3)``, row by row."""
    n = P.shape[0]
    wraps = np.zeros(n, dtype=bool)
    code = np.zeros(n, dtype=int)
    q = np.empty((n, 3))
    t = np.empty((n, 3))
    arc = np.empty(n)
    rows = zip(P.tolist(), S.tolist(), np.asarray(radius, float).tolist(),
               np.asarray(half, float).tolist())
    for i, (p, s, r, h) in enumerate(rows):
        wraps[i], code[i], q[i], t[i], arc[i] = cylinder_row(p, s, r, h, axis, sign,
                                                             single_wrap)
    return WrapSegment(wraps=wraps, code=code, q=q, t=t, arc=arc)
