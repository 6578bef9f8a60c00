"""Reference body, joint and muscle-path values of two OpenSim gait models.

Development script: it needs the ``opensim`` package (``pip install opensim``),
which the package and its default tests do not. It loads the read-only models
``gait10dof18musc.osim`` and ``gait2392_millard2012muscle.osim`` with OpenSim
and writes, per model, a JSON fixture under ``tests/fixtures/``:

* ``opensim_paths_gait10dof18musc.json``
* ``opensim_paths_gait2392.json``

Each holds the bodies (mass, mass center, inertia about the mass center in the
body frame), the coordinates (joint, default, range, locked flag, motion type)
and a list of poses of the right leg. For each pose it records the
musculotendon (path) length ``Muscle.getLength`` and the moment arms
``Muscle.computeMomentArm`` of the right-leg muscles, the transforms of the
right-leg bodies in the pelvis frame, and which ConditionalPathPoints are
active. A ``checks`` section records self-checks made by this script: moment
arm against the central difference of the path length, consistency of the
two ways of getting the body transforms, and the composition conventions of
the ``knee_r`` and (gait2392) ``hip_r`` CustomJoints.

The models are never copied into the repository; by default they are read
from ``<repo>/../shared/models/``. Run from the repository root::

    python tests/reference/make_opensim_path_reference.py
    python tests/reference/make_opensim_path_reference.py --models-dir /path/to/models
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import platform
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
DEFAULT_MODELS_DIR = (REPO / ".." / "shared" / "models").resolve()
FIXTURES = REPO / "tests" / "fixtures"
SCRIPT = "tests/reference/make_opensim_path_reference.py"

LEG_BODIES = ["pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r"]
TRUNK_MUSCLES = {"ercspn_r", "intobl_r", "extobl_r"}
UPRIGHT_DEG = 20.0
# Step of the central difference of the path length [rad].
FD_STEP = 1e-6

TRANSFORM_CONVENTION = (
    "X_PB: maps body-frame coordinates to pelvis-frame coordinates, "
    "p_P = R_PB p_B + p_PB; row-major 4x4 [[R_PB, p_PB], [0 0 0 1]], "
    "from Body.findTransformBetween(state, pelvis)"
)
INERTIA_CONVENTION = (
    "about the body's mass center, expressed in the body frame; "
    "inertia_api from Body.getInertia() (moments Ixx Iyy Izz, products Ixy Ixz Iyz); "
    "inertia_raw is the stored <inertia> property (Ixx Iyy Izz Ixy Ixz Iyz)"
)
MOMENT_ARM_CONVENTION = (
    "Muscle.computeMomentArm(state, coordinate); checks.moment_arm_vs_length "
    "compares it with -dL/dq from a central difference of Muscle.getLength"
)


def _grid_10dof() -> list[tuple[str, dict[str, float]]]:
    poses = [("zero", {"hip_flexion_r": 0.0, "knee_angle_r": 0.0, "ankle_angle_r": 0.0})]
    for hip, knee, ankle in itertools.product((-20, 0, 20, 40), (-60, -40, -20, 0), (-15, 0, 15)):
        if hip == knee == ankle == 0:
            continue  # already the first pose
        poses.append(
            (
                f"hip{hip:+d}_knee{knee:+d}_ankle{ankle:+d}",
                {"hip_flexion_r": hip, "knee_angle_r": knee, "ankle_angle_r": ankle},
            )
        )
    return poses


GAIT2392_COORDS = [
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "ankle_angle_r",
]


def _poses_2392() -> list[tuple[str, dict[str, float]]]:
    def pose(flex=0, add=0, rot=0, knee=0, ankle=0):
        return dict(zip(GAIT2392_COORDS, (flex, add, rot, knee, ankle)))

    poses = [("zero", pose())]
    # Single-coordinate excursions. The knee's range ends at +10 deg, which is
    # also where several ConditionalPathPoints switch off and where OpenSim
    # clamps the MovingPathPoints (see _moving_point_clamp_check), so the knee
    # only goes to +5 deg.
    for coord, values in (
        ("hip_flexion_r", (20, -20)),
        ("hip_adduction_r", (20, -20)),
        ("hip_rotation_r", (20, -20)),
        ("knee_angle_r", (-20, 5, -60, -90)),
        ("ankle_angle_r", (20, -20)),
    ):
        for v in values:
            p = pose()
            p[coord] = v
            poses.append((f"{coord}{v:+d}", p))
    # Combined poses. The knee avoids -45 deg (edge of the gastrocnemius
    # ConditionalPathPoints' range) and hip flexion avoids 45 deg (iliacus,
    # psoas), so that no pose sits on a discontinuity of the path.
    for flex, add, rot, knee, ankle in (
        (30, -10, 10, -50, 10),
        (-10, 10, -10, -10, -10),
        (20, 5, -15, -30, 15),
        (40, -5, 5, -90, -15),
        (10, 15, 20, -60, 5),
        (-15, -15, -5, -5, 20),
        (15, 10, 10, -15, -10),
    ):
        poses.append(
            (
                f"combined_f{flex:+d}_a{add:+d}_r{rot:+d}_k{knee:+d}_an{ankle:+d}",
                pose(flex, add, rot, knee, ankle),
            )
        )
    return poses


MODELS = {
    "gait10dof18musc": {
        "file": "gait10dof18musc.osim",
        "out": "opensim_paths_gait10dof18musc.json",
        "moment_arm_coordinates": ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"],
        "poses": _grid_10dof(),
    },
    "gait2392": {
        "file": "gait2392_millard2012muscle.osim",
        "out": "opensim_paths_gait2392.json",
        "moment_arm_coordinates": GAIT2392_COORDS,
        "poses": _poses_2392(),
    },
}


# --------------------------------------------------------------------- helpers


def _vec3(v) -> list[float]:
    return [float(v.get(i)) for i in range(3)]


def _transform(X) -> np.ndarray:
    R, p = X.R(), X.p()
    T = np.eye(4)
    for i in range(3):
        for j in range(3):
            T[i, j] = R.get(i, j)
        T[i, 3] = p.get(i)
    return T


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


MOTION = {1: "rotational", 2: "translational", 3: "coupled"}


def _right_leg_muscles(model: osim.Model) -> list[str]:
    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    return [n for n in names if n.endswith("_r") and n not in TRUNK_MUSCLES]


def _path_points(muscle: osim.Muscle):
    pps = muscle.getGeometryPath().getPathPointSet()
    return [pps.get(i) for i in range(pps.getSize())]


# ---------------------------------------------------------------- model parts


def _bodies(model: osim.Model) -> list[dict]:
    out = []
    bodies = model.getBodySet()
    for i in range(bodies.getSize()):
        b = bodies.get(i)
        inertia = b.getInertia()
        moments, products = inertia.getMoments(), inertia.getProducts()
        raw = b.get_inertia()
        out.append(
            {
                "name": b.getName(),
                "mass": float(b.getMass()),
                "mass_center": _vec3(b.getMassCenter()),
                "inertia_api": _vec3(moments) + _vec3(products),
                "inertia_raw": [float(raw.get(k)) for k in range(6)],
            }
        )
    return out


def _coordinates(model: osim.Model) -> list[dict]:
    out = []
    coords = model.getCoordinateSet()
    for i in range(coords.getSize()):
        c = coords.get(i)
        out.append(
            {
                "name": c.getName(),
                "joint": c.getJoint().getName(),
                "default_value": float(c.getDefaultValue()),
                "range": [float(c.getRangeMin()), float(c.getRangeMax())],
                "locked": bool(c.getDefaultLocked()),
                "clamped": bool(c.getDefaultClamped()),
                "motion_type": MOTION.get(int(c.getMotionType()), str(c.getMotionType())),
            }
        )
    return out


def _path_point_definitions(model: osim.Model, muscles: list[str]) -> dict:
    conditional, moving = [], []
    for name in muscles:
        for p in _path_points(model.getMuscles().get(name)):
            cp = osim.ConditionalPathPoint.safeDownCast(p)
            mp = osim.MovingPathPoint.safeDownCast(p)
            if cp is not None:
                conditional.append(
                    {
                        "muscle": name,
                        "name": p.getName(),
                        "body": p.getParentFrame().getName(),
                        "coordinate": cp.getCoordinate().getName(),
                        "range": [float(cp.get_range(0)), float(cp.get_range(1))],
                    }
                )
            if mp is not None:
                axes = {}
                for axis, fn, coord in (
                    ("x", mp.get_x_location(), mp.getXCoordinate()),
                    ("y", mp.get_y_location(), mp.getYCoordinate()),
                    ("z", mp.get_z_location(), mp.getZCoordinate()),
                ):
                    axes[axis] = {
                        "coordinate": coord.getName(),
                        "function": fn.getConcreteClassName(),
                    }
                moving.append(
                    {
                        "muscle": name,
                        "name": p.getName(),
                        "body": p.getParentFrame().getName(),
                        "axes": axes,
                    }
                )
    return {"conditional": conditional, "moving": moving}


# ---------------------------------------------------------------------- poses


def _set_pose(model, default_state, values_rad: dict[str, float]):
    state = osim.State(default_state)
    unlocked = []
    coords = model.getCoordinateSet()
    for name, value in values_rad.items():
        c = coords.get(name)
        if c.getLocked(state):
            c.setLocked(state, False)
            unlocked.append(name)
        c.setValue(state, value, False)
    model.realizeVelocity(state)
    for name, value in values_rad.items():
        got = coords.get(name).getValue(state)
        assert got == value, (name, got, value)
    return state, unlocked


def _lengths(model, state, muscles) -> dict[str, float]:
    return {n: float(model.getMuscles().get(n).getLength(state)) for n in muscles}


def _pose_record(model, default_state, pose_name, values_deg, muscles, ma_coords):
    values = {k: math.radians(v) for k, v in values_deg.items()}
    state, unlocked = _set_pose(model, default_state, values)
    coords = model.getCoordinateSet()
    bodies = model.getBodySet()
    pelvis = bodies.get("pelvis")

    moment_arm = {}
    for n in muscles:
        m = model.getMuscles().get(n)
        moment_arm[n] = {c: float(m.computeMomentArm(state, coords.get(c))) for c in ma_coords}

    transforms, transform_mismatch = {}, 0.0
    X_GP = _transform(pelvis.getTransformInGround(state))
    for b in LEG_BODIES:
        body = bodies.get(b)
        X_PB = _transform(body.findTransformBetween(state, pelvis))
        X_GB = _transform(body.getTransformInGround(state))
        transform_mismatch = max(
            transform_mismatch, float(np.abs(np.linalg.solve(X_GP, X_GB) - X_PB).max())
        )
        transforms[b] = X_PB.tolist()

    conditional_active, path_points = {}, {}
    for n in muscles:
        m = model.getMuscles().get(n)
        for p in _path_points(m):
            cp = osim.ConditionalPathPoint.safeDownCast(p)
            if cp is not None:
                conditional_active[p.getName()] = bool(cp.isActive(state))
        current = m.getGeometryPath().getCurrentPath(state)
        path_points[n] = [
            {
                "name": current.get(i).getName(),
                "body": current.get(i).getParentFrame().getName(),
                "location": _vec3(current.get(i).getLocation(state)),
            }
            for i in range(current.getSize())
        ]

    record = {
        "name": pose_name,
        "coordinates": values,
        "coordinates_deg": {k: float(v) for k, v in values_deg.items()},
        "near_upright": all(abs(v) <= UPRIGHT_DEG + 1e-9 for v in values_deg.values()),
        "unlocked_to_set": unlocked,
        "mtu_length": _lengths(model, state, muscles),
        "moment_arm": moment_arm,
        "body_transforms": transforms,
        "conditional_path_points_active": conditional_active,
        "path_points": path_points,
    }
    return record, values, transform_mismatch


def _moment_arm_check(model, default_state, values, record, muscles, ma_coords):
    """Largest |r - (-dL/dq)| and |r - (+dL/dq)| at one pose, and the worst pair."""
    worst_minus, worst_plus, worst_pair = 0.0, 0.0, None
    samples = {}
    for c in ma_coords:
        hi, lo = dict(values), dict(values)
        hi[c] += FD_STEP
        lo[c] -= FD_STEP
        s_hi, _ = _set_pose(model, default_state, hi)
        s_lo, _ = _set_pose(model, default_state, lo)
        L_hi, L_lo = _lengths(model, s_hi, muscles), _lengths(model, s_lo, muscles)
        for n in muscles:
            dLdq = (L_hi[n] - L_lo[n]) / (2 * FD_STEP)
            r = record["moment_arm"][n][c]
            samples[(n, c)] = (r, dLdq)
            if abs(r + dLdq) > worst_minus:
                worst_minus, worst_pair = abs(r + dLdq), (n, c)
            worst_plus = max(worst_plus, abs(r - dLdq))
    return worst_minus, worst_plus, worst_pair, samples


def _knee_check(model, record) -> dict:
    """Compare the tibia's pose in the femur frame with the knee_r SpatialTransform."""
    joint = osim.CustomJoint.safeDownCast(model.getJointSet().get("knee_r"))
    st = joint.getSpatialTransform()
    q = record["coordinates"]["knee_angle_r"]
    t = np.zeros(3)
    for k in range(3):
        axis = st.getTransformAxis(3 + k)
        value = axis.getFunction().calcValue(osim.Vector(1, q))
        t += value * np.array(_vec3(axis.getAxis()))
    T = record["body_transforms"]
    X_FT = np.linalg.solve(np.array(T["femur_r"]), np.array(T["tibia_r"]))
    Rz = _rot("z", q)
    return {
        "pose": record["name"],
        "knee_angle_r": q,
        "translation_functions_tx_ty_tz": t.tolist(),
        "p_FT_opensim": X_FT[:3, 3].tolist(),
        "Rz_q_times_translation": (Rz @ t).tolist(),
        "err_translation_in_parent": float(np.abs(X_FT[:3, 3] - t).max()),
        "err_translation_rotated": float(np.abs(X_FT[:3, 3] - Rz @ t).max()),
        "err_R_FT_vs_Rz_q": float(np.abs(X_FT[:3, :3] - Rz).max()),
    }


