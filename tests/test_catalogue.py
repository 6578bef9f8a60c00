"""The catalogue of bad and unusual inputs (issue 10): ``cli_catalogue.txt``, one case a line.

Each line is ``kind | input | expected``:

- ``error | <command line> | <text>``: ``srs-drake <command line>`` exits with status 2
  and prints exactly one line, ``srs-drake <command>: error: ...``, holding ``<text>``;
  it writes nothing (its ``--out``, added when the line has none, does not appear).
- ``warning | <command line> | <text>``: the command completes (status 0) and prints a
  line ``srs-drake <command>: warning: ...`` holding ``<text>``.
- ``api | <Python expression> | <text>``: evaluating it raises the package's
  ``SrsDrakeError`` whose message holds ``<text>``.

``{w}`` is the folder of bad input files made by ``catalogue_files.make_workspace``
(``W`` in Python expressions). No case may print a traceback. The expected texts are
what a user must be told (the file, column, muscle or value at fault, and the rule); they
were written from the rule each check enforces, not copied from the code's output.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
from catalogue_files import make_workspace

CATALOGUE = Path(__file__).with_name("cli_catalogue.txt")
COMMANDS_WITH_OUT = {"stretch", "perturb", "fit", "study", "import-osim", "sweep"}


def _cases():
    for number, line in enumerate(CATALOGUE.read_text().splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        kind, body, expected = (part.strip() for part in line.split("|", 2))
        yield pytest.param(kind, body, expected, id=f"L{number}")


CASES = list(_cases())


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    return make_workspace(tmp_path_factory.mktemp("catalogue") / "w")


COMMANDS = COMMANDS_WITH_OUT | {"model-info", "paths", "sweep-plot"}


def _command(argv: list[str]) -> str | None:
    words = [a for a in argv if a != "--debug"]
    return words[0] if words and words[0] in COMMANDS else None


API = {
    "srs_drake.opensim_tables": ("read_table",),
    "srs_drake.fit.problem": ("FitOptions",),
    "srs_drake.fit.run": ("FitRequest", "read_activations", "run_fit"),
    "srs_drake.muscle.parameters": ("MuscleParameters",),
    "srs_drake.muscle.table": ("builtin_muscles",),
    "srs_drake.musculoskeletal.model_files": ("load_model_description",),
    "srs_drake.musculoskeletal.plant": ("load_model",),
    "srs_drake.osim.reader": ("read_osim",),
    "srs_drake.perturbation.platform": ("RampAndHold", "load_platform_trajectory"),
    "srs_drake.perturbation.simulate": ("PerturbationOptions", "simulate_perturbation"),
    "srs_drake.stretch": ("StretchProtocol",),
}
"""The names a catalogue ``api`` line may use (besides ``np`` and ``W``)."""


def _api_namespace(workspace: Path) -> dict:
    import importlib

    import numpy as np

    names = {name: getattr(importlib.import_module(module), name)
             for module, group in API.items() for name in group}
    return names | {"np": np, "W": workspace}


def test_the_catalogue_is_large_and_covers_every_command():
    kinds = [c.values[0] for c in CASES]
    assert len(CASES) >= 150
    assert set(kinds) == {"error", "warning", "api"}
    commands = {_command(shlex.split(c.values[1])) for c in CASES if c.values[0] != "api"}
    assert {"stretch", "perturb", "fit", "study", "import-osim", "model-info",
            "paths", "sweep", "sweep-plot"} <= commands


@pytest.mark.parametrize("kind, body, expected", CASES)
def test_catalogue(kind, body, expected, workspace, tmp_path, capfd):
    from srs_drake.cli import main
    from srs_drake.errors import SrsDrakeError

    if kind == "api":
        with pytest.raises(SrsDrakeError) as caught:
            eval(body, _api_namespace(workspace))  # noqa: S307 - the catalogue's own lines
        assert expected in str(caught.value)
        return
    out = tmp_path / "out"
    argv = shlex.split(body.format(w=workspace))
    expected = expected.format(w=workspace)
    command = _command(argv)
    if command in COMMANDS_WITH_OUT and "--out" not in argv:
        argv += ["--out", str(out)]
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's own errors and --help
        code = exit_.code
    captured = capfd.readouterr()
    assert "Traceback" not in captured.err
    lines = [line for line in captured.err.splitlines() if line.strip()]
    prefix = f"srs-drake {command}:" if command else "srs-drake:"
    if kind == "error":
        assert code == 2, captured.err
        assert len(lines) == 1, captured.err
        assert lines[0].startswith(f"{prefix} error: "), lines[0]
        assert expected in lines[0], lines[0]
        assert not out.exists()
    else:
        assert code == 0, captured.err
        warned = [line for line in lines if line.startswith(f"{prefix} warning: ")]
        assert any(expected in line for line in warned), captured.err
