"""WrapEllipsoid (srs_drake.musculoskeletal.wrap_ellipsoid) against OpenSim's own path lengths.

Reference: fixtures/opensim_wrap_ellipsoid.json, written by
reference/make_opensim_wrap_ellipsoid_reference.py with OpenSim 4.6: the GeometryPath
length of a two-point path over one WrapEllipsoid, its tangent points and wrap length,
for arm26's two ellipsoids and a general one, the three PathWrap methods (hybrid with
every quadrant, midpoint and axial with three), three motions, over a grid of poses
plus the poses bracketing each change between wrapping and not wrapping; and single
poses at the edges of OpenSim's algorithm (segments on coordinate planes, through the
centre, from a point on the surface, a wrap of more than 499 polyline segments, poses
where OpenSim's length is NaN).
"""

import functools
import hashlib
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from helpers import FIXTURES

from srs_drake.musculoskeletal.wrap_ellipsoid import (
    length_with_fixed_wrap_points,
    wrap_ellipsoid,
)
from srs_drake.musculoskeletal.wrapping import (
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    NO_WRAP,
    segment_length,
)

REPO = Path(__file__).resolve().parents[1]
FIXTURE = FIXTURES / "opensim_wrap_ellipsoid.json"
REF = json.loads(FIXTURE.read_text())
SETTINGS = REF["settings"]
ELLIPSOIDS = SETTINGS["ellipsoids"]
TOL = 1e-9  # m: lengths, tangent points and wrap lengths against OpenSim


