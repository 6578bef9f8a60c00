"""Reference lengths and tangent points of OpenSim's WrapTorus.

Development script: it needs the ``opensim`` package, which the package and its
default tests do not. For each radius set (``inner_radius``: the tube's radius,
``outer_radius``: the radius of the tube's central circle), each quadrant
(``all``, ``+x``, ``-x``, ``+y``, ``-y``, ``+z``, ``-z``) and each motion it
builds, in code, a model: ground, one body ``b`` on one joint, a ``WrapTorus``
fixed to ground (``translation`` and ``xyz_body_rotation`` below: the torus'
axis is close to ground z) and a ``PathActuator`` whose path has two points and
wraps over the torus. Motions:

* ``through_x``: P fixed on ground below the hole, S on ``b`` on a
  ``SliderJoint`` along ground x, above the torus: the segment passes through
  the middle of the hole (no wrap), over the tube's inner side (wrap) and
  outside the torus;
* ``orbit_x``: P as above, S on ``b`` on a ``PinJoint`` about ground x (the pin
  frames rotated +90 deg about y): S goes round the tube, over the top, past the
  rim, below and back;
* ``sweep_y``: P and S both on ``b`` on a ``SliderJoint`` along ground y (the
  slider frames rotated +90 deg about z): the segment, crossing the torus' plane
  steeply, sweeps across the hole and the tube;
* ``inside_y``: P as above, S on ``b`` on the slider along y, in the torus'
  plane: S passes through the tube (``insideRadius`` of the cylinder) and the
  hole.

``random``: for each radius set and quadrant, P and S on two bodies on
``FreeJoint``s (the points at the bodies' origins, placed by the joints'
translations): segments drawn uniformly in the box ``random_box`` around the
torus (seeded), of which the script keeps ``random_per_kind`` of each of three
kinds, classified by ``srs_drake``'s ``wrap_torus`` (the reference values are
OpenSim's; the classification only picks the inputs): wrapping where the
closest-point iteration OpenSim keeps stopped on its ``ftol`` test away from a
root of its residual (where the result depends on every detail of the
iteration), wrapping where it converged, not wrapping.

Radius set 0 is also run with a second wrap object on the path (``path_wraps``
2: a small sphere far away that the path never touches), for the cylinder's
tangency iteration that a path with one wrap object skips.

For ``n_poses`` coordinate values evenly spaced over the motion's range, plus
the two ends of a bracket (``edge_bisections`` bisections) around each change
between wrapping and not wrapping (the edge poses), it records
``GeometryPath::getLength`` and, when the current path has the two wrap points,
their locations in ground (the tangent points Q, T) and the ``PathWrapPoint``
wrap length. A body point ``b_point`` is at ``Rx(q) b_point`` (pin_x) or
``b_point + q * axis`` (sliders) in ground; a point of the wrap object's frame
``x_w`` is at ``translation + R x_w`` with ``R`` the body-fixed XYZ rotation of
``xyz_body_rotation``.

Writes ``tests/fixtures/opensim_wrap_torus.json`` (one pose per line); takes
a few seconds. Run from the repository root::

    /tmp/osimvenv/bin/python tests/reference/make_opensim_wrap_torus_reference.py
"""

from __future__ import annotations

import json
import math
import os
import platform
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "tests" / "fixtures" / "opensim_wrap_torus.json"
SCRIPT = "tests/reference/make_opensim_wrap_torus_reference.py"

QUADRANTS = ["all", "+x", "-x", "+y", "-y", "+z", "-z"]
N_POSES = 41
EDGE_BISECTIONS = 20  # each wrap/no-wrap change on the grid is bracketed to ~1e-6 of the q range
WRAP_TRANSLATION = [0.004, -0.006, 0.003]
WRAP_ROTATION = [0.05, -0.04, 0.1]  # xyz_body_rotation, rad
RADII = [
    {"inner_radius": 0.02, "outer_radius": 0.05},
    {"inner_radius": 0.01, "outer_radius": 0.08},
    {"inner_radius": 0.03, "outer_radius": 0.04},
]
FAR_SPHERE_TRANSLATION = [5.0, 5.0, 5.0]  # second wrap object of the path_wraps=2 cases
RANDOM_BOX = [-0.15, 0.15]  # ground coordinates of the random segments' end points
RANDOM_CANDIDATES = 3000
RANDOM_PER_KIND = 10
RANDOM_SEED = 20260

