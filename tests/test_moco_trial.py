"""The built-in ``rajagopal_leg`` on OpenSim Moco's 3-D walking example (``moco-walk``).

The trial folder ``srs_drake/data/moco_walk_right_stance`` was written by OpenSim 4.6's own
tools (``reference/make_opensim_moco_trial_files.py``: IK rows of the example, ID with its
ground reactions, AnalyzeTool's Muscle Analysis of all 80 muscles). The model's wrapped
paths reproduce the Muscle Analysis at every row; ``srs-drake fit`` runs on the folder with
and without SRS (slow: about 15-20 s each).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from srs_drake.cli import main
from srs_drake.fit.checks import path_mismatch
from srs_drake.fit.run import WALKING_TRIALS, data_folder
from srs_drake.fit.trial import load_opensim_trial
from srs_drake.musculoskeletal.plant import load_model

FOLDER = data_folder(WALKING_TRIALS["moco-walk"][0])


def test_rajagopal_leg_reproduces_opensims_muscle_analysis():
    """At the 41 rows of the trial (0.48-0.88 s, 100 Hz), MusclePaths' MTU lengths and moment
    arms (hip x3, knee, ankle, mtp) against OpenSim's Muscle Analysis: within 0.1 mm and
    0.5 mm (issue 19's bounds); measured: the files' print rounding (about 1e-8 m)."""
    model = load_model("rajagopal_leg")
    names = model.description.muscle_names
    assert len(names) == 40
    trial = load_opensim_trial(FOLDER, names, model.free_coordinates())
    assert trial.time.size == 41
    lengths, arms = path_mismatch(trial, model, samples=trial.time.size)
    print(f"\nmoco-walk vs rajagopal_leg: max length difference {max(lengths.values()):.1e} m, "
          f"max moment-arm difference {max(arms.values()):.1e} m")
    assert max(lengths.values()) < 1e-4 and max(arms.values()) < 5e-4
    assert max(lengths.values()) < 1e-6 and max(arms.values()) < 1e-6  # what is measured
    # The paths do wrap in the trial: the gastrocnemii and the knee extensors.
    assert np.ptp(trial.mtu_length[:, list(names).index("vaslat_r")]) > 0.005


@pytest.mark.slow
@pytest.mark.parametrize("srs", [True, False])
def test_fit_runs_on_the_moco_trial(tmp_path, srs):
    """``srs-drake fit --trial DIR --model rajagopal_leg --onset steady`` on the folder of
    OpenSim-written files (with and without SRS) solves, reads every role's file and writes
    its results."""
    out = tmp_path / "fit"
    args = ["fit", "--trial", str(FOLDER), "--model", "rajagopal_leg", "--onset", "steady",
            "--weight", "1", "--out", str(out)]
    assert main(args + ([] if srs else ["--no-srs"])) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "converged"
    assert summary["request"]["srs"] is srs
    roles = {r["role"] for r in summary["trial_files"]}
    assert {"inverse dynamics", "muscle analysis lengths", "inverse kinematics"} <= roles
    assert summary["rmse_nm"]["mean"] < 5.0  # N m: the muscles carry the walking torques


def test_rajagopal_leg_is_up_to_date_with_its_source():
    """The committed built-in model equals a fresh build from the committed Moco subject
    (``models/build_models.py``'s options): muscles, wraps, corrections and coordinates.
    (The other built-in models' sources are outside the repository:
    ``test_import_osim.test_builtin_models_are_up_to_date``.)"""
    import warnings
    from importlib import util
    from pathlib import Path

    from srs_drake.osim.drake_model import build_spec
    from srs_drake.osim.reader import read_osim

    repo = Path(__file__).resolve().parents[1]
    spec = util.spec_from_file_location("build_models", repo / "models" / "build_models.py")
    module = util.module_from_spec(spec)
    spec.loader.exec_module(module)
    filename, options = module.MODELS["rajagopal_leg"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the CoordinateActuators left out
        fresh = build_spec(read_osim(filename, skip_unsupported=True), options)
    committed = json.loads((repo / "models" / "rajagopal_leg" / "muscles.json").read_text())
    assert json.loads(json.dumps(fresh.muscles)) == committed["muscles"]
    assert json.loads(json.dumps(fresh.wrap_objects)) == committed["wrap_objects"]
    meta = json.loads((repo / "models" / "rajagopal_leg" / "model.json").read_text())
    assert json.loads(json.dumps(fresh.coordinates)) == meta["coordinates"]


def test_model_info_shows_the_wraps_the_coupling_and_the_approximations(capsys):
    """``model-info rajagopal_leg``: the coupled patella coordinate says what it follows, the
    21 wrap cylinders with their muscles, and the plant's two approximations with their
    measured sizes (model.json's records, made by the import)."""
    assert main(["model-info", "rajagopal_leg"]) == 0
    out = capsys.readouterr().out
    (beta,) = [line for line in out.splitlines() if line.startswith("  knee_angle_r_beta ")]
    assert beta.endswith("follows knee_angle_r (patellofemoral_knee_angle_r_con)")
    assert "wrap objects (21):" in out
    assert "KnExt_at_fem_r             cylinder  on femur_r    recfem_r, vasint_r, vasmed_r" in out
    assert "walker_knee_r is a fixed-axis hinge; child origin within 0.97 mm" in out
    assert "patella_r (patellofemoral_r) is welded in the plant" in out
    assert main(["model-info", "rajagopal_leg", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["coupled_joints"][0]["welded_body"] == "patella_r"
    assert {w["kind"] for w in info["wrap_objects"]} == {"cylinder"}
