"""Muscle path lengths and moment arms of two ScaleTool-scaled models along a walking trial.

Development script: it needs the ``opensim`` package (``pip install opensim``,
made with 4.6), which the package and its default tests do not, OpenSim's
Gait2392 example data of subject01 and the model ``gait10dof18musc.osim``
(CC BY 3.0, the OpenSim authors), which are read from outside the repository
and never copied into it. OpenSim's ScaleTool wraps every scaled joint
translation and moving path point function in a ``MultiplierFunction``; these
reference values check that a model importer reads such files exactly. It
writes to ``tests/fixtures/opensim_scaled_paths/``:

``gait10dof18musc_scaled.osim``
    Output of OpenSim's ``ScaleTool`` on ``gait10dof18musc.osim``: manual
    scale factors only (``ScaleSet``, some of them non-uniform; see
    ``SCALE_FACTORS``), ``preserve_mass_distribution`` on, subject mass 80 kg,
    no markers. The tool is run from a setup file, as ``opensim-cmd run-tool``
    runs it; the setup has no ``MarkerPlacer`` section, because with one whose
    ``apply`` is false ``ScaleTool::run`` reports failure after scaling.
``paths.json``
    For ``subject01_simbody.osim`` (the example's ScaleTool output of
    gait2392, read in place) and for ``gait10dof18musc_scaled.osim``: at 22
    poses, every 10th row of the example's ``subject01_walk1_ik.mot`` (0.5 to
    4.0 s), the coordinate values as set in OpenSim (IK columns, degrees
    converted to radians, not clamped; coordinates the IK lacks stay at their
    defaults), every muscle's musculotendon length ``Muscle.getLength`` and
    its moment arms ``Muscle.computeMomentArm`` about the free coordinates of
    its leg (``_r`` muscles about the right leg's, ``_l`` about the left's).
    Floats rounded to 12 significant digits. Provenance: OpenSim version,
    sha256 of every source file and of the scaled model, the scale factors.

``tests/fixtures/opensim_scaled_paths/README.md`` describes the files. The
script checks what it made (ScaleTool's success, the scaled model's total mass
and its ``MultiplierFunction`` scales against the factors, every coordinate
value read back equal to the value set, finite values, lengths that changed
with scaling) and moves the files into place only when everything passed:
they are written completely or not at all. A second run gives byte-identical
files.

Run from the repository root::

    python tests/reference/make_opensim_scaled_path_reference.py [--data-dir DIR] [--models-dir DIR]

``--data-dir`` defaults to ``<repo>/../shared/data/gait2392_subject01``,
``--models-dir`` to ``<repo>/../shared/models``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import opensim as osim

REPO = Path(__file__).resolve().parents[2]
OUT_DIR = REPO / "tests" / "fixtures" / "opensim_scaled_paths"
DEFAULT_DATA_DIR = REPO.parent / "shared" / "data" / "gait2392_subject01"
DEFAULT_MODELS_DIR = REPO.parent / "shared" / "models"
SCRIPT = "tests/reference/make_opensim_scaled_path_reference.py"

SUBJECT_MODEL = "subject01_simbody.osim"
IK_FILE = "subject01_walk1_ik.mot"
GENERIC_MODEL = "gait10dof18musc.osim"
SCALED_MODEL = "gait10dof18musc_scaled.osim"
OUTPUT_JSON = "paths.json"

ROW_STEP = 10  # every 10th IK row: 22 poses over 0.5 to 4.0 s
SIGNIFICANT_DIGITS = 12

# ScaleTool settings for gait10dof18musc: manual scale factors (x, y, z) per
# body, some non-uniform, so that the x, y and z MultiplierFunctions differ.
SUBJECT_MASS = 80.0  # kg
SCALE_FACTORS = {
    "pelvis": (1.03, 1.03, 1.03),
    "femur_r": (1.06, 1.10, 1.08),
    "tibia_r": (0.95, 0.93, 0.97),
    "talus_r": (1.10, 1.10, 1.10),
    "calcn_r": (1.10, 1.10, 1.10),
    "toes_r": (1.10, 1.10, 1.10),
    "femur_l": (1.06, 1.10, 1.08),
    "tibia_l": (0.95, 0.93, 0.97),
    "talus_l": (1.10, 1.10, 1.10),
    "calcn_l": (1.10, 1.10, 1.10),
    "toes_l": (1.10, 1.10, 1.10),
    "torso": (1.05, 1.05, 1.05),
}

GAIT2392_LEG = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle",
                "ankle_angle", "subtalar_angle", "mtp_angle")
GAIT10DOF_LEG = ("hip_flexion", "knee_angle", "ankle_angle")

CONVENTIONS = {
    "coordinates": "Coordinate.getValue after Coordinate.setValue(state, value, false): "
                   "rad for rotations, m for translations",
    "mtu_length": "Muscle.getLength(state), m",
    "moment_arm": "Muscle.computeMomentArm(state, coordinate), m per rad; r = -dL/dq; "
                  "muscles named *_r about the right leg's coordinates, *_l about the "
                  "left's (the trunk muscles ercspn/intobl/extobl too: zero)",
    "rounding": f"floats rounded to {SIGNIFICANT_DIGITS} significant digits",
}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _round(x: float) -> float:
    return float(f"{float(x):.{SIGNIFICANT_DIGITS}g}")


def _multiplier_functions(path: Path) -> int:
    return path.read_text().count("<MultiplierFunction")


# --------------------------------------------------------------------------
# The walking trial's IK (plain text, degrees).
# --------------------------------------------------------------------------
def read_ik(path: Path):
    """(column labels without time, [(time, {label: value})]) of every row."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    assert "inDegrees=yes" in lines[:end], "IK file not in degrees"
    labels = lines[end + 1].split("\t")
    assert labels[0] == "time", labels[0]
    rows = []
    for line in lines[end + 2:]:
        if not line.strip():
            continue
        values = [float(v) for v in line.split("\t")]
        assert len(values) == len(labels), line
        rows.append((values[0], dict(zip(labels[1:], values[1:]))))
    return labels[1:], rows


