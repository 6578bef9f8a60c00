"""Spline-rotation CustomJoints and coupled coordinates: best-fit hinges and welds in the
plant, OpenSim's geometry exactly in the muscle paths (``musculoskeletal.corrections``).

Reference: ``fixtures/opensim_coupled_joints.json`` (reference/
make_opensim_coupled_joint_reference.py, OpenSim 4.6): points on the tibia and patella,
MTU lengths and knee moment arms of the non-wrapping muscles that cross the knee, at 17
knee angles over the whole range, for the Moco walking subject's right and left knee
(``walker_knee`` + coupled ``patellofemoral``), its right knee extensors with their path
wraps removed (paths through the coupled patella), and leg6dof9musc's knee and coupled
patella.
"""

import hashlib
import json
import math
import re
import warnings

import numpy as np
import pytest
from helpers import FIXTURES, REPO, mini_osim
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.tree import JacobianWrtVariable

from srs_drake.musculoskeletal.corrections import (
    RigidCorrection,
    apply_correction,
    bind_corrections,
)
from srs_drake.musculoskeletal.model_files import write_model_directory
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import load_model
from srs_drake.osim.drake_model import BuildOptions, ModelBuildError, build_spec
from srs_drake.osim.kinematics import body_poses_in_ground, coordinate_values, with_couplers
from srs_drake.osim.reader import read_osim

REF = json.loads((FIXTURES / "opensim_coupled_joints.json").read_text())
# OpenSim's ground in the plant's world (model_files "ground_frame"): +90 deg about x.
R_WG = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
TOL = 1e-9  # m


def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # skipped wrap objects, rigid tendons
        return read_osim(path, skip_unsupported=True)


def strip_wraps(text: str, muscles: list[str]) -> str:
    """The .osim text with the PathWrapSet of each named muscle emptied (the reference
    script's edit)."""
    for name in muscles:
        start = text.index(f'Muscle name="{name}"')
        a = text.index("<PathWrapSet>", start) + len("<PathWrapSet>")
        b = text.index("</PathWrapSet>", a)
        text = text[:a] + "<objects />" + text[b:]
    return text


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Each reference case built as a model folder and loaded, with its MusclePaths."""
    out, osims = {}, {}
    for key, case in REF["cases"].items():
        path = REPO / case["file"]
        assert hashlib.sha256(path.read_bytes()).hexdigest() == case["sha256"]
        if case["strip_wraps"]:
            edited = tmp_path_factory.mktemp("edited") / path.name
            edited.write_text(strip_wraps(path.read_text(), case["strip_wraps"]))
            path = edited
        if path not in osims:
            osims[path] = _read(path)
        osim = osims[path]
        spec = build_spec(osim, BuildOptions(key, root="weld:pelvis",
                                             keep_bodies=tuple(case["keep_bodies"]),
                                             muscles=tuple(case["muscles"])))
        folder = tmp_path_factory.mktemp(key)
        write_model_directory(spec, osim, folder, "tests/test_joint_corrections.py")
        model = load_model(folder)
        out[key] = (case, spec, model, MusclePaths(model.plant, model.description), osim)
    return out


def _state(model, case, knee):
    q = model.positions(case["fixed_coordinates"] | {case["knee"]: knee})
    return q


def _corrected_points(model, q, body, locations):
    """Points fixed in ``body`` placed by the plant and the model's corrections, with their
    translational Jacobians (the path code's own functions)."""
    plant = model.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    frame = plant.GetBodyByName(body).body_frame()
    p_B = np.array(locations, dtype=float).T
    P = plant.CalcPointsPositions(ctx, frame, p_B, plant.world_frame()).T
    J = plant.CalcJacobianTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, frame, p_B, plant.world_frame(), plant.world_frame()
    ).reshape(len(locations), 3, plant.num_velocities())

    def slot(name):
        if not plant.HasJointNamed(name):
            return None, None, None
        joint = plant.GetJointByName(name)
        return joint.position_start(), joint.velocity_start(), None

    bound = bind_corrections(plant, model.description.geometry_corrections,
                             [body] * len(locations), slot)
    for corr, parent, qi, vi, idx in bound:
        apply_correction(plant, ctx, corr, parent, q[qi], vi, idx, P, J, True)
    return P, J, len(bound)


