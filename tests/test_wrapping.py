"""Wrap surfaces (srs_drake.musculoskeletal.wrapping) against OpenSim's own path lengths.

Reference: fixtures/opensim_wrap.json (reference/make_opensim_wrap_reference.py):
for WrapCylinder (alone on the path, and with a second wrap object: OpenSim's
tangency iteration) and WrapSphere, every quadrant and three motions, OpenSim's
GeometryPath length of a two-point path over one wrap object, and its tangent
points, over a grid of poses plus the poses bracketing each change between
wrapping and not wrapping.
"""

import json
import math

import numpy as np
import pytest
from helpers import FIXTURES

from srs_drake.musculoskeletal.wrapping import (
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    NO_WRAP,
    WRAPPED,
    quadrant_axis_sign,
    segment_length,
    wrap_cylinder,
    wrap_sphere,
)

REF = json.loads((FIXTURES / "opensim_wrap.json").read_text())
SETTINGS = REF["settings"]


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
    if motion["joint"] == "pin_z":
        return np.array([_rot(2, q) @ p for q in qs])
    shift = np.zeros((len(qs), 3))
    shift[:, 0 if motion["joint"] == "slider_x" else 2] = qs
    return p + shift


def _case_points(case):
    motion = SETTINGS["motions"][case["motion"]]
    qs = np.array([pose["q"] for pose in case["poses"]])
    P = (_in_ground(motion, "P", qs) - T_GW) @ R_GW  # R^T (x - t), row-wise
    S = (_in_ground(motion, "S", qs) - T_GW) @ R_GW
    return P, S


def _wrap(case, P, S):
    if case["wrap_type"] == "WrapCylinder":
        cyl = SETTINGS["cylinder"]
        single = case["path_wraps"] == 1
        return wrap_cylinder(
            P, S, cyl["radius"], cyl["length"], case["quadrant"], single_wrap=single
        )
    return wrap_sphere(P, S, SETTINGS["sphere"]["radius"], case["quadrant"])


def test_fixture_provenance():
    assert REF["opensim_version"].startswith("version 4.6")
    assert REF["script"] == "tests/reference/make_opensim_wrap_reference.py"
    types = {(c["wrap_type"], c["quadrant"], c["path_wraps"]) for c in REF["cases"]}
    assert len(types) == 3 * 7  # cylinder alone and with a second wrap object, sphere
    for case in REF["cases"]:
        n = len(case["poses"])
        assert n >= 41
        assert 0 < case["n_wrapped"] < n  # every case has wrapping and straight poses


@pytest.mark.parametrize(
    "case",
    REF["cases"],
    ids=lambda c: f"{c['wrap_type']}-{c['quadrant']}-{c['motion']}-{c['path_wraps']}",
)
def test_length_and_tangent_points_match_opensim(case):
    P, S = _case_points(case)
    result = _wrap(case, P, S)
    length = segment_length(P, S, result)
    poses = case["poses"]
    ref = np.array([p["length"] for p in poses])
    wrapped = np.array([p["wrapped"] for p in poses])

    np.testing.assert_array_equal(result.wraps, wrapped)  # same decision at every pose
    np.testing.assert_allclose(length, ref, rtol=0, atol=1e-9)
    # straight poses: exactly the straight distance (OpenSim's, computed in ground, to rounding)
    straight = np.linalg.norm(S - P, axis=1)
    assert np.array_equal(length[~wrapped], straight[~wrapped])
    np.testing.assert_allclose(length[~wrapped], ref[~wrapped], rtol=8e-16, atol=0)
    assert np.all(result.arc[~wrapped] == 0.0)
    # wrapped poses: OpenSim's tangent points (in ground) and wrap length
    q_ground = result.q @ R_GW.T + T_GW
    t_ground = result.t @ R_GW.T + T_GW
    # (the tangency iteration, up to 100 steps of 1.5x, amplifies rounding)
    atol = 1e-13 if case["path_wraps"] == 1 else 1e-11
    for k in np.nonzero(wrapped)[0]:
        np.testing.assert_allclose(q_ground[k], poses[k]["Q"], rtol=0, atol=atol)
        np.testing.assert_allclose(t_ground[k], poses[k]["T"], rtol=0, atol=atol)
        assert result.arc[k] == pytest.approx(poses[k]["wrap_length"], abs=1e-9)
    codes = set(result.code.tolist())
    assert codes <= {NO_WRAP, INSIDE_RADIUS, WRAPPED, MANDATORY_WRAP}
    if case["motion"] == "through":
        assert INSIDE_RADIUS in codes  # S passes through the surface


