"""The bad and unusual input files of the catalogue test (``cli_catalogue.txt``).

Each file is a small edit of a good one: the package's own OpenSim-made trial
(``srs_drake/data/opensim_standing_trials/backward``), the built-in ``standing2d``
model folder, the mini .osim model of ``helpers.py``, a platform motion and an
activations file; and two named pipes (``plat_fifo.csv``, ``model_fifo_json/model.json``),
which no reader may open for reading (nothing ever writes to them). ``make_workspace``
writes them all under one folder; catalogue lines name them as ``{w}/<name>``.
"""

from __future__ import annotations

import os
import shutil
from importlib.resources import files
from pathlib import Path

import numpy as np
from helpers import MINI_OSIM, REPO

STANDING2D_MUSCLES = ("hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r",
                      "vasti_r", "gastroc_r", "soleus_r", "tib_ant_r")
TRIAL = Path(str(files("srs_drake.data"))) / "opensim_standing_trials" / "backward"
LENGTH = "trial_MuscleAnalysis_Length.sto"
ANKLE_ARMS = "trial_MuscleAnalysis_MomentArm_ankle_angle_r.sto"


def _platform_rows(t, x) -> str:
    return "".join(f"{a:.6f},{b:.9g}\n" for a, b in zip(t, x))


def _platforms(w: Path) -> None:
    t = np.linspace(0.0, 0.3, 301)
    x = -0.12 * (3 * (t / 0.3) ** 2 - 2 * (t / 0.3) ** 3)  # smoothstep, 0.12 m in 0.3 s
    good = "time,position\n" + _platform_rows(t, x)
    (w / "plat_ok.csv").write_text(good)
    (w / "plat_mm.csv").write_text("time,position\n" + _platform_rows(t, 1000 * x))
    (w / "plat_short.csv").write_text("time,position\n" + _platform_rows(t[:51], x[:51]))
    spike = x + np.where(np.abs(t - 0.15) < 1e-9, 0.002, 0.0)  # one 2 mm outlier
    (w / "plat_spike.csv").write_text("time,position\n" + _platform_rows(t, spike))
    (w / "plat_nocol.csv").write_text(good.replace("position", "force", 1))
    (w / "plat_notime.csv").write_text(good.replace("time", "t", 1))
    (w / "plat_dupcol.csv").write_text(
        "time,position,position\n" + "".join(f"{a:.6f},{b:.9g},{b:.9g}\n" for a, b in zip(t, x)))
    lines = good.splitlines(keepends=True)
    (w / "plat_nan.csv").write_text("".join(lines[:40]) + "0.039500,nan\n" + "".join(lines[41:]))
    (w / "plat_inf.csv").write_text("".join(lines[:40]) + "0.039500,inf\n" + "".join(lines[41:]))
    (w / "plat_ragged.csv").write_text("".join(lines[:40]) + "0.039500,1,2\n"
                                       + "".join(lines[41:]))
    (w / "plat_text.csv").write_text("".join(lines[:40]) + "0.039500,abc\n"
                                     + "".join(lines[41:]))
    (w / "plat_decreasing.csv").write_text("".join(lines[:40]) + lines[39] + "".join(lines[41:]))
    (w / "plat_semicolons.csv").write_text(good.replace(",", ";"))
    (w / "plat_empty.csv").write_text("")
    (w / "plat_header_only.csv").write_text("time,position\n")
    (w / "plat_three_rows.csv").write_text("".join(lines[:4]))
    (w / "plat_binary.csv").write_bytes(b"\xff\xfe\x00t\x00i\x00m\x00e")
    mot = ("platform\nversion=1\nnRows=301\nnColumns=2\ninDegrees=no\nendheader\n"
           "time\tplatform_tx\n" + "".join(f"{a:.6f}\t{b:.9g}\n" for a, b in zip(t, x)))
    (w / "plat_ok.mot").write_text(mot)
    (w / "plat_endheader_last.mot").write_text("platform\nversion=1\nendheader\n")
    (w / "plat_no_endheader.mot").write_text(mot.replace("endheader\n", ""))
    (w / "plat_truncated.mot").write_text(mot[: len(mot) // 2 - 3])
    (w / "plat_a_folder").mkdir()
    os.mkfifo(w / "plat_fifo.csv")  # a named pipe: reading it would wait for a writer
    ramp = np.zeros(1001)  # SPEC 4's peak acceleration for 0.1 s, one sample at 4 g
    ramp[50:150] = -0.45 * 9.80665
    ramp[150:250] = 0.45 * 9.80665
    ramp[400] = 4 * 9.80665
    (w / "plat_accel_spike.csv").write_text(
        "time,acceleration\n" + _platform_rows(np.linspace(0.0, 1.0, 1001), ramp))


def _activations(w: Path) -> None:
    header = "muscle,activation\n"
    rows = [f"{m},0.05\n" for m in STANDING2D_MUSCLES]
    (w / "act_unbalanced.csv").write_text(header + "".join(rows))
    (w / "act_dup.csv").write_text(header + "".join(rows) + rows[3].replace("0.05", "0.07"))
    (w / "act_missing.csv").write_text(header + "".join(rows[:-1]))
    (w / "act_unknown.csv").write_text(header + "".join(rows) + "sartorius_r,0.05\n")
    (w / "act_nan.csv").write_text(header + "".join(rows[:-1]) + "tib_ant_r,nan\n")
    (w / "act_range.csv").write_text(header + "".join(rows[:-1]) + "tib_ant_r,1.5\n")
    (w / "act_negative.csv").write_text(header + "".join(rows[:-1]) + "tib_ant_r,-0.1\n")
    (w / "act_text.csv").write_text(header + "".join(rows[:-1]) + "tib_ant_r,high\n")
    (w / "act_header.csv").write_text("name,value\n" + "".join(rows))
    (w / "act_fields.csv").write_text(header + "".join(rows[:-1]) + "tib_ant_r,0.05,0.1\n")
    (w / "act_semicolons.csv").write_text((header + "".join(rows)).replace(",", ";"))
    (w / "act_empty.csv").write_text("")
    (w / "act_binary.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")


def _edit_sto(path: Path, edit) -> None:
    """Apply ``edit(labels, data) -> (labels, data)`` to a .sto file's table."""
    lines = path.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    labels = lines[end + 1].split("\t")
    data = np.array([[float(v) for v in line.split()] for line in lines[end + 2:] if line])
    labels, data = edit(labels, data)
    body = "\n".join("\t".join(f"{v:.10g}" for v in row) for row in data)
    path.write_text("\n".join(lines[:end + 1]) + "\n" + "\t".join(labels) + "\n" + body + "\n")


def _trial(w: Path, name: str, edit=None, remove: tuple[str, ...] = ()) -> Path:
    folder = w / name
    shutil.copytree(TRIAL, folder)
    for f in remove:
        (folder / f).unlink()
    if edit is not None:
        edit(folder)
    return folder


def _scale_columns(factor: float, time_too: bool = False):
    def edit(labels, data):
        data = data.copy()
        data[:, 0 if time_too else 1:] *= factor
        return labels, data
    return edit


def _offset_columns(offset: float):
    def edit(labels, data):
        data = data.copy()
        data[:, 1:] += offset
        return labels, data
    return edit


def _trials(w: Path) -> None:
    _trial(w, "trial_ok")
    _trial(w, "trial_no_length", remove=(LENGTH,))
    _trial(w, "trial_no_ankle_arms", remove=(ANKLE_ARMS,))
    _trial(w, "trial_no_id", remove=("id.sto",))
    _trial(w, "trial_two_id", lambda f: shutil.copy(f / "id.sto", f / "id_copy.sto"))
    _trial(w, "trial_lengths_mm", lambda f: _edit_sto(f / LENGTH, _scale_columns(1000)))
    _trial(w, "trial_arms_mm", lambda f: _edit_sto(f / ANKLE_ARMS, _scale_columns(1000)))
    _trial(w, "trial_lengths_offset", lambda f: _edit_sto(f / LENGTH, _offset_columns(0.005)))
    _trial(w, "trial_arms_offset", lambda f: _edit_sto(f / ANKLE_ARMS, _offset_columns(0.01)))
    _trial(w, "trial_time_ms", lambda f: _edit_sto(f / LENGTH, _scale_columns(1000, True)))

    def renamed_moment(f):
        _edit_sto(f / "id.sto", lambda lab, d: ([x.replace("ankle_angle_r_moment", "ankle_mom")
                                                 for x in lab], d))
    _trial(w, "trial_renamed_moment", renamed_moment)

    def duplicated_column(f):
        _edit_sto(f / LENGTH, lambda lab, d: (lab + [lab[3]], np.column_stack([d, d[:, 3]])))
    _trial(w, "trial_dup_column", duplicated_column)

    def missing_muscle(f):
        _edit_sto(f / LENGTH, lambda lab, d: (lab[:-1], d[:, :-1]))
    _trial(w, "trial_missing_muscle", missing_muscle)

    def nan_value(f):
        def edit(lab, d):
            d = d.copy()
            d[10, 4] = np.nan
            return lab, d
        _edit_sto(f / LENGTH, edit)
    _trial(w, "trial_nan", nan_value)

    def truncated(f):
        text = (f / LENGTH).read_text()
        (f / LENGTH).write_text(text[: len(text) // 2])
    _trial(w, "trial_truncated", truncated)

    def short_grid(f):
        _edit_sto(f / LENGTH, lambda lab, d: (lab, d[: d.shape[0] // 2]))
    _trial(w, "trial_short_grid", short_grid)

    def no_degrees(f):
        text = (f / "ik.mot").read_text()
        (f / "ik.mot").write_text(text.replace("inDegrees=yes\n", ""))
    _trial(w, "trial_no_degrees", no_degrees)

    def degrees_garbage(f):
        text = (f / "ik.mot").read_text()
        (f / "ik.mot").write_text(text.replace("inDegrees=yes", "inDegrees=maybe"))
    _trial(w, "trial_degrees_garbage", degrees_garbage)

    def time_not_first(f):
        _edit_sto(f / "id.sto", lambda lab, d: (lab[1:] + lab[:1], np.roll(d, -1, axis=1)))
    _trial(w, "trial_time_not_first", time_not_first)

    def repeated_time(f):
        def edit(lab, d):
            d = d.copy()
            d[5, 0] = d[4, 0]
            return lab, d
        _edit_sto(f / "id.sto", edit)
    _trial(w, "trial_repeated_time", repeated_time)
    (w / "trial_empty").mkdir()
    (w / "not_a_folder.txt").write_text("a file, not a trial folder\n")


def _models(w: Path) -> None:
    source = REPO / "models" / "standing2d"

    def model(name: str, edit) -> None:
        folder = w / name
        shutil.copytree(source, folder)
        edit(folder)

    model("model_empty_sdf", lambda f: (f / "model.sdf").write_text(""))
    model("model_garbage_sdf", lambda f: (f / "model.sdf").write_text("<sdf><model>"))
    model("model_bad_json", lambda f: (f / "model.json").write_text("{not json"))
    model("model_no_muscles", lambda f: (f / "muscles.json").unlink())
    model("model_no_sdf", lambda f: (f / "model.sdf").unlink())

    def replace(file: str, old: str, new: str):
        def edit(f: Path) -> None:
            text = (f / file).read_text()
            assert old in text, (file, old)
            (f / file).write_text(text.replace(old, new, 1))
        return edit

    model("model_format", replace("model.json", '"format": "srs-drake model 1"',
                                  '"format": "something-else/9"'))
    model("model_no_coordinates", replace("model.json", '"coordinates"', '"coords"'))
    model("model_negative_force", replace("muscles.json", '"max_isometric_force": ',
                                          '"max_isometric_force": -'))
    model("model_list_json", lambda f: (f / "muscles.json").write_text("[1, 2, 3]"))
    model("model_fifo_json", lambda f: ((f / "model.json").unlink(),
                                        os.mkfifo(f / "model.json")))
    (w / "model_empty").mkdir()

    wrapped = REPO / "models" / "rajagopal_leg"

    def wrap_model(name: str, old: str, new: str) -> None:
        folder = w / name
        shutil.copytree(wrapped, folder)
        text = (folder / "muscles.json").read_text()
        assert old in text, old
        (folder / "muscles.json").write_text(text.replace(old, new, 1))

    wrap_model("model_wrap_radius", '"radius": 0.', '"radius": -0.')
    wrap_model("model_wrap_kind", '"kind": "cylinder"', '"kind": "cone"')
    wrap_model("model_wrap_object", '"object": "Gmax1_at_pelvis_r"', '"object": "Gmax9_r"')


COUPLER = """<CoordinateCouplerConstraint name="knee_hip"><isEnforced>{enforced}</isEnforced>
  <coupled_coordinates_function><LinearFunction><coefficients>-0.5 0</coefficients>
  </LinearFunction></coupled_coordinates_function>
  <independent_coordinate_names>hip_flexion</independent_coordinate_names>
  <dependent_coordinate_name>knee_angle</dependent_coordinate_name>
  <scale_factor>1</scale_factor></CoordinateCouplerConstraint>"""
"""The mini model's knee made a function of its hip, as OpenSim writes a coupler (the
patella of leg6dof9musc, the knee of Leg39): knee_angle = -0.5 hip_flexion."""

OSIM_CONSTRAINTS = {
    "osim_coupler.osim": COUPLER.format(enforced="true"),
    "osim_coupler_not_enforced.osim": COUPLER.format(enforced="false"),
    "osim_weld_constraint.osim": (
        '<WeldConstraint name="knee_weld"><socket_frame1>thigh_knee</socket_frame1>'
        "<socket_frame2>/bodyset/shank</socket_frame2><frames>"
        '<PhysicalOffsetFrame name="thigh_knee"><socket_parent>/bodyset/thigh</socket_parent>'
        "<translation>0 -0.4 0</translation></PhysicalOffsetFrame></frames></WeldConstraint>"),
    "osim_point_constraint.osim": (
        '<PointConstraint name="ankle_pin"><socket_body_1>/ground</socket_body_1>'
        "<socket_body_2>/bodyset/shank</socket_body_2><location_body_1>0 0.2 0"
        "</location_body_1><location_body_2>0 -0.4 0</location_body_2></PointConstraint>"),
    "osim_bare_constraint.osim": '<WeldConstraint name="w"/>',
}
"""Mini models with one constraint each (``helpers.MINI_OSIM``'s ConstraintSet)."""


KNEE_CYLINDER = ('<WrapCylinder name="knee_cyl"><active>true</active>'
                 "<xyz_body_rotation>0 0 0</xyz_body_rotation><translation>0 -0.4 0</translation>"
                 "<quadrant>+x</quadrant><radius>0.015</radius><length>0.1</length>"
                 "</WrapCylinder>")
QUAD_WRAP = ('<PathWrap name="quad_wrap"><wrap_object>knee_cyl</wrap_object>'
             "<method>hybrid</method><range>-1 -1</range></PathWrap>")
# One bad value each in the mini model's knee cylinder or the quad's path wrap.
WRAP_VARIANTS = {
    "osim_wrap_radius.osim": ("<radius>0.015", "<radius>-0.015"),
    "osim_wrap_length.osim": ("<length>0.1", "<length>nan"),
    "osim_wrap_quadrant.osim": ("<quadrant>+x", "<quadrant>front"),
    "osim_wrap_type.osim": ("WrapCylinder", "WrapDoubleCylinderObst"),
    "osim_wrap_unknown_object.osim": ("<wrap_object>knee_cyl", "<wrap_object>patella_cyl"),
    "osim_wrap_range.osim": ("<range>-1 -1", "<range>1 7"),
    "osim_wrap_reversed_range.osim": ("<range>-1 -1", "<range>3 2"),
    "osim_wrap_method.osim": ("<method>hybrid", "<method>fastest"),
}


MOCO_SUBJECT = REPO / "tests" / "fixtures" / "opensim_wrapped_paths" / "subject_walk_scaled.osim"


def _moco(w: Path) -> None:
    """The Moco walking subject (Rajagopal-based: walker knees, coupled patellae, wrap
    cylinders) with one change each, for the refusals of couplers and spline joints; its
    CoordinateActuators (not muscles, refused without --skip-unsupported) taken out."""
    import re

    text = re.sub(r"<CoordinateActuator name=.*?</CoordinateActuator>\s*", "",
                  MOCO_SUBJECT.read_text(), flags=re.S)

    def variant(name: str, old: str, new: str, start: str = "") -> None:
        at = text.index(old, text.index(start) if start else 0)
        (w / name).write_text(text[:at] + new + text[at + len(old):])

    variant("moco_two_independent.osim",
            "<independent_coordinate_names>knee_angle_r</independent_coordinate_names>",
            "<independent_coordinate_names>knee_angle_r hip_flexion_r"
            "</independent_coordinate_names>")
    variant("moco_spline_hip.osim", "<coefficients> 1 0</coefficients>",
            "<coefficients> 0.5 0</coefficients>", start='<CustomJoint name="hip_r">')
    # a second coupler making the knee angle a function of the hip: the patella's coupler
    # then depends on a dependent coordinate (a chain)
    start = text.index('<CoordinateCouplerConstraint name="patellofemoral_knee_angle_r_con">')
    end = text.index("</CoordinateCouplerConstraint>", start) + len(
        "</CoordinateCouplerConstraint>")
    chained = text[start:end].replace("patellofemoral_knee_angle_r_con", "knee_from_hip")
    chained = chained.replace("<independent_coordinate_names>knee_angle_r<",
                              "<independent_coordinate_names>hip_flexion_r<")
    chained = chained.replace("<dependent_coordinate_name>knee_angle_r_beta<",
                              "<dependent_coordinate_name>knee_angle_r<")
    (w / "moco_chained_coupler.osim").write_text(text[:end] + chained + text[end:])


def _osim(w: Path) -> None:
    values = {"thigh_wraps": "", "path_wraps": "", "extra_forces": "", "constraints": "",
              "knee_type": "CustomJoint", "moving_body": "shank"}
    text = MINI_OSIM.format(**values)
    (w / "mini.osim").write_text(text)

    def variant(name: str, old: str, new: str) -> None:
        assert old in text, old
        (w / name).write_text(text.replace(old, new, 1))

    variant("osim_negative_lm0.osim", "<optimal_fiber_length>0.09",
            "<optimal_fiber_length>-0.09")
    variant("osim_zero_lm0.osim", "<optimal_fiber_length>0.09", "<optimal_fiber_length>0")
    variant("osim_negative_f0.osim", "<max_isometric_force>3000",
            "<max_isometric_force>-3000")
    variant("osim_negative_lts.osim", "<tendon_slack_length>0.25",
            "<tendon_slack_length>-0.25")
    variant("osim_pennation.osim", "<pennation_angle_at_optimal>0.05",
            "<pennation_angle_at_optimal>2")
    variant("osim_nan_mass.osim", "<mass>8</mass>", "<mass>nan</mass>")
    variant("osim_bad_inertia.osim", "<inertia>0.04 0.005 0.04 0 0 0</inertia>",
            "<inertia>-1 0.005 0.04 0 0 0</inertia>")
    variant("osim_huge_mass.osim", "<mass>3</mass>", "<mass>1e300</mass>")
    variant("osim_bad_root_inertia.osim", "<inertia>0.1 0.02 0.1 0 0 0</inertia>",
            "<inertia>0.01 0.02 0.5 0 0 0</inertia>")
    variant("osim_text_mass.osim", "<mass>8</mass>", "<mass>heavy</mass>")
    (w / "osim_made_up_class.osim").write_text(text.replace("Thelen2003Muscle",
                                                            "Made2099UpMuscle"))
    variant("osim_version.osim", 'Version="40000"', 'Version="forty"')
    variant("osim_old_version.osim", 'Version="40000"', 'Version="20302"')
    variant("osim_units.osim", "<length_units>meters", "<length_units>millimeters")
    variant("osim_bad_range.osim", "<range>-2 0.2</range>", "<range>-2</range>")
    start = text.index("<Thelen2003Muscle")
    end = text.index("</Thelen2003Muscle>") + len("</Thelen2003Muscle>")
    body = text.index('<Body name="shank">')
    body_end = text.index("</Body>", body) + len("</Body>")
    (w / "osim_two_shanks.osim").write_text(text[:body_end] + text[body:body_end]
                                            + text[body_end:])
    variant("osim_two_hips.osim", 'name="knee"', 'name="hip"')
    variant("osim_two_hip_flexions.osim", 'Coordinate name="knee_angle"',
            'Coordinate name="hip_flexion"')
    variant("osim_ground_body.osim", '<Body name="thigh">', '<Body name="ground">')
    (w / "osim_limit_force.osim").write_text(MINI_OSIM.format(**(values | {
        "extra_forces": '<CoordinateLimitForce name="limit"/>'})))
    (w / "osim_two_quads.osim").write_text(text[:end] + text[start:end] + text[end:])
    for name, constraint in OSIM_CONSTRAINTS.items():
        (w / name).write_text(MINI_OSIM.format(**(values | {"constraints": constraint})))
    (w / "osim_rigid_tendon.osim").write_text(text.replace("Thelen2003Muscle",
                                                           "RigidTendonMuscle"))
    (w / "osim_schutte.osim").write_text(text.replace("Thelen2003Muscle",
                                                      "Schutte1993Muscle_Deprecated"))
    (w / "osim_contact.osim").write_text(MINI_OSIM.format(**(values | {"extra_forces": (
        '<HuntCrossleyForce name="contact"><HuntCrossleyForce::ContactParametersSet '
        'name="p"><objects/></HuntCrossleyForce::ContactParametersSet></HuntCrossleyForce>')})))
    (w / "osim_ellipsoid_knee.osim").write_text(MINI_OSIM.format(**(values | {
        "knee_type": "EllipsoidJoint"})))
    variant("osim_ignore_compliance.osim", "<pennation_angle_at_optimal>",
            "<ignore_tendon_compliance>true</ignore_tendon_compliance>"
            "<pennation_angle_at_optimal>")
    (w / "osim_platform_body.osim").write_text(text.replace("shank", "platform"))
    (w / "osim_truncated.osim").write_text(text[: len(text) // 2])
    (w / "osim_not_opensim.osim").write_text("<?xml version='1.0'?><html><body/></html>")
    (w / "osim_empty.osim").write_text("")
    (w / "osim_binary.osim").write_bytes(b"\x00\x01\x02\xff")
    wrapped = values | {"thigh_wraps": KNEE_CYLINDER, "path_wraps": QUAD_WRAP}
    (w / "mini_wrapped.osim").write_text(MINI_OSIM.format(**wrapped))
    for name, (old, new) in WRAP_VARIANTS.items():
        (w / name).write_text(MINI_OSIM.format(**(wrapped | {
            "thigh_wraps": KNEE_CYLINDER.replace(old, new),
            "path_wraps": QUAD_WRAP.replace(old, new)})))
    variant("osim_unknown_encoding.osim", 'encoding="UTF-8"', 'encoding="x-unknown"')
    variant("osim_utf16_declared_ascii.osim", 'encoding="UTF-8"', 'encoding="UTF-16"')


def _sweep(w: Path) -> None:
    """A finished two-cell sweep folder, written by the sweep's own store (no simulation):
    the inputs of the sweep-plot cases."""
    from srs_drake.sweep import store

    folder = w / "sweep_done"
    design = {"format": store.FORMAT, "design": {"parameters": ["srs_gamma"], "cells": [
        {"srs_gamma": 0.0}, {"srs_gamma": 280.8}], "base": {}}}
    store.prepare_folder(folder, design, "new")
    store.write_rows(folder, [
        {"srs_gamma": g, "cell": f"c{k}", "status": "ok", "error": "", "seconds": 1.0,
         "max_abs_angle_change_deg.0.1": v}
        for k, (g, v) in enumerate(((0.0, 2.6), (280.8, 1.3)))], ["srs_gamma"])


def _gains(w: Path) -> None:
    """Feedback gains files (``perturb --feedback``), each wrong in one way."""
    files = {
        "gains_unknown_muscle.json": '{"muscles": {"soleus": {"sway": "forward"}}}',
        "gains_bad_sway.json": '{"muscles": {"soleus_r": {"sway": "up", "position": 1}}}',
        "gains_negative.json": '{"muscles": {"soleus_r": {"sway": "forward", '
                               '"position": -1}}}',
        "gains_not_json.json": '{"muscles": {"soleus_r": ',
        "gains_long_delay.json": '{"delay_s": 0.5, "muscles": {}}',
        "gains_no_muscles.json": '{"delay_s": 0.1}',
        "gains_unknown_key.json": '{"delay": 0.1, "muscles": {}}',
    }
    for name, text in files.items():
        (w / name).write_text(text + "\n")


def make_workspace(root: Path) -> Path:
    """Write every catalogue input under ``root`` and return it."""
    root.mkdir(parents=True, exist_ok=True)
    _platforms(root)
    _activations(root)
    _trials(root)
    _models(root)
    _osim(root)
    _moco(root)
    _sweep(root)
    _gains(root)
    (root / "existing_file").write_text("not a folder\n")
    earlier = root / "earlier_results"
    earlier.mkdir()
    (earlier / "srs-drake-results.json").write_text('{"files": {}}\n')
    others = root / "other_files"
    others.mkdir()
    (others / "notes.txt").write_text("keep me\n")
    return root
