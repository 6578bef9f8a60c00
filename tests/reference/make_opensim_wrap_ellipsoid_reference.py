"""Reference lengths and tangent points of OpenSim's WrapEllipsoid.

Development script: it needs the ``opensim`` package, which the package and its
default tests do not. For each ellipsoid below (arm26's two, ``TRIlonghh`` and
``BIClonghh``, with the dimensions, ``translation``, ``xyz_body_rotation`` and
quadrant of ``arm26.osim``, read from the file, and a general one turned so
that segments along ground axes are oblique in its frame), each ``PathWrap``
method (``hybrid``: every quadrant; ``midpoint``, ``axial``: a few) and each
motion, it builds in code a model:
ground, one body ``b`` on one joint, the ellipsoid fixed to ground, and a
``PathActuator`` whose path has two points and wraps over it. Motions (point
coordinates and slider ranges in units of ``scale``, the ellipsoid's mean
semi-axis):

* ``orbit``: P fixed on ground, S on ``b``, a ``PinJoint`` about ground z at
  the origin: S swings around the ellipsoid;
* ``through``: P fixed on ground, S on ``b`` on a ``SliderJoint`` along ground x:
  S crosses the ellipsoid (``insideRadius`` poses) and passes it;
* ``axial``: P and S both on ``b``, a ``SliderJoint`` along ground z (slider
  frames rotated -90 deg about y): the segment slides past the ellipsoid.

For ``n_poses`` coordinate values evenly spaced over the motion's range
(``dense_poses`` for arm26's own two configurations: hybrid, the model's
quadrant), plus
the two ends of a bracket (``edge_bisections`` bisections) around each change
between wrapping and not wrapping (the edge poses), it records
``GeometryPath::getLength``, ``GeometryPath::computeMomentArm`` about the
motion's coordinate (the script checks that ``getLengtheningSpeed`` at unit
coordinate speed is its negative; OpenSim's ``MomentArmSolver``, once it has
given NaN, gives NaN at every later pose, so a NaN pose is recomputed with a
fresh model, which the following poses then use) and, when the current path
has the two wrap points,
their locations in ground (the tangent points Q, T), the ``PathWrapPoint`` wrap
length and the number of surface points of its wrap path. A body point
``b_point`` is at ``Rz(q) b_point`` (orbit) or ``q * axis + b_point`` (sliders)
in ground; a point ``x_w`` of the ellipsoid's frame is at ``translation + R x_w``
with ``R`` the body-fixed XYZ rotation of ``xyz_body_rotation``.

Poses are stored column-wise (one list per quantity, ``null`` where the path
does not wrap) to keep the file small. Then single poses (``points``) at the
edges of OpenSim's algorithm: segments on coordinate planes (its 2-d
closest-point cases), through the centre, from a point on the surface, a
wrap of more than 499 polyline segments, and poses where OpenSim's length is
NaN (written as ``NaN``, which Python's ``json`` reads). Writes
``tests/fixtures/opensim_wrap_ellipsoid.json``; takes a few seconds. Run from
the repository root::

    /tmp/osimvenv/bin/python tests/reference/make_opensim_wrap_ellipsoid_reference.py
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "tests" / "fixtures" / "opensim_wrap_ellipsoid.json"
SCRIPT = "tests/reference/make_opensim_wrap_ellipsoid_reference.py"
# arm26.osim (CC BY 3.0, OpenSim's distributed model): the copy committed beside the wrapped-path
# fixtures, else the shared one; the fixture records which and its sha256
ARM26_CANDIDATES = [
    "tests/fixtures/opensim_wrapped_paths/arm26.osim",
    "../shared/models/arm26.osim",
]
ARM26_REL = next(p for p in ARM26_CANDIDATES if (REPO / p).is_file())
ARM26 = (REPO / ARM26_REL).resolve()

N_POSES = 61
# arm26's own configurations (hybrid, the model's quadrant) get a finer grid: their length's
# jumps (far side, quadrant mirror) and NaN poses are then in the fixture
DENSE_POSES = 401
EDGE_BISECTIONS = 20
ALL_QUADRANTS = ["all", "+x", "-x", "+y", "-y", "+z", "-z"]
FEW_QUADRANTS = ["all", "-y", "+z"]  # midpoint and axial
METHODS = ["hybrid", "midpoint", "axial"]
GENERAL = {
    "dimensions": [0.06, 0.035, 0.045],
    "translation": [0.01, -0.02, 0.015],
    "xyz_body_rotation": [0.6, -0.5, 0.7],
}

# Single poses at the edges of OpenSim's algorithm: an ellipsoid at the ground origin, not
# turned, and both path points fixed on ground. (dimensions, P, S, [(quadrant, method), ...])
_EVERY = [(q, m) for m in METHODS for q in ("all", "+y", "-y", "+z", "-z")]
POINTS = {
    # a segment in the plane y = 0, parallel to x: the 2-d closest-point special cases
    "plane_parallel": ([0.035, 0.02, 0.02], [-0.1, 0.0, 0.015], [0.1, 0.0, 0.015], _EVERY),
    # the same in the planes z = 0 and y = 0, where the axial point is the closed form off
    # the rim of the cross-section's ellipse
    "plane_z0_inner": ([0.06, 0.045, 0.03], [-0.15, 0.01, 0.0], [0.15, 0.008, 0.0], _EVERY),
    "plane_y0_inner": ([0.06, 0.03, 0.045], [-0.15, 0.0, 0.01], [0.15, 0.0, 0.008], _EVERY),
    # through the centre along x: the point where it crosses x = 0 is on the other two axes
    "through_centre": ([0.035, 0.02, 0.02], [-0.1, 0.0, 0.0], [0.1, 0.0, 0.0], _EVERY),
    # oblique in the plane y = 0: every fan point is on a coordinate plane
    "plane_oblique": ([0.035, 0.02, 0.02], [-0.08, 0.0, 0.07], [0.07, 0.0, -0.06], _EVERY),
    # P on the surface to 2e-5 (|e_P| < 1e-4: P is its own tangent point)
    "on_surface": (
        [0.035, 0.02, 0.02], [-0.0350007, 0.0001, 0.0], [0.08, -0.01, 0.0105], _EVERY
    ),
    # a long wrap: more than 499 polyline segments of 1 mm (OpenSim's cap)
    "long_wrap": ([0.9, 0.7, 0.6], [-2.5, 0.2, 0.5], [2.4, -0.3, -0.45], _EVERY),
    # arm26's TRIlonghh, poses of the orbit motion (in the ellipsoid's frame, rounded) where
    # some of the polyline's rays from a0 miss the surface: OpenSim's length is NaN
    "rays_miss_hybrid": (
        [0.035, 0.02, 0.02], [0.05143, 0.05419, 0.04252], [-0.01938, -0.0831, -0.03241],
        [("-x", "hybrid"), ("-z", "hybrid"), ("all", "hybrid"), ("z", "hybrid")],
    ),
    "rays_miss_midpoint": (
        [0.035, 0.02, 0.02], [0.05143, 0.05419, 0.04252], [-0.07171, -0.02132, -0.06213],
        [("z", "midpoint"), ("all", "midpoint"), ("z", "hybrid")],
    ),
}

# joint, q range (the sliders' / scale), P (frame, point / scale), S (frame, point / scale)
MOTIONS = {
    "orbit": {
        "joint": "pin_z",
        "q": [-3.0, 3.0],
        "P": ["ground", [-3.5, 0.7, 0.9]],
        "S": ["b", [3.5, 0.0, -0.7]],
    },
    "through": {
        "joint": "slider_x",
        "q": [-7.0, 7.0],
        "P": ["ground", [-3.5, 0.7, 0.9]],
        "S": ["b", [0.0, 0.25, -0.1]],
    },
    "axial": {
        "joint": "slider_z",
        "q": [-6.0, 6.0],
        "P": ["b", [-3.0, 0.3, 0.0]],
        "S": ["b", [3.0, -0.25, 0.7]],
    },
}


def arm26_ellipsoids() -> dict:
    """The WrapEllipsoids of arm26.osim: name -> dimensions, translation, rotation, quadrant."""
    out = {}
    for el in ET.parse(ARM26).getroot().iter("WrapEllipsoid"):
        out["arm26_" + el.get("name")] = {
            "dimensions": [float(v) for v in el.findtext("dimensions").split()],
            "translation": [float(v) for v in el.findtext("translation").split()],
            "xyz_body_rotation": [float(v) for v in el.findtext("xyz_body_rotation").split()],
            "quadrant": el.findtext("quadrant").strip(),
        }
    return out


def scaled_motion(motion: dict, scale: float) -> dict:
    out = {"joint": motion["joint"]}
    out["q"] = [v * (1.0 if motion["joint"] == "pin_z" else scale) for v in motion["q"]]
    for label in ("P", "S"):
        frame, point = motion[label]
        out[label] = [frame, [v * scale for v in point]]
    return out


def build(ellipsoid: dict, quadrant: str, method: str, motion: dict):
    model = osim.Model()
    model.setName("wrap_ellipsoid_case")
    model.set_gravity(osim.Vec3(0, 0, 0))
    ground = model.getGround()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.01, 0.01, 0.01))
    model.addBody(body)
    kind = motion["joint"]
    if kind == "pin_z":
        joint = osim.PinJoint(
            "j", ground, osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0)
        )
    elif kind == "slider_x":
        joint = osim.SliderJoint(
            "j", ground, osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0)
        )
    elif kind == "slider_z":
        rot = osim.Vec3(0, -math.pi / 2, 0)  # the slider's x axis -> ground z
        joint = osim.SliderJoint("j", ground, osim.Vec3(0), rot, body, osim.Vec3(0), rot)
    else:
        raise ValueError(kind)
    model.addJoint(joint)
    coord = joint.upd_coordinates(0)
    coord.setName("q")
    coord.setRangeMin(-10.0)
    coord.setRangeMax(10.0)

    wrap = osim.WrapEllipsoid()
    wrap.setName("wrap")
    wrap.set_dimensions(osim.Vec3(*ellipsoid["dimensions"]))
    wrap.set_translation(osim.Vec3(*ellipsoid["translation"]))
    wrap.set_xyz_body_rotation(osim.Vec3(*ellipsoid["xyz_body_rotation"]))
    wrap.set_quadrant(quadrant)
    wrap.setFrame(ground)
    ground.addWrapObject(wrap)

    act = osim.PathActuator()
    act.setName("m")
    frames = {"ground": ground, "b": body}
    for label in ("P", "S"):
        frame, point = motion[label]
        act.addNewPathPoint(label, frames[frame], osim.Vec3(*point))
    act.updGeometryPath().addPathWrap(wrap)
    pathwrap = act.updGeometryPath().updWrapSet().get(0)
    pathwrap.setName("pathwrap_0")
    pathwrap.set_method(method)
    model.addForce(act)
    model.finalizeConnections()
    return model


def body_point_in_ground(kind: str, q: float, p) -> np.ndarray:
    p = np.asarray(p, float)
    if kind == "pin_z":
        c, s = math.cos(q), math.sin(q)
        return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]])
    if kind == "slider_x":
        return p + np.array([q, 0.0, 0.0])
    return p + np.array([0.0, 0.0, q])


def fresh(ellipsoid: dict, quadrant: str, method: str, motion: dict):
    """A new model and its state, coordinate and path."""
    model = build(ellipsoid, quadrant, method, motion)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("q")
    path = osim.PathActuator.safeDownCast(model.getForceSet().get("m")).getGeometryPath()
    assert path.getWrapSet().get(0).getMethodName() == method
    return model, state, coord, path


def run_case(name: str, ellipsoid: dict, quadrant: str, method: str, motion_name: str) -> dict:
    motion = ellipsoid["motions"][motion_name]
    model, state, coord, path = fresh(ellipsoid, quadrant, method, motion)

    def wraps_at(q):
        coord.setValue(state, float(q))
        model.realizePosition(state)
        path.getLength(state)
        return path.getCurrentPath(state).getSize() == 4

    dense = name.startswith("arm26_") and method == "hybrid" and quadrant == ellipsoid["quadrant"]
    grid = np.linspace(motion["q"][0], motion["q"][1], DENSE_POSES if dense else N_POSES)
    flags = [wraps_at(q) for q in grid]
    edges = []
    for lo, hi, flo, fhi in zip(grid[:-1], grid[1:], flags[:-1], flags[1:]):
        if flo == fhi:
            continue
        for _ in range(EDGE_BISECTIONS):
            mid = 0.5 * (lo + hi)
            if wraps_at(mid) == flo:
                lo = mid
            else:
                hi = mid
        edges += [lo, hi]
    keys = ("q", "length", "moment_arm", "wrapped", "Q", "T", "wrap_length", "n_wrap_pts")
    cols = {k: [] for k in keys}
    for q in sorted([float(q) for q in grid] + edges):
        coord.setValue(state, float(q))
        coord.setSpeedValue(state, 1.0)
        model.realizeVelocity(state)
        length = path.getLength(state)
        moment_arm = path.computeMomentArm(state, coord)
        if not math.isfinite(moment_arm):
            # once computeMomentArm has given NaN (where a tangent point is a path point, e.g.
            # at the edge of wrapping), its MomentArmSolver gives NaN at every later pose: a
            # fresh model for this pose and the next
            model, state, coord, path = fresh(ellipsoid, quadrant, method, motion)
            coord.setValue(state, float(q))
            coord.setSpeedValue(state, 1.0)
            model.realizeVelocity(state)
            length = path.getLength(state)
            moment_arm = path.computeMomentArm(state, coord)
        # OpenSim's lengthening speed is -moment arm * qdot (both hold the wrap points fixed on
        # the wrap object's frame); checked here, stored once
        speed = path.getLengtheningSpeed(state)
        if math.isfinite(moment_arm):
            assert abs(speed + moment_arm) <= 1e-12, (q, speed, moment_arm)
        current = path.getCurrentPath(state)
        wrapped = current.getSize() == 4
        for label, k in (("P", 0), ("S", current.getSize() - 1)):  # the geometry the test uses
            loc = current.get(k).getLocationInGround(state)
            got = [loc.get(i) for i in range(3)]
            frame, point = motion[label]
            want = (
                np.asarray(point, float)
                if frame == "ground"
                else body_point_in_ground(motion["joint"], q, point)
            )
            assert np.allclose(got, want, atol=1e-14), (label, got, want)
        cols["q"].append(float(q))
        cols["length"].append(length)
        cols["moment_arm"].append(moment_arm)
        cols["wrapped"].append(wrapped)
        if wrapped:
            for label, k in (("Q", 1), ("T", 2)):
                loc = current.get(k).getLocationInGround(state)
                cols[label].append([loc.get(i) for i in range(3)])
            wp = osim.PathWrapPoint.safeDownCast(current.get(2))
            cols["wrap_length"].append(wp.getWrapLength(state))
            cols["n_wrap_pts"].append(wp.getWrapPath(state).getSize())
        else:
            for key in ("Q", "T", "wrap_length", "n_wrap_pts"):
                cols[key].append(None)
    return {
        "ellipsoid": name,
        "quadrant": quadrant,
        "method": method,
        "motion": motion_name,
        "n_grid": len(grid),
        "n_wrapped": sum(cols["wrapped"]),
        "poses": cols,
    }


def run_points(name: str, dims, P, S, settings) -> list[dict]:
    out = []
    motion = {"joint": "pin_z", "P": ["ground", P], "S": ["ground", S]}
    ellipsoid = {"dimensions": dims, "translation": [0, 0, 0], "xyz_body_rotation": [0, 0, 0]}
    for quadrant, method in settings:
        model = build(ellipsoid, quadrant, method, motion)
        state = model.initSystem()
        path = osim.PathActuator.safeDownCast(model.getForceSet().get("m")).getGeometryPath()
        model.realizePosition(state)
        length = path.getLength(state)
        current = path.getCurrentPath(state)
        pose = {"name": name, "quadrant": quadrant, "method": method, "length": length}
        pose["wrapped"] = current.getSize() == 4
        if pose["wrapped"]:
            for label, k in (("Q", 1), ("T", 2)):
                loc = current.get(k).getLocationInGround(state)
                pose[label] = [loc.get(i) for i in range(3)]
            wp = osim.PathWrapPoint.safeDownCast(current.get(2))
            pose["wrap_length"] = wp.getWrapLength(state)
            pose["n_wrap_pts"] = wp.getWrapPath(state).getSize()
        out.append(pose)
    return out


def main() -> None:
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    ellipsoids = arm26_ellipsoids()
    ellipsoids["general"] = dict(GENERAL, quadrant=None)
    for e in ellipsoids.values():
        e["scale"] = float(np.mean(e["dimensions"]))
        e["motions"] = {k: scaled_motion(m, e["scale"]) for k, m in MOTIONS.items()}
    cases = []
    for name, e in ellipsoids.items():
        own = e["quadrant"]
        for method in METHODS:
            quadrants = list(ALL_QUADRANTS if method == "hybrid" else FEW_QUADRANTS)
            if own is not None and own not in quadrants:  # arm26 spells "+z" as "z"
                quadrants = [own if quadrant_key(q) == quadrant_key(own) else q for q in quadrants]
                if own not in quadrants:
                    quadrants.append(own)
            for quadrant in quadrants:
                for motion_name in MOTIONS:
                    cases.append(run_case(name, e, quadrant, method, motion_name))
    points = []
    for name, (dims, P, S, settings) in POINTS.items():
        points += run_points(name, dims, P, S, settings)
    doc = {
        "opensim_version": osim.GetVersionAndDate(),
        "script": SCRIPT,
        "python": platform.python_version(),
        "arm26": {
            "file": ARM26_REL,
            "sha256": hashlib.sha256(ARM26.read_bytes()).hexdigest(),
            "used": "the dimensions, translation, xyz_body_rotation and quadrant of its two "
            "WrapEllipsoids",
            "licence": "CC BY 3.0",
            "attribution": (
                "arm26.osim from opensim-org/opensim-models (Models/Arm26): the OpenSim "
                "Development Team (Reinbolt, J.; Seth, A.; Habib, A.; Hamner, S.), adapted from "
                "a model by Kate Holzbaur; Holzbaur, Murray, Delp, Ann. Biomed. Eng. "
                "33:829-840, 2005"
            ),
        },
        "settings": {
            "n_poses": N_POSES,
            "dense_poses": DENSE_POSES,
            "edge_bisections": EDGE_BISECTIONS,
            "wrap_rotation_convention": (
                "body-fixed XYZ: R = Rx(a) Ry(b) Rz(c); x_ground = translation + R x_wrap"
            ),
            "ellipsoids": ellipsoids,
            "joints": {
                "pin_z": "body point in ground = Rz(q) p",
                "slider_x": "body point in ground = p + (q, 0, 0)",
                "slider_z": "body point in ground = p + (0, 0, q)",
            },
        },
        "cases": cases,
        "points": {
            "cases": {k: {"dimensions": v[0], "P": v[1], "S": v[2]} for k, v in POINTS.items()},
            "frame": "ellipsoid at the ground origin, not turned; P and S fixed on ground",
            "poses": points,
        },
    }
    text = json.dumps(doc, separators=(",", ":")) + "\n"
    fd, tmp = tempfile.mkstemp(dir=OUT.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, OUT)  # atomically; a second run writes the same bytes
    for c in cases:
        label = f"{c['ellipsoid']:18s} {c['method']:8s} {c['quadrant']:4s} {c['motion']:8s}"
        print(f"{label} wrapped {c['n_wrapped']}/{len(c['poses']['q'])}")
    for p in points:
        print(f"{p['name']:15s} {p['method']:8s} {p['quadrant']:4s} wrapped {p['wrapped']} "
              f"{p.get('n_wrap_pts')}")
    print(f"{OUT}: {len(text) / 1e6:.2f} MB")


def quadrant_key(q: str) -> str:
    """'z', '+z', '+Z' -> '+z' (OpenSim's spellings of one quadrant)."""
    q = q.strip().lower()
    return q if q == "all" or q[0] in "+-" else "+" + q


if __name__ == "__main__":
    main()