def _rot(axis: int, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = -s, s
    return m


def _frame(name: str):
    """(R, t) of the ellipsoid: x_ground = t + R x_wrap, R body-fixed XYZ."""
    e = ELLIPSOIDS[name]
    a, b, c = e["xyz_body_rotation"]
    return _rot(0, a) @ _rot(1, b) @ _rot(2, c), np.array(e["translation"])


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
    motion = ELLIPSOIDS[case["ellipsoid"]]["motions"][case["motion"]]
    qs = np.array(case["poses"]["q"])
    R, t = _frame(case["ellipsoid"])
    P = (_in_ground(motion, "P", qs) - t) @ R  # R^T (x - t), row-wise
    S = (_in_ground(motion, "S", qs) - t) @ R
    return P, S


def _groups():
    """The fixture's cases by (ellipsoid, method, quadrant): one call for its motions."""
    out = {}
    for case in REF["cases"]:
        out.setdefault((case["ellipsoid"], case["method"], case["quadrant"]), []).append(case)
    return out


GROUPS = _groups()


@functools.cache
def _group_result(key):
    """(P, S, the fixture's columns, wrap_ellipsoid's result) for one group, all motions."""
    name, method, quadrant = key
    cases = GROUPS[key]
    points = [_case_points(c) for c in cases]
    P = np.concatenate([p for p, _ in points])
    S = np.concatenate([s for _, s in points])
    cols = {k: sum((c["poses"][k] for c in cases), []) for k in cases[0]["poses"]}
    return P, S, cols, wrap_ellipsoid(P, S, ELLIPSOIDS[name]["dimensions"], quadrant, method)


def test_fixture_provenance():
    script = REPO / REF["script"]
    assert REF["script"] == "tests/reference/make_opensim_wrap_ellipsoid_reference.py"
    assert script.is_file()
    assert '"opensim_wrap_ellipsoid.json"' in script.read_text()  # the script writes this file
    assert REF["opensim_version"].startswith("version 4.6")
    # every ellipsoid with every method, hybrid with every quadrant
    assert set(ELLIPSOIDS) == {"arm26_TRIlonghh", "arm26_BIClonghh", "general"}
    methods = {(c["ellipsoid"], c["method"]) for c in REF["cases"]}
    assert len(methods) == 3 * 3
    for name in ELLIPSOIDS:
        quads = {c["quadrant"] for c in REF["cases"] if c["ellipsoid"] == name and
                 c["method"] == "hybrid"}
        assert len(quads) == 7
    for case in REF["cases"]:
        n = len(case["poses"]["q"])
        assert n >= SETTINGS["n_poses"] >= 41
        assert 0 < case["n_wrapped"] < n  # every case has wrapping and straight poses


def test_arm26_ellipsoids_are_the_models():
    """The arm26 ellipsoids of the fixture are those of arm26.osim (sha256 recorded)."""
    arm26 = REF["arm26"]
    assert arm26["file"].endswith("arm26.osim") and len(arm26["sha256"]) == 64
    assert arm26["licence"] == "CC BY 3.0" and "Holzbaur" in arm26["attribution"]
    path = (REPO / arm26["file"]).resolve()
    if not path.is_file():
        pytest.skip(f"{arm26['file']} not present")
    assert hashlib.sha256(path.read_bytes()).hexdigest() == arm26["sha256"]
    found = {}
    for el in ET.parse(path).getroot().iter("WrapEllipsoid"):
        found["arm26_" + el.get("name")] = el
    assert set(found) == {"arm26_TRIlonghh", "arm26_BIClonghh"}
    for name, el in found.items():
        e = ELLIPSOIDS[name]
        for key in ("dimensions", "translation", "xyz_body_rotation"):
            assert e[key] == [float(v) for v in el.findtext(key).split()]
        assert e["quadrant"] == el.findtext("quadrant").strip()
        own = [c for c in REF["cases"] if c["ellipsoid"] == name and
               c["quadrant"] == e["quadrant"]]
        assert {c["method"] for c in own} == {"hybrid", "midpoint", "axial"}


@pytest.mark.parametrize("key", sorted(GROUPS), ids=lambda k: "-".join(k))
def test_length_and_tangent_points_match_opensim(key):
    name, method, quadrant = key
    cases = GROUPS[key]
    P, S, cols, result = _group_result(key)
    length = segment_length(P, S, result)
    ref = np.array(cols["length"])
    wrapped = np.array(cols["wrapped"])

    np.testing.assert_array_equal(result.wraps, wrapped)  # the same decision at every pose
    np.testing.assert_allclose(length, ref, rtol=0, atol=TOL)
    # straight poses: exactly the straight distance
    straight = np.linalg.norm(S - P, axis=1)
    assert np.array_equal(length[~wrapped], straight[~wrapped])
    np.testing.assert_allclose(length[~wrapped], ref[~wrapped], rtol=8e-16, atol=0)
    assert np.all(result.arc[~wrapped] == 0.0)
    assert np.all(result.code[wrapped] == MANDATORY_WRAP)  # an ellipsoid's only wrap code
    assert set(result.code[~wrapped].tolist()) <= {NO_WRAP, INSIDE_RADIUS}
    # wrapped poses: OpenSim's tangent points (in ground) and wrap length
    R, t = _frame(name)
    k = np.nonzero(wrapped)[0]
    np.testing.assert_allclose(result.q[k] @ R.T + t, [cols["Q"][i] for i in k], rtol=0, atol=TOL)
    np.testing.assert_allclose(result.t[k] @ R.T + t, [cols["T"][i] for i in k], rtol=0, atol=TOL)
    np.testing.assert_allclose(result.arc[k], [cols["wrap_length"][i] for i in k], rtol=0,
                               atol=TOL)
    # S passes through the ellipsoid in the "through" motion
    through = np.concatenate([np.full(len(c["poses"]["q"]), c["motion"] == "through")
                              for c in cases])
    assert np.any(result.code[through] == INSIDE_RADIUS)


def _case_points_ad(case):
    """P and S (wrap frame) as AutoDiffXd with one derivative: d/dq of the motion."""
    from pydrake.autodiffutils import AutoDiffXd

    motion = ELLIPSOIDS[case["ellipsoid"]]["motions"][case["motion"]]
    R, t = _frame(case["ellipsoid"])
    qa = np.array([AutoDiffXd(q, [1.0]) for q in case["poses"]["q"]], dtype=object)
    out = []
    for label in ("P", "S"):
        frame, point = motion[label]
        p = np.asarray(point, float)
        if frame == "ground":
            x = p + 0.0 * qa[:, None]
        elif motion["joint"] == "pin_z":
            c, s = np.cos(qa), np.sin(qa)
            x = np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1], p[2] + 0.0 * qa], axis=-1)
        else:
            x = p + qa[:, None] * np.eye(3)[0 if motion["joint"] == "slider_x" else 2]
        out.append((x - t) @ R)
    return out