@pytest.mark.parametrize("key", list(REF["cases"]))
def test_points_lengths_and_moment_arms_match_opensim(built, key):
    """Tibia and patella points, MTU lengths and knee moment arms equal OpenSim's to 1e-9 m
    at 17 knee angles over the whole range (the plant's hinge and weld alone are off by
    millimetres to centimetres there)."""
    case, spec, model, paths, _ = built[key]
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    names = list(model.description.muscle_names)
    assert sorted(names) == sorted(case["muscles"]) and len(names) >= 3
    knee_v = model.velocity_index(case["knee"])
    worst = {"points": 0.0, "plant_only": 0.0, "length": 0.0, "arm": 0.0}
    for pose in case["poses"]:
        q = _state(model, case, pose["knee"])
        for body, locations in case["points"].items():
            P, _, n = _corrected_points(model, q, body, locations)
            assert n >= 1  # every reference point lies beyond a corrected joint
            exact = np.array(pose["points_in_ground"][body]) @ R_WG.T
            worst["points"] = max(worst["points"], float(np.abs(P - exact).max()))
            plant = model.plant
            ctx = plant.CreateDefaultContext()
            plant.SetPositions(ctx, q)
            raw = plant.CalcPointsPositions(ctx, plant.GetBodyByName(body).body_frame(),
                                            np.array(locations, dtype=float).T,
                                            plant.world_frame()).T
            worst["plant_only"] = max(worst["plant_only"], float(np.abs(raw - exact).max()))
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        lengths = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        for i, m in enumerate(names):
            worst["length"] = max(worst["length"], abs(lengths[i] - pose["mtu_length"][m]))
            worst["arm"] = max(worst["arm"], abs(arms[i, knee_v] - pose["knee_moment_arm"][m]))
    print(f"{key}: max error points {worst['points']:.1e} m (plant alone "
          f"{worst['plant_only']:.1e} m), MTU length {worst['length']:.1e} m, knee moment "
          f"arm {worst['arm']:.1e} m")
    assert worst["points"] < TOL and worst["length"] < TOL and worst["arm"] < TOL
    assert worst["plant_only"] > 1e-4  # the corrections do something


@pytest.mark.parametrize("key", list(REF["cases"]))
def test_point_jacobians_match_central_differences(built, key):
    """The corrected points' translational Jacobians (w.r.t. v = qdot here: revolute joints
    only) against central differences of their corrected positions: the q-column of the
    correction (dE/dq), the parent's rotation and, for leg6dof9musc's patella, two nested
    corrections."""
    case, _, model, _, _ = built[key]
    nq = model.plant.num_positions()
    assert nq == model.plant.num_velocities()
    pose = case["poses"][len(case["poses"]) // 3]
    q = _state(model, case, pose["knee"])
    h = 1e-6
    for body, locations in case["points"].items():
        _, J, _ = _corrected_points(model, q, body, locations)
        for j in range(nq):
            e = np.zeros(nq)
            e[j] = h
            dP = (_corrected_points(model, q + e, body, locations)[0]
                  - _corrected_points(model, q - e, body, locations)[0]) / (2 * h)
            np.testing.assert_allclose(J[:, :, j], dP, rtol=0, atol=1e-8)


@pytest.mark.parametrize("key", ["moco_right_unwrapped", "leg6dof9musc"])
def test_autodiff_jacobian_matches_central_differences(built, key):
    """The AutoDiffXd MusclePaths' d(length)/dq and d(moment arm)/dq (the latter needs
    E''(q)) against central differences of the float outputs, at three knee angles."""
    case, _, model, paths, _ = built[key]
    nq, nv = model.plant.num_positions(), model.plant.num_velocities()
    ad = paths.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    context = paths.CreateDefaultContext()
    knee_q = model.plant.GetJointByName(case["knee"]).position_start()
    knee_v = model.velocity_index(case["knee"])
    lo, hi = case["poses"][0]["knee"], case["poses"][-1]["knee"]

    def floats(q):
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        return (paths.GetOutputPort("mtu_length").Eval(context).copy(),
                paths.moment_arm_matrix(context)[:, knee_v].copy())

    h = 1e-6
    for frac in (0.2, 0.5, 0.85):
        q = _state(model, case, lo + frac * (hi - lo))
        x = InitializeAutoDiff(np.r_[q, np.zeros(nv)])
        ad.get_input_port().FixValue(ad_context, x)
        L = ad.GetOutputPort("mtu_length").Eval(ad_context)
        arms = ad.GetOutputPort("moment_arms").Eval(ad_context).reshape(-1, nv)[:, knee_v]
        np.testing.assert_allclose(ExtractValue(L).ravel(), floats(q)[0], rtol=0, atol=1e-15)
        dL = ExtractGradient(L)[:, :nq]
        dR = ExtractGradient(arms)[:, :nq]
        for j in range(nq):
            e = np.zeros(nq)
            e[j] = h
            (Lp, Rp), (Lm, Rm) = floats(q + e), floats(q - e)
            np.testing.assert_allclose(dL[:, j], (Lp - Lm) / (2 * h), rtol=0, atol=1e-8)
            np.testing.assert_allclose(dR[:, j], (Rp - Rm) / (2 * h), rtol=0, atol=1e-6)
        # Moment arms are -dL/dq about the knee (v = qdot for a revolute joint).
        np.testing.assert_allclose(-dL[:, knee_q], floats(q)[1], rtol=0, atol=1e-12)


def _rotation_from_points(a, b):
    """Rotation R with b_k - b_0 = R (a_k - a_0) for three points (Kabsch)."""
    A, B = a[1:] - a[0], b[1:] - b[0]
    A = np.vstack([A, np.cross(A[0], A[1])])
    B = np.vstack([B, np.cross(B[0], B[1])])
    U, _, Vt = np.linalg.svd(B.T @ A)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def _angle(R):
    return math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0))))