# --------------------------------------------------------------------------
# ScaleTool on gait10dof18musc.
# --------------------------------------------------------------------------
def run_scale_tool(generic_model: Path, work: Path) -> Path:
    """Scale ``generic_model`` with manual factors; return the scaled model's path."""
    tool = osim.ScaleTool()
    tool.setName(Path(SCALED_MODEL).stem)  # becomes the scaled model's name
    tool.setSubjectMass(SUBJECT_MASS)
    tool.getGenericModelMaker().setModelFileName(str(generic_model))
    scaler = tool.getModelScaler()
    scaler.setApply(True)
    order = osim.ArrayStr()
    order.append("manualScale")
    scaler.setScalingOrder(order)
    scaler.setPreserveMassDist(True)
    scale_set = scaler.getScaleSet()
    for body, factors in SCALE_FACTORS.items():
        scale = osim.Scale()
        scale.setName(body)
        scale.setSegmentName(body)
        scale.setScaleFactors(osim.Vec3(*factors))
        scale.setApply(True)
        scale_set.cloneAndAppend(scale)
    scaler.setOutputModelFileName(SCALED_MODEL)  # relative to the setup file's folder
    setup = work / "scale_setup.xml"
    tool.printToXML(str(setup))
    # Drop the MarkerPlacer section: ScaleTool::run calls MarkerPlacer::processModel
    # whenever the section is present, and that returns false when apply is false.
    text = setup.read_text()
    text, n = re.subn(r"\n\s*<!--[^\n]*-->\s*<MarkerPlacer>.*?</MarkerPlacer>", "", text,
                      flags=re.S)
    assert n == 1, "MarkerPlacer section not found in the ScaleTool setup"
    setup.write_text(text)
    # Its "Marker placement parameters disabled" message (logged as an error) is expected.
    if not osim.ScaleTool(str(setup)).run():
        raise RuntimeError("ScaleTool failed")
    scaled = work / SCALED_MODEL
    if not scaled.is_file():
        raise RuntimeError(f"ScaleTool wrote no {SCALED_MODEL}")
    return scaled


