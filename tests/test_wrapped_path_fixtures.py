"""Provenance and self-consistency of the OpenSim wrapped-path fixtures.

The fixtures in ``tests/fixtures/opensim_wrapped_paths/`` are made by
``tests/reference/make_opensim_wrapped_path_reference.py`` with OpenSim 4.6. These tests
read them with the standard library and numpy only (no ``opensim``, no ``srs_drake``): the
model files are the ones the JSON names (sha256), every muscle and every wrap object of each
model file is in its JSON, the poses span every free coordinate's range, dependent
coordinates follow their ``LinearFunction`` couplers, the synthetic motions are the
sinusoids they declare, and the summary counts agree with the per-pose records. The
derived shoulder model (``ThoracoscapularShoulderModel_glenohumeral.osim``, written by the
same script) is checked against its source file: the same muscle paths, bodies and wrap
objects, the scapula welded where the source's default pose holds it, only the recorded
edits, and the recorded OpenSim comparison of the two within 1e-12.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

FIXTURES = Path(__file__).parent / "fixtures" / "opensim_wrapped_paths"
REPO = Path(__file__).resolve().parents[1]

# JSON stem -> model file
MODELS = {
    "arm26": "arm26.osim",
    "leg6dof9musc": "leg6dof9musc.osim",
    "subject_walk_scaled": "subject_walk_scaled.osim",
    "ThoracoscapularShoulderModel": "ThoracoscapularShoulderModel.osim",
    "ThoracoscapularShoulderModel_glenohumeral": "ThoracoscapularShoulderModel_glenohumeral.osim",
    "wrist": "wrist.osim",
}
DERIVED = "ThoracoscapularShoulderModel_glenohumeral"  # JSON stem of the derived model
SOURCE = "ThoracoscapularShoulderModel"  # ... and of its source
GLENOHUMERAL = ["plane_elv", "shoulder_elv", "axial_rot"]
DERIVED_TOL = 1e-12
WRAP_TAGS = {"WrapCylinder", "WrapSphere", "WrapEllipsoid", "WrapTorus"}
MAX_BYTES = 2_000_000

_cache: dict[str, dict] = {}


def _data(stem: str) -> dict:
    if stem not in _cache:
        _cache[stem] = json.loads((FIXTURES / f"{stem}.json").read_text())
    return _cache[stem]


def _xml(model_file: str) -> ET.Element:
    return ET.parse(FIXTURES / model_file).getroot()


def _xml_muscles(root: ET.Element) -> list[str]:
    """Names of every ``<...Muscle name=...>`` element, in document order."""
    return [e.get("name") for e in root.iter()
            if e.tag.endswith(("Muscle", "Muscle_Deprecated")) and e.get("name")]


def _xml_wrap_objects(root: ET.Element) -> dict[str, str]:
    return {e.get("name"): e.tag for e in root.iter() if e.tag in WRAP_TAGS}


def _xml_coordinates(root: ET.Element) -> dict[str, ET.Element]:
    return {e.get("name"): e for e in root.iter("Coordinate")}


stems = pytest.mark.parametrize("stem", list(MODELS))


@stems
def test_provenance_and_model_file(stem):
    data = _data(stem)
    prov = data["provenance"]
    model_file = FIXTURES / MODELS[stem]
    assert prov["model_file"] == MODELS[stem]
    assert hashlib.sha256(model_file.read_bytes()).hexdigest() == prov["model_sha256"]
    assert prov["opensim_version"].startswith("4.6")
    assert (REPO / prov["script"]).is_file()
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", prov["date"])
    readme = (FIXTURES / "README.md").read_text()
    assert prov["model_sha256"] in readme
    assert (FIXTURES / f"{stem}.json").stat().st_size < MAX_BYTES


@stems
def test_every_muscle_of_the_model_file_is_recorded(stem):
    data = _data(stem)
    xml_names = _xml_muscles(_xml(MODELS[stem]))
    assert xml_names, "no muscles found in the model file"
    assert [m["name"] for m in data["muscles"]] == xml_names
    for record in data["poses"] + [{"length": f} for f in data["motion"]["length"]]:
        assert list(record["length"]) == xml_names
    for speeds in data["motion"]["speed"]:
        assert list(speeds) == xml_names
        assert all(math.isfinite(v) for v in speeds.values())


@stems
def test_coordinates_match_the_model_file(stem):
    data = _data(stem)
    xml_coords = _xml_coordinates(_xml(MODELS[stem]))
    assert [c["name"] for c in data["coordinates"]] == list(xml_coords)
    locked_here = set(data["provenance"]["locked_by_this_script"])
    for c in data["coordinates"]:
        e = xml_coords[c["name"]]
        lo, hi = (float(x) for x in e.findtext("range").split())
        assert c["range"] == [lo, hi]
        assert c["default_value"] == float(e.findtext("default_value"))
        xml_locked = (e.findtext("locked") or "false").strip() == "true"
        assert c["locked"] == (xml_locked or c["name"] in locked_here)
    free = [c["name"] for c in data["coordinates"] if not c["locked"] and not c["dependent_of"]]
    assert data["free_coordinates"] == free
    assert free


@stems
def test_poses_span_every_free_coordinate_range(stem):
    data = _data(stem)
    poses = data["poses"]
    assert len(poses) >= 12
    assert poses[0]["name"] == "default"
    ranges = {c["name"]: c["range"] for c in data["coordinates"]}
    for name in data["free_coordinates"]:
        values = np.array([p["q"][name] for p in poses[1:]])
        lo, hi = ranges[name]
        assert values.min() == pytest.approx(lo, abs=1e-12)
        assert values.max() == pytest.approx(hi, abs=1e-12)
        # the spanning poses take N evenly spaced values, each once
        steps = np.sort((values - lo) / (hi - lo)) * (len(values) - 1)
        np.testing.assert_allclose(steps, np.arange(len(values)), atol=1e-9)
    n_free = len(data["free_coordinates"])
    for p in poses:
        assert set(p["q"]) == set(ranges)
        assert all(len(r) == n_free for r in p["moment_arm"].values())
        assert all(math.isfinite(x) for r in p["moment_arm"].values() for x in r)


@stems
def test_locked_and_dependent_coordinates(stem):
    data = _data(stem)
    root = _xml(MODELS[stem])
    couplers = {
        e.findtext("dependent_coordinate_name").strip(): e
        for e in root.iter("CoordinateCouplerConstraint")
    }
    by_name = {c["name"]: c for c in data["coordinates"]}
    assert {n for n, c in by_name.items() if c["dependent_of"]} == set(couplers)
    for dep, e in couplers.items():
        ind = e.findtext("independent_coordinate_names").split()
        assert by_name[dep]["dependent_of"] == ind
        lin = e.find("coupled_coordinates_function/LinearFunction")
        if lin is None:
            continue  # a spline coupler (the wrist's): OpenSim's residual is checked below
        slope, intercept = (float(x) for x in lin.findtext("coefficients").split())
        scale = float(e.findtext("scale_factor") or 1.0)
        frames = data["poses"] + [
            {"q": q, "u": u} for q, u in zip(data["motion"]["q"], data["motion"]["u"])
        ]
        for f in frames:
            assert f["q"][dep] == pytest.approx(scale * (slope * f["q"][ind[0]] + intercept),
                                                abs=1e-14)
            if "u" in f:
                assert f["u"][dep] == pytest.approx(scale * slope * f["u"][ind[0]], abs=1e-14)
    for p in data["poses"]:
        assert p["coupler_residual"] < 1e-12
        for c in data["coordinates"]:
            if c["locked"]:
                assert p["q"][c["name"]] == c["default_value"]


@stems
def test_every_wrap_object_is_accounted_for(stem):
    data = _data(stem)
    xml_wraps = _xml_wrap_objects(_xml(MODELS[stem]))
    recorded = {w["name"]: w["type"] for w in data["wrap_objects"]}
    assert recorded == xml_wraps
    summary = data["summary"]
    per = summary["per_wrap_object"]
    assert set(per) == set(xml_wraps)
    for name in xml_wraps:
        poses_wrapping = sum(any(name in ws for ws in p["wrapped"].values()) for p in data["poses"])
        assert per[name]["poses_wrapping"] == poses_wrapping
        assert (poses_wrapping > 0) != (name in summary["never_wrapping_in_poses"])
        pairs = sum(name in ws for p in data["poses"] for ws in p["wrapped"].values())
        assert per[name]["pose_muscle_pairs"] == pairs
    # a wrapped object is one of the muscle's own PathWraps, with its two points recorded
    path_wraps = {m["name"]: {w["wrap_object"] for w in m["path_wraps"]} for m in data["muscles"]}
    for p in data["poses"]:
        for muscle, ws in p["wrapped"].items():
            assert set(ws) <= path_wraps[muscle]
            if ws:
                assert set(p["wrap_points"][muscle]) == set(ws)
                assert all(len(pts) == 2 for pts in p["wrap_points"][muscle].values())
                assert all(v >= 0.0 for v in p["wrap_length"][muscle].values())


def test_the_wrap_types_are_exercised():
    """Cylinders, ellipsoids and spheres each wrap some muscle in some pose."""
    wrapping = set()
    for stem in MODELS:
        per = _data(stem)["summary"]["per_wrap_object"]
        wrapping |= {v["type"] for v in per.values() if v["poses_wrapping"] > 0}
    assert {"WrapCylinder", "WrapEllipsoid", "WrapSphere"} <= wrapping


@stems
def test_motion_frames(stem):
    data = _data(stem)
    motion = data["motion"]
    times = np.array(motion["times"])
    assert len(times) == 25
    assert np.all(np.diff(times) > 0)
    for key in ("q", "u", "length", "speed", "wrapped"):
        assert len(motion[key]) == len(times)
    if motion["kind"] != "synthetic":
        assert motion["coordinates_not_in_file"] is not None
        return
    by_name = {c["name"]: c for c in data["coordinates"]}
    for name, s in motion["sinusoids"].items():
        lo, hi = by_name[name]["range"]
        w = 2.0 * math.pi * s["frequency_hz"]
        q = s["center"] + s["amplitude"] * np.sin(w * times + s["phase"])
        u = s["amplitude"] * w * np.cos(w * times + s["phase"])
        np.testing.assert_allclose([f[name] for f in motion["q"]], q, rtol=0, atol=1e-15)
        np.testing.assert_allclose([f[name] for f in motion["u"]], u, rtol=0, atol=1e-14)
        assert lo <= q.min() and q.max() <= hi
    assert set(motion["sinusoids"]) == set(data["free_coordinates"])


# ------------------------------------------------------------ the derived shoulder model


def _by_name(root: ET.Element, tag: str) -> dict[str, ET.Element]:
    return {e.get("name"): e for e in root.iter(tag)}


def _same(a: ET.Element, b: ET.Element, skip: set[str] = frozenset()) -> bool:
    """Whether two elements are equal (tag, attributes, stripped text, children in order),
    ignoring children whose tag is in ``skip``."""
    if a.tag != b.tag or a.attrib != b.attrib or (a.text or "").strip() != (b.text or "").strip():
        return False
    ca = [c for c in a if c.tag not in skip]
    cb = [c for c in b if c.tag not in skip]
    return len(ca) == len(cb) and all(_same(x, y, skip) for x, y in zip(ca, cb))


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split()]


def _inertia(values) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = values
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _physical(values) -> bool:
    """Principal moments >= 0 and each at most the sum of the other two."""
    lam = np.linalg.eigvalsh(_inertia(values))
    return lam.min() >= 0.0 and 2.0 * lam.max() <= lam.sum()


def _euler_xyz(a: float, b: float, c: float) -> np.ndarray:
    """Body-fixed x-y-z rotation (OpenSim's PhysicalOffsetFrame orientation)."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def test_derived_model_provenance():
    prov = _data(DERIVED)["provenance"]
    src = prov["derived_from"]
    assert src["file"] == MODELS[SOURCE]
    assert src["sha256"] == _data(SOURCE)["provenance"]["model_sha256"]
    assert src["sha256"] == hashlib.sha256((FIXTURES / src["file"]).read_bytes()).hexdigest()
    assert prov["model_sha256"] != src["sha256"]
    assert prov["locked_by_this_script"] == []  # the locks are in the file
    check = _data(DERIVED)["checks"]["derived_vs_source"]
    assert check["source_model_sha256"] == src["sha256"]
    assert check["tolerance"] == DERIVED_TOL
    for key in ("length_max_abs_diff", "moment_arm_max_abs_diff", "motion_length_max_abs_diff",
                "speed_max_abs_diff", "body_transforms_default_max_abs_diff"):
        assert 0.0 <= check[key] < DERIVED_TOL, key
    assert check["wrapped_identical"] is True


def test_derived_model_keeps_every_muscle_path_body_and_wrap_object():
    src, der = _xml(MODELS[SOURCE]), _xml(MODELS[DERIVED])
    edits = _data(DERIVED)["provenance"]["derived_from"]
    tendons = edits["tendon_slack_length_replaced"]
    m_src = {e.get("name"): e for e in src.iter() if e.tag.endswith("Muscle") and e.get("name")}
    m_der = {e.get("name"): e for e in der.iter() if e.tag.endswith("Muscle") and e.get("name")}
    assert list(m_src) == list(m_der) and len(m_der) == 33
    for name, e in m_src.items():
        assert _same(e.find("GeometryPath"), m_der[name].find("GeometryPath")), name
        assert _same(e, m_der[name], skip={"tendon_slack_length"}), name
        old = float(e.findtext("tendon_slack_length"))
        new = float(m_der[name].findtext("tendon_slack_length"))
        assert new > 0.0
        if name in tendons:
            assert (old, new) == (tendons[name]["old"], tendons[name]["new"]) and old <= 0.0
        else:
            assert new == old
    assert set(tendons) == {n for n, e in m_src.items()
                            if float(e.findtext("tendon_slack_length")) <= 0.0}
    b_src, b_der = _by_name(src, "Body"), _by_name(der, "Body")
    assert list(b_src) == list(b_der)
    replaced = edits["inertia_replaced"]
    assert set(replaced) == {n for n, e in b_src.items()
                             if not _physical(_floats(e.findtext("inertia")))}
    for name, e in b_src.items():
        assert _same(e, b_der[name], skip={"inertia"}), name  # wrap objects, mass, COM
        old, new = _floats(e.findtext("inertia")), _floats(b_der[name].findtext("inertia"))
        assert _physical(new), name
        if name in replaced:
            assert (old, new) == (replaced[name]["old"], replaced[name]["new"])
            # same principal axes: the new inertia commutes with the old one
            io, inew = _inertia(old), _inertia(new)
            np.testing.assert_allclose(io @ inew, inew @ io, rtol=0, atol=1e-20)
            # the largest principal moment is kept
            assert np.linalg.eigvalsh(inew).max() == pytest.approx(
                np.linalg.eigvalsh(io).max(), rel=1e-12)
        else:
            assert new == old, name


def test_derived_model_joints_coordinates_and_constraints():
    src, der = _xml(MODELS[SOURCE]), _xml(MODELS[DERIVED])
    j_src = {e.get("name"): e for e in src.find(".//JointSet/objects")}
    j_der = {e.get("name"): e for e in der.find(".//JointSet/objects")}
    assert list(j_src) == list(j_der)
    assert j_src["scapulothoracic"].tag == "ScapulothoracicJoint"
    assert j_der["scapulothoracic"].tag == "WeldJoint"
    for name in j_src:
        if name != "scapulothoracic":
            assert _same(j_src[name], j_der[name], skip={"locked"}), name
    c_src, c_der = _xml_coordinates(src), _xml_coordinates(der)
    removed = [c.get("name") for c in j_src["scapulothoracic"].iter("Coordinate")]
    assert removed == _data(DERIVED)["provenance"]["derived_from"]["removed_coordinates"]
    assert list(c_der) == [n for n in c_src if n not in removed]
    for name, e in c_der.items():
        assert (e.findtext("locked").strip() == "true") == (name not in GLENOHUMERAL), name
        assert e.findtext("default_value") == c_src[name].findtext("default_value")
    assert [e.tag for e in src.find(".//ConstraintSet/objects")] == ["PointConstraint"]
    assert len(der.find(".//ConstraintSet/objects")) == 0
    assert _data(DERIVED)["constraints"] == []
    assert _data(DERIVED)["free_coordinates"] == GLENOHUMERAL


def test_derived_weld_holds_the_scapula_where_the_source_default_pose_has_it():
    """The weld's frames, composed in numpy, give the scapula pose in the thorax that the
    source model's fixture records at its default state (OpenSim, whole model), and the
    derived model's default body poses (OpenSim) equal the source's."""
    weld = _xml(MODELS[DERIVED]).find(".//WeldJoint[@name='scapulothoracic']")
    frames = {f.get("name"): f for f in weld.iter("PhysicalOffsetFrame")}
    parent = frames[weld.findtext("socket_parent_frame").strip()]
    child = frames[weld.findtext("socket_child_frame").strip()]
    assert parent.findtext("socket_parent").strip() == "/bodyset/thorax"
    assert child.findtext("socket_parent").strip() == "/bodyset/scapula"

    def offset(frame) -> np.ndarray:
        X = np.eye(4)
        X[:3, :3] = _euler_xyz(*_floats(frame.findtext("orientation")))
        X[:3, 3] = _floats(frame.findtext("translation"))
        return X

    X_ts = offset(parent) @ np.linalg.inv(offset(child))  # weld: parent frame = child frame
    source = np.array(_data(SOURCE)["body_transforms_default"]["thorax"])
    X_gs = np.array(_data(SOURCE)["body_transforms_default"]["scapula"])
    np.testing.assert_allclose(np.linalg.inv(source) @ X_gs, X_ts, rtol=0, atol=1e-14)
    derived = _data(DERIVED)["body_transforms_default"]
    for body, X in _data(SOURCE)["body_transforms_default"].items():
        np.testing.assert_allclose(derived[body], X, rtol=0, atol=DERIVED_TOL, err_msg=body)