@pytest.mark.parametrize("key", ["moco_right", "moco_left"])
def test_recorded_fit_errors_and_coupling(built, key):
    """model.json: the walker knee's hinge fit with its child-origin and rotation errors over
    the fit range and the whole range (the rotation errors checked against the tibia's
    rotation in OpenSim, recovered from the reference points), the dependent coordinate
    marked with its function, the welded patella's mass and mass-center displacement."""
    case, spec, model, _, osim = built[key]
    side = case["knee"][-1]
    meta = model.description.meta
    (fit,) = meta["hinge_approximations"]
    assert fit["joint"] == f"walker_knee_{side}" and fit["kind"] == "spline rotation"
    lo, hi = fit["fit_range_rad"]
    krange = osim.coordinates[case["knee"]].range
    assert krange[0] <= lo < hi <= krange[1]
    for what in ("child_origin_error", "rotation_error"):
        unit = "m" if what == "child_origin_error" else "rad"
        inside = fit[f"max_{what}_in_fit_range_{unit}"]
        whole = fit[f"max_{what}_over_coordinate_range_{unit}"]
        assert 0.0 < inside <= whole
    # Rotation error of the plant's tibia (no correction) measured against OpenSim.
    plant = model.plant
    ctx = plant.CreateDefaultContext()
    measured = {True: 0.0, False: 0.0}
    for pose in case["poses"]:
        plant.SetPositions(ctx, _state(model, case, pose["knee"]))
        tibia = f"tibia_{side}"
        locations = np.array(case["points"][tibia], dtype=float)
        raw = plant.CalcPointsPositions(ctx, plant.GetBodyByName(tibia).body_frame(),
                                        locations.T, plant.world_frame()).T
        femur_ok = _rotation_from_points(raw, np.array(pose["points_in_ground"][tibia])
                                         @ R_WG.T)
        in_range = lo - 1e-12 <= pose["knee"] <= hi + 1e-12
        measured[in_range] = max(measured[in_range], _angle(femur_ok))
    measured[False] = max(measured.values())  # the whole range includes the fit range
    assert measured[True] <= fit["max_rotation_error_in_fit_range_rad"] * 1.01
    assert measured[False] <= fit["max_rotation_error_over_coordinate_range_rad"] * 1.01
    assert measured[False] >= 0.9 * fit["max_rotation_error_over_coordinate_range_rad"]
    (coupled,) = meta["coupled_joints"]
    assert coupled["joint"] == f"patellofemoral_{side}"
    assert coupled["dependent_coordinate"] == case["dependent"]
    assert coupled["body_mass_kg"] == osim.bodies[f"patella_{side}"].mass
    # Displacement of the patella's mass center between the weld and OpenSim's pose at the
    # reference knee angles, from OpenSim's own kinematics: within the recorded maximum.
    mc = osim.bodies[f"patella_{side}"].mass_center
    rest = case["fixed_coordinates"]
    q0 = coordinate_values(osim, rest)
    femur = f"femur_{side}"

    def mass_center_in_femur(values):
        poses = body_poses_in_ground(osim, values)
        X = np.linalg.inv(poses[femur]) @ poses[f"patella_{side}"]
        return X[:3, :3] @ mc + X[:3, 3]

    welded = mass_center_in_femur(q0)  # knee and beta at their defaults (0)
    largest = 0.0
    for p in case["poses"]:
        values = with_couplers(osim, rest | {case["knee"]: p["knee"]})
        assert values[case["dependent"]] == pytest.approx(p["dependent"], abs=1e-15)
        largest = max(largest, np.linalg.norm(mass_center_in_femur(values) - welded))
    assert 0.5 * coupled["max_mass_center_displacement_m"] <= largest
    assert largest <= coupled["max_mass_center_displacement_m"] + 1e-12
    (dep,) = [c for c in meta["coordinates"] if c["name"] == case["dependent"]]
    assert dep["locked"] and dep["coupled"]["independent_coordinate"] == case["knee"]
    assert dep["coupled"]["function"]["type"] == "LinearFunction"
    assert not plant.HasJointNamed(case["dependent"])
    (record,) = [c for c in spec.constraints if c["name"] == case["coupler"]]
    assert record["status"].startswith("honoured")