def test_cylinder_length_limit_and_inside():
    r, length = 0.05, 0.2
    # crossing the axis well inside the ends: wraps; the same line beyond the ends: no wrap
    P = np.array([[-0.2, 0.01, 0.0], [-0.2, 0.01, 0.3], [-0.2, 0.01, 0.0]])
    S = np.array([[0.2, 0.0, 0.02], [0.2, 0.0, 0.32], [0.04, 0.0, 0.0]])
    res = wrap_cylinder(P, S, r, length, "all")
    assert res.wraps.tolist() == [True, False, False]
    assert res.code.tolist() == [MANDATORY_WRAP, NO_WRAP, INSIDE_RADIUS]
    np.testing.assert_array_equal(segment_length(P, S, res)[1:], np.linalg.norm(S - P, axis=1)[1:])
    # the wrapped length: tangents plus the helix, longer than straight
    assert segment_length(P, S, res)[0] > np.linalg.norm(S[0] - P[0])


def test_quadrant_names():
    assert quadrant_axis_sign("all") == (0, 0)
    assert quadrant_axis_sign("Unassigned") == (0, 0)
    assert quadrant_axis_sign("x") == (0, 1)
    assert quadrant_axis_sign("+Y") == (1, 1)
    assert quadrant_axis_sign("-z") == (2, -1)
    for bad in ("w", "+-x", "xy", ""):
        with pytest.raises(ValueError):
            quadrant_axis_sign(bad)


def test_one_segment_shape():
    res = wrap_cylinder([-0.2, 0.01, 0.0], [0.2, 0.0, 0.02], 0.05, 0.2)
    assert res.wraps.shape == () and res.q.shape == (3,) and res.arc.shape == ()
    assert bool(res.wraps)


# ---------------------------------------------------------------------------
# AutoDiffXd: the same values, and derivatives that match central differences

AD_CASES = [
    ("cylinder", "all", [-0.2, 0.01, 0.03], [0.18, -0.02, -0.04]),
    ("cylinder2", "all", [-0.2, 0.01, 0.03], [0.18, -0.02, -0.04]),  # tangency iteration
    ("cylinder2", "-y", [-0.15, 0.09, 0.02], [0.16, 0.08, -0.03]),
    ("cylinder", "-y", [-0.15, 0.09, 0.02], [0.16, 0.08, -0.03]),  # long wrap under the -y side
    ("cylinder", "+x", [-0.15, 0.03, 0.04], [0.1, -0.12, -0.03]),
    ("sphere", "all", [-0.2, 0.01, 0.03], [0.18, -0.02, -0.04]),
    ("sphere", "-y", [-0.15, 0.02, 0.02], [0.16, 0.01, -0.03]),
    ("sphere", "+z", [-0.15, 0.02, 0.02], [0.16, 0.01, -0.03]),
]


def _length(kind, quadrant, P, S):
    if kind == "sphere":
        res = wrap_sphere(P, S, 0.05, quadrant)
    else:
        res = wrap_cylinder(P, S, 0.05, 0.2, quadrant, single_wrap=kind == "cylinder")
    return segment_length(P, S, res), res


