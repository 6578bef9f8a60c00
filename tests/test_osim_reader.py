"""Reading .osim files: contents, agreement with OpenSim, and bad input."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import FIXTURES, mini_osim, osim_models_dir

import srs_drake
from srs_drake.osim.drake_model import BuildOptions, ModelBuildError, build_spec
from srs_drake.osim.reader import OsimImportError, parse_osim_xml, read_osim

SHARED = osim_models_dir()
needs_shared = pytest.mark.skipif(SHARED is None, reason="OpenSim source models not found")


@needs_shared
@pytest.mark.parametrize("file, fixture, n_bodies, n_coords, n_muscles", [
    ("gait10dof18musc.osim", "opensim_paths_gait10dof18musc.json", 12, 10, 18),
    ("gait2392_millard2012muscle.osim", "opensim_paths_gait2392.json", 12, 23, 92),
])
def test_gait_models_match_opensim(file, fixture, n_bodies, n_coords, n_muscles):
    model = read_osim(SHARED / file)
    ref = json.loads((FIXTURES / fixture).read_text())
    assert len(model.bodies) == n_bodies
    assert len(model.coordinates) == n_coords
    assert len(model.muscles) == n_muscles
    assert not model.skipped
    for b in ref["bodies"]:
        ours = model.bodies[b["name"]]
        assert ours.mass == b["mass"]
        np.testing.assert_array_equal(ours.mass_center, b["mass_center"])
        np.testing.assert_array_equal(ours.inertia, b["inertia_api"])
    for c in ref["coordinates"]:
        ours = model.coordinates[c["name"]]
        assert ours.default_value == pytest.approx(c["default_value"], abs=1e-15)
        np.testing.assert_allclose(ours.range, c["range"], atol=1e-15)
        assert ours.locked == c["locked"]
        assert ours.motion_type == c["motion_type"]
    # Muscle parameters against the package's table (models/extract_muscle_table.py read
    # them from the same file), and path points against the fixture's OpenSim definitions.
    table = "gait10dof18musc_right_leg.json" if "10dof" in file else "gait2392_right_leg.json"
    rows = json.loads((Path(srs_drake.__file__).parent / "data" / table).read_text())["muscles"]
    for row in rows:
        ours = model.muscle(row["name"])
        assert ours.opensim_class == row["opensim_class"], row["name"]
        for field in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                      "pennation_angle_at_optimal", "max_contraction_velocity"):
            assert getattr(ours, field) == row[field], (row["name"], field)
    for kind, points in ref["path_point_definitions"].items():
        for d in points:
            ours = next(p for p in model.muscle(d["muscle"]).path if p.name == d["name"])
            assert ours.body == d["body"], d["name"]
            if kind == "conditional":
                assert ours.coordinate == d["coordinate"], d["name"]
                np.testing.assert_allclose(ours.range, d["range"], atol=1e-15)
            else:
                assert ours.moving_coordinates == tuple(d["axes"][a]["coordinate"]
                                                        for a in "xyz"), d["name"]


def test_mini_model_contents(tmp_path):
    model = read_osim(mini_osim(tmp_path))
    assert set(model.bodies) == {"thigh", "shank"}
    assert [j.kind for j in model.joints] == ["PinJoint", "CustomJoint"]
    assert model.coordinates["hip_flexion"].default_value == 0.1
    quad = model.muscle("quad")
    assert quad.opensim_class == "Thelen2003Muscle"
    assert quad.max_contraction_velocity == 10.0  # OpenSim's default when absent
    kinds = [p.kind for p in quad.path]
    assert kinds == ["fixed", "conditional", "moving"]
    assert quad.path[1].range == (-2.0, -0.5)
    np.testing.assert_allclose(quad.path[2].location, [0.05, 0.02, 0.001])
    assert model.markers[0].name == "knee_marker"
    np.testing.assert_array_equal(model.gravity, [0, -9.80665, 0])


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(OsimImportError, match="nope.osim: no such .osim file"):
        read_osim(tmp_path / "nope.osim")
    bad = tmp_path / "bad.osim"
    bad.write_text("<OpenSimDocument><Model name='x'><BodySet></Model>")
    with pytest.raises(OsimImportError, match="bad.osim: malformed XML"):
        read_osim(bad)
    other = tmp_path / "other.osim"
    other.write_text("<svg/>")
    with pytest.raises(OsimImportError, match="not an OpenSim model"):
        read_osim(other)


def test_unknown_body_in_a_muscle_path(tmp_path):
    path = mini_osim(tmp_path, moving_body="tibia")
    with pytest.raises(OsimImportError,
                       match=r"Thelen2003Muscle\[quad\].*MovingPathPoint\[quad-P3\].*"
                             r"unknown body 'tibia'"):
        read_osim(path)


@pytest.mark.parametrize("changes, element", [
    ({"path_wraps": '<WrapCylinder name="cyl"/>'},
     r"GeometryPath/PathWrapSet/objects/WrapCylinder\[cyl\].*wrap object"),
    ({"thigh_wraps": '<WrapDoubleCylinderObst name="ball"/>'},
     r"Body\[thigh\]/WrapObjectSet/objects/WrapDoubleCylinderObst\[ball\]"),
    ({"extra_forces": '<CoordinateLimitForce name="limit"/>'},
     r"ForceSet/objects/CoordinateLimitForce\[limit\].*not a muscle"),
])
def test_unsupported_elements_stop_the_import(tmp_path, changes, element):
    path = mini_osim(tmp_path, **changes)
    with pytest.raises(OsimImportError, match=f"mini.osim: .*{element}.*not supported"):
        read_osim(path)


def test_skip_unsupported_warns_and_lists(tmp_path):
    path = mini_osim(tmp_path, path_wraps='<WrapCylinder name="cyl"/>',
                     extra_forces='<CoordinateLimitForce name="limit"/>')
    with pytest.warns(UserWarning, match="skipped unsupported elements.*WrapCylinder"):
        model = read_osim(path, skip_unsupported=True)
    assert len(model.skipped) == 2
    assert any("CoordinateLimitForce[limit]" in s for s in model.skipped)
    # A wrap would change the muscle's path: the whole muscle is left out, never kept with
    # part of its geometry.
    assert model.muscles == []
    assert any("WrapCylinder" in s and "whole muscle is left out" in s for s in model.skipped)


def test_skipping_never_changes_a_kept_joint(tmp_path):
    """A function that shapes a joint cannot be skipped: an error even with
    --skip-unsupported."""
    text = mini_osim(tmp_path).read_text().replace(
        '<SimmSpline name="function"><x>-2 -1 0 0.2</x><y>0.004 0.002 -0.003 -0.004</y>'
        '</SimmSpline>', '<StepFunction name="function"/>')
    path = tmp_path / "step.osim"
    path.write_text(text)
    model = read_osim(path, skip_unsupported=True)  # refused only if the knee is kept:
    with pytest.raises(ModelBuildError, match="StepFunction is not supported .*geometry.*; "
                                              "to import the rest, leave shank out with "
                                              "--keep-bodies"):
        build_spec(model, BuildOptions("m"))
    assert build_spec(model, BuildOptions("m", keep_bodies=("thigh",))).links


def test_bad_values_name_the_element(tmp_path):
    path = mini_osim(tmp_path)
    path.write_text(path.read_text().replace("<mass>3</mass>", "<mass>heavy</mass>"))
    with pytest.raises(OsimImportError, match=r"Body\[shank\]: <mass> is not a number"):
        read_osim(path)


def test_constraints_are_read_for_what_they_join(tmp_path):
    """Constraints are never skipped by the reader (build_spec refuses those on kept
    bodies): a coupler's coordinates, the bodies behind another's sockets, as OpenSim 4
    writes them (leg6dof9musc's pat_angle_r; bouncing_block's PointOnLineConstraint)."""
    constraints = (
        '<CoordinateCouplerConstraint name="c"><isEnforced>true</isEnforced>'
        "<coupled_coordinates_function><SimmSpline><x>-1 0 1.5</x><y>0 -0.1 -1</y></SimmSpline>"
        "</coupled_coordinates_function><independent_coordinate_names>hip_flexion"
        "</independent_coordinate_names><dependent_coordinate_name>knee_angle"
        "</dependent_coordinate_name><scale_factor>2</scale_factor>"
        "</CoordinateCouplerConstraint>"
        '<PointOnLineConstraint name="line"><isEnforced>false</isEnforced>'
        "<socket_line_body>/ground</socket_line_body><socket_follower_body>/bodyset/shank"
        "</socket_follower_body></PointOnLineConstraint>"
        '<WeldConstraint name="w"/>')
    for skip in (False, True):
        model = read_osim(mini_osim(tmp_path, constraints=constraints), skip_unsupported=skip)
        assert not model.skipped
        coupler, line, weld = model.constraints
        assert (coupler.kind, coupler.dependent, coupler.independent) == (
            "CoordinateCouplerConstraint", "knee_angle", ("hip_flexion",))
        assert coupler.scale_factor == 2 and float(coupler.function.value(0.0)) == -0.1
        assert (line.bodies, line.enforced) == (("ground", "shank"), False)
        assert weld.bodies is None and weld.enforced
    bad = mini_osim(tmp_path, constraints=constraints.replace(
        "<dependent_coordinate_name>knee_angle", "<dependent_coordinate_name>knee"))
    with pytest.raises(OsimImportError, match=r"CoordinateCouplerConstraint\[c\]: unknown "
                                              "coordinate 'knee'"):
        read_osim(bad)


def test_element_names_with_double_colons_parse(tmp_path):
    """OpenSim writes ``HuntCrossleyForce::ContactParametersSet``; a namespace-aware parser
    refuses it, srs-drake reads it (the contact force itself is then an unsupported force)."""
    contact = ('<HuntCrossleyForce name="contact"><HuntCrossleyForce::ContactParametersSet '
               'name="contact_parameters"><objects><HuntCrossleyForce::ContactParameters>'
               '<stiffness>1e6</stiffness></HuntCrossleyForce::ContactParameters></objects>'
               '</HuntCrossleyForce::ContactParametersSet></HuntCrossleyForce>')
    path = mini_osim(tmp_path, extra_forces=contact)
    with pytest.raises(OsimImportError, match=r"ForceSet/objects/HuntCrossleyForce\[contact\]"
                                              ".*not a muscle.*not supported"):
        read_osim(path)
    with pytest.warns(UserWarning, match="HuntCrossleyForce"):
        model = read_osim(path, skip_unsupported=True)
    assert [m.name for m in model.muscles] == ["quad"]
    root = parse_osim_xml(path.read_text(), "mini.osim")
    tags = {e.tag for e in root.iter()}
    assert {"HuntCrossleyForce::ContactParametersSet",
            "HuntCrossleyForce::ContactParameters"} <= tags
    # A real XML error still names the file's own line and column.
    lines = path.read_text().splitlines()
    n = next(i for i, line in enumerate(lines) if "HuntCrossleyForce::ContactParametersSet" in line)
    lines[n] = lines[n].replace("</HuntCrossleyForce::ContactParametersSet>", "")
    bad = tmp_path / "bad.osim"
    bad.write_text("\n".join(lines))
    with pytest.raises(OsimImportError, match=rf"bad.osim: malformed XML: mismatched tag: line "
                                              rf"{n + 1}, column"):
        read_osim(bad)


@pytest.mark.parametrize("version, release", [("20302", "2.x"), ("30000", "3.x")])
def test_old_opensim_files_say_what_to_do(tmp_path, version, release):
    path = mini_osim(tmp_path)
    path.write_text(path.read_text().replace('Version="40000"', f'Version="{version}"'))
    with pytest.raises(OsimImportError) as err:
        read_osim(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f'mini.osim: an OpenSim {release} file (<OpenSimDocument '
                              f'Version="{version}">)')
    assert "open the model in OpenSim 4 and save it" in message
    assert "opensim-cmd update-file mini.osim new.osim" in message


def test_deprecated_muscle_classes_are_mapped_with_a_warning(tmp_path):
    base = mini_osim(tmp_path).read_text()
    for cls in ("Schutte1993Muscle_Deprecated", "Delp1990Muscle_Deprecated"):
        path = tmp_path / f"{cls}.osim"
        path.write_text(base.replace("Thelen2003Muscle", cls))
        with pytest.warns(UserWarning, match=f"1 muscle\\(s\\) of the deprecated OpenSim class "
                                             f"{cls} \\(quad\\) mapped"):
            (quad,) = read_osim(path).muscles
        assert quad.opensim_class == cls and quad.max_isometric_force == 3000
        assert quad.max_contraction_velocity == 10.0
    # Thelen2003Muscle_Deprecated's own Vmax (full activation) is its maximum contraction
    # velocity; its max_contraction_velocity is not used (OpenSim's computeActuation).
    path = tmp_path / "thelen_old.osim"
    path.write_text(base.replace("Thelen2003Muscle", "Thelen2003Muscle_Deprecated").replace(
        "<pennation_angle_at_optimal>", "<Vmax>8</Vmax><max_contraction_velocity>12"
        "</max_contraction_velocity><pennation_angle_at_optimal>"))
    with pytest.warns(UserWarning, match="Thelen2003Muscle_Deprecated"):
        (quad,) = read_osim(path).muscles
    assert quad.max_contraction_velocity == 8.0
    path.write_text(path.read_text().replace("<Vmax>8</Vmax>", ""))
    with pytest.warns(UserWarning, match="Thelen2003Muscle_Deprecated"):
        (quad,) = read_osim(path).muscles
    assert quad.max_contraction_velocity == 10.0  # OpenSim's default Vmax, not the 12
    # Not warned about: the current classes.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_osim(mini_osim(tmp_path))
    # MeyerFregly2016Muscle is refused by name.
    path = tmp_path / "meyer.osim"
    path.write_text(base.replace("Thelen2003Muscle", "MeyerFregly2016Muscle"))
    with pytest.raises(OsimImportError, match="muscle class MeyerFregly2016Muscle .*'quad'"):
        read_osim(path)


def test_left_out_problems_are_recorded_not_refused(tmp_path):
    """A non-physical inertia or an unsupported joint is refused only when kept
    (``build_spec``); the reader records it."""
    path = mini_osim(tmp_path, knee_type="EllipsoidJoint")
    path.write_text(path.read_text().replace("<inertia>0.04 0.005 0.04 0 0 0</inertia>",
                                             "<inertia>1 0.005 0.04 0 0 0</inertia>"))
    model = read_osim(path)
    assert "Body[shank]: <inertia> 1 0.005 0.04 0 0 0 is not a physical inertia" in (
        model.bodies["shank"].problem)
    assert model.bodies["thigh"].problem is None
    knee = next(j for j in model.joints if j.name == "knee")
    assert "JointSet/objects/EllipsoidJoint[knee]: joint type EllipsoidJoint is not " \
           "supported" in knee.problem