def test_mini_model_coupler_is_exact_in_the_paths(tmp_path):
    """A coupler making the mini model's knee a function of its hip (knee = -0.5 hip): the
    shank is welded in the plant, and the quad's length follows OpenSim's kinematics
    exactly (independent of Drake) as the hip moves."""
    coupler = ('<CoordinateCouplerConstraint name="knee_hip"><isEnforced>true</isEnforced>'
               "<coupled_coordinates_function><LinearFunction><coefficients>-0.5 0"
               "</coefficients></LinearFunction></coupled_coordinates_function>"
               "<independent_coordinate_names>hip_flexion</independent_coordinate_names>"
               "<dependent_coordinate_name>knee_angle</dependent_coordinate_name>"
               "</CoordinateCouplerConstraint>")
    path = mini_osim(tmp_path, constraints=coupler)
    # Its conditional and moving points of knee_angle follow the coupler too (the moving
    # point's location is its function of knee_angle = -0.5 hip, clamped to the knee's
    # range; the conditional point is active while -0.5 hip is in its range).
    full = read_osim(path)
    write_model_directory(build_spec(full, BuildOptions("m")), full, tmp_path / "full", "test")
    model = load_model(tmp_path / "full")
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    v_hip = model.velocity_index("hip_flexion")
    h = 1e-6
    for hip in (-0.3, 0.2, 0.9, 1.6):  # knee 0.15 .. -0.8: the conditional point on and off
        lengths = []
        for dq in (0.0, h, -h):
            paths.get_input_port().FixValue(
                context, np.r_[model.positions({"hip_flexion": hip + dq}), np.zeros(nv)])
            lengths.append(paths.GetOutputPort("mtu_length").Eval(context)[0])
        assert lengths[0] == pytest.approx(
            _exact_length(full, "quad", with_couplers(full, {"hip_flexion": hip})), abs=1e-12)
        paths.get_input_port().FixValue(
            context, np.r_[model.positions({"hip_flexion": hip}), np.zeros(nv)])
        arm = paths.moment_arm_matrix(context)[0, v_hip]
        assert arm == pytest.approx(-(lengths[1] - lengths[2]) / (2 * h), abs=1e-8)
    # The same with fixed points only (the shank's point moves with the welded shank).
    text = re.sub(r"<ConditionalPathPoint .*?</ConditionalPathPoint>", "", path.read_text(),
                  flags=re.S)
    text = re.sub(r"<MovingPathPoint (name=\"quad-P3\">.*?</socket_parent_frame>).*?"
                  r"</MovingPathPoint>", r"<PathPoint \1<location>0.04 -0.05 0.01</location>"
                  r"</PathPoint>", text, flags=re.S)
    path.write_text(text)
    osim = read_osim(path)
    assert [(p.kind, p.body) for p in osim.muscle("quad").path] == [("fixed", "thigh"),
                                                                    ("fixed", "shank")]
    spec = build_spec(osim, BuildOptions("m"))
    assert not spec.hinge_fits and [w.joint for w in spec.coupled_welds] == ["knee"]
    write_model_directory(spec, osim, tmp_path / "m", "test")
    model = load_model(tmp_path / "m")
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    v_hip = model.velocity_index("hip_flexion")
    h = 1e-6
    for hip in (-0.3, 0.2, 0.9, 1.6):
        lengths = []
        for dq in (0.0, h, -h):
            paths.get_input_port().FixValue(
                context, np.r_[model.positions({"hip_flexion": hip + dq}), np.zeros(nv)])
            lengths.append(paths.GetOutputPort("mtu_length").Eval(context)[0])
        q = with_couplers(osim, {"hip_flexion": hip})
        assert q["knee_angle"] == -0.5 * hip
        exact = _exact_length(osim, "quad", q)
        assert lengths[0] == pytest.approx(exact, abs=1e-12)
        # the moment arm at the pose against central differences around it
        paths.get_input_port().FixValue(
            context, np.r_[model.positions({"hip_flexion": hip}), np.zeros(nv)])
        arm = paths.moment_arm_matrix(context)[0, v_hip]
        assert arm == pytest.approx(-(lengths[1] - lengths[2]) / (2 * h), abs=1e-8)


