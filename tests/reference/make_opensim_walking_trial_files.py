"""A real walking trial's IK, ID and Muscle Analysis files, written by OpenSim's own tools.

Development script: it needs the ``opensim`` package (``pip install opensim``, made with 4.6),
which the package and its default tests do not, and OpenSim's Gait2392 example data of subject01
(CC BY 3.0, the OpenSim authors), which are read from outside the repository and never copied
into it. It writes to ``srs_drake/data/subject01_walk1/`` (installed with the package: the study
fits it), for 0.6 to 1.4 s of walking trial 1, the right leg's stance (its foot is loaded from
0.598 to 1.428 s; the left foot is off the ground from 0.813 to 1.225 s, so the window holds
the right single stance and the two double-support phases around it):

``ik.mot``
    The example's Inverse Kinematics (``subject01_walk1_ik.mot``, 60 Hz,
    degrees) over 0.6 to 1.4 s: read with OpenSim's ``Storage``, cropped
    with ``Storage::crop`` and written with ``Storage::print`` (no marker
    file is available to rerun ``InverseKinematicsTool``). Its 49 data rows
    are the source's rows, character for character.
``id.sto``
    Output of ``InverseDynamicsTool`` with the settings of the example's setup
    file (``subject01_Setup_InverseDynamics.xml``: the whole-trial IK file,
    the ground reaction forces of ``subject01_walk1_grf.xml``, coordinates
    low-pass filtered at 6 Hz) over 0.6 to 1.4 s, muscles excluded. The
    filter pads and resamples the coordinates, so its time column is the
    filtered one: about 1e-6 s before the IK's times, not equal to them.
``subject01_walk1_MuscleAnalysis_Length.sto``, ``..._MomentArm_<coordinate>.sto``
    Outputs of ``AnalyzeTool`` with a ``MuscleAnalysis`` (all 92 muscles;
    moment arms about hip_flexion_r, hip_adduction_r, hip_rotation_r,
    knee_angle_r, ankle_angle_r, subtalar_angle_r, mtp_angle_r) on ``ik.mot``
    resampled to 100 Hz with ``Storage::resampleLinear``, so these eight files
    have 81 rows every 0.01 s, a grid unlike ID's. The tool writes 28 files;
    only these eight are
    kept (the resampled coordinates file is not kept either).

``srs_drake/data/subject01_walk1/README.md`` describes the files. The
script checks what it wrote (headers, finite values, the IK rows equal to the
source's, ID's time column within 2e-6 s of the IK's but not equal, the
ground reactions applied, ID within 2 N or N m of the example's own
``InverseDynamicsOutput.sto``, Muscle Analysis on its own 100 Hz grid,
lengths and moment arms matching ``Muscle.getLength`` and
``Muscle.computeMomentArm`` at the IK rows that fall on that grid) and moves
the files into place only when everything passed: they are written completely
or not at all.

Run from the repository root::

    python tests/reference/make_opensim_walking_trial_files.py [--data-dir DIR]

``DIR`` defaults to ``<repo>/../shared/data/gait2392_subject01``.
"""

from __future__ import annotations

import argparse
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
OUT_DIR = REPO / "srs_drake" / "data" / "subject01_walk1"
DEFAULT_DATA_DIR = REPO.parent / "shared" / "data" / "gait2392_subject01"
MODEL_FILE = "subject01_simbody.osim"
IK_FILE = "subject01_walk1_ik.mot"
ID_SETUP_FILE = "subject01_Setup_InverseDynamics.xml"
EXAMPLE_ID_FILE = "InverseDynamicsOutput.sto"  # the example's ID output, 0.4-1.6 s

TRIAL = "subject01_walk1"  # the tools' name: prefix of the Muscle Analysis files
T_START, T_END = 0.6, 1.4  # s; right stance (0.598-1.428 s), IK rows 0.5 + k/60
IK_RATE = 60.0  # Hz, the example's IK
MA_RATE = 100.0  # Hz, the coordinates given to the AnalyzeTool
LOWPASS_HZ = 6.0  # the example's ID filter, checked against its setup file
MOMENT_ARM_COORDINATES = (
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "ankle_angle_r",
    "subtalar_angle_r",
    "mtp_angle_r",
)
MA_COORDINATES = "coordinates_100Hz.mot"  # scratch input of the AnalyzeTool