def _hip_check(record) -> dict:
    """Compare R_PF of gait2392's hip_r with the two z-x-y sequences."""
    q = record["coordinates"]
    a, b, c = q["hip_flexion_r"], q["hip_adduction_r"], q["hip_rotation_r"]
    R = np.array(record["body_transforms"]["femur_r"])[:3, :3]
    body_fixed = _rot("z", a) @ _rot("x", b) @ _rot("y", c)
    space_fixed = _rot("y", c) @ _rot("x", b) @ _rot("z", a)
    return {
        "pose": record["name"],
        "hip_flexion_adduction_rotation": [a, b, c],
        "R_PF_opensim": R.tolist(),
        "err_body_fixed_Rz_Rx_Ry": float(np.abs(R - body_fixed).max()),
        "err_space_fixed_Ry_Rx_Rz": float(np.abs(R - space_fixed).max()),
    }


def _moving_point_clamp_check(model, default_state, muscles) -> dict:
    """How OpenSim evaluates a MovingPathPoint beyond its coordinate's range.

    Evaluates the first MovingPathPoint of the right-leg muscles at 5 deg past
    the upper end of its x coordinate's range and compares its location with
    the functions evaluated at that value and at the range limit; also compares
    computeMomentArm there with -dL/dq.
    """
    for name in muscles:
        muscle = model.getMuscles().get(name)
        for p in _path_points(muscle):
            mp = osim.MovingPathPoint.safeDownCast(p)
            if mp is None:
                continue
            coord = mp.getXCoordinate()
            q_max = coord.getRangeMax()
            q = q_max + math.radians(5.0)
            state, _ = _set_pose(model, default_state, {coord.getName(): q})
            loc = np.array(_vec3(mp.getLocation(state)))
            fns = (mp.get_x_location(), mp.get_y_location(), mp.get_z_location())
            at_q = np.array([f.calcValue(osim.Vector(1, q)) for f in fns])
            at_max = np.array([f.calcValue(osim.Vector(1, q_max)) for f in fns])
            r = muscle.computeMomentArm(state, coord)
            s_hi, _ = _set_pose(model, default_state, {coord.getName(): q + FD_STEP})
            s_lo, _ = _set_pose(model, default_state, {coord.getName(): q - FD_STEP})
            dLdq = (muscle.getLength(s_hi) - muscle.getLength(s_lo)) / (2 * FD_STEP)
            return {
                "muscle": name,
                "point": p.getName(),
                "coordinate": coord.getName(),
                "range_max": q_max,
                "q": q,
                "location": loc.tolist(),
                "functions_at_q": at_q.tolist(),
                "functions_at_range_max": at_max.tolist(),
                "err_vs_functions_at_q": float(np.abs(loc - at_q).max()),
                "err_vs_functions_at_range_max": float(np.abs(loc - at_max).max()),
                "moment_arm": float(r),
                "minus_dL_dq": float(-dLdq),
                "note": (
                    "OpenSim evaluates MovingPathPoint locations at the coordinate "
                    "clamped to its range, but computeMomentArm does not see the "
                    "clamp, so outside the range it differs from -dL/dq"
                    if np.abs(loc - at_max).max() < 1e-12
                    else "location follows the functions outside the range"
                ),
            }
    return {}