def _exact_length(osim, muscle, q):
    poses = body_poses_in_ground(osim, coordinate_values(osim, q))
    values = coordinate_values(osim, q)
    points = []
    for p in osim.muscle(muscle).path:
        if p.kind == "conditional" and not (p.range[0] <= values[p.coordinate] <= p.range[1]):
            continue
        loc = p.location
        if p.kind == "moving":
            loc = np.array([float(f.value(np.clip(values[c], *osim.coordinates[c].range)))
                            for f, c in zip(p.functions, p.moving_coordinates)])
        X = poses[p.body]
        points.append(X[:3, :3] @ loc + X[:3, 3])
    return sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:]))


def test_unhonoured_couplings_are_refused_by_name(tmp_path):
    """A coupler of two independent coordinates is refused, naming it and the way out."""
    case = REF["cases"]["moco_right"]
    text = (REPO / case["file"]).read_text()
    two = text.replace("<independent_coordinate_names>knee_angle_r</independent_coordinate_"
                       "names>", "<independent_coordinate_names>knee_angle_r hip_flexion_r"
                       "</independent_coordinate_names>")
    assert two != text
    path = tmp_path / "two.osim"
    path.write_text(two)
    osim = _read(path)
    with pytest.raises(ModelBuildError, match=r"patellofemoral_knee_angle_r_con.*function of "
                       r"2 coordinates .*--lock knee_angle_r_beta=DEG.*leave patella_r out"):
        build_spec(osim, BuildOptions("x", root="weld:pelvis",
                                      keep_bodies=tuple(case["keep_bodies"]),
                                      muscles=tuple(case["muscles"])))


def test_rigid_correction_jets_match_finite_differences():
    """E'(q) and E''(q) of a RigidCorrection (the walker knee's rotations are polynomials
    of the knee angle) against central differences of E."""
    from srs_drake.osim.drake_model import exact_joint_axes

    osim = _read(REPO / REF["cases"]["moco_right"]["file"])
    spec = build_spec(osim, BuildOptions("x", root="weld:pelvis",
                                         keep_bodies=tuple(REF["cases"]["moco_right"][
                                             "keep_bodies"]), muscles=("bflh_r",)))
    for entry in [f.geometry_correction() for f in spec.hinge_fits + spec.coupled_welds]:
        corr = RigidCorrection(entry)
        h = 1e-5
        for q in (0.1, 0.7, 1.9):
            E, dE, d2E = corr.E(q)
            Ep, Em = corr.E(q + h)[0], corr.E(q - h)[0]
            np.testing.assert_allclose(dE, (Ep - Em) / (2 * h), atol=1e-8)
            np.testing.assert_allclose(d2E, (Ep - 2 * E + Em) / h ** 2, atol=1e-4)
            np.testing.assert_allclose(E[:3, :3] @ E[:3, :3].T, np.eye(3), atol=1e-14)
    joint = next(j for j in osim.joints if j.name == "walker_knee_r")
    assert exact_joint_axes(joint, {})[1] == {"knee_angle_r"}


@pytest.mark.parametrize("key, root", [("moco_right", "weld:tibia_r"),
                                       ("moco_right_unwrapped", "weld:patella_r"),
                                       ("leg6dof9musc", "weld:patella_r")])