@pytest.mark.parametrize("key", sorted(GROUPS), ids=lambda k: "-".join(k))
def test_moment_arms_match_opensim(key):
    """OpenSim's computeMomentArm (and so getLengtheningSpeed, its negative at unit speed):
    the derivative with the tangent points fixed in the ellipsoid's frame."""
    P, S, cols, res = _group_result(key)  # the float evaluation, as a caller may do
    ad = [_case_points_ad(c) for c in GROUPS[key]]
    P_ad = np.concatenate([p for p, _ in ad])
    S_ad = np.concatenate([s for _, s in ad])
    length = length_with_fixed_wrap_points(P_ad, S_ad, res)
    values = np.array([v.value() for v in length])
    np.testing.assert_allclose(values, segment_length(P, S, res), rtol=1e-14, atol=0)
    arm = -np.array([v.derivatives()[0] for v in length])
    ref = np.array(cols["moment_arm"], dtype=float)
    # NaN where a tangent point is a path point (S on the surface), in OpenSim too
    np.testing.assert_array_equal(np.isnan(arm), np.isnan(ref))
    # m (OpenSim's loose tangent-point tolerance amplifies rounding)
    np.testing.assert_allclose(arm, ref, rtol=0, atol=5e-9)


@pytest.mark.slow  # 1-2 s; the default tests run the same code paths
def test_moment_arm_is_not_the_length_derivative():
    """For arm26's TRIlonghh (hybrid, its quadrant z) the derivative of the wrapped length
    differs from OpenSim's moment arm by more than a millimetre at some poses."""
    case = next(c for c in GROUPS[("arm26_TRIlonghh", "hybrid", "z")] if c["motion"] == "orbit")
    k = [i for i, w in enumerate(case["poses"]["wrapped"]) if w][10:50:8]
    P_ad, S_ad = (x[k] for x in _case_points_ad(case))
    res = wrap_ellipsoid(P_ad, S_ad, ELLIPSOIDS["arm26_TRIlonghh"]["dimensions"], "z")
    d_length = -np.array([v.derivatives()[0] for v in segment_length(P_ad, S_ad, res)])
    ref = np.array(case["poses"]["moment_arm"])[k]
    assert np.max(np.abs(d_length - ref)) > 1e-3


POINTS = REF["points"]


@pytest.mark.parametrize(
    "pose", POINTS["poses"], ids=lambda p: f"{p['name']}-{p['method']}-{p['quadrant']}"
)
def test_edge_poses_match_opensim(pose):
    case = POINTS["cases"][pose["name"]]
    P, S = np.array(case["P"]), np.array(case["S"])
    res = wrap_ellipsoid(P, S, case["dimensions"], pose["quadrant"], pose["method"])
    assert res.wraps.shape == () and res.q.shape == (3,) and res.arc.shape == ()
    assert bool(res.wraps) == pose["wrapped"]
    length = float(segment_length(P, S, res))
    if math.isnan(pose["length"]):  # some rays of OpenSim's polyline miss the surface
        assert pose["name"].startswith("rays_miss") and math.isnan(length)
        assert math.isnan(pose["wrap_length"]) and math.isnan(float(res.arc))
    else:
        assert length == pytest.approx(pose["length"], abs=TOL, rel=0)
    if pose["wrapped"]:  # the ellipsoid is at the ground origin, not turned
        np.testing.assert_allclose(res.q, pose["Q"], rtol=0, atol=TOL)
        np.testing.assert_allclose(res.t, pose["T"], rtol=0, atol=TOL)
        np.testing.assert_allclose(float(res.arc), pose["wrap_length"], rtol=0, atol=TOL)
    if pose["name"] == "long_wrap":  # OpenSim's polyline is capped at 499 segments
        assert pose["n_wrap_pts"] == 500


