"""Reference geometry of spline-rotation knees and coupled patellae, from OpenSim 4.6.

Development script (needs ``pip install opensim``). For the right and left knee of the Moco
walking subject (``subject_walk_scaled.osim``: ``walker_knee_r/l``, whose rotations and
translations are functions of ``knee_angle_r/l``, and ``patellofemoral_r/l``, driven by
``knee_angle_r/l_beta``, which a CoordinateCouplerConstraint ties to the knee angle) and for
leg6dof9musc's knee and patella (``knee_r``, ``tib_pat_r`` of ``knee_angle_pat_r``), it sets
the hip and ankle to a fixed, non-zero pose, sweeps the knee angle over its whole range (17
values) with the coupled coordinate set from its coupler (``scale_factor * f(knee)``, no
assembly), and records, in OpenSim's ground frame: the positions of three points on the tibia
and three on the patella (``findStationLocationInGround``), and the MTU length
(``getLength``) and knee moment arm (``computeMomentArm``) of every muscle that crosses the
knee and has no path wrap (``PathWrapSet`` size 0); in a fourth case, the Moco subject's
right knee extensors (which attach to the patella) with their path wraps removed from the
file (``strip_wraps``), for a path through the coupled patella. Writes
``tests/fixtures/opensim_coupled_joints.json`` for ``tests/test_joint_corrections.py``.

Model files: ``tests/fixtures/opensim_wrapped_paths/`` (sources, licences and attribution in
the README.md there).

Run from the repository root::

    python tests/reference/make_opensim_coupled_joint_reference.py
"""

from __future__ import annotations

import hashlib
import json
import platform
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

TESTS = Path(__file__).resolve().parents[1]
MODELS = TESTS / "fixtures" / "opensim_wrapped_paths"
OUT = TESTS / "fixtures" / "opensim_coupled_joints.json"

TIBIA_POINTS = [[0.0, 0.0, 0.0], [0.02, -0.1, 0.01], [-0.03, -0.3, 0.02]]
PATELLA_POINTS = [[0.0, 0.0, 0.0], [0.01, 0.02, -0.005], [0.03, -0.01, 0.01]]

CASES = {
    "moco_right": {
        "file": "subject_walk_scaled.osim", "side": "r", "knee": "knee_angle_r",
        "coupler": "patellofemoral_knee_angle_r_con",
        "keep_bodies": ["pelvis", "femur_r", "tibia_r", "patella_r", "talus_r", "calcn_r",
                        "toes_r"],
        "pose": {"hip_flexion_r": 0.4, "hip_adduction_r": -0.1, "hip_rotation_r": 0.15,
                 "ankle_angle_r": 0.2},
    },
    "moco_left": {
        "file": "subject_walk_scaled.osim", "side": "l", "knee": "knee_angle_l",
        "coupler": "patellofemoral_knee_angle_l_con",
        "keep_bodies": ["pelvis", "femur_l", "tibia_l", "patella_l", "talus_l", "calcn_l",
                        "toes_l"],
        "pose": {"hip_flexion_l": 0.3, "hip_adduction_l": 0.1, "hip_rotation_l": -0.2,
                 "ankle_angle_l": -0.15},
    },
    "moco_right_unwrapped": {
        "file": "subject_walk_scaled.osim", "side": "r", "knee": "knee_angle_r",
        "coupler": "patellofemoral_knee_angle_r_con",
        "keep_bodies": ["pelvis", "femur_r", "tibia_r", "patella_r", "talus_r", "calcn_r",
                        "toes_r"],
        "pose": {"hip_flexion_r": 0.4, "hip_adduction_r": -0.1, "hip_rotation_r": 0.15,
                 "ankle_angle_r": 0.2},
        # The knee extensors on the patella, their path wraps removed (strip_wraps): a
        # path through the coupled patella, moment arm included.
        "strip_wraps": ["recfem_r", "vasint_r", "vaslat_r", "vasmed_r"],
    },
    "leg6dof9musc": {
        "file": "leg6dof9musc.osim", "side": "r", "knee": "knee_angle_r",
        "coupler": "pat_angle_r",
        "keep_bodies": ["pelvis", "femur_r", "tibia_r", "patella_r", "talus_r", "calcn_r"],
        "pose": {"hip_flexion_r": 0.5, "ankle_angle_r": 0.1},
    },
}


