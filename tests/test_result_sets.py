"""Results as a set, output folders checked first, one error path (issue 10, items 1 and 5)."""

import json

import pytest

from srs_drake.cli import main
from srs_drake.results import MANIFEST

PERTURB = ["perturb", "--no-srs", "--duration", "0.005"]


def test_output_locations_are_checked_before_any_computation(tmp_path, capsys, monkeypatch):
    from srs_drake.perturbation import simulate

    def must_not_run(*args, **kwargs):
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(simulate, "simulate_perturbation", must_not_run)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    assert main([*PERTURB, "--out", str(a_file)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert main([*PERTURB, "--out", str(a_file / "below")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    assert main([*PERTURB, "--out", str(other), "--overwrite"]) == 2
    assert "holds other files" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "keep me"


def test_a_rerun_is_refused_or_replaces_the_whole_set(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*PERTURB, "--out", str(out)]) == 0
    first = json.loads((out / MANIFEST).read_text())
    assert set(first["files"]) == {"kinematics.csv", "summary.json", "perturb.png"}
    assert main([*PERTURB, "--out", str(out)]) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    (out / "stale.txt").write_text("from an earlier run")
    assert main([*PERTURB, "--direction", "forward", "--out", str(out), "--overwrite"]) == 0
    assert not (out / "stale.txt").exists()  # replaced as a whole, never a mix
    summary = json.loads((out / "summary.json").read_text())
    assert summary["options"]["direction"] == "forward"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run.")]  # no staging left


def test_a_failed_write_leaves_the_folder_as_it_was(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert main([*PERTURB, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    from srs_drake import provenance

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(provenance, "save_figure", broken)
    assert main([*PERTURB, "--direction", "forward", "--out", str(out), "--overwrite"]) == 1
    err = capsys.readouterr().err
    assert "internal error: OSError: disk full" in err and "--debug" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run.")]
    with pytest.raises(OSError, match="disk full"):
        main(["--debug", *PERTURB, "--out", str(tmp_path / "new")])
    assert not (tmp_path / "new").exists()


def test_an_interrupt_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    from srs_drake.perturbation import simulate

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate, "simulate_perturbation", interrupted)
    out = tmp_path / "run"
    assert main([*PERTURB, "--out", str(out)]) == 130
    assert "interrupted; nothing was written" in capsys.readouterr().err
    assert not out.exists()


def test_user_errors_derive_from_one_base():
    from srs_drake.errors import SrsDrakeError
    from srs_drake.fit.opensim_files import TrialFileError
    from srs_drake.fit.problem import FitError
    from srs_drake.muscle.validation import CompressiveForceError
    from srs_drake.musculoskeletal.model_files import ModelFileError
    from srs_drake.osim.drake_model import ModelBuildError
    from srs_drake.osim.reader import OsimImportError
    from srs_drake.perturbation.integrate import IntegrationError

    for cls in (TrialFileError, FitError, CompressiveForceError, ModelFileError,
                ModelBuildError, OsimImportError, IntegrationError):
        assert issubclass(cls, SrsDrakeError) and issubclass(cls, ValueError)