def check_scaled_model(generic_path: Path, scaled_path: Path) -> int:
    """Mass, knee MultiplierFunction scales, lengths changed; the MultiplierFunction count."""
    generic, scaled = osim.Model(str(generic_path)), osim.Model(str(scaled_path))
    mass = sum(b.getMass() for b in scaled.getBodySet())
    assert abs(mass - SUBJECT_MASS) < 1e-9, f"scaled model's mass {mass} kg"
    for side in "rl":
        joint = osim.CustomJoint.safeDownCast(scaled.getJointSet().get(f"knee_{side}"))
        st = joint.getSpatialTransform()
        for k in range(3):
            fn = osim.MultiplierFunction.safeDownCast(st.getTransformAxis(3 + k).getFunction())
            assert fn is not None, f"knee_{side} translation {k + 1} is not a MultiplierFunction"
            expected = SCALE_FACTORS[f"femur_{side}"][k]
            assert abs(fn.getScale() - expected) < 1e-15, (side, k, fn.getScale())
    gs, ss = generic.initSystem(), scaled.initSystem()
    generic.realizePosition(gs)
    scaled.realizePosition(ss)
    changed = [m.getName() for m in scaled.getMuscles()
               if abs(m.getLength(ss) - generic.getMuscles().get(m.getName()).getLength(gs))
               > 1e-3]
    assert len(changed) == scaled.getMuscles().getSize(), "some lengths did not change"
    count = _multiplier_functions(scaled_path)
    assert count > 0, "no MultiplierFunction in the scaled model"
    return count


