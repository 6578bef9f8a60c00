"""Property tests that hunt for parser crashes (issue 10, item 6).

Every parser of a user's file (.osim models, OpenSim .sto/.mot tables, platform motion
files, activations files, model folders) is fed good files damaged at random: truncated
anywhere, garbage or NUL bytes inserted, a number replaced by NaN, inf, a huge value or
text, a line deleted or doubled, columns reordered or doubled. Each must parse or raise
the package's ``SrsDrakeError``; no other exception may escape. Reordered columns and
lines must parse to the same values (a correct parse, not just no crash).

Each property runs twice: a bounded, derandomized number of examples in the default
test run, and many random ones in the ``slow`` run (``pytest -m slow``).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from catalogue_files import STANDING2D_MUSCLES, TRIAL
from helpers import FIXTURES, MINI_OSIM, REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from srs_drake.errors import SrsDrakeError

EXAMPLES = [pytest.param(40, id="bounded"),
            pytest.param(1500, id="long", marks=pytest.mark.slow)]

NUMBER = re.compile(r"-?\d+\.?\d*(?:[eE][-+]?\d+)?")
GARBAGE = st.sampled_from(["nan", "NaN", "inf", "-inf", "1e400", "-1e400", "abc", "", "\x00",
                           ",", "\t", " ", "1,5", "0x1p3", "\ufffd", "--", "1e-400", "  \n"])


def _run(examples: int, strategy, check) -> None:
    """Run ``check`` on ``examples`` draws of ``strategy`` (derandomized when bounded)."""
    bounded = examples <= 100

    @settings(max_examples=examples, deadline=None, database=None, derandomize=bounded,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.function_scoped_fixture])
    @given(strategy)
    def prop(value):
        check(value)

    prop()


@st.composite
def damaged(draw, text: str) -> str:
    """``text`` with one to three random edits (module doc)."""
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["truncate", "insert", "number", "delete_line",
                                     "double_line", "bytes"]))
        if kind == "truncate":
            text = text[:draw(st.integers(0, len(text)))]
        elif kind == "insert":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.one_of(GARBAGE, st.text(max_size=8))) + text[at:]
        elif kind == "number":
            numbers = list(NUMBER.finditer(text))
            if numbers:
                m = numbers[draw(st.integers(0, len(numbers) - 1))]
                text = text[:m.start()] + draw(GARBAGE) + text[m.end():]
        elif kind in ("delete_line", "double_line"):
            lines = text.splitlines(keepends=True)
            if lines:
                k = draw(st.integers(0, len(lines) - 1))
                lines[k:k + 1] = [] if kind == "delete_line" else [lines[k], lines[k]]
                text = "".join(lines)
        else:
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.binary(min_size=1, max_size=4)).decode(
                "latin-1") + text[at:]
    return text


def _write(path: Path, text: str) -> Path:
    path.write_bytes(text.encode("utf-8", errors="surrogateescape"))
    return path


def _clean(call) -> object | None:
    """The parser's result, or None after a clean error; anything else fails the test."""
    try:
        return call()
    except SrsDrakeError:
        return None


# -- .osim ------------------------------------------------------------------------------

MINI = MINI_OSIM.format(thigh_wraps="", path_wraps="", extra_forces="", constraints="",
                        knee_type="CustomJoint", moving_body="shank")
SCALED = (FIXTURES / "opensim_scaled_paths" / "gait10dof18musc_scaled.osim").read_text()


@pytest.mark.parametrize("examples", EXAMPLES)
@pytest.mark.parametrize("source", ["mini", "gait10dof18musc"])
def test_osim_reader_parses_or_refuses(tmp_path, examples, source):
    from srs_drake.osim.reader import read_osim

    text = MINI if source == "mini" else SCALED
    path = tmp_path / "model.osim"

    def check(bad: str) -> None:
        _write(path, bad)
        _clean(lambda: read_osim(path))
        _clean(lambda: read_osim(path, skip_unsupported=True))

    _run(examples, damaged(text), check)


# -- OpenSim tables ---------------------------------------------------------------------

STO = (TRIAL / "trial_MuscleAnalysis_Length.sto").read_text()
MOT = (TRIAL / "ik.mot").read_text()


@pytest.mark.parametrize("examples", EXAMPLES)
@pytest.mark.parametrize("source", ["sto", "mot"])
def test_opensim_table_reader_parses_or_refuses(tmp_path, examples, source):
    from srs_drake.opensim_tables import read_table

    text = STO if source == "sto" else MOT
    path = tmp_path / f"table.{source}"

    def check(bad: str) -> None:
        _write(path, bad)
        table = _clean(lambda: read_table(path))
        if table is not None:
            assert table.data.shape == (table.time.size, len(table.labels))
            assert np.all(np.isfinite(table.data)) and np.all(np.diff(table.time) > 0)

    _run(examples, damaged(text), check)


def _columns(text: str, order: list[int], header_end: int) -> str:
    lines = text.splitlines()
    rows = [line.split("\t") for line in lines[header_end:] if line.strip()]
    return "\n".join(lines[:header_end] + ["\t".join(r[j] for j in order) for r in rows]) + "\n"