# ----------------------------------------------------------------------- main


def build(model_key: str, models_dir: Path) -> dict:
    spec = MODELS[model_key]
    path = models_dir / spec["file"]
    model = osim.Model(str(path))
    default_state = model.initSystem()
    model.realizeVelocity(default_state)

    muscles = _right_leg_muscles(model)
    ma_coords = spec["moment_arm_coordinates"]
    coords = model.getCoordinateSet()
    locked = [
        coords.get(i).getName() for i in range(coords.getSize()) if coords.get(i).getDefaultLocked()
    ]

    poses, transform_mismatch = [], 0.0
    ma_worst_minus, ma_worst_plus, ma_worst_pair = 0.0, 0.0, None
    ma_samples = {}
    for pose_name, values_deg in spec["poses"]:
        record, values, mismatch = _pose_record(
            model, default_state, pose_name, values_deg, muscles, ma_coords
        )
        transform_mismatch = max(transform_mismatch, mismatch)
        wm, wp, pair, samples = _moment_arm_check(
            model, default_state, values, record, muscles, ma_coords
        )
        if wm > ma_worst_minus:
            ma_worst_minus, ma_worst_pair = wm, (pose_name,) + pair
        ma_worst_plus = max(ma_worst_plus, wp)
        if pose_name == "zero":
            ma_samples = samples
        poses.append(record)

    soleus = ma_samples[("soleus_r", "ankle_angle_r")]
    checks = {
        "moment_arm_vs_length": {
            "description": (
                "at every pose, for every recorded muscle and coordinate, dL/dq is a "
                f"central difference of Muscle.getLength with step {FD_STEP} rad"
            ),
            "max_abs_r_plus_dLdq": ma_worst_minus,
            "worst_pose_muscle_coordinate": list(ma_worst_pair) if ma_worst_pair else None,
            "max_abs_r_minus_dLdq": ma_worst_plus,
            "conclusion": (
                "computeMomentArm == -dL/dq"
                if ma_worst_minus < 1e-6 < ma_worst_plus
                else "see numbers"
            ),
            "soleus_r_ankle_angle_r_at_zero": {
                "moment_arm": soleus[0],
                "dL_dq": soleus[1],
            },
        },
        "transform_findTransformBetween_vs_ground": {
            "description": "max |X_PB - inv(X_GP) X_GB| over poses and bodies",
            "max_abs_difference": transform_mismatch,
        },
        "knee_r_spatial_transform": {
            "description": (
                "X_FT = inv(X_PF) X_PT from body_transforms (knee_r offset frames are "
                "identity); compares p_FT with the translation functions t(q) summed "
                "along their axes, expressed in the parent (femur) frame, and with "
                "Rz(q) t(q)"
            ),
            "poses": [_knee_check(model, r) for r in poses],
        },
    }
    checks["moving_path_point_beyond_range"] = _moving_point_clamp_check(
        model, default_state, muscles
    )
    knee = checks["knee_r_spatial_transform"]
    for key in ("err_translation_in_parent", "err_translation_rotated", "err_R_FT_vs_Rz_q"):
        knee["max_" + key] = max(p[key] for p in knee["poses"])

    if model_key == "gait2392":
        hip = {
            "description": (
                "R_PF of femur_r in pelvis (hip_r offset frames have zero orientation) "
                "against body-fixed Rz(flex) Rx(add) Ry(rot) and space-fixed "
                "Ry(rot) Rx(add) Rz(flex)"
            ),
            "poses": [
                _hip_check(r)
                for r in poses
                if any(r["coordinates"][c] != 0.0 for c in GAIT2392_COORDS[:3])
            ],
        }
        hip["max_err_body_fixed"] = max(p["err_body_fixed_Rz_Rx_Ry"] for p in hip["poses"])
        hip["max_err_space_fixed"] = max(p["err_space_fixed_Ry_Rx_Rz"] for p in hip["poses"])
        checks["hip_r_rotation_sequence"] = hip

    muscle_set = model.getMuscles()
    return {
        "source": f"OpenSim model {spec['file']}",
        "opensim_version": osim.__version__,
        "python": platform.python_version(),
        "script": SCRIPT,
        "model_file": spec["file"],
        "model_sha256": _sha256(path),
        "model_name": model.getName(),
        "units": "SI: m, kg, kg m^2, rad",
        "conventions": {
            "body_transforms": TRANSFORM_CONVENTION,
            "inertia": INERTIA_CONVENTION,
            "moment_arm": MOMENT_ARM_CONVENTION,
            "mtu_length": "Muscle.getLength(state): length of the muscle-tendon path",
            "poses": (
                "coordinates not listed stay at their default values (including the "
                "pelvis placement); state realized to Velocity stage"
            ),
            "near_upright": f"every coordinate of the pose within {UPRIGHT_DEG} deg of 0",
        },
        "locked_by_default": locked,
        "right_leg_muscles": [
            {"name": n, "class": muscle_set.get(n).getConcreteClassName()} for n in muscles
        ],
        "moment_arm_coordinates": ma_coords,
        "path_point_definitions": _path_point_definitions(model, muscles),
        "bodies": _bodies(model),
        "coordinates": _coordinates(model),
        "poses": poses,
        "checks": checks,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--models-dir",
        type=Path,
        default=DEFAULT_MODELS_DIR,
        help=f"directory holding the .osim files (default {DEFAULT_MODELS_DIR})",
    )
    parser.add_argument(
        "--out-dir", type=Path, default=FIXTURES, help=f"output directory (default {FIXTURES})"
    )
    args = parser.parse_args()

    args.out_dir.mkdir(parents=True, exist_ok=True)
    for key, spec in MODELS.items():
        data = build(key, args.models_dir.resolve())
        out = args.out_dir / spec["out"]
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        tmp.replace(out)
        c = data["checks"]
        print(f"wrote {out} ({len(data['poses'])} poses)")
        print(f"  moment arm: {c['moment_arm_vs_length']['conclusion']}, "
              f"max|r+dL/dq|={c['moment_arm_vs_length']['max_abs_r_plus_dLdq']:.3g}, "
              f"max|r-dL/dq|={c['moment_arm_vs_length']['max_abs_r_minus_dLdq']:.3g}")
        k = c["knee_r_spatial_transform"]
        print(f"  knee_r: err t in parent={k['max_err_translation_in_parent']:.3g}, "
              f"err Rz t={k['max_err_translation_rotated']:.3g}, "
              f"err R={k['max_err_R_FT_vs_Rz_q']:.3g}")
        if "hip_r_rotation_sequence" in c:
            h = c["hip_r_rotation_sequence"]
            print(f"  hip_r: err body-fixed={h['max_err_body_fixed']:.3g}, "
                  f"err space-fixed={h['max_err_space_fixed']:.3g}")


if __name__ == "__main__":
    main()