# --------------------------------------------------------------------------
# Lengths and moment arms at the trial's poses.
# --------------------------------------------------------------------------
def record_model(model_path: Path, ik_labels, ik_rows, leg: tuple[str, ...]) -> dict:
    model = osim.Model(str(model_path))
    default_state = model.initSystem()
    coords = model.getCoordinateSet()
    coordinate_names = [c.getName() for c in coords]
    ma_coords = {side: [f"{c}_{side}" for c in leg] for side in "rl"}
    for side in "rl":
        for name in ma_coords[side]:
            assert not coords.get(name).getDefaultLocked(), f"{name} is locked"
    muscles = [m.getName() for m in model.getMuscles()]
    assert all(n[-2:] in ("_r", "_l") for n in muscles), muscles
    from_ik = [c for c in coordinate_names if c in ik_labels]
    poses = []
    for t, row in ik_rows:
        state = osim.State(default_state)
        for c in coords:
            name = c.getName()
            if name not in row:
                continue  # stays at its default value
            value = math.radians(row[name]) if c.getMotionType() == 1 else row[name]
            if c.getLocked(state):
                c.setLocked(state, False)
            c.setValue(state, value, False)
            assert c.getValue(state) == value, (name, c.getValue(state), value)
        model.realizePosition(state)
        q = {c.getName(): _round(c.getValue(state)) for c in coords}
        lengths, moment_arms = {}, {}
        for m in model.getMuscles():
            name = m.getName()
            lengths[name] = _round(m.getLength(state))
            moment_arms[name] = {c: _round(m.computeMomentArm(state, coords.get(c)))
                                 for c in ma_coords[name[-1]]}
        values = list(q.values()) + list(lengths.values()) + [
            v for r in moment_arms.values() for v in r.values()]
        assert all(math.isfinite(v) for v in values), f"non-finite value at t = {t}"
        poses.append({"time": t, "coordinates": q, "mtu_length": lengths,
                      "moment_arm": moment_arms})
    return {
        "model_name": model.getName(),
        "coordinates_from_ik": from_ik,
        "coordinates_at_default": [c for c in coordinate_names if c not in from_ik],
        "muscles": muscles,
        "moment_arm_coordinates": ma_coords,
        "poses": poses,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", type=Path, default=DEFAULT_DATA_DIR,
                        help=f"folder of {SUBJECT_MODEL} and {IK_FILE} "
                             f"(default: {DEFAULT_DATA_DIR})")
    parser.add_argument("--models-dir", type=Path, default=DEFAULT_MODELS_DIR,
                        help=f"folder of {GENERIC_MODEL} (default: {DEFAULT_MODELS_DIR})")
    args = parser.parse_args()
    subject_path = (args.data_dir / SUBJECT_MODEL).resolve()
    ik_path = (args.data_dir / IK_FILE).resolve()
    generic_path = (args.models_dir / GENERIC_MODEL).resolve()
    for path in (subject_path, ik_path, generic_path):
        if not path.is_file():
            parser.error(f"not found: {path}")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    osim.Logger.setLevelString("error")  # the models' missing .vtp meshes
    start = time.perf_counter()

    ik_labels, ik_rows = read_ik(ik_path)
    rows = ik_rows[::ROW_STEP]
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".make-", dir=OUT_DIR))
    cwd = os.getcwd()
    try:
        scaled_path = run_scale_tool(generic_path, work)
        os.chdir(cwd)  # in case the tool changed it
        n_multiplier = check_scaled_model(generic_path, scaled_path)
        models = {}
        for key, path, leg, read_from in (
            ("subject01", subject_path, GAIT2392_LEG,
             f"<repo>/../shared/data/gait2392_subject01/{SUBJECT_MODEL} (not in the repository)"),
            ("gait10dof18musc_scaled", scaled_path, GAIT10DOF_LEG,
             f"tests/fixtures/opensim_scaled_paths/{SCALED_MODEL}"),
        ):
            models[key] = {
                "file": path.name,
                "read_from": read_from,
                "sha256": _sha256(path),
                "multiplier_functions": _multiplier_functions(path),
                **record_model(path, ik_labels, rows, leg),
            }
        assert models["gait10dof18musc_scaled"]["multiplier_functions"] == n_multiplier
        data = {
            "description": "Musculotendon lengths and moment arms computed by OpenSim for two "
                           "ScaleTool-scaled models (MultiplierFunction joint translations and "
                           "moving path points) at poses of the subject01 walking trial.",
            "provenance": {
                "opensim": osim.GetVersionAndDate(),
                "script": SCRIPT,
                "sources": {
                    SUBJECT_MODEL: {"sha256": _sha256(subject_path),
                                    "from": "OpenSim Gait2392 example, subject01 (CC BY 3.0)"},
                    IK_FILE: {"sha256": _sha256(ik_path),
                              "from": "OpenSim Gait2392 example, subject01 (CC BY 3.0)"},
                    GENERIC_MODEL: {"sha256": _sha256(generic_path),
                                    "from": "OpenSim gait10dof18musc model (CC BY 3.0)"},
                },
                "poses": f"every {ROW_STEP}th row of {IK_FILE} from the first "
                         f"({len(rows)} rows, {rows[0][0]} to {rows[-1][0]} s)",
                "scale_tool": {
                    "generic_model": GENERIC_MODEL,
                    "output_model": SCALED_MODEL,
                    "subject_mass": SUBJECT_MASS,
                    "preserve_mass_distribution": True,
                    "scaling_order": ["manualScale"],
                    "marker_placer": "none (no MarkerPlacer section in the setup)",
                    "scale_factors": {b: list(f) for b, f in SCALE_FACTORS.items()},
                    "unlisted_bodies": "factor 1",
                },
            },
            "conventions": CONVENTIONS,
            "models": models,
        }
        (work / OUTPUT_JSON).write_text(json.dumps(data, indent=1) + "\n")
        for name in (SCALED_MODEL, OUTPUT_JSON):
            os.replace(work / name, OUT_DIR / name)
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    print(f"{SCALED_MODEL}: {n_multiplier} MultiplierFunction elements; "
          f"subject01: {models['subject01']['multiplier_functions']}")
    for name in (SCALED_MODEL, OUTPUT_JSON):
        path = OUT_DIR / name
        print(f"wrote {path} ({path.stat().st_size} bytes, sha256 {_sha256(path)[:16]})")
    print(f"done in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
