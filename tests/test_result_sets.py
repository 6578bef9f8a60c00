"""Results as a set, output folders checked first, one error path (issue 10, items 1 and 5)."""

import json
from pathlib import Path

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
    assert set(first["files"]) == {"kinematics.csv", "summary.json"}  # no --figure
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

    monkeypatch.setattr(provenance, "write_json", broken)  # summary.json, the last file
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
    from srs_drake.fit.problem import FitError
    from srs_drake.muscle.validation import CompressiveForceError
    from srs_drake.musculoskeletal.model_files import ModelFileError
    from srs_drake.opensim_tables import TrialFileError
    from srs_drake.osim.drake_model import ModelBuildError
    from srs_drake.osim.reader import OsimImportError
    from srs_drake.perturbation.integrate import IntegrationError

    for cls in (TrialFileError, FitError, CompressiveForceError, ModelFileError,
                ModelBuildError, OsimImportError, IntegrationError):
        assert issubclass(cls, SrsDrakeError) and issubclass(cls, ValueError)


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("failing", ["manifest", "move"])
def test_a_failure_of_the_last_write_leaves_the_folder_as_it_was(tmp_path, capsys, monkeypatch,
                                                                  failing):
    """The manifest is the last file written and the move into place the last step: when
    either fails, the earlier set stays whole and no staging folder is left."""
    from srs_drake import results

    out = tmp_path / "run"
    assert main([*PERTURB, "--out", str(out)]) == 0
    before = _snapshot(out)
    if failing == "manifest":
        real_dumps = results.json.dumps

        def dumps(value, **kwargs):
            if isinstance(value, dict) and "files" in value:
                raise OSError("disk full")
            return real_dumps(value, **kwargs)

        monkeypatch.setattr(results.json, "dumps", dumps)
    else:
        real_rename = results._rename
        moves = []

        def rename(src, dst):  # every rename of the final swap passes here
            moves.append((Path(src).name, Path(dst).name))
            if ".new-" in str(src):  # the staged set moving into place
                raise OSError("read-only file system")
            return real_rename(src, dst)

        monkeypatch.setattr(results, "_rename", rename)
    assert main([*PERTURB, "--direction", "forward", "--out", str(out), "--overwrite"]) == 1
    assert "internal error: OSError" in capsys.readouterr().err
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    if failing == "move":  # the earlier set was moved aside, then back when the move failed
        assert [m[0] for m in moves] == ["run", moves[1][0], moves[0][1]]
        assert moves[1][0].startswith(".run.new-") and moves[0][1].startswith(".run.old-")


def test_an_interrupted_study_leaves_the_earlier_study_whole(tmp_path, capsys, monkeypatch):
    """Ctrl-C after the study's first section has written its files: the earlier study's
    folder is unchanged (no new file beside the old report) and nothing is left behind."""
    from srs_drake import study

    out = tmp_path / "results"
    out.mkdir()
    (out / "report.md").write_text("# the earlier study\n")
    (out / MANIFEST).write_text(json.dumps({"files": ["report.md"]}) + "\n")
    before = _snapshot(out)

    def interrupted_after_writing(opts, progress):
        (Path(opts.out) / "stretch_a0.1.csv").write_text("time,force\n0,1\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(study, "_stretch_section", interrupted_after_writing)
    assert main(["study", "--out", str(out), "--overwrite"]) == 130
    assert "interrupted; nothing was written" in capsys.readouterr().err
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_solver_that_does_not_converge_is_one_clean_error(tmp_path, capsys, monkeypatch):
    """A real SNOPT failure (its optimality tolerance tightened to 1e-15 and 3 major
    iterations allowed: exit 32, iteration limit) is a FitError: one line, exit 2, and no
    results (it used to end in a traceback)."""
    import functools

    from srs_drake.fit import problem, run

    monkeypatch.setattr(run, "FitOptions",
                        functools.partial(problem.FitOptions, major_iterations_limit=3))
    monkeypatch.setattr(problem, "SNOPT_SETTINGS", tuple(
        s for s in problem.SNOPT_SETTINGS if s[0] != "Major optimality tolerance")
        + (("Major optimality tolerance", 1e-15),))
    out = tmp_path / "fit"
    assert main(["fit", "--weight", "1", "--out", str(out)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines()
           if not line.startswith("[srs-drake fit]")]
    assert len(err) == 1 and err[0].startswith("srs-drake fit: error: SNOPT did not converge")
    assert "SNOPT exit code 32" in err[0]
    assert not out.exists()
