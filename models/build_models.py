"""Generate the built-in Drake models from OpenSim's gait models.

Reads ``gait10dof18musc.osim`` and ``gait2392_millard2012muscle.osim`` (from
``../shared/models`` by default; never committed) and writes, for each model,
``models/<name>/model.sdf``, ``muscles.json`` and ``model.json``, then
``models/README.md`` with the attribution, the approximations and their
errors measured against OpenSim (from the reference fixtures in
``tests/fixtures``, made by ``tests/reference/make_opensim_path_reference.py``).

- ``standing2d``: one-leg sagittal standing model (SPEC 3): the right foot
  (calcaneus, talus, toes) welded to a platform on a horizontal prismatic
  joint; ankle, knee and hip hinges; head-arms-trunk = pelvis + torso with the
  lumbar joint locked; the nine right-leg muscles of gait10dof18musc; leg
  segment masses and inertias doubled, muscle forces doubled, trunk not.
- ``standing2d_one_leg``: the same standing model for ONE leg (masses and
  muscle forces as in the OpenSim model, not doubled): for per-leg
  inverse-dynamics torques, such as OpenSim's.
- ``leg3d``: right leg of gait2392 with the pelvis welded to the world; hip
  flexion, adduction and rotation, knee, ankle (subtalar and toes locked at
  0); its 43 right-leg muscles.
- ``rajagopal_leg``: the right leg of OpenSim Moco's 3-D walking subject
  (``subject_walk_scaled.osim``, a scaled Rajagopal-based model, Apache 2.0; committed in
  ``tests/fixtures/opensim_wrapped_paths``) with the pelvis welded to the world: hip (3),
  walker knee (a best-fit hinge in the plant, exact in the paths) with its coupled patella,
  ankle and toes; its 40 right-leg muscles with their wrap cylinders.
- ``subject01_leg3d``: the right leg of the ScaleTool-scaled
  ``subject01_simbody.osim`` of OpenSim's Gait2392 example (read from
  ``../shared/data/gait2392_subject01``), with its subtalar and toe joints free
  (7 DOF, as its IK moves them): the subject's own geometry and muscle
  parameters, for its walking trial.

Run from the repository root::

    python models/build_models.py [--models-dir ../shared/models]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from srs_drake import provenance  # noqa: E402
from srs_drake.musculoskeletal.model_files import write_model_directory  # noqa: E402
from srs_drake.musculoskeletal.paths import MusclePaths  # noqa: E402
from srs_drake.musculoskeletal.plant import load_model  # noqa: E402
from srs_drake.musculoskeletal.posture import gravity_torques, solve_standing_posture  # noqa: E402
from srs_drake.osim.drake_model import BuildOptions, build_spec  # noqa: E402
from srs_drake.osim.reader import read_osim  # noqa: E402

LEG_R = ("femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r")
GENERATOR = "models/build_models.py"

MODELS = {
    "standing2d": (
        "gait10dof18musc.osim",
        BuildOptions(
            name="standing2d",
            root="platform:calcn_r",
            keep_bodies=("pelvis", "torso", *LEG_R),
            lock={"lumbar_extension": 0.0},
            mass_scale={b: 2.0 for b in LEG_R},
            force_scale={"*": 2.0},
        ),
    ),
    "standing2d_one_leg": (
        "gait10dof18musc.osim",
        BuildOptions(
            name="standing2d_one_leg",
            root="platform:calcn_r",
            keep_bodies=("pelvis", "torso", *LEG_R),
            lock={"lumbar_extension": 0.0},
        ),
    ),
    "leg3d": (
        "gait2392_millard2012muscle.osim",
        BuildOptions(
            name="leg3d",
            root="weld:pelvis",
            keep_bodies=("pelvis", *LEG_R),
            lock={"subtalar_angle_r": 0.0, "mtp_angle_r": 0.0},
        ),
    ),
    "subject01_leg3d": (
        "../data/gait2392_subject01/subject01_simbody.osim",
        BuildOptions(
            name="subject01_leg3d",
            root="weld:pelvis",
            keep_bodies=("pelvis", *LEG_R),
        ),
    ),
    "rajagopal_leg": (
        str(ROOT / "tests" / "fixtures" / "opensim_wrapped_paths" / "subject_walk_scaled.osim"),
        BuildOptions(
            name="rajagopal_leg",
            root="weld:pelvis",
            keep_bodies=("pelvis", "femur_r", "patella_r", *LEG_R[1:]),
        ),
    ),
}
# Sources with force elements that are not muscles (the Moco subject's CoordinateActuators),
# read with skip_unsupported: what is left out is listed in model.json.
SKIP_UNSUPPORTED = {"rajagopal_leg"}
STANDING = ("standing2d", "standing2d_one_leg")
FIXTURES = {"standing2d": "opensim_paths_gait10dof18musc.json",
            "standing2d_one_leg": "opensim_paths_gait10dof18musc.json",
            "leg3d": "opensim_paths_gait2392.json"}


WRAPPED_FIXTURES = {"rajagopal_leg": "opensim_wrapped_paths/subject_walk_scaled.json"}


def compare_wrapped_with_opensim(name: str) -> dict:
    """Max MTU length and moment-arm differences from OpenSim at the wrapped-path fixture's
    poses (``tests/reference/make_opensim_wrapped_path_reference.py``), this model's muscles
    and free coordinates."""
    ref = json.loads((ROOT / "tests" / "fixtures" / WRAPPED_FIXTURES[name]).read_text())
    model = load_model(ROOT / "models" / name)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    free = model.free_coordinates()
    worst_length = worst_arm = 0.0
    wrapped = 0
    for pose in ref["poses"]:
        q = model.positions({c: pose["q"][c] for c in free})
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        length = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        for i, muscle in enumerate(model.description.muscle_names):
            wrapped += bool(pose["wrapped"][muscle])
            worst_length = max(worst_length, abs(length[i] - pose["length"][muscle]))
            for j, c in enumerate(ref["free_coordinates"]):
                if c in free:
                    worst_arm = max(worst_arm, abs(arms[i, model.velocity_index(c)]
                                                   - pose["moment_arm"][muscle][j]))
    return {"poses": len(ref["poses"]), "muscles": len(model.description.muscle_names),
            "wrapped_pairs": wrapped, "max_mtu_length_error_m": worst_length,
            "max_moment_arm_error_m": worst_arm}


def compare_with_opensim(name: str) -> dict | None:
    """Max MTU length and moment-arm differences from OpenSim at the fixture poses."""
    if name in WRAPPED_FIXTURES:
        return compare_wrapped_with_opensim(name)
    if name not in FIXTURES:
        return None
    fixture = ROOT / "tests" / "fixtures" / FIXTURES[name]
    if not fixture.exists():
        return None
    ref = json.loads(fixture.read_text())
    model = load_model(ROOT / "models" / name)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    worst = {"near": [0.0, 0.0], "other": [0.0, 0.0]}
    for pose in ref["poses"]:
        q = model.positions(pose["coordinates"])
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        length = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        group = worst["near" if pose["near_upright"] else "other"]
        for i, muscle in enumerate(model.description.muscle_names):
            group[0] = max(group[0], abs(length[i] - pose["mtu_length"][muscle]))
            for c in ref["moment_arm_coordinates"]:
                group[1] = max(group[1], abs(arms[i, model.velocity_index(c)]
                                             - pose["moment_arm"][muscle][c]))
    return {"poses": len(ref["poses"]),
            "near_upright_poses": sum(p["near_upright"] for p in ref["poses"]),
            "max_mtu_length_error_m": {k: v[0] for k, v in worst.items()},
            "max_moment_arm_error_m": {k: v[1] for k, v in worst.items()},
            "muscles": len(ref["right_leg_muscles"])}


def build(name: str, models_dir: Path) -> dict:
    filename, options = MODELS[name]
    osim = read_osim(models_dir / filename, skip_unsupported=name in SKIP_UNSUPPORTED)
    spec = build_spec(osim, options)
    out = ROOT / "models" / name
    write_model_directory(spec, osim, out, GENERATOR)
    summary = {"name": name, "source": Path(filename).name if Path(filename).is_absolute()
               else filename, "links": len(spec.links),
               "muscles": len(spec.muscles), "hinges": spec.hinge_fits,
               "coupled": json.loads((out / "model.json").read_text()).get("coupled_joints", [])}
    if name in STANDING:
        model = load_model(out)
        posture = solve_standing_posture(model)
        extra = {
            "standing_posture": {
                "coordinates_rad": posture.coordinates,
                "coordinates_deg": {k: math.degrees(v) for k, v in posture.coordinates.items()},
                "com_anterior_of_ankle_m": posture.com_anterior_of_ankle_m,
                "com_height_m": posture.com_height_m,
                "trunk_lean_rad": posture.trunk_lean_rad,
                "rule": "knee -5 deg; ankle and hip solved for an upright trunk and the whole-"
                        "body center of mass 4.5 cm anterior of the ankle axis (SPEC 4)",
            },
            "gravity_torques_at_standing_posture_Nm": gravity_torques(model,
                                                                       posture.coordinates),
        }
        write_model_directory(spec, osim, out, GENERATOR, extra=extra)
        summary["posture"] = posture
    summary["opensim"] = compare_with_opensim(name)
    return summary


def readme(summaries: list[dict]) -> str:
    lines = [
        "# Built-in models",
        "",
        "Generated by `models/build_models.py` from OpenSim's example models; do not edit by "
        "hand. Each folder holds `model.sdf` (SDFormat: load it with Drake's `Parser`), "
        "`muscles.json` (muscle parameters and paths) and `model.json` (coordinates, mass "
        "properties, approximations, provenance).",
        "",
        "## Attribution and license",
        "",
        "Derived from the OpenSim models *gait10dof18musc* (a planar 10-DOF, 18-muscle gait "
        "model by Ajay Seth) and *gait2392* (Delp, Loan, Hoy, Zajac, Topp, Rosen, Thelen, "
        "Anderson and Seth; lower-extremity joints after Delp et al. 1990, IEEE Trans Biomed "
        "Eng 37:757; low back and anthropometry after Anderson and Pandy 1999, 2001; planar "
        "knee after Yamaguchi and Zajac 1989), distributed with OpenSim by the OpenSim "
        "authors under the Creative Commons Attribution 3.0 license "
        "(https://creativecommons.org/licenses/by/3.0/). Changes: bodies removed, joints "
        "re-rooted, coordinates locked, masses and forces scaled as described below. The "
        "`.osim` sources are not included.",
        "",
        "## Frames and names",
        "",
        "Link frames are the OpenSim body frames; OpenSim's ground (y up) is the SDF frame "
        "`opensim_ground`, rotated +90 deg about x so that OpenSim y is Drake's z (up) and "
        "OpenSim z (right) is Drake's -y. Revolute and prismatic joints are named after the "
        "OpenSim coordinates and keep their axes and signs (`knee_angle_r` < 0 is flexion).",
        "",
        "## The knee",
        "",
        "OpenSim's knee (a `CustomJoint`) translates the tibia along spline functions of the "
        "knee angle; Drake's joints cannot. The plant uses a fixed-axis hinge through the "
        "center of rotation that best fits the exact motion over knee angles -60..0 deg "
        "(least squares on the tibia origin). Muscle geometry does not inherit this error: "
        "`MusclePaths` adds the exact-minus-hinge translation to the path points beyond the "
        "knee, so muscle-tendon lengths and moment arms are OpenSim's.",
        "",
    ]
    for s in summaries:
        lines += [f"## {s['name']}", "", f"Source: `{s['source']}`. {s['links']} links, "
                  f"{s['muscles']} muscles.", ""]
        if s["name"] in STANDING:
            legs = ("To stand for both legs, the leg segments' masses and inertias and the "
                    "muscles' max isometric forces are doubled; the trunk is not. Use it for "
                    "the perturbation of a whole person." if s["name"] == "standing2d" else
                    "One leg as it is: masses and muscle forces not doubled, so that its "
                    "muscle torques are one leg's. Use it to fit per-leg inverse-dynamics "
                    "torques (OpenSim's ID of one leg).")
            lines += [
                "One-leg sagittal standing model (SPEC 3): the right foot (calcaneus, talus, "
                "toes, welded) fixed to a platform body that slides along x (`platform_tx`); "
                "ankle, knee and hip hinges; head-arms-trunk = pelvis + torso (lumbar locked "
                "at 0). " + legs,
                "",
            ]
            p = s["posture"]
            lines += [f"Quiet-standing posture (knee fixed at -5 deg): {p.describe()}.", ""]
        elif s["name"] == "rajagopal_leg":
            lines += [
                "Right leg of OpenSim Moco's 3-D walking subject (`subject_walk_scaled.osim` of "
                "Moco's example3DWalking, a scaled model after Rajagopal et al. 2016 with the "
                "changes of Lai et al. 2017 and Uhlrich et al. 2022; Apache License 2.0, the "
                "OpenSim and Moco authors; the file is in "
                "`tests/fixtures/opensim_wrapped_paths/`), with the pelvis welded to the "
                "world at its default pose: hip flexion, adduction, rotation, the walker knee "
                "(`knee_angle_r`, flexion positive), ankle and toes (mtp) free; the patella "
                "follows the knee through the model's CoordinateCouplerConstraint; the 40 "
                "right-leg muscles with their wrap cylinders (MusclePaths wraps them as "
                "OpenSim 4.6 does). The model's CoordinateActuators are not muscles and are "
                "left out (model.json `skipped_elements`).",
                "",
            ]
            for c in s["coupled"]:
                lines += [
                    f"Coupled patella ({c['joint']}): welded in the plant at "
                    f"{c['dependent_coordinate']} = {c['welded_at_dependent_value']:g} (its "
                    f"{c['body_mass_kg'] * 1e3:.0f} g move up to "
                    f"{c['max_mass_center_displacement_m'] * 1e3:.0f} mm over the knee's "
                    "range: the plant's only other approximation); exact in the muscle "
                    "geometry.", ""]
        else:
            subject = ("From the ScaleTool-scaled subject01 of OpenSim's Gait2392 example "
                       "(`subject01_simbody.osim`, CC BY 3.0): " if s["name"].startswith(
                           "subject01") else "")
            toes = ("subtalar and toe joints free (7 DOF, as the subject's IK moves them)"
                    if subject else "subtalar and toe joints locked at 0")
            lines += [
                subject + "Right leg of gait2392 with the pelvis welded to the world at its "
                "default pose: hip flexion, adduction, rotation (three revolute joints "
                "through massless links, body-fixed z-x-y as in OpenSim), knee, ankle; "
                f"{toes}; the 43 right-leg muscles (the three trunk muscles are left out with "
                "the torso).",
                "",
            ]
        for h in s["hinges"]:
            lo, hi = (math.degrees(v) for v in h.fit_range)
            rotation = getattr(h, "max_rotation_error_in_fit_range", None)
            lines.append(
                f"Knee hinge fit ({h.joint}): tibia-origin error at most "
                f"{h.max_error_in_fit_range * 1e3:.2f} mm over {lo:.0f}..{hi:.0f} deg and "
                f"{h.max_error_over_coordinate_range * 1e3:.2f} mm over the knee's whole range"
                + ("" if rotation is None else
                   f"; tibia orientation error at most {math.degrees(rotation):.1f} deg over "
                   f"the fit range and "
                   f"{math.degrees(h.max_rotation_error_over_coordinate_range):.1f} deg over "
                   "the whole range")
                + (" (this is the skeleton's only approximation)." if rotation is None else
                   "; muscle geometry is exact (MusclePaths follows OpenSim's knee)."))
        o = s["opensim"]
        if o and "wrapped_pairs" in o:
            lines += [
                "",
                f"Against OpenSim 4.6 ({o['poses']} poses spanning every coordinate's range, "
                f"{o['muscles']} muscles, {o['wrapped_pairs']} (pose, muscle) pairs wrapped "
                f"over a cylinder): MTU length error at most {o['max_mtu_length_error_m']:.1e} "
                f"m, moment-arm error at most {o['max_moment_arm_error_m']:.1e} m.",
            ]
        elif o:
            lines += [
                "",
                f"Against OpenSim 4.6 ({o['poses']} poses, {o['near_upright_poses']} within 20 "
                f"deg of upright, {o['muscles']} muscles): MTU length error at most "
                f"{o['max_mtu_length_error_m']['near']:.1e} m near upright and "
                f"{o['max_mtu_length_error_m']['other']:.1e} m elsewhere; moment-arm error at "
                f"most {o['max_moment_arm_error_m']['near']:.1e} m near upright and "
                f"{o['max_moment_arm_error_m']['other']:.1e} m elsewhere.",
            ]
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models-dir", type=Path, default=ROOT.parent / "shared" / "models")
    args = parser.parse_args()
    summaries = [build(name, args.models_dir) for name in MODELS]
    provenance.write_text(ROOT / "models" / "README.md", readme(summaries))
    for s in summaries:
        print(f"wrote models/{s['name']} ({s['links']} links, {s['muscles']} muscles)")


if __name__ == "__main__":
    main()