def test_reversed_joints_are_exact(built, tmp_path, key, root):
    """Re-rooted at the tibia or the patella, the knee and the coupled patella are walked
    child to parent (reversed corrections, nested for leg6dof9musc: the knee's correction
    maps the patella's): MTU lengths and knee moment arms still equal OpenSim's."""
    case, _, _, _, osim = built[key]
    spec = build_spec(osim, BuildOptions(key, root=root, keep_bodies=tuple(case["keep_bodies"]),
                                         muscles=tuple(case["muscles"])))
    assert not all(f.forward for f in spec.hinge_fits + spec.coupled_welds)
    write_model_directory(spec, osim, tmp_path / key, "test")
    model = load_model(tmp_path / key)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    names = list(model.description.muscle_names)
    knee_v = model.velocity_index(case["knee"])
    worst = 0.0
    for pose in case["poses"]:
        q = _state(model, case, pose["knee"])
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        lengths = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        for i, m in enumerate(names):
            worst = max(worst, abs(lengths[i] - pose["mtu_length"][m]),
                        abs(arms[i, knee_v] - pose["knee_moment_arm"][m]))
    assert worst < TOL


def test_poor_hinge_fit_is_warned_and_still_exact(tmp_path):
    """A knee rotating at half its coordinate (rotation1 = 0.5 knee_angle): the plant's hinge
    (angle = the coordinate) is 15 deg off over the fit range, which is warned about and
    recorded, while the muscle path stays OpenSim's exactly."""
    path = mini_osim(tmp_path)
    text = path.read_text()
    half = text.replace('<coordinates>knee_angle</coordinates><axis>0 0 1</axis>\n'
                        '            <LinearFunction name="function"><coefficients>1 0',
                        '<coordinates>knee_angle</coordinates><axis>0 0 1</axis>\n'
                        '            <LinearFunction name="function"><coefficients>0.5 0')
    assert half != text
    path.write_text(half)
    osim = read_osim(path)
    with pytest.warns(UserWarning, match=r"joint knee: the plant's best-fit fixed-axis hinge "
                                         r"is up to 15 deg"):
        spec = build_spec(osim, BuildOptions("m"))
    (fit,) = spec.hinge_fits
    # The hinge turns at the coordinate's rate, OpenSim's knee at half of it.
    assert fit.max_rotation_error_in_fit_range == pytest.approx(0.25 * math.radians(60), 1e-9)
    write_model_directory(spec, osim, tmp_path / "m", "test")
    model = load_model(tmp_path / "m")
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    for knee in (-1.5, -0.6, -0.2, 0.1):
        q = {"knee_angle": knee, "hip_flexion": 0.3}
        paths.get_input_port().FixValue(context, np.r_[model.positions(q), np.zeros(nv)])
        length = paths.GetOutputPort("mtu_length").Eval(context)[0]
        assert length == pytest.approx(_exact_length(osim, "quad", q), abs=1e-12)


def test_spline_rotation_with_several_coordinates_is_refused(tmp_path):
    """A non-linear rotation in a joint of several free coordinates (the Moco subject's hip
    with hip_flexion_r at half rate) is refused, naming the joint and the way out."""
    case = REF["cases"]["moco_right"]
    text = (REPO / case["file"]).read_text()
    start = text.index('<CustomJoint name="hip_r">')
    at = text.index("<coefficients> 1 0</coefficients>", start)
    path = tmp_path / "hip.osim"
    path.write_text(text[:at] + "<coefficients> 0.5 0</coefficients>"
                    + text[at + len("<coefficients> 1 0</coefficients>"):])
    osim = _read(path)
    with pytest.raises(ModelBuildError, match=r"joint hip_r: a rotation that is a non-linear "
                       r"function .*\['hip_adduction_r', 'hip_flexion_r', 'hip_rotation_r'\].*"
                       r"leave femur_r out with --keep-bodies"):
        build_spec(osim, BuildOptions("x", root="weld:pelvis",
                                      keep_bodies=tuple(case["keep_bodies"]),
                                      muscles=tuple(case["muscles"])))


def test_coupler_of_a_removed_joint_is_refused_by_name(built):
    """The patella kept without the tibia: the coupler's independent coordinate (the knee)
    is on a removed joint, so the patella cannot follow it: refused, naming both."""
    case, _, _, _, osim = built["moco_right"]
    with pytest.raises(ModelBuildError, match=r"patellofemoral_knee_angle_r_con.*independent "
                       r"coordinate knee_angle_r is on joint walker_knee_r, which is left out"):
        build_spec(osim, BuildOptions("x", root="weld:pelvis",
                                      keep_bodies=("pelvis", "femur_r", "patella_r")))
