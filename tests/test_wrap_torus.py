"""WrapTorus (srs_drake.musculoskeletal.wrap_torus) against OpenSim's own path lengths.

Reference: fixtures/opensim_wrap_torus.json (reference/make_opensim_wrap_torus_reference.py):
for three (inner_radius, outer_radius) sets, every quadrant and four motions (through
the hole, round the tube, a sweep across it, a point passing through the tube),
OpenSim's GeometryPath length of a two-point path over one WrapTorus (and, for the
first radius set, with a second wrap object on the path), its tangent points and wrap
length, over a grid of poses plus the poses bracketing each change between wrapping
and not wrapping.
"""

import functools
import json
import math
from collections import defaultdict

import numpy as np
import pytest
from helpers import FIXTURES

from srs_drake.musculoskeletal.wrap_torus import (
    _line_coefficients,
    _residual,
    _residual_du,
    closest_circle_point,
    wrap_torus,
)
from srs_drake.musculoskeletal.wrapping import NO_WRAP, WRAPPED, WrapSegment, segment_length

REF = json.loads((FIXTURES / "opensim_wrap_torus.json").read_text())
SETTINGS = REF["settings"]
RADII = SETTINGS["radii"]


def _rot(axis: int, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = -s, s
    return m


# x_ground = translation + R x_wrap, R body-fixed XYZ
_A, _B, _C = SETTINGS["wrap_xyz_body_rotation"]
R_GW = _rot(0, _A) @ _rot(1, _B) @ _rot(2, _C)
T_GW = np.array(SETTINGS["wrap_translation"])


def _in_ground(motion: dict, label: str, qs: np.ndarray) -> np.ndarray:
    frame, point = motion[label]
    p = np.asarray(point, float)
    if frame == "ground":
        return np.tile(p, (len(qs), 1))
    if motion["joint"] == "pin_x":
        return np.array([_rot(0, q) @ p for q in qs])
    shift = np.zeros((len(qs), 3))
    shift[:, 0 if motion["joint"] == "slider_x" else 1] = qs
    return p + shift


def _case_points(case):
    if case["motion"] == "random":
        P = np.array([pose["P"] for pose in case["poses"]])
        S = np.array([pose["S"] for pose in case["poses"]])
    else:
        motion = SETTINGS["motions"][case["motion"]]
        qs = np.array([pose["q"] for pose in case["poses"]])
        P = _in_ground(motion, "P", qs)
        S = _in_ground(motion, "S", qs)
    return (P - T_GW) @ R_GW, (S - T_GW) @ R_GW  # R^T (x - t), row-wise


def _wrap(case, P, S):
    radii = RADII[case["radius_set"]]
    return wrap_torus(
        P,
        S,
        radii["inner_radius"],
        radii["outer_radius"],
        case["quadrant"],
        single_wrap=case["path_wraps"] == 1,
    )


@functools.cache
def _all_results():
    """Every case's (P, S, result), the poses of the cases with the same radius set,
    quadrant and number of wrap objects evaluated in one vectorized call."""
    groups = defaultdict(list)
    for i, case in enumerate(REF["cases"]):
        groups[(case["radius_set"], case["quadrant"], case["path_wraps"])].append(i)
    out = {}
    for idx in groups.values():
        points = [_case_points(REF["cases"][i]) for i in idx]
        P = np.concatenate([p for p, _ in points])
        S = np.concatenate([s for _, s in points])
        res = _wrap(REF["cases"][idx[0]], P, S)
        start = 0
        for i, (p, s) in zip(idx, points):
            sl = slice(start, start + len(p))
            start += len(p)
            fields = (getattr(res, f)[sl] for f in WrapSegment.__annotations__)
            out[i] = (p, s, WrapSegment(*fields))
    return out


def _case_id(c):
    return f"set{c['radius_set']}-{c['quadrant']}-{c['motion']}-{c['path_wraps']}"


def test_fixture_provenance():
    assert REF["opensim_version"].startswith("version 4.6")
    assert REF["script"] == "tests/reference/make_opensim_wrap_torus_reference.py"
    keys = {(c["radius_set"], c["quadrant"], c["motion"], c["path_wraps"]) for c in REF["cases"]}
    assert len(keys) == len(REF["cases"]) == 3 * 7 * 4 + 7 * 4 + 3 * 7
    assert len(RADII) == 3
    for radii in RADII:
        assert 0 < radii["inner_radius"] < radii["outer_radius"]
    n_edges = 0
    for case in REF["cases"]:
        n = len(case["poses"])
        assert case["n_wrapped"] == sum(p["wrapped"] for p in case["poses"])
        if case["motion"] == "random":
            kinds = [p["kind"] for p in case["poses"]]
            per_kind = SETTINGS["random"]["per_kind"]
            assert all(kinds.count(k) == per_kind for k in ("stalled", "converged", "straight"))
            continue
        assert n >= SETTINGS["n_poses"] == 41
        n_edges += n - 41
    assert n_edges > 100  # the bracketed wrap/no-wrap changes
    for k in range(3):  # every radius set and motion has wrapping and straight poses
        for motion in [*SETTINGS["motions"], "random"]:
            cases = [c for c in REF["cases"] if c["radius_set"] == k and c["motion"] == motion]
            assert any(0 < c["n_wrapped"] < len(c["poses"]) for c in cases)


@pytest.mark.parametrize("index", range(len(REF["cases"])), ids=[_case_id(c) for c in REF["cases"]])
def test_length_and_tangent_points_match_opensim(index):
    case = REF["cases"][index]
    P, S, result = _all_results()[index]
    length = segment_length(P, S, result)
    poses = case["poses"]
    ref = np.array([p["length"] for p in poses])
    wrapped = np.array([p["wrapped"] for p in poses])

    # where OpenSim's closest-point iteration stalled (random segments of kind "stalled")
    # the result is sensitive to rounding: 1e-10 there, 1e-12 elsewhere
    stalled = np.array([p.get("kind") == "stalled" for p in poses])
    atol = np.where(stalled, 1e-10, 1e-12)

    np.testing.assert_array_equal(result.wraps, wrapped)  # same decision at every pose
    assert np.all(np.abs(length - ref) <= atol), np.abs(length - ref).max()
    # straight poses: exactly the straight distance (OpenSim's, computed in ground, to rounding)
    straight = np.linalg.norm(S - P, axis=1)
    assert np.array_equal(length[~wrapped], straight[~wrapped])
    np.testing.assert_allclose(length[~wrapped], ref[~wrapped], rtol=8e-16, atol=0)
    assert np.all(result.arc[~wrapped] == 0.0)
    # wrapped poses: OpenSim's tangent points (in ground) and wrap length
    q_ground = result.q @ R_GW.T + T_GW
    t_ground = result.t @ R_GW.T + T_GW
    for k in np.nonzero(wrapped)[0]:
        np.testing.assert_allclose(q_ground[k], poses[k]["Q"], rtol=0, atol=1e-10)
        np.testing.assert_allclose(t_ground[k], poses[k]["T"], rtol=0, atol=1e-10)
        assert result.arc[k] == pytest.approx(poses[k]["wrap_length"], abs=atol[k])
    # OpenSim's WrapTorus returns "wrapped" whenever it finds a circle point
    assert set(result.code.tolist()) <= {NO_WRAP, WRAPPED}
    assert not np.any(result.wraps & (result.code == NO_WRAP))


def test_no_wrap_decisions():
    """The three ways OpenSim's torus does not wrap, each seen in the fixture."""
    seen = {"quadrant": 0, "cylinder": 0, "inside": 0}
    for index, case in enumerate(REF["cases"]):
        P, S, res = _all_results()[index]
        seen["quadrant"] += int(np.sum(res.code == NO_WRAP))
        not_wrapped = (res.code == WRAPPED) & ~res.wraps
        seen["cylinder"] += int(np.sum(not_wrapped))
        if case["motion"] == "inside_y":
            radii = RADII[case["radius_set"]]
            # S within the tube: |S - nearest circle point| < inner radius
            rho = np.hypot(S[:, 0], S[:, 1])
            d = np.hypot(rho - radii["outer_radius"], S[:, 2])
            seen["inside"] += int(np.sum(not_wrapped & (d < radii["inner_radius"])))
    assert all(v > 0 for v in seen.values()), seen

    ri, ro = 0.02, 0.05
    # both candidate line points on the -x side: quadrant +x rejects them (noWrap)
    P, S = np.array([-0.06, 0.0, -0.1]), np.array([-0.06, 0.01, 0.1])
    res = wrap_torus(P, S, ri, ro, "+x")
    assert int(res.code) == NO_WRAP and not bool(res.wraps) and float(res.arc) == 0.0
    # the same segment over all quadrants: it crosses the tube and wraps
    res = wrap_torus(P, S, ri, ro, "all")
    assert int(res.code) == WRAPPED and bool(res.wraps) and float(res.arc) > 0.0
    assert float(segment_length(P, S, res)) > np.linalg.norm(S - P)
    # straight through the middle of the hole: OpenSim says "wrapped", the cylinder does not;
    # its tangent points are then NaN (no candidate for a path's best wrap)
    res = wrap_torus([0.0, 0.001, -0.1], [0.001, 0.0, 0.1], ri, ro)
    assert int(res.code) == WRAPPED and not bool(res.wraps)
    assert np.all(np.isnan(res.q)) and np.all(np.isnan(res.t)) and float(res.arc) == 0.0
    # S inside the tube: no wrap (the cylinder's insideRadius)
    res = wrap_torus([0.0, 0.001, -0.1], [0.05, 0.0, 0.005], ri, ro)
    assert int(res.code) == WRAPPED and not bool(res.wraps)


def test_radii_and_quadrant_checked():
    for ri, ro in ((0.05, 0.05), (0.06, 0.05), (0.0, 0.05), (-0.01, 0.05)):
        with pytest.raises(ValueError):
            wrap_torus([0, 0, -1], [0, 0, 1], ri, ro)
    with pytest.raises(ValueError):
        wrap_torus([0, 0, -1], [0, 0, 1], 0.01, 0.05, "xy")


def test_shapes():
    P = np.array([-0.06, 0.0, -0.1])
    S = np.array([-0.06, 0.01, 0.1])
    res = wrap_torus(P, S, 0.02, 0.05)
    assert res.wraps.shape == () and res.q.shape == (3,) and res.arc.shape == ()
    many = wrap_torus(np.broadcast_to(P, (2, 3, 3)), np.broadcast_to(S, (2, 3, 3)), 0.02, 0.05)
    assert many.wraps.shape == (2, 3) and many.t.shape == (2, 3, 3)
    assert np.all(many.arc == res.arc) and np.all(many.q == res.q)


def test_closest_point_iteration():
    """OpenSim's Levenberg-Marquardt stops near a root of its residual (``xtol``) or
    where the residual stalls (``ftol``); the wrapped poses here use converged ones."""
    n_runs = 0
    n_close = 0
    for k, radii in enumerate(RADII):
        for quadrant in SETTINGS["quadrants"]:
            cases = [
                c
                for c in REF["cases"]
                if c["radius_set"] == k and c["quadrant"] == quadrant and c["path_wraps"] == 1
            ]
            P = np.concatenate([_case_points(c)[0] for c in cases])
            S = np.concatenate([_case_points(c)[1] for c in cases])
            wrapped = np.array([p["wrapped"] for c in cases for p in c["poses"]])
            kind = np.array([p.get("kind", "motion") for c in cases for p in c["poses"]])
            ro = radii["outer_radius"]
            found, a, u1, u2, info1, info2, which = closest_circle_point(P, S, ro, quadrant)
            assert set(info1.tolist()) | set(info2.tolist()) <= {1, 2, 3}
            chosen = np.where(which == 0, info1, info2)
            # the motions' wrapped poses all keep a converged pass; the random segments
            # were picked to have wrapped poses that keep a stalled one
            assert np.all(chosen[wrapped & (kind == "motion")] == 2)
            picked = wrapped & (kind != "motion")
            np.testing.assert_array_equal(chosen[picked] != 2, kind[picked] == "stalled")
            # the kept point is the pass's line point
            line = np.where((which == 0)[:, None], P, S)
            dist = np.where(which == 0, np.abs(u1), np.abs(u2))
            np.testing.assert_allclose(np.linalg.norm(a - line, axis=1), dist, rtol=1e-13)
            if quadrant != "all":
                continue  # the two passes do not depend on the quadrant
            for u, info, (p1, p2) in ((u1, info1, (P, S)), (u2, info2, (S, P))):
                _, coef = _line_coefficients(p1, p2)
                step = np.abs(_residual(u, coef, ro) / _residual_du(u, coef, ro))
                conv = info == 2
                n_runs += int(conv.sum())
                n_close += int(np.sum(step[conv] < 1e-9))  # a Newton step from the root
    assert n_close >= 0.99 * n_runs


def test_vectorized_evaluation_is_elementwise():
    """One case alone gives the same bits as within the grouped evaluation."""
    index = next(i for i, c in enumerate(REF["cases"]) if c["path_wraps"] == 2)
    P, S, grouped = _all_results()[index]
    alone = _wrap(REF["cases"][index], P, S)
    for field in WrapSegment.__annotations__:
        np.testing.assert_array_equal(getattr(alone, field), getattr(grouped, field))


# ---------------------------------------------------------------------------
# AutoDiffXd: the same values, and derivatives that match central differences

AD_CASES = [
    # radius set, quadrant, single wrap, P, S (torus frame)
    (0, "all", True, [-0.00394, 0.01028, -0.12355], [-0.09699, 0.02765, 0.12032]),
    (0, "all", True, [-0.00394, 0.01028, -0.12355], [-0.24612, 0.04262, 0.12632]),
    (1, "all", True, [-0.00394, 0.01028, -0.12355], [0.01506, 0.12321, 0.01701]),
    (2, "+x", True, [-0.00394, 0.01028, -0.12355], [0.00819, 0.09498, -0.08326]),
    (0, "-z", False, [-0.00115, -0.08185, -0.09941], [0.01316, -0.06922, 0.09978]),
    (0, "+y", True, [-0.00394, 0.01028, -0.12355], [0.0084, 0.09642, -0.0068]),
    # the kept pass of the closest-point iteration stalled (ftol): derivatives of the
    # iteration's last iterate, not of a root
    (1, "all", True, [-0.1088, 0.0206, -0.0747], [-0.0435, -0.0945, 0.0343]),
]
STALLED_AD_CASE = 6


def _length(k, quadrant, single, P, S):
    radii = RADII[k]
    res = wrap_torus(
        P, S, radii["inner_radius"], radii["outer_radius"], quadrant, single_wrap=single
    )
    return segment_length(P, S, res), res


@pytest.mark.parametrize("index", range(len(AD_CASES)))
def test_autodiff_values_and_gradient(index):
    from pydrake.autodiffutils import AutoDiffXd

    k, quadrant, single, P, S = AD_CASES[index]
    P = np.array(P)
    S = np.array(S)
    value, res = _length(k, quadrant, single, P, S)
    assert bool(res.wraps)
    _, _, _, _, info1, info2, which = closest_circle_point(
        P[None], S[None], RADII[k]["outer_radius"], quadrant
    )
    kept_info = int(np.where(which == 0, info1, info2)[0])
    assert (kept_info != 2) == (index == STALLED_AD_CASE)
    x = np.concatenate([P, S])
    x_ad = np.array([AutoDiffXd(v, np.eye(6)[i]) for i, v in enumerate(x)], dtype=object)
    length_ad, res_ad = _length(k, quadrant, single, x_ad[:3], x_ad[3:])
    # the same decisions and arithmetic (numpy's float arcsin/arccos may differ from
    # libm's, which AutoDiffXd uses, in the last bit)
    assert length_ad.value() == pytest.approx(float(value), rel=1e-15, abs=0)
    assert bool(res_ad.wraps) and int(res_ad.code) == int(res.code)
    for got, want in ((res_ad.q, res.q), (res_ad.t, res.t)):
        np.testing.assert_allclose(np.vectorize(lambda a: a.value())(got), want, atol=1e-15)
    grad = length_ad.derivatives()
    h = 1e-6
    fd = np.empty(6)
    for i in range(6):
        e = np.eye(6)[i] * h
        lp, _ = _length(k, quadrant, single, (x + e)[:3], (x + e)[3:])
        lm, _ = _length(k, quadrant, single, (x - e)[:3], (x - e)[3:])
        fd[i] = (lp - lm) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=0, atol=1e-8)
    assert np.abs(grad).max() > 0.1  # a length's gradient: of order one


def test_autodiff_vectorized_mixed_poses():
    """Object arrays over several poses (wrapping, straight, inside) give the float values."""
    from pydrake.autodiffutils import AutoDiffXd

    case = next(
        c
        for c in REF["cases"]
        if c["radius_set"] == 0 and c["quadrant"] == "+y" and c["motion"] == "inside_y"
    )
    P, S = _case_points(case)
    P, S = P[::3], S[::3]
    to_ad = np.vectorize(lambda v: AutoDiffXd(v, [1.0]), otypes=[object])
    res = _wrap(case, P, S)
    res_ad = _wrap(case, to_ad(P), to_ad(S))
    assert 0 < res.wraps.sum() < len(res.wraps)
    np.testing.assert_array_equal(res_ad.wraps, res.wraps)
    np.testing.assert_array_equal(res_ad.code, res.code)
    length = segment_length(P, S, res)
    length_ad = segment_length(to_ad(P), to_ad(S), res_ad)
    np.testing.assert_allclose(
        np.vectorize(lambda a: a.value())(length_ad), length, rtol=1e-15, atol=0
    )