OUTPUTS = (
    "ik.mot",
    "id.sto",
    f"{TRIAL}_MuscleAnalysis_Length.sto",
    *(f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto" for c in MOMENT_ARM_COORDINATES),
)
MA_OUTPUTS = OUTPUTS[2:]



# --------------------------------------------------------------------------
# Reading the written files (plain text, as a test would).
# --------------------------------------------------------------------------

# --------------------------------------------------------------------------
# The tools.
# --------------------------------------------------------------------------
def write_ik(data_dir: Path, work: Path) -> None:
    """Crop the example's IK to the window; OpenSim's Storage::print writes it."""
    storage = osim.Storage(str(data_dir / IK_FILE))
    storage.crop(T_START, T_END)
    if not storage.printToFile(str(work / "ik.mot"), "w"):
        raise RuntimeError("Storage::print failed for ik.mot")


def run_inverse_dynamics(data_dir: Path, work: Path) -> None:
    """The example's ID setup, with the window, Muscles excluded, our output name."""
    tool = osim.InverseDynamicsTool(str(data_dir / ID_SETUP_FILE), False)
    if tool.getLowpassCutoffFrequency() != LOWPASS_HZ:
        raise RuntimeError(f"{ID_SETUP_FILE}: filter is not {LOWPASS_HZ} Hz")
    # The setup's paths are relative to its folder, and the tool opens the
    # model before it changes to that folder: make them all absolute.
    model = osim.Model(str(data_dir / tool.getModelFileName()))  # kept referenced
    tool.setModel(model)
    tool.setCoordinatesFileName(str(data_dir / tool.getCoordinatesFileName()))
    tool.setExternalLoadsFileName(str(data_dir / tool.getExternalLoadsFileName()))
    tool.setName(TRIAL)
    tool.setStartTime(T_START)
    tool.setEndTime(T_END)
    excluded = osim.ArrayStr()
    excluded.append("Muscles")  # the setup says "muscles"; the tool ignores case
    tool.setExcludedForces(excluded)
    tool.setResultsDir(str(work))
    tool.setOutputGenForceFileName("id.sto")
    if not tool.run():
        raise RuntimeError("InverseDynamicsTool failed")


def write_resampled_coordinates(work: Path) -> None:
    """``ik.mot`` resampled to MA_RATE by Storage::resampleLinear, still in degrees."""
    storage = osim.Storage(str(work / "ik.mot"))
    storage.resampleLinear(1.0 / MA_RATE)
    # resampleLinear rebuilds the storage and drops the inDegrees flag: without
    # this line the file would say inDegrees=no over values in degrees.
    storage.setInDegrees(True)
    if not storage.printToFile(str(work / MA_COORDINATES), "w"):
        raise RuntimeError("Storage::print failed for the resampled coordinates")


def run_muscle_analysis(data_dir: Path, work: Path) -> None:
    """AnalyzeTool from a setup file, as ``opensim-cmd run-tool`` runs it."""
    tool = osim.AnalyzeTool()
    tool.setName(TRIAL)
    tool.setModelFilename(str(data_dir / MODEL_FILE))
    tool.setCoordinatesFileName(str(work / MA_COORDINATES))
    tool.setLowpassCutoffFrequency(-1.0)  # the rows as given
    tool.setInitialTime(T_START)
    tool.setFinalTime(T_END)
    tool.setSolveForEquilibrium(False)  # lengths and moment arms are geometric
    tool.setResultsDir(str(work / "analyze"))
    add_muscle_analysis(tool, MOMENT_ARM_COORDINATES)  # all muscles, step interval 1
    run_from_setup_file(tool, work)
    for name in MA_OUTPUTS:
        os.replace(work / "analyze" / name, work / name)


# --------------------------------------------------------------------------
# Checks of what the tools wrote.
# --------------------------------------------------------------------------
def check_outputs(data_dir: Path, work: Path) -> dict:
    model = osim.Model(str(data_dir / MODEL_FILE))
    coords = list(model.getCoordinateSet())
    coord_names = [c.getName() for c in coords]
    muscle_names = [m.getName() for m in model.getMuscles()]
    files = {name: read_storage_file(work / name) for name in OUTPUTS}
    report = {}

    # Every file: Storage::print's header keys, counts that match, finite values.
    for name, (header, labels, data, _) in files.items():
        assert header[1] == "version=1", name
        assert f"nRows={data.shape[0]}" in header, name
        assert f"nColumns={len(labels)}" in header, name
        assert len(labels) == data.shape[1] and labels[0] == "time", name
        assert np.all(np.isfinite(data)), f"{name}: non-finite values"
        degrees = "inDegrees=yes" if name == "ik.mot" else "inDegrees=no"
        assert degrees in header, name

    # ik.mot: the source's labels and its rows in the window, as text.
    src_header, src_labels, src_data, src_rows = read_storage_file(data_dir / IK_FILE)
    assert "inDegrees=yes" in src_header
    _, ik_labels, ik, ik_rows = files["ik.mot"]
    window = (src_data[:, 0] >= T_START - 1e-9) & (src_data[:, 0] <= T_END + 1e-9)
    assert ik_labels == src_labels and ik_labels[1:] == coord_names, ik_labels
    assert ik_rows == [r for r, w in zip(src_rows, window) if w], "ik.mot rows differ"
    assert ik.shape[0] == round((T_END - T_START) * IK_RATE) + 1, ik.shape
    assert np.allclose(np.diff(ik[:, 0]), 1 / IK_RATE, atol=1e-7, rtol=0)

    # id.sto: <coordinate>_moment / _force; filtered times close to the IK's.
    _, id_labels, gen, id_rows = files["id.sto"]
    suffix = {c.getName(): "_moment" if is_rotational(c) else "_force" for c in coords}
    assert sorted(id_labels[1:]) == sorted(c + suffix[c] for c in coord_names), id_labels
    assert gen.shape[0] == ik.shape[0], (gen.shape, ik.shape)
    dt = gen[:, 0] - ik[:, 0]
    report["id_minus_ik_time"] = (float(dt.min()), float(dt.max()))
    assert np.abs(dt).max() < 2e-6, f"ID times off the IK's by {np.abs(dt).max()}"
    id_times = [r.split("\t")[0] for r in id_rows]
    assert all(a != r.split("\t")[0] for a, r in zip(id_times, ik_rows)), "ID time = IK time"
    # The ground reactions were applied: the pelvis residual forces are then a
    # small fraction of the body weight, which they would carry without them
    # (after the right heel strike at 0.598 s, in double support, they reach
    # 10.5 % of it at 0.667 s, in the example's own ID output too: the bound is 15 %).
    weight = model.getTotalMass(model.initSystem()) * 9.80665
    residual = np.abs(gen[:, [id_labels.index(f"pelvis_t{a}_force") for a in "xyz"]]).max()
    report["pelvis_residual_force"] = (float(residual), weight)
    assert residual < 0.15 * weight, f"pelvis residual {residual} N: were the GRF applied?"

    # Against the example's own ID output (same settings over 0.4-1.6 s, made
    # from an earlier IK of the trial), interpolated linearly at our times.
    _, ex_labels, example = read_storage_file(data_dir / EXAMPLE_ID_FILE)[:3]
    assert sorted(ex_labels) == sorted(id_labels), ex_labels
    worst = (0.0, "")
    for j, name in enumerate(id_labels[1:], start=1):
        ref = np.interp(gen[:, 0], example[:, 0], example[:, ex_labels.index(name)])
        worst = max(worst, (float(np.abs(gen[:, j] - ref).max()), name))
    report["example_id_difference"] = worst
    assert worst[0] < 2.0, f"id.sto differs from {EXAMPLE_ID_FILE}: {worst}"

    # Muscle Analysis: every muscle, one time column, its own 100 Hz grid.
    _, _, length, ma_rows = files[f"{TRIAL}_MuscleAnalysis_Length.sto"]
    ma_times = [r.split("\t")[0] for r in ma_rows]
    for name in MA_OUTPUTS:
        _, labels, _, rows = files[name]
        assert labels[1:] == muscle_names, name
        assert [r.split("\t")[0] for r in rows] == ma_times, name
    grid = length[:, 0]
    n_ma = round((T_END - T_START) * MA_RATE) + 1
    assert grid.size == n_ma, grid.size
    assert np.allclose(grid, T_START + np.arange(n_ma) / MA_RATE, atol=1e-9, rtol=0)
    assert grid.size != gen.shape[0]
    report["rates"] = (
        float((gen.shape[0] - 1) / (gen[-1, 0] - gen[0, 0])),
        float((grid.size - 1) / (grid[-1] - grid[0])),
    )

    # Lengths and moment arms against the model, states from the IK rows
    # (degrees to radians) at the times where the two grids meet (every 0.05 s).
    arms = {
        c: files[f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto"][2] for c in MOMENT_ARM_COORDINATES
    }
    common = []  # (IK row, Muscle Analysis row)
    for k, t in enumerate(ik[:, 0]):
        match = np.flatnonzero(np.abs(grid - t) < 1e-9)
        if match.size:
            common.append((k, int(match[0])))
    assert len(common) == round((T_END - T_START) * 20) + 1, common
    state = model.initSystem()
    rot = [is_rotational(c) for c in coords]
    cs = model.getCoordinateSet()
    worst_length = worst_arm = 0.0
    for k, i in common:
        for j, c in enumerate(coords):
            value = math.radians(ik[k, j + 1]) if rot[j] else ik[k, j + 1]
            c.setValue(state, float(value), False)
        model.realizePosition(state)
        for col, m in enumerate(model.getMuscles(), start=1):
            worst_length = max(worst_length, abs(length[i, col] - m.getLength(state)))
            for c in MOMENT_ARM_COORDINATES:
                r = m.computeMomentArm(state, cs.get(c))
                worst_arm = max(worst_arm, abs(arms[c][i, col] - r))
    report["length_error"] = worst_length
    report["moment_arm_error"] = worst_arm
    report["common_rows"] = len(common)
    assert worst_length < 1e-6, f"lengths differ from Muscle.getLength by {worst_length}"
    assert worst_arm < 1e-6, f"moment arms differ from computeMomentArm by {worst_arm}"
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=DEFAULT_DATA_DIR,
        help=f"directory holding OpenSim's subject01 files (default: {DEFAULT_DATA_DIR})",
    )
    args = parser.parse_args()
    data_dir = args.data_dir.resolve()
    for name in (MODEL_FILE, IK_FILE, ID_SETUP_FILE):
        if not (data_dir / name).is_file():
            parser.error(f"not found: {data_dir / name}")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    osim.Logger.setLevelString("error")  # the model's missing .vtp meshes

    start = time.perf_counter()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".make-", dir=OUT_DIR))
    cwd = os.getcwd()
    try:
        write_ik(data_dir, work)
        run_inverse_dynamics(data_dir, work)
        write_resampled_coordinates(work)
        run_muscle_analysis(data_dir, work)
        os.chdir(cwd)  # the tools may change it
        report = check_outputs(data_dir, work)
        for name in OUTPUTS:
            os.replace(work / name, OUT_DIR / name)
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    lo, hi = report["id_minus_ik_time"]
    residual, weight = report["pelvis_residual_force"]
    id_rate, ma_rate = report["rates"]
    example_diff, example_column = report["example_id_difference"]
    print(
        f"checks passed: ID - IK time in [{lo:.2e}, {hi:.2e}] s; "
        f"pelvis residual force <= {residual:.1f} N (weight {weight:.1f} N); "
        f"vs the example's ID output <= {example_diff:.2f} ({example_column}); "
        f"ID grid {id_rate:.4f} Hz, Muscle Analysis grid {ma_rate:.4f} Hz; "
        f"at {report['common_rows']} common rows, length error "
        f"{report['length_error']:.1e} m, moment-arm error {report['moment_arm_error']:.1e} m"
    )
    for name in OUTPUTS:
        print(f"wrote {OUT_DIR / name} ({(OUT_DIR / name).stat().st_size} bytes)")
    print(f"run time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
