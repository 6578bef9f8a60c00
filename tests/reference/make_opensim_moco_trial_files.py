"""A walking trial folder (IK, ID, Muscle Analysis) from OpenSim Moco's 3-D walking example.

Development script: it needs the ``opensim`` package (``pip install opensim``, made with 4.6),
which the package and its default tests do not, and the files of OpenSim Moco's
``example3DWalking`` (Apache License 2.0, the OpenSim and Moco authors; model after Rajagopal et
al. 2016, Lai et al. 2017, Uhlrich et al. 2022), read from outside the repository and never
copied into it. It writes ``srs_drake/data/moco_walk_right_stance/``, for 0.48 to 0.88 s of the
example's walk, a stance window of the right leg (its foot carries 604 to 942 N throughout; the
left foot is in swing until it strikes at 0.797 s):

``ik.mot``
    The example's coordinates (``coordinates.sto``: IK after RRA, 1 kHz,
    radians, state-path labels such as ``/jointset/hip_r/hip_flexion_r/value``)
    as OpenSim's usual Inverse Kinematics motion file: every 10th row (the
    source's own rows at 0.01 s steps, not interpolated), labels shortened to
    the coordinate names, converted with ``SimbodyEngine::convertRadiansToDegrees``
    (rotational coordinates to degrees; translations stay in m, and the coupled
    patellofemoral coordinates ``knee_angle_*_beta`` stay in rad, because
    OpenSim converts only ``Coordinate::Rotational`` columns), cropped with
    ``Storage::crop`` and written with ``Storage::print``. The source's
    ``knee_angle_*_beta`` columns hold the knee angle in degrees (57.2958 times
    it) in a radians file; they are replaced by their CoordinateCouplerConstraint's
    function of the knee angle (the identity), as assembly would place them: with
    the source's values the ID tool, which does not assemble, spins the patellae
    and gives pelvis residual forces up to 372 N. ``mtp_angle_r/l`` (free in the model)
    are not in the source; the tools hold them at their default, 0.
``id.sto``
    Output of ``InverseDynamicsTool`` (run from a setup file, as
    ``opensim-cmd run-tool`` runs it) on the same conversion of the whole trial
    (0.45 to 1.79 s, so the filter sees all of it), external loads from the
    example's ``grf_walk.xml`` (``Right_GRF`` on ``calcn_r``, ``Left_GRF`` on
    ``calcn_l``), coordinates low-pass filtered at 6 Hz as in the Gait2392
    script (``make_opensim_walking_trial_files.py``), muscles excluded, time
    0.48 to 0.88 s. Its time column is the filtered storage's; at 100 Hz it
    prints exactly as the IK's (checked within 1e-5 s).
``moco_walk_MuscleAnalysis_Length.sto``, ``..._MomentArm_<coordinate>.sto``
    Outputs of ``AnalyzeTool`` with a ``MuscleAnalysis`` (all 80 muscles;
    moment arms about the free right-leg coordinates hip_flexion_r,
    hip_adduction_r, hip_rotation_r, knee_angle_r, ankle_angle_r, mtp_angle_r;
    the model welds the subtalar joint) on ``ik.mot`` itself, unfiltered: one
    row per IK row. The tool writes 30 files; only these seven are kept.
``electromyography.sto``
    The example's processed EMG (``electromyography.sto``: 10 right-leg channels, each
    normalized to its peak, 2 kHz) cropped to the window as text: its header with ``nRows``
    set to the rows kept, its label line, and its data lines with 0.48 <= t <= 0.88 s,
    character for character (Storage would reprint the values, and the format is the
    example's, not Storage::print's).
``emg_muscles.json``
    Which muscles of the model (srs-drake's ``rajagopal_leg``) each EMG channel stands for:
    for soleus, gastrocnemius and tibialis_anterior the mapping of Moco's own
    ``exampleMocoInverse`` (``solveMocoInverseWithEMG``: soleus_r; gasmed_r and gaslat_r;
    tibant_r); for the other seven channels, which the example does not map, the muscles
    under the electrode by anatomy (srs-drake's choice, marked so in the file).

``srs_drake/data/moco_walk_right_stance/README.md`` describes the files. The script checks what it
wrote (headers, finite values, the IK values equal to the source's rows converted, the coupled
coordinates on their constraint, ID's columns and time column, the right foot loaded over the
window, the ground reactions applied, Muscle Analysis lengths and moment arms equal to
``Muscle.getLength`` and ``Muscle.computeMomentArm`` at every row) and moves the files into place
only when everything passed: they are written completely or not at all. It prints each file's
sha256, how ``id.sto`` compares with the example's own ``id_walk.sto``, and where OpenSim's
moment arms (``computeMomentArm``: the generalized forces of a unit tension) differ from
``-dL/dq`` by central differences of ``Muscle.getLength`` (gaslat_r about the knee by 16 mm:
reported, not asserted; these files are OpenSim's values).

Run from the repository root::

    python tests/reference/make_opensim_moco_trial_files.py [--data-dir DIR]

``DIR`` defaults to ``<repo>/../shared/data/moco_example3d_walking``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim
from opensim_tools import add_muscle_analysis, is_rotational, read_storage_file, run_from_setup_file

REPO = Path(__file__).resolve().parents[2]
OUT_DIR = REPO / "srs_drake" / "data" / "moco_walk_right_stance"
DEFAULT_DATA_DIR = REPO.parent / "shared" / "data" / "moco_example3d_walking"
MODEL_FILE = "subject_walk_scaled.osim"
COORDINATES_FILE = "coordinates.sto"  # IK after RRA, 1 kHz, radians, state-path labels
GRF_FILE = "grf_walk.mot"
LOADS_FILE = "grf_walk.xml"
EXAMPLE_ID_FILE = "id_walk.sto"  # the example's own ID, 1 kHz (its settings are not given)

TRIAL = "moco_walk"  # the AnalyzeTool's name: prefix of the Muscle Analysis files
T_START, T_END = 0.48, 0.88  # s; right stance (foot loaded 0.228-1.067 s)
SOURCE_RATE = 1000.0  # Hz, coordinates.sto
RATE = 100.0  # Hz, the IK file (every 10th source row)
LOWPASS_HZ = 6.0  # the ID filter, as the Gait2392 example's setup
FD_STEP = 1e-5  # rad, central differences of the lengths (reported, not asserted)
MIN_RIGHT_LOAD = 0.5  # the right vertical GRF over the window, fraction of body weight
MOMENT_ARM_COORDINATES = (
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "ankle_angle_r",
    "mtp_angle_r",
)
WHOLE_TRIAL = "coordinates_100Hz_degrees.mot"  # scratch input of the ID tool

OUTPUTS = (
    "ik.mot",
    "id.sto",
    f"{TRIAL}_MuscleAnalysis_Length.sto",
    *(f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto" for c in MOMENT_ARM_COORDINATES),
)
MA_OUTPUTS = OUTPUTS[2:]
EMG_FILE = "electromyography.sto"  # the example's EMG, 2 kHz, cropped to the window as text
EMG_MAP_FILE = "emg_muscles.json"
EMG_OUTPUTS = (EMG_FILE, EMG_MAP_FILE)
EMG_RATE = 2000.0  # Hz
EMG_MODEL = "rajagopal_leg"  # srs-drake's model of this trial (models/rajagopal_leg)
# Channel -> muscles of rajagopal_leg, and where the correspondence comes from.
MOCO_EXAMPLE = ("OpenSim Moco, exampleMocoInverse (solveMocoInverseWithEMG), "
                "opensim-core OpenSim/Examples/Moco/example3DWalking/exampleMocoInverse.cpp and "
                "Bindings/Python/examples/Moco/example3DWalking/exampleMocoInverse.py: "
                "MocoControlTrackingGoal.setReferenceLabel")
ANATOMY = ("srs-drake: the model's muscles under the channel's electrode site, by anatomy; "
           "Moco's example does not map this channel")
EMG_MUSCLES = {
    "soleus": (["soleus_r"], "moco_example"),
    "gastrocnemius": (["gasmed_r", "gaslat_r"], "moco_example"),
    "tibialis_anterior": (["tibant_r"], "moco_example"),
    "medial_hamstrings": (["semimem_r", "semiten_r"], "anatomy"),
    "biceps_femoris": (["bflh_r"], "anatomy"),  # surface EMG: the long head
    "vastus_lateralis": (["vaslat_r"], "anatomy"),
    "vastus_medius": (["vasmed_r"], "anatomy"),  # the file's label (vastus medialis)
    "rectus_femoris": (["recfem_r"], "anatomy"),
    "gluteus_maximus": (["glmax1_r", "glmax2_r", "glmax3_r"], "anatomy"),
    "gluteus_medius": (["glmed1_r", "glmed2_r", "glmed3_r"], "anatomy"),
}


def coordinate_name(label: str) -> str:
    """``/jointset/<joint>/<coordinate>/value`` -> ``<coordinate>``."""
    parts = label.strip("/").split("/")
    if len(parts) != 4 or parts[0] != "jointset" or parts[3] != "value":
        raise RuntimeError(f"{COORDINATES_FILE}: unexpected column label {label!r}")
    return parts[2]


# --------------------------------------------------------------------------
# The conversion and the tools.
# --------------------------------------------------------------------------
def couplers(model) -> list:
    """(name, dependent coordinate, independent coordinates, function) of each
    CoordinateCouplerConstraint of the model."""
    out = []
    for constraint in model.getConstraintSet():
        coupler = osim.CoordinateCouplerConstraint.safeDownCast(constraint)
        if coupler is None:
            continue
        names = coupler.getIndependentCoordinateNames()
        independent = [names.get(i) for i in range(names.getSize())]
        out.append((coupler.getName(), coupler.getDependentCoordinateName(), independent,
                    coupler.getFunction()))
    return out


def write_coordinates(data_dir: Path, work: Path) -> None:
    """The example's coordinates as a degrees motion file: the whole trial at RATE
    (scratch, for the ID tool's filter) and its window (``ik.mot``)."""
    model = osim.Model(str(data_dir / MODEL_FILE))
    model.initSystem()
    source = osim.Storage(str(data_dir / COORDINATES_FILE))
    if source.isInDegrees():
        raise RuntimeError(f"{COORDINATES_FILE}: expected radians")
    labels = source.getColumnLabels()
    short = osim.ArrayStr()
    short.append("time")
    for i in range(1, labels.getSize()):
        short.append(coordinate_name(labels.get(i)))
    step = round(SOURCE_RATE / RATE)
    out = osim.Storage()
    out.setName("Coordinates")
    out.setColumnLabels(short)
    for i in range(source.getSize()):
        vector = source.getStateVector(i)
        if round(vector.getTime() * SOURCE_RATE) % step == 0:
            out.append(vector)
    # The source's coupled coordinates (knee_angle_*_beta) hold the knee angle in
    # degrees in a radians file; put them on their constraints, in rad, as the tools
    # would have them: dependent = the coupler's function of the independent ones.
    for constraint, dependent, independent, function in couplers(model):
        column = out.getStateIndex(dependent)
        inputs = [out.getStateIndex(c) for c in independent]
        if column < 0 or min(inputs) < 0:
            raise RuntimeError(f"{COORDINATES_FILE}: no columns for {constraint}")
        x = osim.Vector(len(inputs), 0.0)
        for i in range(out.getSize()):
            vector = out.getStateVector(i)
            for k, j in enumerate(inputs):
                x.set(k, vector.getData().get(j))
            vector.getData().set(column, function.calcValue(x))
    out.setInDegrees(False)
    model.getSimbodyEngine().convertRadiansToDegrees(out)  # sets inDegrees
    if not out.printToFile(str(work / WHOLE_TRIAL), "w"):
        raise RuntimeError("Storage::print failed for the whole-trial coordinates")
    out.crop(T_START, T_END)
    if not out.printToFile(str(work / "ik.mot"), "w"):
        raise RuntimeError("Storage::print failed for ik.mot")


def run_inverse_dynamics(data_dir: Path, work: Path) -> None:
    """InverseDynamicsTool from a setup file: whole-trial coordinates filtered at 6 Hz,
    the example's external loads, muscles excluded, the window."""
    tool = osim.InverseDynamicsTool()
    tool.setName(TRIAL)
    tool.setModelFileName(str(data_dir / MODEL_FILE))
    tool.setCoordinatesFileName(str(work / WHOLE_TRIAL))
    tool.setExternalLoadsFileName(str(data_dir / LOADS_FILE))
    tool.setLowpassCutoffFrequency(LOWPASS_HZ)
    tool.setStartTime(T_START)
    tool.setEndTime(T_END)
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(str(work))
    tool.setOutputGenForceFileName("id.sto")
    setup = work / "id_setup.xml"
    tool.printToXML(str(setup))
    if not osim.InverseDynamicsTool(str(setup), True).run():
        raise RuntimeError("InverseDynamicsTool failed")


def run_muscle_analysis(data_dir: Path, work: Path) -> None:
    """AnalyzeTool from a setup file, as ``opensim-cmd run-tool`` runs it, on ``ik.mot``."""
    tool = osim.AnalyzeTool()
    tool.setName(TRIAL)
    tool.setModelFilename(str(data_dir / MODEL_FILE))
    tool.setCoordinatesFileName(str(work / "ik.mot"))
    tool.setLowpassCutoffFrequency(-1.0)  # the rows as given
    tool.setInitialTime(T_START)
    tool.setFinalTime(T_END)
    tool.setSolveForEquilibrium(False)  # lengths and moment arms are geometric
    tool.setResultsDir(str(work / "analyze"))
    add_muscle_analysis(tool, MOMENT_ARM_COORDINATES)  # all muscles, step interval 1
    run_from_setup_file(tool, work)
    for name in MA_OUTPUTS:
        os.replace(work / "analyze" / name, work / name)


def write_emg(data_dir: Path, work: Path) -> None:
    """The example's EMG cropped to [T_START, T_END] as text (rows kept unchanged), and
    the channel-to-muscle map."""
    lines = (data_dir / EMG_FILE).read_text().splitlines()
    end = lines.index("endheader")
    rows = [r for r in lines[end + 2:] if r.strip()]
    times = [float(r.split("\t")[0]) for r in rows]
    kept = [r for r, t in zip(rows, times) if T_START - 1e-9 <= t <= T_END + 1e-9]
    header = [f"nRows={len(kept)}" if h.startswith("nRows=") else h for h in lines[:end]]
    text = "\n".join([*header, *lines[end:end + 2], *kept]) + "\n"
    (work / EMG_FILE).write_text(text)
    emg_map = {
        "emg_file": EMG_FILE,
        "model": EMG_MODEL,
        "channels": {c: m for c, (m, _) in EMG_MUSCLES.items()},
        "basis": {c: b for c, (_, b) in EMG_MUSCLES.items()},
        "sources": {"moco_example": MOCO_EXAMPLE, "anatomy": ANATOMY},
        "note": ("each EMG channel is normalized so that its maximum over the whole recording "
                 "(0 to 2.3895 s) is 1 (Moco's example says so; checked); Moco's example scales "
                 "soleus, gastrocnemius and tibialis_anterior by 0.77, 0.87 and 0.37 (peak "
                 "levels from Perry and Burnfield 2010) before tracking them."),
    }
    (work / EMG_MAP_FILE).write_text(json.dumps(emg_map, indent=1) + "\n")


def check_emg(data_dir: Path, work: Path) -> dict:
    """The cropped EMG: the source's header (but nRows), labels and rows; the window's
    rows only, every 1/EMG_RATE s from T_START to T_END; the map's muscles in the model."""
    src = (data_dir / EMG_FILE).read_text().splitlines()
    out = (work / EMG_FILE).read_text().splitlines()
    s_end, o_end = src.index("endheader"), out.index("endheader")
    assert o_end == s_end and out[o_end + 1] == src[s_end + 1], "EMG header or labels differ"
    for a, b in zip(src[:s_end], out[:o_end]):
        assert a == b or (a.startswith("nRows=") and b.startswith("nRows=")), (a, b)
    rows = out[o_end + 2:]
    assert out[0:o_end].count(f"nRows={len(rows)}") == 1, "EMG nRows"
    source_rows = set(src[s_end + 2:])
    assert all(r in source_rows for r in rows), "EMG rows are not the source's"
    t = np.array([float(r.split("\t")[0]) for r in rows])
    n = round((T_END - T_START) * EMG_RATE) + 1
    assert t.size == n, (t.size, n)
    assert np.allclose(t, T_START + np.arange(n) / EMG_RATE, atol=1e-9, rtol=0)
    labels = out[o_end + 1].split("\t")
    assert labels[1:] == list(EMG_MUSCLES), labels
    data = np.array([[float(x) for x in r.split("\t")[1:]] for r in rows])
    # Normalized to each channel's peak over the whole recording (1 exactly there); the
    # processing leaves small negative values (to -0.027 in the recording).
    assert np.all(np.isfinite(data)) and data.min() > -0.05 and data.max() <= 1.0
    model_json = REPO / "models" / EMG_MODEL / "muscles.json"
    names = {m["name"] for m in json.loads(model_json.read_text())["muscles"]}
    mapped = [m for ms, _ in EMG_MUSCLES.values() for m in ms]
    assert set(mapped) <= names, sorted(set(mapped) - names)
    return {"emg_rows": int(t.size), "emg_range": (float(data.min()), float(data.max()))}


# --------------------------------------------------------------------------
# Checks of what the tools wrote.
# --------------------------------------------------------------------------
def check_outputs(data_dir: Path, work: Path) -> dict:
    model = osim.Model(str(data_dir / MODEL_FILE))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    coords = list(cs)
    coord_names = [c.getName() for c in coords]
    muscle_names = [m.getName() for m in model.getMuscles()]
    files = {name: read_storage_file(work / name) for name in OUTPUTS}
    report = {}

    for name, (header, labels, data, _) in files.items():
        assert header[1] == "version=1", name
        assert f"nRows={data.shape[0]}" in header, name
        assert f"nColumns={len(labels)}" in header, name
        assert len(labels) == data.shape[1] and labels[0] == "time", name
        assert np.all(np.isfinite(data)), f"{name}: non-finite values"
        degrees = "inDegrees=yes" if name == "ik.mot" else "inDegrees=no"
        assert degrees in header, name

    # ik.mot: the source's rows on the RATE grid, converted as OpenSim converts.
    _, src_labels, src = read_storage_file(data_dir / COORDINATES_FILE)[:3]
    _, ik_labels, ik, ik_rows = files["ik.mot"]
    assert ik_labels[1:] == [coordinate_name(lb) for lb in src_labels[1:]], ik_labels
    n = round((T_END - T_START) * RATE) + 1
    assert ik.shape[0] == n, ik.shape
    assert np.allclose(ik[:, 0], T_START + np.arange(n) / RATE, atol=1e-9, rtol=0)
    rows = [int(np.flatnonzero(np.abs(src[:, 0] - t) < 1e-9)[0]) for t in ik[:, 0]]
    motion = {c.getName(): c.getMotionType() for c in coords}
    coupled = {}
    x = osim.Vector(1, 0.0)
    for _, dependent, independent, function in couplers(model):
        assert len(independent) == 1, independent
        j = ik_labels.index(independent[0])
        values = []
        for value in src[rows, j]:
            x.set(0, float(value))
            values.append(function.calcValue(x))
        coupled[dependent] = np.array(values)
        # The source's own column: the knee angle in degrees (checked, reported).
        ratio = src[rows, ik_labels.index(dependent)] / coupled[dependent]
        report.setdefault("source_coupled_ratio", []).append(
            (dependent, float(ratio.min()), float(ratio.max())))
    worst = 0.0
    for j, c in enumerate(ik_labels[1:], start=1):
        if c in coupled:
            expected = coupled[c]
        else:
            expected = src[rows, j] * (180 / math.pi if motion[c] == 1 else 1.0)
        worst = max(worst, float(np.abs(ik[:, j] - expected).max()))
    report["ik_conversion_error"] = worst
    assert worst < 1e-7, f"ik.mot differs from the converted source by {worst}"
    assert set(coupled) == {c for c in ik_labels[1:] if motion[c] == 3}, coupled
    missing = [c for c in coord_names if c not in ik_labels]
    report["ik_missing_coordinates"] = missing

    # id.sto: every coordinate, <name>_moment for rotations, _force otherwise.
    _, id_labels, gen, _ = files["id.sto"]
    suffix = {c.getName(): "_moment" if is_rotational(c) else "_force" for c in coords}
    assert sorted(id_labels[1:]) == sorted(c + suffix[c] for c in coord_names), id_labels
    assert gen.shape[0] == ik.shape[0], (gen.shape, ik.shape)
    dt = gen[:, 0] - ik[:, 0]
    report["id_minus_ik_time"] = (float(dt.min()), float(dt.max()))
    assert np.abs(dt).max() < 1e-5, f"ID times off the IK's by {np.abs(dt).max()}"
    weight = model.getTotalMass(state) * 9.80665
    residual = np.abs(gen[:, [id_labels.index(f"pelvis_t{a}_force") for a in "xyz"]]).max()
    report["pelvis_residual_force"] = (float(residual), weight)
    assert residual < 0.1 * weight, f"pelvis residual {residual} N: were the GRF applied?"
    report["id_ranges"] = {
        c: (float(gen[:, id_labels.index(f"{c}_moment")].min()),
            float(gen[:, id_labels.index(f"{c}_moment")].max()))
        for c in MOMENT_ARM_COORDINATES}

    # The example's own ID (settings unknown), interpolated at our times: reported.
    _, ex_labels, example = read_storage_file(data_dir / EXAMPLE_ID_FILE)[:3]
    diffs = {}
    for j, name in enumerate(id_labels[1:], start=1):
        if name in ex_labels:
            ref = np.interp(gen[:, 0], example[:, 0], example[:, ex_labels.index(name)])
            diffs[name] = float(np.abs(gen[:, j] - ref).max())
    report["example_id_difference"] = diffs

    # The right foot carries the body over the whole window (the GRF file's own rows).
    _, grf_labels, grf = read_storage_file(data_dir / GRF_FILE)[:3]
    inside = (grf[:, 0] >= T_START - 1e-9) & (grf[:, 0] <= T_END + 1e-9)
    right = grf[inside, grf_labels.index("ground_force_r_vy")]
    left = grf[inside, grf_labels.index("ground_force_l_vy")]
    report["grf"] = (float(right.min()), float(right.max()), float(left.min()),
                     float(left.max()))
    assert right.min() > MIN_RIGHT_LOAD * weight, f"right foot unloaded: {right.min()} N"

    # Muscle Analysis: every muscle, on the IK's rows.
    _, _, length, ma_rows = files[f"{TRIAL}_MuscleAnalysis_Length.sto"]
    ma_times = [r.split("\t")[0] for r in ma_rows]
    assert ma_times == [r.split("\t")[0] for r in ik_rows], "Muscle Analysis grid != IK's"
    for name in MA_OUTPUTS:
        _, labels, _, rows_ = files[name]
        assert labels[1:] == muscle_names, name
        assert [r.split("\t")[0] for r in rows_] == ma_times, name
    arms = {
        c: files[f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto"][2] for c in MOMENT_ARM_COORDINATES
    }
    # Poses from the ik.mot rows (rotations from degrees), the coupled coordinates
    # placed on their constraints by assembly, as the tools' formCompleteStorages does.
    worst_length = worst_arm = worst_coupled = 0.0
    fd_gap = {}  # (muscle, coordinate) -> (|r - (-dL/dq)|, r, -dL/dq, time), worst row
    coupled_by = {}  # independent coordinate -> [(dependent, function)]
    for _, dependent, independent, function in couplers(model):
        coupled_by.setdefault(independent[0], []).append((dependent, function))
    for k in range(ik.shape[0]):
        for j, c in enumerate(ik_labels[1:], start=1):
            value = math.radians(ik[k, j]) if motion[c] == 1 else ik[k, j]
            cs.get(c).setValue(state, float(value), False)
        for c in missing:
            cs.get(c).setValue(state, cs.get(c).getDefaultValue(), False)
        model.assemble(state)
        model.realizePosition(state)
        for j, c in enumerate(ik_labels[1:], start=1):
            if motion[c] == 3:
                worst_coupled = max(worst_coupled, abs(cs.get(c).getValue(state) - ik[k, j]))
        for col, m in enumerate(model.getMuscles(), start=1):
            worst_length = max(worst_length, abs(length[k, col] - m.getLength(state)))
            for c in MOMENT_ARM_COORDINATES:
                r = m.computeMomentArm(state, cs.get(c))
                worst_arm = max(worst_arm, abs(arms[c][k, col] - r))
        # -dL/dq by central differences of Muscle.getLength (dependent coordinates
        # moved with their couplers), reported beside computeMomentArm: OpenSim's
        # moment arms come from a unit tension's generalized forces, not from dL/dq.
        for c in MOMENT_ARM_COORDINATES:
            q0 = cs.get(c).getValue(state)
            sides = []
            for q in (q0 + FD_STEP, q0 - FD_STEP):
                set_with_couplers(model, state, c, q, coupled_by)
                model.realizePosition(state)
                sides.append(np.array([m.getLength(state) for m in model.getMuscles()]))
            set_with_couplers(model, state, c, q0, coupled_by)
            minus_dl_dq = -(sides[0] - sides[1]) / (2 * FD_STEP)
            gap = np.abs(arms[c][k, 1:] - minus_dl_dq)
            for i, g in enumerate(gap):
                key = (muscle_names[i], c)
                if g > fd_gap.get(key, (0.0,))[0]:
                    fd_gap[key] = (float(g), float(arms[c][k, i + 1]), float(minus_dl_dq[i]),
                                   float(ik[k, 0]))
        model.realizePosition(state)
    report["coupled_error"] = worst_coupled
    report["fd_gap"] = fd_gap
    report["length_error"] = worst_length
    report["moment_arm_error"] = worst_arm
    assert worst_coupled < 1e-6, f"coupled coordinates off their constraint by {worst_coupled}"
    assert worst_length < 1e-6, f"lengths differ from Muscle.getLength by {worst_length}"
    assert worst_arm < 1e-6, f"moment arms differ from computeMomentArm by {worst_arm}"
    report["lengths"] = (float(length[:, 1:].min()), float(length[:, 1:].max()))
    right_muscles = [j for j, m in enumerate(muscle_names, start=1) if m.endswith("_r")]
    report["crossing"] = {
        c: int(np.sum(np.abs(arms[c][:, right_muscles]).max(axis=0) > 1e-9))
        for c in MOMENT_ARM_COORDINATES}
    left_and_other = [j for j in range(1, len(muscle_names) + 1) if j not in right_muscles]
    report["left_arms_max"] = max(
        float(np.abs(arms[c][:, left_and_other]).max()) for c in MOMENT_ARM_COORDINATES)
    return report


def set_with_couplers(model, state, name: str, value: float, coupled_by: dict) -> None:
    """Set a coordinate and the coordinates coupled to it (their functions of it)."""
    cs = model.getCoordinateSet()
    cs.get(name).setValue(state, value, False)
    x = osim.Vector(1, value)
    for dependent, function in coupled_by.get(name, ()):
        cs.get(dependent).setValue(state, function.calcValue(x), False)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=DEFAULT_DATA_DIR,
        help=f"directory holding the Moco example's files (default: {DEFAULT_DATA_DIR})",
    )
    args = parser.parse_args()
    data_dir = args.data_dir.resolve()
    for name in (MODEL_FILE, COORDINATES_FILE, GRF_FILE, LOADS_FILE, EXAMPLE_ID_FILE, EMG_FILE):
        if not (data_dir / name).is_file():
            parser.error(f"not found: {data_dir / name}")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    osim.Logger.setLevelString("error")  # the model's missing .vtp meshes

    start = time.perf_counter()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".make-", dir=OUT_DIR))
    cwd = os.getcwd()
    try:
        write_coordinates(data_dir, work)
        run_inverse_dynamics(data_dir, work)
        os.chdir(cwd)  # the tools may change it
        run_muscle_analysis(data_dir, work)
        os.chdir(cwd)
        report = check_outputs(data_dir, work)
        write_emg(data_dir, work)
        report.update(check_emg(data_dir, work))
        for name in (*OUTPUTS, *EMG_OUTPUTS):
            os.replace(work / name, OUT_DIR / name)
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    lo, hi = report["id_minus_ik_time"]
    residual, weight = report["pelvis_residual_force"]
    r_min, r_max, l_min, l_max = report["grf"]
    print(f"OpenSim {osim.GetVersionAndDate()}")
    print(f"model sha256 {sha256(data_dir / MODEL_FILE)}")
    for name, lo_, hi_ in report["source_coupled_ratio"]:
        print(f"source {name} / coupler function of the source's knee angle: {lo_:.6f} to "
              f"{hi_:.6f} (180/pi = {180 / math.pi:.6f})")
    print(f"ik.mot vs converted source <= {report['ik_conversion_error']:.1e}; coordinates "
          f"not in the source (defaults): {', '.join(report['ik_missing_coordinates'])}")
    print(f"ID - IK time in [{lo:.2e}, {hi:.2e}] s; pelvis residual force <= {residual:.1f} N "
          f"(weight {weight:.1f} N)")
    print(f"right vertical GRF {r_min:.1f} to {r_max:.1f} N, left {l_min:.1f} to {l_max:.1f} N")
    for c, (a, b) in report["id_ranges"].items():
        print(f"ID {c}: {a:.1f} to {b:.1f} N m")
    worst = sorted(report["example_id_difference"].items(), key=lambda kv: -kv[1])
    right = [kv for kv in worst if kv[0].removesuffix("_moment") in MOMENT_ARM_COORDINATES]
    print("vs the example's id_walk.sto, worst columns: "
          + ", ".join(f"{k} {v:.2f}" for k, v in worst[:4])
          + "; right leg: " + ", ".join(f"{k} {v:.2f}" for k, v in right))
    print(f"coupled coordinates vs constraint <= {report['coupled_error']:.1e} rad; "
          f"length error {report['length_error']:.1e} m, moment-arm error "
          f"{report['moment_arm_error']:.1e} m; lengths {report['lengths'][0]:.3f} to "
          f"{report['lengths'][1]:.3f} m")
    gaps = sorted(report["fd_gap"].items(), key=lambda kv: -kv[1][0])
    print("computeMomentArm vs -dL/dq (central differences): "
          + "; ".join(f"{m} {c} {g * 1e3:.2f} mm (r {r * 1e3:.2f}, -dL/dq {d * 1e3:.2f} mm "
                      f"at {t:.2f} s)" for (m, c), (g, r, d, t) in gaps if g > 1e-4)
          + f"; all others <= {max(v[0] for _, v in gaps if v[0] <= 1e-4):.1e} m")
    print("right-leg muscles with non-zero moment arms: "
          + ", ".join(f"{c} {k}" for c, k in report["crossing"].items())
          + f"; left-leg max |r| {report['left_arms_max']:.1e} m")
    print(f"EMG: {report['emg_rows']} rows, values {report['emg_range'][0]:.4f} to "
          f"{report['emg_range'][1]:.4f}")
    total = 0
    for name in (*OUTPUTS, *EMG_OUTPUTS):
        size = (OUT_DIR / name).stat().st_size
        total += size
        print(f"wrote {name} ({size} bytes) sha256 {sha256(OUT_DIR / name)}")
    print(f"total {total} bytes; run time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
