"""Building Drake models from .osim files: options, the knee hinge, errors, the CLI."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO, mini_osim, osim_models_dir

from srs_drake.cli import main
from srs_drake.musculoskeletal.model_files import ModelFileError, load_model_description
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import load_model
from srs_drake.osim.drake_model import BuildOptions, ModelBuildError, build_spec
from srs_drake.osim.kinematics import body_poses_in_ground, coordinate_values
from srs_drake.osim.reader import read_osim


def exact_length(osim, muscle, q):
    """Path length from OpenSim's exact kinematics (independent of Drake)."""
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


@pytest.mark.parametrize("root", ["ground", "weld:thigh", "platform:shank"])
def test_mini_model_paths_are_exact_for_every_root(tmp_path, root):
    osim = read_osim(mini_osim(tmp_path))
    spec = build_spec(osim, BuildOptions("mini", root=root))
    assert [f.joint for f in spec.hinge_fits] == ["knee"]
    out = tmp_path / root.replace(":", "_")
    assert main(["import-osim", str(osim.source), "--out", str(out), "--root", root]) == 0
    model = load_model(out)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    for knee in (-1.5, -0.6, -0.2, 0.1, 0.3):  # conditional point on and off; beyond range
        q = {"knee_angle": knee}
        if model.plant.HasJointNamed("hip_flexion"):
            q["hip_flexion"] = 0.3
        paths.get_input_port().FixValue(context, np.r_[model.positions(q), np.zeros(nv)])
        ours = paths.GetOutputPort("mtu_length").Eval(context)[0]
        full_q = {"hip_flexion": 0.3, **q}
        assert ours == pytest.approx(exact_length(osim, "quad", full_q), abs=1e-12)


def test_builder_options(tmp_path):
    osim = read_osim(mini_osim(tmp_path))
    spec = build_spec(osim, BuildOptions("m", lock={"knee_angle": -0.5},
                                         mass_scale={"shank": 3.0}, force_scale={"quad": 0.5}))
    assert not spec.hinge_fits  # a locked knee is an exact weld
    joints = {j.name: j.kind for j in spec.joints}
    assert joints["knee"] == "fixed" and joints["hip_flexion"] == "revolute"
    link = next(x for x in spec.links if x.name == "shank")
    assert link.mass == 9.0
    np.testing.assert_allclose(link.inertia, 3.0 * osim.bodies["shank"].inertia)
    assert spec.muscles[0]["max_isometric_force"] == 1500.0
    # Removing the shank drops the muscle that attaches to it.
    spec = build_spec(osim, BuildOptions("m", keep_bodies=("thigh",)))
    assert spec.dropped_muscles == ["quad"] and not spec.muscles


def test_builder_errors(tmp_path):
    osim = read_osim(mini_osim(tmp_path))
    with pytest.raises(ModelBuildError, match="unknown body"):
        build_spec(osim, BuildOptions("m", keep_bodies=("thigh", "foot")))
    with pytest.raises(ModelBuildError, match="root 'weld:pelvis'"):
        build_spec(osim, BuildOptions("m", root="weld:pelvis"))
    with pytest.raises(ModelBuildError, match=r"bodies \['shank'\] are not connected"):
        build_spec(osim, BuildOptions("m", root="ground", keep_bodies=("shank",)))
    # (a rotation at slope 0.5 of its coordinate is a best-fit hinge now, with a warning:
    # test_joint_corrections.test_poor_hinge_fit_is_warned_and_still_exact)