MOTIONS = {
    # joint, q range, P (frame, point), S (frame, point)
    "through_x": {
        "joint": "slider_x",
        "q": [-0.25, 0.25],
        "P": ["ground", [0.004, 0.01, -0.12]],
        "S": ["b", [0.0, 0.006, 0.12]],
    },
    "orbit_x": {
        "joint": "pin_x",
        "q": [-3.0, 3.0],
        "P": ["ground", [0.004, 0.01, -0.12]],
        "S": ["b", [0.006, 0.0, 0.12]],
    },
    "sweep_y": {
        "joint": "slider_y",
        "q": [-0.15, 0.15],
        "P": ["b", [0.015, 0.0, -0.1]],
        "S": ["b", [0.02, 0.004, 0.1]],
    },
    "inside_y": {
        "joint": "slider_y",
        "q": [-0.14, 0.14],
        "P": ["ground", [0.004, 0.01, -0.12]],
        "S": ["b", [0.003, 0.0, 0.001]],
    },
}


def build(radii: dict, quadrant: str, motion: dict, path_wraps: int = 1):
    model = osim.Model()
    model.setName("wrap_torus_case")
    model.set_gravity(osim.Vec3(0, 0, 0))
    ground = model.getGround()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.01, 0.01, 0.01))
    model.addBody(body)
    kind = motion["joint"]
    zero = osim.Vec3(0)
    if kind == "slider_x":
        joint = osim.SliderJoint("j", ground, zero, zero, body, zero, zero)
    elif kind == "slider_y":
        # the slider translates along its frames' x axis: rotate both frames so x -> ground y
        rot = osim.Vec3(0, 0, math.pi / 2)
        joint = osim.SliderJoint("j", ground, zero, rot, body, zero, rot)
    elif kind == "pin_x":
        # the pin turns about its frames' z axis: rotate both frames so z -> ground x
        rot = osim.Vec3(0, math.pi / 2, 0)
        joint = osim.PinJoint("j", ground, zero, rot, body, zero, rot)
    else:
        raise ValueError(kind)
    model.addJoint(joint)
    coord = joint.upd_coordinates(0)
    coord.setName("q")
    coord.setRangeMin(-10.0)
    coord.setRangeMax(10.0)

    wrap = osim.WrapTorus()
    wrap.set_inner_radius(radii["inner_radius"])
    wrap.set_outer_radius(radii["outer_radius"])
    wrap.setName("torus")
    wrap.set_translation(osim.Vec3(*WRAP_TRANSLATION))
    wrap.set_xyz_body_rotation(osim.Vec3(*WRAP_ROTATION))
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
    act.updGeometryPath().updWrapSet().get(0).setName("pathwrap_0")  # unique names
    if path_wraps == 2:
        far = osim.WrapSphere()
        far.setName("far_sphere")
        far.set_radius(0.01)
        far.set_translation(osim.Vec3(*FAR_SPHERE_TRANSLATION))
        far.setFrame(ground)
        ground.addWrapObject(far)
        act.updGeometryPath().addPathWrap(far)
    model.addForce(act)
    model.finalizeConnections()
    return model


def build_random(radii: dict, quadrant: str):
    """P and S at the origins of two bodies on free joints; the torus as in ``build``."""
    model = osim.Model()
    model.setName("wrap_torus_random")
    model.set_gravity(osim.Vec3(0, 0, 0))
    ground = model.getGround()
    zero = osim.Vec3(0)
    bodies = []
    for name in ("bP", "bS"):
        body = osim.Body(name, 1.0, zero, osim.Inertia(0.01, 0.01, 0.01))
        model.addBody(body)
        joint = osim.FreeJoint("j" + name, ground, zero, zero, body, zero, zero)
        model.addJoint(joint)
        for i in range(6):
            coord = joint.upd_coordinates(i)
            coord.setName(f"{name}_{i}")
            coord.setRangeMin(-10.0)
            coord.setRangeMax(10.0)
        bodies.append(body)
    wrap = osim.WrapTorus()
    wrap.set_inner_radius(radii["inner_radius"])
    wrap.set_outer_radius(radii["outer_radius"])
    wrap.setName("torus")
    wrap.set_translation(osim.Vec3(*WRAP_TRANSLATION))
    wrap.set_xyz_body_rotation(osim.Vec3(*WRAP_ROTATION))
    wrap.set_quadrant(quadrant)
    wrap.setFrame(ground)
    ground.addWrapObject(wrap)
    act = osim.PathActuator()
    act.setName("m")
    for label, body in zip(("P", "S"), bodies):
        act.addNewPathPoint(label, body, zero)
    act.updGeometryPath().addPathWrap(wrap)
    act.updGeometryPath().updWrapSet().get(0).setName("pathwrap_0")
    model.addForce(act)
    model.finalizeConnections()
    return model


