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


@pytest.mark.parametrize("argv, message", [
    (["stretch", "--speed", "100"], "speed 100 lM0/s: at most 10 lM0/s"),
    (["fit", "--window", "5"], "window 5 s: at most 0.5 s"),
    (["fit", "--window", "1"], "window 1 s: at most 0.5 s"),
])
def test_long_work_is_refused_with_the_admissible_range(tmp_path, capsys, argv, message):
    """Inputs that used to run for minutes (or without end) are refused at once."""
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_import_options_are_validated_at_the_door(tmp_path, capsys):
    """--lock within the coordinate's range and finite; --mass-scale and --force-scale of
    known bodies and muscles, positive: errors naming the option, nothing written."""
    from helpers import mini_osim

    path = mini_osim(tmp_path)
    for option, message in (
        (["--lock", "knee_angle=nan"], "--lock knee_angle=nan: outside the coordinate's range"),
        (["--lock", "knee_angle=200"], "--lock knee_angle=3.49"),
        (["--lock", "kneee=10"], "--lock: unknown coordinate 'kneee'"),
        (["--mass-scale", "shank=-1"], "--mass-scale shank=-1.0: must be a positive number"),
        (["--force-scale", "quadd=2"], "--force-scale quadd: unknown muscle"),
        (["--force-scale", "quad=0"], "--force-scale quad=0.0: must be a positive number"),
    ):
        out = tmp_path / "model"
        assert main(["import-osim", str(path), "--out", str(out), *option]) == 2, option
        assert message in capsys.readouterr().err, option
        assert not out.exists()


@pytest.mark.parametrize("old, new, message", [
    ("<optimal_fiber_length>0.09</optimal_fiber_length>",
     "<optimal_fiber_length>-0.09</optimal_fiber_length>", "muscle 'quad': optimal_fiber_length"),
    ("<optimal_fiber_length>0.09</optimal_fiber_length>",
     "<optimal_fiber_length>0</optimal_fiber_length>", "muscle 'quad': optimal_fiber_length"),
    ("<max_isometric_force>3000</max_isometric_force>",
     "<max_isometric_force>-3000</max_isometric_force>", "muscle 'quad': max_isometric_force"),
    ("<tendon_slack_length>0.25</tendon_slack_length>",
     "<tendon_slack_length>-0.25</tendon_slack_length>", "muscle 'quad': tendon_slack_length"),
    ("<pennation_angle_at_optimal>0.05</pennation_angle_at_optimal>",
     "<pennation_angle_at_optimal>2</pennation_angle_at_optimal>",
     "muscle 'quad': pennation_angle_at_optimal"),
])
def test_import_never_writes_a_model_the_package_refuses(tmp_path, capsys, old, new, message):
    from helpers import mini_osim

    path = mini_osim(tmp_path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    out = tmp_path / "model"
    assert main(["import-osim", str(path), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_import_refuses_two_muscles_with_one_name(tmp_path, capsys):
    from helpers import mini_osim

    path = mini_osim(tmp_path)
    text = path.read_text()
    start = text.index("<Thelen2003Muscle")
    end = text.index("</Thelen2003Muscle>") + len("</Thelen2003Muscle>")
    path.write_text(text[:end] + text[start:end] + text[end:])
    assert main(["import-osim", str(path), "--out", str(tmp_path / "m")]) == 2
    assert "duplicate muscle names ['quad']" in capsys.readouterr().err