def test_import_osim_cli_errors(tmp_path, capsys):
    assert main(["import-osim", str(tmp_path / "none.osim"), "--out", str(tmp_path / "o")]) == 2
    assert "none.osim: no such .osim file" in capsys.readouterr().err
    path = mini_osim(tmp_path, path_wraps='<WrapCylinder name="cyl"/>')
    assert main(["import-osim", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "WrapCylinder[cyl]" in err and "not supported" in err
    assert not (tmp_path / "o").exists()
    # Skipping the wrap leaves the muscle out whole; with no muscle left the folder would
    # be refused on loading, so it is not written.
    assert main(["import-osim", str(path), "--out", str(tmp_path / "o"),
                 "--skip-unsupported"]) == 2
    assert "no muscles to write" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    path = mini_osim(tmp_path, extra_forces='<CoordinateLimitForce name="limit"/>')
    assert main(["import-osim", str(path), "--out", str(tmp_path / "o"),
                 "--skip-unsupported"]) == 0
    assert "warning: mini.osim: skipped unsupported elements" in capsys.readouterr().err
    meta = json.loads((tmp_path / "o" / "model.json").read_text())
    assert meta["skipped_elements"] and meta["source"] == "mini.osim"


def test_model_directory_errors(tmp_path):
    with pytest.raises(ModelFileError, match="neither a built-in model"):
        load_model_description(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ModelFileError, match="model.json: missing"):
        load_model_description(tmp_path / "empty")


@pytest.mark.skipif(osim_models_dir() is None, reason="OpenSim source models not found")
def test_builtin_models_are_up_to_date(tmp_path):
    """Regenerating from the OpenSim files reproduces the committed muscles and coordinates."""
    from importlib import util

    spec = util.spec_from_file_location("build_models", REPO / "models" / "build_models.py")
    module = util.module_from_spec(spec)
    spec.loader.exec_module(module)
    import warnings

    for name, (filename, options) in module.MODELS.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the Moco subject's CoordinateActuators left out
            osim = read_osim(osim_models_dir() / filename,
                             skip_unsupported=name in module.SKIP_UNSUPPORTED)
        fresh = build_spec(osim, options)
        committed = json.loads((REPO / "models" / name / "muscles.json").read_text())
        assert json.loads(json.dumps(fresh.muscles)) == committed["muscles"]
        meta = json.loads((REPO / "models" / name / "model.json").read_text())
        assert json.loads(json.dumps(fresh.coordinates)) == meta["coordinates"]


def test_model_info_and_paths_cli(capsys):
    assert main(["model-info", "standing2d"]) == 0
    out = capsys.readouterr().out
    assert "total mass: 75.1646 kg (all 7 bodies; the platform is not included)" in out
    assert "platform: platform 10.0000 kg, sliding on joint platform_tx" in out
    assert "gravity torques at that posture" in out and "ankle_angle_r" in out
    assert main(["model-info", "leg3d", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["total_mass_kg"] == pytest.approx(26.3525, abs=1e-9)
    assert len(info["muscles"]) == 43
    # At one of OpenSim's reference poses (tests/reference/make_opensim_path_reference.py),
    # the command prints OpenSim's MTU lengths and moment arms (to 1e-12 m: the JSON's
    # printed digits).
    ref = json.loads((REPO / "tests" / "fixtures" / "opensim_paths_gait10dof18musc.json")
                     .read_text())
    pose = next(p for p in ref["poses"] if p["name"] == "hip-20_knee-20_ankle+15")
    assert main(["paths", "standing2d", "--json", "--pose",
                 *(f"{c}={v:g}" for c, v in pose["coordinates_deg"].items())]) == 0
    table = json.loads(capsys.readouterr().out)
    assert table["pose_rad_or_m"]["knee_angle_r"] == pytest.approx(math.radians(-20))
    assert set(table["mtu_length"]) == set(pose["mtu_length"])
    for m, length in pose["mtu_length"].items():
        assert table["mtu_length"][m] == pytest.approx(length, abs=1e-12), m
        for c in ref["moment_arm_coordinates"]:
            assert table["moment_arm"][m][c] == pytest.approx(pose["moment_arm"][m][c],
                                                              abs=1e-12), (m, c)
    assert main(["paths", "standing2d", "--pose", "knee=-20"]) == 2
    assert "unknown coordinate 'knee'" in capsys.readouterr().err
    assert main(["paths", "standing2d", "--pose", "lumbar_extension=5"]) == 2
    assert "locked" in capsys.readouterr().err
    assert main(["model-info", "nomodel"]) == 2
    assert "neither a built-in model" in capsys.readouterr().err


def test_muscle_classes_are_mapped_or_refused(tmp_path, capsys):
    """The mapped OpenSim muscle classes import, with the mapping recorded in
    model.json; any other class is an error naming it (and the muscle)."""
    base = mini_osim(tmp_path).read_text()
    assert base.count("Thelen2003Muscle") == 2
    for cls in ("RigidTendonMuscle", "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle"):
        path = tmp_path / f"{cls}.osim"
        path.write_text(base.replace("Thelen2003Muscle", cls))
        out = tmp_path / cls
        assert main(["import-osim", str(path), "--out", str(out)]) == 0
        mapping = json.loads((out / "model.json").read_text())["muscle_class_mapping"]
        assert list(mapping) == [cls] and "F0 = max_isometric_force" in mapping[cls]
    capsys.readouterr()
    # A deprecated class is mapped too, stated in model.json and on stderr.
    cls = "Schutte1993Muscle_Deprecated"
    path = tmp_path / f"{cls}.osim"
    path.write_text(base.replace("Thelen2003Muscle", cls))
    assert main(["import-osim", str(path), "--out", str(tmp_path / cls)]) == 0
    mapping = json.loads((tmp_path / cls / "model.json").read_text())["muscle_class_mapping"]
    assert list(mapping) == [cls] and "deprecated OpenSim class" in mapping[cls]
    err = capsys.readouterr().err
    assert f"deprecated OpenSim class {cls} (quad) mapped to srs-drake's muscle" in err
    made_up = tmp_path / "made_up.osim"
    made_up.write_text(base.replace("Thelen2003Muscle", "FancyMuscle2031"))
    with pytest.raises(ValueError, match="muscle class FancyMuscle2031 .*'quad'"):
        read_osim(made_up)
    assert main(["import-osim", str(made_up), "--out", str(tmp_path / "x")]) == 2
    assert "FancyMuscle2031" in capsys.readouterr().err


SCALED = REPO / "tests" / "fixtures" / "opensim_scaled_paths"


@pytest.mark.parametrize("model_key", ["subject01", "gait10dof18musc_scaled"])
def test_scaletool_outputs_import_exactly(tmp_path, model_key):
    """ScaleTool outputs import without --skip-unsupported, with OpenSim's MTU lengths
    (bound 1 mm) and moment arms (bound 2 mm) at 22 poses across the walking trial.
    Reference: fixtures/opensim_scaled_paths (reference/make_opensim_scaled_path_reference.py;
    OpenSim 4.6's Muscle.getLength and computeMomentArm)."""
    ref = json.loads((SCALED / "paths.json").read_text())["models"][model_key]
    if model_key == "subject01":
        data = osim_models_dir()
        source = None if data is None else (
            data.parent / "data" / "gait2392_subject01" / "subject01_simbody.osim")
        if source is None or not source.exists():
            pytest.skip("the Gait2392 subject01 example is not beside the repository")
    else:
        source = SCALED / ref["file"]
    out = tmp_path / model_key
    assert main(["import-osim", str(source), "--out", str(out), "--root", "ground"]) == 0
    model = load_model(out)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    names = list(model.description.muscle_names)
    worst_length = worst_arm = 0.0
    for pose in ref["poses"]:
        q = model.positions({c: v for c, v in pose["coordinates"].items()
                             if c in model.free_coordinates()})
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        length = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        for muscle, value in pose["mtu_length"].items():
            worst_length = max(worst_length, abs(length[names.index(muscle)] - value))
        for muscle, by_coordinate in pose["moment_arm"].items():
            for c, value in by_coordinate.items():
                worst_arm = max(worst_arm, abs(arms[names.index(muscle),
                                                    model.velocity_index(c)] - value))
    print(f"{model_key}: {len(ref['poses'])} poses, max MTU length error {worst_length:.2e} m, "
          f"max moment-arm error {worst_arm:.2e} m")
    assert worst_length < 1e-3 and worst_arm < 2e-3
    assert worst_length < 1e-9 and worst_arm < 1e-9  # what is measured: geometry is exact


COUPLER = ('<CoordinateCouplerConstraint name="knee_hip"><isEnforced>{}</isEnforced>'
           "<coupled_coordinates_function><LinearFunction><coefficients>-0.5 0</coefficients>"
           "</LinearFunction></coupled_coordinates_function>"
           "<independent_coordinate_names>hip_flexion</independent_coordinate_names>"
           "<dependent_coordinate_name>knee_angle</dependent_coordinate_name>"
           "</CoordinateCouplerConstraint>")


def test_constraints_on_kept_bodies_are_refused_unless_locked(tmp_path):
    """A coupler is honoured (issue 19; issue 17 refused it): with or without
    skip_unsupported the dependent coordinate follows its independent one; locked, it stays
    at its locked value, with a warning; constraints on removed bodies or not enforced have
    no effect and are recorded."""
    path = mini_osim(tmp_path, constraints=COUPLER.format("true"))
    for skip in (False, True):
        osim = read_osim(path, skip_unsupported=skip)
        assert not osim.skipped
        # The knee follows the coupler in the plant and the paths, its conditional and
        # moving points too (test_joint_corrections.test_mini_model_coupler_is_exact...).
        spec = build_spec(osim, BuildOptions("m"))
        assert [w.joint for w in spec.coupled_welds] == ["knee"]
    with pytest.warns(UserWarning, match="'knee_hip' .* is not honoured: knee_angle is locked "
                                         "at -10 deg"):
        spec = build_spec(osim, BuildOptions("m", lock={"knee_angle": math.radians(-10)}))
    (record,) = spec.constraints
    assert record["status"].startswith("not honoured")
    assert record["coupled_value_at_default_pose"] == pytest.approx(-0.05)
    assert {j.name: j.kind for j in spec.joints}["knee"] == "fixed"
    # Locked in the file works as --lock does.
    locked = tmp_path / "locked.osim"
    locked.write_text(path.read_text().replace(
        "<range>-2 0.2</range>\n          <clamped>false</clamped><locked>false</locked>",
        "<range>-2 0.2</range>\n          <clamped>false</clamped><locked>true</locked>"))
    with pytest.warns(UserWarning, match="knee_angle is locked at 0 deg"):
        build_spec(read_osim(locked), BuildOptions("m"))
    # The knee's joint left out with the shank: the coupling has no effect.
    spec = build_spec(osim, BuildOptions("m", keep_bodies=("thigh",)))
    assert spec.constraints[0]["status"] == "on removed bodies: no effect"
    disabled = read_osim(mini_osim(tmp_path, constraints=COUPLER.format("false")))
    spec = build_spec(disabled, BuildOptions("m"))
    assert spec.constraints[0]["status"] == "not enforced in the file: no effect"


@pytest.mark.parametrize("constraint, message", [
    ('<WeldConstraint name="knee_weld"><socket_frame1>thigh_knee</socket_frame1>'
     "<socket_frame2>/bodyset/shank</socket_frame2><frames><PhysicalOffsetFrame "
     'name="thigh_knee"><socket_parent>/bodyset/thigh</socket_parent></PhysicalOffsetFrame>'
     "</frames></WeldConstraint>", "WeldConstraint 'knee_weld' joins thigh and shank"),
    ('<PointConstraint name="p"><socket_body_1>/ground</socket_body_1><socket_body_2>'
     "/jointset/knee/shank_offset</socket_body_2></PointConstraint>",
     "PointConstraint 'p' joins ground and shank: .*leave shank out with --keep-bodies"),
    ('<ConstantDistanceConstraint name="rod"><socket_body_1>/bodyset/thigh</socket_body_1>'
     "<socket_body_2>/bodyset/nowhere</socket_body_2></ConstantDistanceConstraint>",
     "ConstantDistanceConstraint 'rod': .*cannot tell which bodies"),
])
def test_body_constraints_on_kept_bodies_are_refused(tmp_path, constraint, message):
    osim = read_osim(mini_osim(tmp_path, constraints=constraint), skip_unsupported=True)
    with pytest.raises(ModelBuildError, match=message):
        build_spec(osim, BuildOptions("m"))


def test_rigid_tendons_are_warned_about(tmp_path, capsys):
    """A RigidTendonMuscle (or ignore_tendon_compliance) gets a compliant tendon: said on
    stderr, with the stiffness, and the mapping stays in model.json."""
    base = mini_osim(tmp_path).read_text()
    rigid = tmp_path / "rigid.osim"
    rigid.write_text(base.replace("Thelen2003Muscle", "RigidTendonMuscle"))
    assert main(["import-osim", str(rigid), "--out", str(tmp_path / "r")]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line]
    assert err == ["srs-drake import-osim: warning: rigid.osim: rigid tendon in OpenSim for 1 "
                   "muscle(s): quad (RigidTendonMuscle); srs-drake has no rigid tendon and "
                   "models it with a compliant one (De Groote 2016 tendon curve, stiffness kT "
                   "35)"]
    meta = json.loads((tmp_path / "r" / "model.json").read_text())
    assert "rigid tendon becomes a compliant one" in meta["muscle_class_mapping"][
        "RigidTendonMuscle"]
    ignoring = tmp_path / "ignoring.osim"
    ignoring.write_text(base.replace("<pennation_angle_at_optimal>", "<ignore_tendon_compliance>"
                                     "true</ignore_tendon_compliance><pennation_angle_at_optimal>"))
    with pytest.warns(UserWarning, match=r"quad \(Thelen2003Muscle with ignore_tendon_compliance"):
        build_spec(read_osim(ignoring), BuildOptions("m"))
    # A muscle left out is not warned about.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        build_spec(read_osim(rigid), BuildOptions("m", keep_bodies=("thigh",)))
    assert main(["import-osim", str(mini_osim(tmp_path)), "--out", str(tmp_path / "t")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_model_info_mass_counts_every_body(tmp_path, capsys):
    """Every OpenSim body is in the total mass, whatever its name (ToyLanding's body called
    'platform'); only the platform link --root platform:BODY adds is reported apart."""
    named = tmp_path / "named.osim"
    named.write_text(mini_osim(tmp_path).read_text().replace("shank", "platform"))
    assert main(["import-osim", str(named), "--out", str(tmp_path / "n")]) == 0
    capsys.readouterr()
    assert main(["model-info", str(tmp_path / "n"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [b["name"] for b in info["bodies"]] == ["thigh", "platform"]
    assert info["total_mass_kg"] == 11.0 and info["platform"] is None
    assert main(["import-osim", str(mini_osim(tmp_path)), "--out", str(tmp_path / "p"),
                 "--root", "platform:shank"]) == 0
    capsys.readouterr()
    assert main(["model-info", str(tmp_path / "p"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert sorted(b["name"] for b in info["bodies"]) == ["shank", "thigh"]
    assert info["total_mass_kg"] == 11.0
    assert info["platform"]["name"] == "platform" and info["platform"]["mass_kg"] == 10.0
    assert main(["model-info", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert "total mass: 11.0000 kg (all 2 bodies; the platform is not included)" in out
    assert "platform: platform 10.0000 kg, sliding on joint platform_tx (added by --root " \
           "platform:shank" in out
    # A body called 'platform' cannot share the name of the platform link.
    assert main(["import-osim", str(named), "--out", str(tmp_path / "x"), "--root",
                 "platform:thigh"]) == 2
    assert "the model has a body named 'platform'" in capsys.readouterr().err


def test_recorded_source_hash_is_of_the_bytes_parsed(tmp_path):
    """import-osim records the sha256 of the bytes the reader parsed (read once), not of the
    file as it is when model.json is written: here the file changes after the read."""
    import hashlib

    from srs_drake.osim import reader

    source = mini_osim(tmp_path)
    parsed = source.read_bytes()
    real_read = reader.read_input

    def read_then_change(path, *args, **kwargs):
        file = real_read(path, *args, **kwargs)
        Path(path).write_bytes(parsed + b"\n<!-- changed after the read -->\n")
        return file

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reader, "read_input", read_then_change)
        assert main(["import-osim", str(source), "--out", str(tmp_path / "out")]) == 0
    meta = json.loads((tmp_path / "out" / "model.json").read_text())
    assert meta["source_sha256"] == hashlib.sha256(parsed).hexdigest()
    assert meta["source_sha256"] != hashlib.sha256(source.read_bytes()).hexdigest()


def test_left_out_bodies_and_joints_never_block_an_import(tmp_path, capsys):
    """A body with a non-physical inertia behind an unsupported joint (OpenSim loads such
    models) imports once --keep-bodies leaves it out; kept, each is a one-line error naming
    the element and the way out."""
    psoas = ('<Thelen2003Muscle name="psoas"><GeometryPath><PathPointSet><objects>'
             '<PathPoint name="a"><socket_parent_frame>/bodyset/thigh</socket_parent_frame>'
             '<location>0.05 0.1 0</location></PathPoint>'
             '<PathPoint name="b"><socket_parent_frame>/bodyset/thigh</socket_parent_frame>'
             '<location>0.03 -0.1 0</location></PathPoint></objects></PathPointSet>'
             '</GeometryPath><max_isometric_force>1000</max_isometric_force>'
             '<optimal_fiber_length>0.1</optimal_fiber_length>'
             '<tendon_slack_length>0.1</tendon_slack_length></Thelen2003Muscle>')
    path = mini_osim(tmp_path, knee_type="EllipsoidJoint", extra_forces=psoas)
    path.write_text(path.read_text().replace("<inertia>0.04 0.005 0.04 0 0 0</inertia>",
                                             "<inertia>1 0.005 0.04 0 0 0</inertia>"))
    osim = read_osim(path)
    for root in ("ground", "weld:thigh", "platform:thigh"):
        spec = build_spec(osim, BuildOptions("m", root=root, keep_bodies=("thigh",)))
        assert "shank" not in {link.name for link in spec.links}
        assert spec.dropped_muscles == ["quad"]
    with pytest.raises(ModelBuildError) as err:  # every problem of the kept part, one line
        build_spec(osim, BuildOptions("m"))
    message = str(err.value)
    assert "\n" not in message and message.count("mini.osim") == 1
    assert message.startswith("mini.osim: Model[mini]/BodySet/objects/Body[shank]: <inertia> 1 "
                              "0.005 0.04 0 0 0 is not a physical inertia")
    assert "; Model[mini]/JointSet/objects/EllipsoidJoint[knee]: joint type EllipsoidJoint" in (
        message)
    assert message.endswith("; to import the rest, leave shank out with --keep-bodies")
    fixed = tmp_path / "fixed_inertia.osim"
    fixed.write_text(path.read_text().replace("<inertia>1 0.005", "<inertia>0.04 0.005"))
    with pytest.raises(ModelBuildError, match=r"EllipsoidJoint\[knee\]: joint type "
                                              r"EllipsoidJoint is not supported .*leave shank "
                                              r"out with --keep-bodies"):
        build_spec(read_osim(fixed), BuildOptions("m"))
    out = tmp_path / "thigh_only"
    assert main(["import-osim", str(path), "--out", str(out), "--keep-bodies", "thigh"]) == 0
    capsys.readouterr()
    model = load_model(out)
    assert model.plant.HasBodyNamed("thigh") and not model.plant.HasBodyNamed("shank")
    assert json.loads((out / "model.json").read_text())["dropped_muscles"] == ["quad"]
    assert main(["import-osim", str(path), "--out", str(tmp_path / "all")]) == 2
    err = capsys.readouterr().err
    assert "is not a physical inertia" in err and "--keep-bodies" in err


@pytest.mark.parametrize("root", ["ground", "weld:shank"])
def test_mirrored_axes_are_exact_drake_joints(tmp_path, root):
    """A rotation ``-q + b`` (the left side's axes in Rajagopal's models: hip_l's
    ``rotation2`` is ``-hip_adduction_l``) is a Drake revolute joint about the negated axis
    after a fixed ``Rot(a, b)``: the plant's position is OpenSim's coordinate, the thigh's
    pose (no hinge above it) is exact and the muscle's length is OpenSim's exactly."""
    path = mini_osim(tmp_path)
    path.write_text(path.read_text().replace(
        '<coordinates>knee_angle</coordinates><axis>0 0 1</axis>\n            <LinearFunction '
        'name="function"><coefficients>1 0</coefficients>',
        '<coordinates>knee_angle</coordinates><axis>0 0 1</axis>\n            <LinearFunction '
        'name="function"><coefficients>-1 0.1</coefficients>'))
    osim = read_osim(path)
    out = tmp_path / "mirrored"
    assert main(["import-osim", str(path), "--out", str(out), "--root", root]) == 0
    model = load_model(out)
    plant = model.plant
    assert plant.GetJointByName("knee_angle").revolute_axis() @ [0, 0, 1] in (1.0, -1.0)
    paths = MusclePaths(plant, model.description)
    context = paths.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    nv = plant.num_velocities()
    for knee in (-1.5, -0.6, -0.2, 0.1):
        q = {"knee_angle": knee} | ({"hip_flexion": 0.3} if root == "ground" else {})
        paths.get_input_port().FixValue(context, np.r_[model.positions(q), np.zeros(nv)])
        length = paths.GetOutputPort("mtu_length").Eval(context)[0]
        assert length == pytest.approx(exact_length(osim, "quad", {"hip_flexion": 0.3} | q),
                                       abs=1e-12)
        plant.SetPositions(plant_context, model.positions(q))
        exact = body_poses_in_ground(osim, coordinate_values(osim, {"hip_flexion": 0.3} | q))
        X_Wt = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("thigh"))
        X_Ws = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("shank"))
        ours = (X_Ws.inverse() @ X_Wt).rotation().matrix()  # the knee's rotation, exact
        theirs = (np.linalg.inv(exact["shank"]) @ exact["thigh"])[:3, :3]
        np.testing.assert_allclose(ours, theirs, atol=1e-12)
