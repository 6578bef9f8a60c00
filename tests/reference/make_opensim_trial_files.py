"""Small trial files in OpenSim's own formats, written by OpenSim's own tools.

Development script: it needs the ``opensim`` package (``pip install opensim``,
made with 4.6), which the package and its default tests do not, and the model
``gait10dof18musc.osim``, which is read from outside the repository and never
copied into it. It writes to ``tests/fixtures/opensim_trial/``:

``ik.mot``
    Output of OpenSim's ``InverseKinematicsTool``. The motion is synthetic: a
    standing posture perturbed over 0.1 s, sampled at 1 kHz (pelvis_tx ramps
    forward 2 cm and hips and knees flex a few degrees, all along
    minimum-jerk ramps; the ankles oscillate a few degrees at 10 Hz; every
    other coordinate stays at its default). Virtual markers
    are fixed to the bodies of an in-memory copy of the model, their ground
    positions along that motion are written to a scratch ``.trc`` file, and
    the tool solves IK on it, so the file is the tool's real output (written
    by its ``Kinematics`` reporter through ``Storage::print``).
``id.sto``
    Output of ``InverseDynamicsTool`` on ``ik.mot``: no external loads,
    muscles excluded, no filtering of the coordinates.
``trial_MuscleAnalysis_Length.sto``, ``trial_MuscleAnalysis_MomentArm_<coordinate>.sto``
    Outputs of ``AnalyzeTool`` with a ``MuscleAnalysis`` on ``ik.mot``
    (coordinates hip_flexion_r, knee_angle_r, ankle_angle_r). The tool writes
    about twenty files; only these four are kept.

``tests/fixtures/opensim_trial/README.md`` describes the files. The script
checks what it wrote (headers, identical time columns, finite values,
agreement with OpenSim's solvers evaluated directly) and moves the files into
place only when everything passed: they are written completely or not at all.

Run from the repository root::

    python tests/reference/make_opensim_trial_files.py [--models-dir DIR]

``DIR`` defaults to ``<repo>/../shared/models``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim
from opensim_tools import (
    add_muscle_analysis,
    is_rotational,
    read_storage_file,
    run_from_setup_file,
    time_strings,
)

REPO = Path(__file__).resolve().parents[2]
OUT_DIR = REPO / "tests" / "fixtures" / "opensim_trial"
DEFAULT_MODELS_DIR = REPO.parent / "shared" / "models"
MODEL_FILE = "gait10dof18musc.osim"

TRIAL = "trial"  # AnalyzeTool name: prefix of the Muscle Analysis files
DURATION = 0.1  # s
RATE = 1000.0  # Hz; the marker, and so every output, sampling
MOMENT_ARM_COORDINATES = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
IK_ACCURACY = 1e-10  # IK reproduces the synthetic motion to ~1e-6 deg

OUTPUTS = (
    "ik.mot",
    "id.sto",
    f"{TRIAL}_MuscleAnalysis_Length.sto",
    *(f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto" for c in MOMENT_ARM_COORDINATES),
)

# Virtual markers (body, location in the body frame in m), only to drive IK.
MARKERS = {
    "pelvis": [(0.0, 0.0, 0.12), (-0.16, 0.0, 0.08), (-0.05, 0.08, -0.12)],
    "femur_r": [(0.03, -0.10, 0.07), (0.0, -0.30, 0.07)],
    "femur_l": [(0.03, -0.10, -0.07), (0.0, -0.30, -0.07)],
    "tibia_r": [(0.02, -0.10, 0.05), (0.0, -0.35, 0.05)],
    "tibia_l": [(0.02, -0.10, -0.05), (0.0, -0.35, -0.05)],
    "calcn_r": [(0.0, 0.03, 0.0), (0.20, 0.03, 0.03)],
    "calcn_l": [(0.0, 0.03, 0.0), (0.20, 0.03, -0.03)],
    "torso": [(0.05, 0.30, 0.10), (-0.10, 0.50, 0.0)],
}


# --------------------------------------------------------------------------
# The synthetic motion, analytic (SI units: rad, m) with two derivatives.
# --------------------------------------------------------------------------
def _min_jerk(t):
    """Minimum-jerk ramp 0 -> 1 over [0, DURATION]; value, d/dt, d2/dt2."""
    s = t / DURATION
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / DURATION
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / DURATION**2
    return p, dp, ddp


def _sine(t, freq):
    w = 2 * math.pi * freq
    return np.sin(w * t), w * np.cos(w * t), -(w**2) * np.sin(w * t)


def synthetic_motion(t):
    """{coordinate: (q, qdot, qddot)} for the coordinates that move."""
    ramp = _min_jerk(t)
    osc = _sine(t, 10.0)
    deg = math.pi / 180
    amplitudes = {  # coordinate: (shape, amplitude)
        "pelvis_tx": (ramp, 0.02),  # m
        "hip_flexion_r": (ramp, 3.0 * deg),
        "hip_flexion_l": (ramp, 2.0 * deg),
        "knee_angle_r": (ramp, -4.0 * deg),  # flexion is negative
        "knee_angle_l": (ramp, -3.0 * deg),
        "ankle_angle_r": (osc, 3.0 * deg),
        "ankle_angle_l": (osc, 2.0 * deg),
    }
    return {c: tuple(a * x for x in shape) for c, (shape, a) in amplitudes.items()}


def coordinate_values(model, t):
    """(n_times, n_coordinates) q, qdot, qddot in the coordinate-set order."""
    moving = synthetic_motion(t)
    coords = list(model.getCoordinateSet())
    q = np.empty((t.size, len(coords)))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    for j, c in enumerate(coords):
        if c.getName() in moving:
            q[:, j], qd[:, j], qdd[:, j] = moving[c.getName()]
        else:
            q[:, j] = c.getDefaultValue()
    return [c.getName() for c in coords], q, qd, qdd



# --------------------------------------------------------------------------
# Reading the written files (plain text, as a test would).
# --------------------------------------------------------------------------

# --------------------------------------------------------------------------
# The three tools.
# --------------------------------------------------------------------------
def write_markers(model, t, work: Path) -> Path:
    """Add the virtual markers to ``model``; write their trajectories (TRC)."""
    names = []
    for body, points in MARKERS.items():
        for i, p in enumerate(points):
            name = f"{body}_m{i}"
            names.append(name)
            model.addMarker(osim.Marker(name, model.getBodySet().get(body), osim.Vec3(*p)))
    model.finalizeConnections()
    state = model.initSystem()
    _, q, _, _ = coordinate_values(model, t)
    coords = list(model.getCoordinateSet())
    markers = model.getMarkerSet()
    table = osim.TimeSeriesTableVec3()
    table.setColumnLabels(names)
    for k, tk in enumerate(t):
        for j, c in enumerate(coords):
            c.setValue(state, float(q[k, j]), False)
        model.realizePosition(state)
        row = osim.RowVectorVec3(len(names))
        for i, name in enumerate(names):
            row[i] = markers.get(name).getLocationInGround(state)
        table.appendRow(float(tk), row)
    table.addTableMetaDataString("DataRate", repr(RATE))
    table.addTableMetaDataString("Units", "m")
    path = work / "markers.trc"
    osim.TRCFileAdapter.write(table, str(path))
    return path


def run_inverse_kinematics(model_path: Path, t, work: Path) -> None:
    model = osim.Model(str(model_path))
    trc = write_markers(model, t, work)
    tool = osim.InverseKinematicsTool()
    tool.setName(TRIAL)
    tool.setModel(model)
    tool.setMarkerDataFileName(str(trc))
    tool.setStartTime(float(t[0]))
    tool.setEndTime(float(t[-1]))
    tool.set_accuracy(IK_ACCURACY)
    tool.set_report_errors(False)
    tool.setResultsDir(str(work))
    tool.setOutputMotionFileName(str(work / "ik.mot"))
    for marker in model.getMarkerSet():
        task = osim.IKMarkerTask()
        task.setName(marker.getName())
        task.setWeight(1.0)
        tool.getIKTaskSet().cloneAndAppend(task)
    if not tool.run():
        raise RuntimeError("InverseKinematicsTool failed")


def run_inverse_dynamics(model_path: Path, t, work: Path) -> None:
    model = osim.Model(str(model_path))  # kept referenced: the tool does not own it
    tool = osim.InverseDynamicsTool()
    tool.setName(TRIAL)
    tool.setModel(model)
    tool.setCoordinatesFileName(str(work / "ik.mot"))
    tool.setLowpassCutoffFrequency(-1.0)  # no filtering
    tool.setStartTime(float(t[0]))
    tool.setEndTime(float(t[-1]))
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(str(work))
    tool.setOutputGenForceFileName("id.sto")
    if not tool.run():
        raise RuntimeError("InverseDynamicsTool failed")


def run_muscle_analysis(model_path: Path, t, work: Path) -> None:
    """AnalyzeTool from a setup file, as ``opensim-cmd run-tool`` runs it."""
    tool = osim.AnalyzeTool()
    tool.setName(TRIAL)
    tool.setModelFilename(str(model_path))
    tool.setCoordinatesFileName(str(work / "ik.mot"))
    tool.setLowpassCutoffFrequency(-1.0)
    tool.setInitialTime(float(t[0]))
    tool.setFinalTime(float(t[-1]))
    tool.setSolveForEquilibrium(False)  # lengths and moment arms are geometric
    tool.setResultsDir(str(work / "analyze"))
    add_muscle_analysis(tool, MOMENT_ARM_COORDINATES)
    run_from_setup_file(tool, work)
    for name in OUTPUTS[2:]:
        os.replace(work / "analyze" / name, work / name)


# --------------------------------------------------------------------------
# Checks of what the tools wrote.
# --------------------------------------------------------------------------
def check_outputs(model_path: Path, t, work: Path) -> None:
    model = osim.Model(str(model_path))
    coords = list(model.getCoordinateSet())
    coord_names = [c.getName() for c in coords]
    muscle_names = [m.getName() for m in model.getMuscles()]
    files = {name: read_storage_file(work / name) for name in OUTPUTS}
    n = t.size

    # Identical time columns, as text, on the intended grid.
    times = time_strings(files["ik.mot"][3])
    for name, (_, _, data, raw) in files.items():
        assert time_strings(raw) == times, f"{name}: time column differs from ik.mot"
        assert data.shape[0] == n, name
        assert np.all(np.isfinite(data)), f"{name}: non-finite values"
        assert np.allclose(data[:, 0], t, atol=1e-12, rtol=0), name

    # Headers: Storage::print's keys, the row and column counts, inDegrees.
    for name, (header, labels, data, _) in files.items():
        assert header[1] == "version=1", name
        assert f"nRows={n}" in header and f"nColumns={len(labels)}" in header, name
        assert len(labels) == data.shape[1] and labels[0] == "time", name
        degrees = "inDegrees=yes" if name == "ik.mot" else "inDegrees=no"
        assert degrees in header, name

    # ik.mot: every coordinate, degrees for rotations, matches the motion.
    _, labels, data, _ = files["ik.mot"]
    assert labels[1:] == coord_names, labels
    _, q, qd, qdd = coordinate_values(model, t)
    rot = np.array([is_rotational(c) for c in coords])
    expected = np.where(rot, np.degrees(q), q)
    ik_error = np.abs(data[:, 1:] - expected).max()
    assert ik_error < 1e-4, f"IK does not reproduce the motion ({ik_error})"

    # id.sto: one column per coordinate, <name>_moment or <name>_force.
    _, labels, data, _ = files["id.sto"]
    suffix = {c.getName(): "_moment" if is_rotational(c) else "_force" for c in coords}
    assert sorted(labels[1:]) == sorted(c + suffix[c] for c in coord_names), labels
    # Against InverseDynamicsSolver with the analytic motion, muscles off.
    for m in model.getMuscles():
        m.set_appliesForce(False)
    state = model.initSystem()
    solver = osim.InverseDynamicsSolver(model)
    u_index = []  # where each coordinate's speed sits in the system's u vector
    for c in coords:
        for other in coords:
            other.setSpeedValue(state, 0.0)
        c.setSpeedValue(state, 1.0)
        u = state.getU().to_numpy()
        u_index.append(int(np.flatnonzero(u)[0]))
    column = [labels.index(c + suffix[c]) for c in coord_names]
    ref = np.empty((n, len(coords)))
    for k in range(n):
        state.setTime(float(t[k]))
        udot = osim.Vector(state.getNU(), 0.0)
        for j, c in enumerate(coords):
            c.setValue(state, float(q[k, j]), False)
            c.setSpeedValue(state, float(qd[k, j]))
            udot.set(u_index[j], float(qdd[k, j]))
        model.realizeVelocity(state)
        tau = solver.solve(state, udot)
        ref[k] = [tau.get(i) for i in u_index]
    # The tool differentiates GCV splines of ik.mot; their end effects spoil
    # the first and last two rows, so those are left out of the comparison.
    error = np.abs(data[2:-2, column] - ref[2:-2]) / np.abs(ref).max(axis=0)
    worst = float(error.max())
    assert worst < 1e-2, f"id.sto disagrees with InverseDynamicsSolver ({worst})"

    # Muscle Analysis: every muscle a column; values match the model's own.
    for name in OUTPUTS[2:]:
        assert files[name][1][1:] == muscle_names, name
    k = n // 2
    state = model.initSystem()
    ik_row = files["ik.mot"][2][k, 1:]
    for j, c in enumerate(coords):
        c.setValue(state, float(math.radians(ik_row[j]) if rot[j] else ik_row[j]), False)
    model.realizePosition(state)
    cs = model.getCoordinateSet()
    for i, m in enumerate(model.getMuscles()):
        length = files[f"{TRIAL}_MuscleAnalysis_Length.sto"][2][k, i + 1]
        assert abs(length - m.getLength(state)) < 1e-7, m.getName()
        for c in MOMENT_ARM_COORDINATES:
            r = files[f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto"][2][k, i + 1]
            assert abs(r - m.computeMomentArm(state, cs.get(c))) < 1e-7, (m.getName(), c)
    print(
        f"checks passed: IK error {ik_error:.1e} (deg or m), "
        f"ID vs solver {worst:.1e} of the column peaks"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--models-dir",
        type=Path,
        default=DEFAULT_MODELS_DIR,
        help=f"directory holding {MODEL_FILE} (default: {DEFAULT_MODELS_DIR})",
    )
    args = parser.parse_args()
    model_path = (args.models_dir / MODEL_FILE).resolve()
    if not model_path.is_file():
        parser.error(f"model not found: {model_path}")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    osim.Logger.setLevelString("error")  # the model's missing .vtp meshes

    n = int(round(DURATION * RATE)) + 1
    t = np.arange(n) / RATE
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".make-", dir=OUT_DIR))
    cwd = os.getcwd()
    try:
        run_inverse_kinematics(model_path, t, work)
        run_inverse_dynamics(model_path, t, work)
        run_muscle_analysis(model_path, t, work)
        os.chdir(cwd)  # the tools may change it
        check_outputs(model_path, t, work)
        for name in OUTPUTS:
            os.replace(work / name, OUT_DIR / name)
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    for name in OUTPUTS:
        print(f"wrote {OUT_DIR / name}")


if __name__ == "__main__":
    main()