@pytest.mark.parametrize("examples", EXAMPLES)
def test_opensim_table_columns_in_any_order_parse_the_same(tmp_path, examples):
    """Columns reordered (time kept first) give the same values by label; a column
    given twice is refused."""
    from srs_drake.opensim_tables import read_table

    original = read_table(TRIAL / "trial_MuscleAnalysis_Length.sto")
    end = STO.splitlines().index("endheader") + 1
    n = len(original.labels)
    path = tmp_path / "table.sto"

    def check(choice) -> None:
        order, doubled = choice
        _write(path, _columns(STO, [0] + [j + 1 for j in order], end))
        table = read_table(path)
        for label in original.labels:
            np.testing.assert_array_equal(table.column(label), original.column(label))
        _write(path, _columns(STO, [0] + [j + 1 for j in order] + [doubled + 1], end))
        with pytest.raises(SrsDrakeError, match="appears twice"):
            read_table(path)

    _run(examples, st.tuples(st.permutations(range(n)), st.integers(0, n - 1)), check)


# -- platform files -----------------------------------------------------------------------

_T = np.linspace(0.0, 0.3, 61)
_X = -0.12 * (3 * (_T / 0.3) ** 2 - 2 * (_T / 0.3) ** 3)
PLATFORM_CSV = "time,position\n" + "".join(f"{a:.6f},{b:.9g}\n" for a, b in zip(_T, _X))
PLATFORM_MOT = ("platform\nversion=1\nnRows=61\nnColumns=2\ninDegrees=no\nendheader\n"
                "time\tplatform_tx\n" + "".join(f"{a:.6f}\t{b:.9g}\n" for a, b in zip(_T, _X)))


@pytest.mark.parametrize("examples", EXAMPLES)
@pytest.mark.parametrize("suffix", [".csv", ".mot"])
def test_platform_reader_parses_or_refuses(tmp_path, examples, suffix):
    from srs_drake.perturbation.platform import check_platform_motion, load_platform_trajectory

    text = PLATFORM_CSV if suffix == ".csv" else PLATFORM_MOT
    path = tmp_path / f"platform{suffix}"

    def check(bad: str) -> None:
        _write(path, bad)
        traj = _clean(lambda: load_platform_trajectory(path))
        if traj is not None:
            _clean(lambda: check_platform_motion(traj, path, 0.1))

    _run(examples, damaged(text), check)


@pytest.mark.parametrize("examples", EXAMPLES)
def test_platform_columns_in_any_order_parse_the_same(tmp_path, examples):
    from srs_drake.perturbation.platform import load_platform_trajectory

    extra = np.cos(_T)
    columns = {"time": _T, "position": _X, "note": extra}
    reference = load_platform_trajectory(_write(tmp_path / "ref.csv", PLATFORM_CSV))
    path = tmp_path / "platform.csv"

    def check(order) -> None:
        names = [list(columns)[j] for j in order]
        rows = "".join(",".join(f"{columns[c][k]:.9g}" for c in names) + "\n"
                       for k in range(_T.size))
        traj = load_platform_trajectory(_write(path, ",".join(names) + "\n" + rows))
        for t in (0.05, 0.15, 0.25):
            assert traj.value(t)[0, 0] == pytest.approx(reference.value(t)[0, 0], abs=1e-9)

    _run(examples, st.permutations(range(3)), check)


# -- activations files ---------------------------------------------------------------------

ACTIVATIONS = "muscle,activation\n" + "".join(
    f"{m},{0.02 + 0.01 * i:.3f}\n" for i, m in enumerate(STANDING2D_MUSCLES))


@pytest.mark.parametrize("examples", EXAMPLES)
def test_activations_reader_parses_or_refuses(tmp_path, examples):
    from srs_drake.fit.run import read_activations

    path = tmp_path / "activations.csv"

    def check(bad: str) -> None:
        _write(path, bad)
        act = _clean(lambda: read_activations(path, STANDING2D_MUSCLES))
        if act is not None:
            assert act.shape == (9,) and np.all((act >= 0) & (act <= 1))

    _run(examples, damaged(ACTIVATIONS), check)


@pytest.mark.parametrize("examples", EXAMPLES)
def test_activation_lines_in_any_order_parse_the_same(tmp_path, examples):
    from srs_drake.fit.run import read_activations

    rows = ACTIVATIONS.splitlines(keepends=True)
    expected = read_activations(_write(tmp_path / "ref.csv", ACTIVATIONS), STANDING2D_MUSCLES)
    path = tmp_path / "activations.csv"

    def check(order) -> None:
        _write(path, rows[0] + "".join(rows[1 + j] for j in order))
        np.testing.assert_array_equal(read_activations(path, STANDING2D_MUSCLES), expected)

    _run(examples, st.permutations(range(9)), check)


# -- model folders -------------------------------------------------------------------------


@pytest.mark.parametrize("examples", EXAMPLES)
@pytest.mark.parametrize("file", ["model.json", "muscles.json"])
def test_model_folder_reader_parses_or_refuses(tmp_path, examples, file):
    from srs_drake.musculoskeletal.model_files import load_model_description

    folder = tmp_path / "model"
    shutil.copytree(REPO / "models" / "standing2d", folder)
    text = (folder / file).read_text()

    def check(bad: str) -> None:
        _write(folder / file, bad)
        _clean(lambda: load_model_description(folder))

    _run(examples, damaged(text), check)