def test_edge_poses_cover_nan():
    """OpenSim's length is NaN at some of the fixture's poses (and so is ours, above)."""
    nan = [p for p in POINTS["poses"] if math.isnan(p["length"])]
    assert {p["method"] for p in nan} == {"hybrid", "midpoint"}


def test_no_wrap_decisions():
    dims = (0.035, 0.02, 0.02)
    P = np.array([
        [0.0, 0.0, 0.01],  # inside
        [-0.1, 0.0, 0.0],  # S on the same ray from the centre: no wrap
        [-0.1, 0.05, 0.0],  # the line misses the ellipsoid
        [-0.1, 0.0, 0.0],  # the line crosses it, but beyond S
        [-0.1, 0.0, 0.0],  # crosses it: wraps
    ])
    S = np.array([
        [0.1, 0.0, 0.0],
        [-0.2, 0.0, 0.0],
        [0.1, 0.05, 0.0],
        [-0.05, 0.0, 0.001],
        [0.1, 0.001, 0.002],
    ])
    res = wrap_ellipsoid(P, S, dims, "all")
    assert res.code.tolist() == [INSIDE_RADIUS, NO_WRAP, NO_WRAP, NO_WRAP, MANDATORY_WRAP]
    assert res.wraps.tolist() == [False] * 4 + [True]
    length = segment_length(P, S, res)
    np.testing.assert_array_equal(length[:4], np.linalg.norm(S - P, axis=1)[:4])
    assert length[4] > np.linalg.norm(S[4] - P[4]) + 0.003  # around the ellipsoid


def test_arguments():
    P, S = [-0.1, 0.0, 0.01], [0.1, 0.001, 0.002]
    ref = wrap_ellipsoid(P, S, (0.035, 0.02, 0.02))
    for method in ("Hybrid", "HYBRID", "Unassigned"):  # OpenSim's accepted spellings
        assert float(wrap_ellipsoid(P, S, (0.035, 0.02, 0.02), method=method).arc) == float(
            ref.arc
        )
    for bad in ("hybird", "hYbrid", ""):
        with pytest.raises(ValueError):
            wrap_ellipsoid(P, S, (0.035, 0.02, 0.02), method=bad)
    for dims in ((0.035, 0.02), (0.035, -0.02, 0.02), (0.0, 0.02, 0.02)):
        with pytest.raises(ValueError):
            wrap_ellipsoid(P, S, dims)
    with pytest.raises(ValueError):
        wrap_ellipsoid(P, S, (0.035, 0.02, 0.02), quadrant="w")
    with pytest.raises(ValueError):
        wrap_ellipsoid([0.0, 1.0], S, (0.035, 0.02, 0.02))
    # leading axes: a (2, 3, 3) batch gives the single-segment results
    many = wrap_ellipsoid(np.tile(P, (2, 3, 1)), np.tile(S, (2, 3, 1)), (0.035, 0.02, 0.02))
    assert many.q.shape == (2, 3, 3) and many.arc.shape == (2, 3)
    assert np.all(many.arc == ref.arc) and np.all(many.q == ref.q)


# ---------------------------------------------------------------------------
# AutoDiffXd: the same values, and derivatives that match central differences

# (ellipsoid, method, quadrant, motion): the middle wrapped grid pose of each. Between them:
# the fan, the fan-axial blend and the axial point alone (hybrid), c1 mirrored to the
# quadrant's side, the far-side polyline, midpoint and axial methods.
AD_CASES = [
    ("arm26_TRIlonghh", "hybrid", "all", "orbit"),
    ("arm26_TRIlonghh", "hybrid", "z", "orbit"),
    ("arm26_BIClonghh", "hybrid", "all", "through"),
    ("arm26_BIClonghh", "hybrid", "-y", "axial"),
    ("general", "hybrid", "-y", "through"),
    ("general", "midpoint", "+z", "orbit"),
    ("general", "axial", "-y", "axial"),
    ("arm26_TRIlonghh", "axial", "z", "through"),
]