@pytest.mark.parametrize("kind,quadrant,P,S", AD_CASES)
def test_autodiff_values_and_gradient(kind, quadrant, P, S):
    from pydrake.autodiffutils import AutoDiffXd

    P = np.array(P)
    S = np.array(S)
    value, res = _length(kind, quadrant, P, S)
    assert bool(res.wraps)
    x = np.concatenate([P, S])
    x_ad = np.array([AutoDiffXd(v, np.eye(6)[i]) for i, v in enumerate(x)], dtype=object)
    length_ad, res_ad = _length(kind, quadrant, x_ad[:3], x_ad[3:])
    # the same decisions and arithmetic; numpy's float arcsin/arccos may differ from
    # libm's (which AutoDiffXd uses) in the last bit
    assert length_ad.value() == pytest.approx(float(value), rel=1e-15, abs=0)
    assert bool(res_ad.wraps) and int(res_ad.code) == int(res.code)
    np.testing.assert_allclose(
        np.vectorize(lambda a: a.value())(res_ad.q), res.q, rtol=0, atol=1e-16
    )
    np.testing.assert_allclose(
        np.vectorize(lambda a: a.value())(res_ad.t), res.t, rtol=0, atol=1e-16
    )
    grad = length_ad.derivatives()
    h = 1e-6
    fd = np.empty(6)
    for i in range(6):
        e = np.eye(6)[i] * h
        lp, _ = _length(kind, quadrant, (x + e)[:3], (x + e)[3:])
        lm, _ = _length(kind, quadrant, (x - e)[:3], (x - e)[3:])
        fd[i] = (lp - lm) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=0, atol=1e-7)


def test_autodiff_vectorized_mixed_poses():
    """Object arrays over several poses (wrapping, straight, inside) give the float values."""
    from pydrake.autodiffutils import AutoDiffXd

    case = next(
        c for c in REF["cases"] if c["wrap_type"] == "WrapCylinder" and c["motion"] == "through"
    )
    P, S = _case_points(case)
    to_ad = np.vectorize(lambda v: AutoDiffXd(v, [1.0]), otypes=[object])
    for wrap in (
        lambda p, s: wrap_cylinder(p, s, 0.05, 0.2, case["quadrant"]),
        lambda p, s: wrap_sphere(p, s, 0.05, case["quadrant"]),
    ):
        res = wrap(P, S)
        res_ad = wrap(to_ad(P), to_ad(S))
        length = segment_length(P, S, res)
        length_ad = segment_length(to_ad(P), to_ad(S), res_ad)
        np.testing.assert_array_equal(res_ad.wraps, res.wraps)
        np.testing.assert_allclose(
            np.vectorize(lambda a: a.value())(length_ad), length, rtol=1e-15, atol=0
        )


@pytest.mark.parametrize("quadrant", ["all", "+x", "-y", "+z"])
@pytest.mark.parametrize("single_wrap", [True, False])
def test_float_rows_and_array_code_agree(quadrant, single_wrap):
    """Consistency check of srs-drake's two implementations of the cylinder (both checked
    against OpenSim above): the plain-float rows (``wrap_cylinder_rows``, what float
    inputs use) and the array code (what AutoDiffXd inputs use), on 400 random segments
    around a cylinder of radius 0.05, length 0.2: same decisions, same numbers to 1e-12."""
    from srs_drake.musculoskeletal.wrapping import _cylinder

    rng = np.random.default_rng(7)
    P = rng.uniform(-0.2, 0.2, (400, 3))
    S = rng.uniform(-0.2, 0.2, (400, 3))
    rows = _cylinder(P, S, 0.05, 0.2, quadrant, single_wrap)
    array = _cylinder(P, S, 0.05, 0.2, quadrant, single_wrap, float_rows=False)
    assert np.array_equal(rows.wraps, array.wraps) and np.array_equal(rows.code, array.code)
    assert rows.wraps.sum() > 20  # the cases wrap
    w = rows.wraps
    np.testing.assert_allclose(rows.q[w], array.q[w], atol=1e-12)
    np.testing.assert_allclose(rows.t[w], array.t[w], atol=1e-12)
    np.testing.assert_allclose(rows.arc, array.arc, atol=1e-12)