def strip_wraps(text: str, muscles: list[str]) -> str:
    """The .osim text with the PathWrapSet of each named muscle emptied (the same edit as
    ``tests/test_joint_corrections.py``'s)."""
    for name in muscles:
        start = text.index(f'Muscle name="{name}"')
        a = text.index("<PathWrapSet>", start) + len("<PathWrapSet>")
        b = text.index("</PathWrapSet>", a)
        text = text[:a] + "<objects />" + text[b:]
    return text


def _bodies_of(muscle) -> list[str]:
    pps = muscle.getGeometryPath().getPathPointSet()
    return [pps.get(i).getParentFrame().findBaseFrame().getName() for i in range(pps.getSize())]


def reference(key: str, case: dict) -> dict:
    path = MODELS / case["file"]
    if case.get("strip_wraps"):
        with tempfile.TemporaryDirectory() as tmp:
            edited = Path(tmp) / case["file"]
            edited.write_text(strip_wraps(path.read_text(), case["strip_wraps"]))
            model = osim.Model(str(edited))
    else:
        model = osim.Model(str(path))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    coupler = osim.CoordinateCouplerConstraint.safeDownCast(
        model.getConstraintSet().get(case["coupler"]))
    dependent = coupler.getDependentCoordinateName()
    fn = coupler.getFunction()
    scale = osim.PropertyHelper.getValueDouble(coupler.getPropertyByName("scale_factor"))
    knee = coords.get(case["knee"])
    lo, hi = knee.getRangeMin(), knee.getRangeMax()
    side = case["side"]
    beyond = {b for b in case["keep_bodies"] if not b.startswith(("pelvis", "femur"))}
    muscles = []
    for i in range(model.getMuscles().getSize()):
        m = model.getMuscles().get(i)
        bodies = set(_bodies_of(m))
        if not bodies <= set(case["keep_bodies"]) or not m.getName().endswith("_" + side):
            continue
        if not (bodies & beyond and bodies - beyond):
            continue  # does not cross the knee
        if m.getGeometryPath().getWrapSet().getSize() != 0:
            continue
        muscles.append(m.getName())
    tibia = model.getBodySet().get(f"tibia_{side}")
    patella = model.getBodySet().get(f"patella_{side}")
    for name, value in case["pose"].items():
        coords.get(name).setValue(state, value, False)
    poses = []
    for q in np.linspace(lo, hi, 17):
        q = float(q)
        knee.setValue(state, q, False)
        dep = scale * fn.calcValue(osim.Vector(1, q))
        coords.get(dependent).setValue(state, dep, False)
        model.realizePosition(state)
        points = {}
        for body, locs in ((tibia, TIBIA_POINTS), (patella, PATELLA_POINTS)):
            out = []
            for loc in locs:
                p = body.findStationLocationInGround(state, osim.Vec3(*loc))
                out.append([p.get(0), p.get(1), p.get(2)])
            points[body.getName()] = out
        lengths, arms = {}, {}
        for name in muscles:
            m = model.getMuscles().get(name)
            lengths[name] = m.getLength(state)
            arms[name] = m.getGeometryPath().computeMomentArm(state, knee)
            model.realizePosition(state)
        poses.append({"knee": q, "dependent": dep, "points_in_ground": points,
                      "mtu_length": lengths, "knee_moment_arm": arms})
    print(f"{key}: {len(muscles)} muscles ({', '.join(muscles)}), {len(poses)} poses over "
          f"[{lo:.4g}, {hi:.4g}] rad")
    return {
        "file": f"tests/fixtures/opensim_wrapped_paths/{case['file']}",
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "knee": case["knee"], "dependent": dependent, "coupler": case["coupler"],
        "keep_bodies": case["keep_bodies"], "fixed_coordinates": case["pose"],
        "points": {f"tibia_{side}": TIBIA_POINTS, f"patella_{side}": PATELLA_POINTS},
        "muscles": muscles, "poses": poses,
        "strip_wraps": case.get("strip_wraps", []),
    }


def main() -> None:
    out = {
        "source": "tests/reference/make_opensim_coupled_joint_reference.py (OpenSim "
                  f"{osim.GetVersionAndDate()}, Python {platform.python_version()})",
        "frame": "OpenSim ground; all other coordinates at their default values",
        "cases": {key: reference(key, case) for key, case in CASES.items()},
    }
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