def _ad_pose(name, method, quadrant, motion):
    case = next(c for c in GROUPS[(name, method, quadrant)] if c["motion"] == motion)
    P, S = _case_points(case)
    grid = set(np.linspace(*ELLIPSOIDS[name]["motions"][motion]["q"], case["n_grid"]))
    k = [i for i, (q, w) in enumerate(zip(case["poses"]["q"], case["poses"]["wrapped"]))
         if w and q in grid]
    return P[k[len(k) // 2]], S[k[len(k) // 2]]


def _length(name, method, quadrant, P, S):
    res = wrap_ellipsoid(P, S, ELLIPSOIDS[name]["dimensions"], quadrant, method)
    return segment_length(P, S, res), res


def test_ad_cases_cover_the_hybrid_regimes():
    """Of the hybrid AD poses, some take the fan (|u_k| <= 0.7073), some the blend, some
    the axial point alone (>= 0.9): u the segment's direction in the ellipsoid frame."""
    mus = []
    for name, method, quadrant, motion in AD_CASES:
        if method == "hybrid":
            P, S = _ad_pose(name, method, quadrant, motion)
            u = (P - S) / np.linalg.norm(P - S)
            mus.append(np.abs(u).max())
    mus = np.array(mus)
    assert np.any(mus <= 0.7073) and np.any((mus > 0.7073) & (mus < 0.9)) and np.any(mus >= 0.9)


@pytest.mark.parametrize("name,method,quadrant,motion", AD_CASES)
def test_autodiff_values_and_gradient(name, method, quadrant, motion):
    from pydrake.autodiffutils import AutoDiffXd

    P, S = _ad_pose(name, method, quadrant, motion)
    value, res = _length(name, method, quadrant, P, S)
    assert bool(res.wraps)
    x = np.concatenate([P, S])
    x_ad = np.array([AutoDiffXd(v, np.eye(6)[i]) for i, v in enumerate(x)], dtype=object)
    length_ad, res_ad = _length(name, method, quadrant, x_ad[:3], x_ad[3:])
    # the same decisions and arithmetic (numpy's float trigonometry may differ from libm's,
    # which AutoDiffXd uses, in the last bit)
    assert length_ad.value() == pytest.approx(float(value), rel=1e-13, abs=0)
    assert bool(res_ad.wraps) and int(res_ad.code) == int(res.code)
    for got, want in ((res_ad.q, res.q), (res_ad.t, res.t)):
        np.testing.assert_allclose(np.vectorize(lambda a: a.value())(got), want, rtol=0,
                                   atol=1e-13)
    grad = length_ad.derivatives()
    assert np.all(np.isfinite(grad)) and np.linalg.norm(grad) > 0.1
    # OpenSim's length has small steps (1e-12 m and up) where an iteration count or the
    # polyline's segment count changes; the derivative is that of the smooth piece. Central
    # differences with two small steps: each component matches with one of them.
    errors = [np.abs(grad - _central_differences(name, method, quadrant, x, h))
              for h in (1e-7, 3e-7)]
    assert np.all(np.min(errors, axis=0) < 1e-7), errors


def _central_differences(name, method, quadrant, x, h):
    """d length / d x by central differences, the 12 perturbed segments in one call."""
    steps = np.concatenate([np.eye(6), -np.eye(6)]) * h
    xs = x + steps
    lengths, _ = _length(name, method, quadrant, xs[:, :3], xs[:, 3:])
    return (lengths[:6] - lengths[6:]) / (2 * h)


def test_autodiff_long_wrap():
    """The 499-segment polyline carries derivatives too."""
    from pydrake.autodiffutils import AutoDiffXd

    case = POINTS["cases"]["long_wrap"]
    x = np.concatenate([case["P"], case["S"]])
    x_ad = np.array([AutoDiffXd(v, np.eye(6)[i]) for i, v in enumerate(x)], dtype=object)

    def length(p, s):
        return segment_length(p, s, wrap_ellipsoid(p, s, case["dimensions"], "-y", "hybrid"))

    value = float(length(x[:3], x[3:]))
    ad = length(x_ad[:3], x_ad[3:])
    assert ad.value() == pytest.approx(value, rel=1e-13, abs=0)
    h = 1e-7
    xs = x + np.concatenate([np.eye(6), -np.eye(6)]) * h
    lengths = length(xs[:, :3], xs[:, 3:])
    fd = (lengths[:6] - lengths[6:]) / (2 * h)
    np.testing.assert_allclose(ad.derivatives(), fd, rtol=0, atol=1e-7)


def test_autodiff_one_point_fixed():
    """P a float array, S AutoDiffXd (a path point on ground, the other on a moving body)."""
    from pydrake.autodiffutils import AutoDiffXd

    P, S = _ad_pose("arm26_TRIlonghh", "hybrid", "z", "orbit")
    s_ad = np.array([AutoDiffXd(v, np.eye(3)[i]) for i, v in enumerate(S)], dtype=object)
    dims = ELLIPSOIDS["arm26_TRIlonghh"]["dimensions"]
    res = wrap_ellipsoid(P, s_ad, dims, "z")
    length = segment_length(P, s_ad, res)
    value = float(segment_length(P, S, wrap_ellipsoid(P, S, dims, "z")))
    assert length.value() == pytest.approx(value, rel=1e-13, abs=0)
    x = np.concatenate([P, S])
    full = _central_differences("arm26_TRIlonghh", "hybrid", "z", x, 1e-7)
    np.testing.assert_allclose(length.derivatives(), full[3:], rtol=0, atol=1e-7)


@pytest.mark.slow  # 1-2 s; the default tests run the same code paths
def test_autodiff_vectorized_mixed_poses():
    """Object arrays over a whole motion (inside, straight, wrapping) give the float values."""
    from pydrake.autodiffutils import AutoDiffXd

    case = next(c for c in GROUPS[("arm26_BIClonghh", "hybrid", "+z")] if c["motion"] == "through")
    P, S = _case_points(case)
    P, S = P[::4], S[::4]
    to_ad = np.vectorize(lambda v: AutoDiffXd(v, [1.0]), otypes=[object])
    res = wrap_ellipsoid(P, S, ELLIPSOIDS["arm26_BIClonghh"]["dimensions"], "+z")
    res_ad = wrap_ellipsoid(to_ad(P), to_ad(S), ELLIPSOIDS["arm26_BIClonghh"]["dimensions"], "+z")
    np.testing.assert_array_equal(res_ad.wraps, res.wraps)
    np.testing.assert_array_equal(res_ad.code, res.code)
    assert len(set(res.code.tolist())) == 3
    length = segment_length(P, S, res)
    with np.errstate(divide="ignore", invalid="ignore"):  # T = S at the edge poses
        length_ad = segment_length(to_ad(P), to_ad(S), res_ad)
    np.testing.assert_allclose(
        np.vectorize(lambda a: a.value())(length_ad), length, rtol=1e-13, atol=0
    )
    # and the derivatives of each pose are those of the pose alone (wrap polylines of
    # different segment counts side by side)
    # (not where a tangent point is the path point: segment_length's norm of the zero
    # vector has NaN derivatives there)
    apart = np.minimum(np.linalg.norm(res.t - S, axis=1), np.linalg.norm(res.q - P, axis=1))
    apart = apart > 1e-12
    for k in np.nonzero(res.wraps & apart)[0][::3]:
        alone = segment_length(to_ad(P[k]), to_ad(S[k]), wrap_ellipsoid(
            to_ad(P[k]), to_ad(S[k]), ELLIPSOIDS["arm26_BIClonghh"]["dimensions"], "+z"))
        assert np.isfinite(alone.derivatives()[0])
        assert length_ad[k].derivatives()[0] == pytest.approx(alone.derivatives()[0],
                                                               rel=1e-12, abs=1e-15)