def _rotation(axis: int, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = -s, s
    return m


def random_segments(radius_set: int, quadrant: str):
    """Candidate segments in ground and the kept ones, by kind (see the module docstring)."""
    from srs_drake.musculoskeletal.wrap_torus import closest_circle_point, wrap_torus

    seed = RANDOM_SEED + 100 * radius_set + QUADRANTS.index(quadrant)
    rng = np.random.default_rng(seed)
    lo, hi = RANDOM_BOX
    P = rng.uniform(lo, hi, (RANDOM_CANDIDATES, 3))
    S = rng.uniform(lo, hi, (RANDOM_CANDIDATES, 3))
    a, b, c = WRAP_ROTATION
    rot = _rotation(0, a) @ _rotation(1, b) @ _rotation(2, c)
    t = np.asarray(WRAP_TRANSLATION)
    Pw, Sw = (P - t) @ rot, (S - t) @ rot
    radii = RADII[radius_set]
    res = wrap_torus(Pw, Sw, radii["inner_radius"], radii["outer_radius"], quadrant)
    _, _, _, _, info1, info2, which = closest_circle_point(
        Pw, Sw, radii["outer_radius"], quadrant
    )
    stalled = np.where(which == 0, info1, info2) != 2
    kinds = {
        "stalled": np.nonzero(res.wraps & stalled)[0],
        "converged": np.nonzero(res.wraps & ~stalled)[0],
        "straight": np.nonzero(~res.wraps)[0],
    }
    keep = sorted(int(i) for idx in kinds.values() for i in idx[:RANDOM_PER_KIND])
    kind_of = {int(i): k for k, idx in kinds.items() for i in idx[:RANDOM_PER_KIND]}
    return P, S, keep, kind_of


def run_random_case(radius_set: int, quadrant: str) -> dict:
    model = build_random(RADII[radius_set], quadrant)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    path = osim.PathActuator.safeDownCast(model.getForceSet().get("m")).getGeometryPath()
    P, S, keep, kind_of = random_segments(radius_set, quadrant)
    poses = []
    for i in keep:
        for name, point in (("bP", P[i]), ("bS", S[i])):
            for k in range(3):
                coords.get(f"{name}_{k}").setValue(state, 0.0, False)
                coords.get(f"{name}_{k + 3}").setValue(state, float(point[k]), False)
        model.assemble(state)
        model.realizePosition(state)
        length = path.getLength(state)
        current = path.getCurrentPath(state)
        pose = {
            "P": P[i].tolist(),
            "S": S[i].tolist(),
            "kind": kind_of[i],
            "length": length,
            "wrapped": current.getSize() == 4,
        }
        for label, k in (("P", 0), ("S", current.getSize() - 1)):
            loc = current.get(k).getLocationInGround(state)
            got = [loc.get(j) for j in range(3)]
            assert np.allclose(got, pose[label], atol=1e-15, rtol=0), (label, got, pose[label])
        if current.getSize() == 4:
            for name, k in (("Q", 1), ("T", 2)):
                loc = current.get(k).getLocationInGround(state)
                pose[name] = [loc.get(j) for j in range(3)]
            pose["wrap_length"] = osim.PathWrapPoint.safeDownCast(current.get(2)).getWrapLength(
                state
            )
        poses.append(pose)
    return {
        "radius_set": radius_set,
        "quadrant": quadrant,
        "motion": "random",
        "path_wraps": 1,
        "n_wrapped": sum(p["wrapped"] for p in poses),
        "poses": poses,
    }


def body_point_in_ground(kind: str, q: float, p) -> np.ndarray:
    p = np.asarray(p, float)
    if kind == "pin_x":
        c, s = math.cos(q), math.sin(q)
        return np.array([p[0], c * p[1] - s * p[2], s * p[1] + c * p[2]])
    if kind == "slider_x":
        return p + np.array([q, 0.0, 0.0])
    return p + np.array([0.0, q, 0.0])


def run_case(radius_set: int, quadrant: str, motion_name: str, path_wraps: int = 1) -> dict:
    motion = MOTIONS[motion_name]
    model = build(RADII[radius_set], quadrant, motion, path_wraps)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("q")
    path = osim.PathActuator.safeDownCast(model.getForceSet().get("m")).getGeometryPath()

    def wraps_at(q):
        coord.setValue(state, float(q))
        model.realizePosition(state)
        path.getLength(state)
        return path.getCurrentPath(state).getSize() == 4

    grid = np.linspace(motion["q"][0], motion["q"][1], N_POSES)
    flags = [wraps_at(q) for q in grid]
    edges = []
    for lo, hi, flo, fhi in zip(grid[:-1], grid[1:], flags[:-1], flags[1:]):
        if flo == fhi:
            continue
        for _ in range(EDGE_BISECTIONS):  # bracket the pose where the wrap starts or ends
            mid = 0.5 * (lo + hi)
            if wraps_at(mid) == flo:
                lo = mid
            else:
                hi = mid
        edges += [lo, hi]
    qs = sorted([float(q) for q in grid] + edges)
    poses = []
    for q in qs:
        coord.setValue(state, float(q))
        model.realizePosition(state)
        length = path.getLength(state)
        current = path.getCurrentPath(state)
        pose = {"q": float(q), "length": length, "wrapped": current.getSize() == 4}
        ground_points = []
        for k in (0, current.getSize() - 1):
            loc = current.get(k).getLocationInGround(state)
            ground_points.append([loc.get(i) for i in range(3)])
        for label, got in zip(("P", "S"), ground_points):  # the geometry the test uses
            frame, point = motion[label]
            want = (
                np.asarray(point, float)
                if frame == "ground"
                else body_point_in_ground(motion["joint"], q, point)
            )
            assert np.allclose(got, want, atol=1e-14), (label, got, want)
        if current.getSize() == 4:
            for name, k in (("Q", 1), ("T", 2)):
                loc = current.get(k).getLocationInGround(state)
                pose[name] = [loc.get(i) for i in range(3)]
            pose["wrap_length"] = osim.PathWrapPoint.safeDownCast(current.get(2)).getWrapLength(
                state
            )
        poses.append(pose)
    return {
        "radius_set": radius_set,
        "quadrant": quadrant,
        "motion": motion_name,
        "path_wraps": path_wraps,
        "n_wrapped": sum(p["wrapped"] for p in poses),
        "poses": poses,
    }


def dumps(doc: dict) -> str:
    """JSON with the settings indented and one pose per line (a small, diffable file)."""
    head = {k: v for k, v in doc.items() if k != "cases"}
    text = json.dumps(head, indent=1)[:-2] + ',\n "cases": [\n'
    cases = []
    for case in doc["cases"]:
        meta = {k: v for k, v in case.items() if k != "poses"}
        lines = ",\n".join("   " + json.dumps(p) for p in case["poses"])
        cases.append("  " + json.dumps(meta)[:-1] + ', "poses": [\n' + lines + "\n  ]}")
    return text + ",\n".join(cases) + "\n ]\n}\n"


def main() -> None:
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    cases = []
    for radius_set in range(len(RADII)):
        for quadrant in QUADRANTS:
            for motion_name in MOTIONS:
                cases.append(run_case(radius_set, quadrant, motion_name))
    for quadrant in QUADRANTS:
        for motion_name in MOTIONS:
            cases.append(run_case(0, quadrant, motion_name, path_wraps=2))
    for radius_set in range(len(RADII)):
        for quadrant in QUADRANTS:
            cases.append(run_random_case(radius_set, quadrant))
    doc = {
        "opensim_version": osim.GetVersionAndDate(),
        "script": SCRIPT,
        "python": platform.python_version(),
        "settings": {
            "n_poses": N_POSES,
            "edge_bisections": EDGE_BISECTIONS,
            "quadrants": QUADRANTS,
            "radii": RADII,
            "wrap_translation": WRAP_TRANSLATION,
            "wrap_xyz_body_rotation": WRAP_ROTATION,
            "wrap_rotation_convention": (
                "body-fixed XYZ: R = Rx(a) Ry(b) Rz(c); x_ground = translation + R x_wrap"
            ),
            "far_sphere": {"radius": 0.01, "translation": FAR_SPHERE_TRANSLATION},
            "random": {
                "box": RANDOM_BOX,
                "candidates": RANDOM_CANDIDATES,
                "per_kind": RANDOM_PER_KIND,
                "seed": RANDOM_SEED,
                "joints": "two FreeJoints; P and S at the bodies' origins, in ground",
            },
            "motions": MOTIONS,
            "joints": {
                "slider_x": "body point in ground = p + (q, 0, 0)",
                "slider_y": "body point in ground = p + (0, q, 0)",
                "pin_x": "body point in ground = Rx(q) p",
            },
        },
        "cases": cases,
    }
    text = dumps(doc)
    assert json.loads(text) == json.loads(json.dumps(doc))
    fd, tmp = tempfile.mkstemp(dir=OUT.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, OUT)  # atomically; a second run writes the same bytes
    for c in cases:
        label = f"set {c['radius_set']} {c['quadrant']:4s} {c['motion']:10s} {c['path_wraps']}"
        print(f"{label} wrapped {c['n_wrapped']}/{len(c['poses'])}")
    print(f"{OUT.relative_to(REPO)}: {len(text)} bytes")


if __name__ == "__main__":
    main()
