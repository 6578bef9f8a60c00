"""Inputs that are not what a reader expects (issue 18, items 4, 5 and 6).

* Bounded reading: a named pipe, a device (``/dev/zero``) and a 200 MB file given as any
  input are refused within a second and 300 MB of memory, measured in a subprocess (the
  command line itself for the platform file); a path over NAME_MAX or PATH_MAX is a
  one-line error naming it.
* A trial file changed while ``fit`` reads it: the recorded sha256 is of the bytes parsed.
* Plausibility and encodings: a one-sample 4 g spike in platform data is refused with its
  time; an ``.osim`` in UTF-16 or a declared 8-bit encoding reads like the UTF-8 one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from catalogue_files import STANDING2D_MUSCLES, TRIAL
from helpers import MINI_OSIM, REPO

from srs_drake.errors import SrsDrakeError
from srs_drake.perturbation.platform import G, RampAndHold

TIME_LIMIT_S = 1.0
MEMORY_LIMIT_MB = 300.0
BIG_BYTES = 200_000_000


@pytest.fixture(scope="module")
def big_file(tmp_path_factory):
    """200 MB of numbers in two columns (what a platform reader would try to parse)."""
    path = tmp_path_factory.mktemp("big") / "junk.csv"
    chunk = b"0.001,0.25\n" * 800_000
    with path.open("wb") as f:
        written = 0
        while written < BIG_BYTES:
            written += f.write(chunk[:BIG_BYTES - written])
    yield path
    path.unlink()


def _cli() -> list[str]:
    script = Path(sys.executable).with_name("srs-drake")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from srs_drake.cli import main; "
            "sys.exit(main(sys.argv[1:]))"]


_MEASURED = """
import json, resource, subprocess, sys, time
start = time.monotonic()
try:
    run = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=60)
    status, err = run.returncode, run.stderr
except subprocess.TimeoutExpired:
    status, err = "timeout", ""
print(json.dumps({"status": status, "stderr": err, "seconds": time.monotonic() - start,
                  "peak_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""
"""Runs a command as its only child and reports its exit status, stderr, wall time and
peak resident memory (``RUSAGE_CHILDREN``: the largest of its children, here the one)."""


def _measured(argv: list[str]) -> dict:
    out = subprocess.run([sys.executable, "-c", _MEASURED, *argv], capture_output=True,
                         text=True, timeout=120, check=True, cwd=Path(argv[-1]).parent)
    return json.loads(out.stdout)


@pytest.mark.slow  # 7-12 s of subprocesses; the readers' own refusals are in the default run
def test_cli_refuses_a_fifo_a_device_and_a_200_mb_platform_file_quickly(tmp_path, big_file):
    """``srs-drake perturb --platform FILE`` as a subprocess: one error line, within a
    second of the same command's refusal of a missing file (its start-up: imports), and a
    peak memory under 300 MB (the package's imports take about 150 MB)."""
    fifo = tmp_path / "platform.csv"
    os.mkfifo(fifo)

    def perturb(platform) -> dict:
        return _measured([*_cli(), "perturb", "--platform", str(platform), "--duration",
                          "0.01", "--out", str(tmp_path / "out")])

    baseline = min(perturb(tmp_path / "missing.csv")["seconds"] for _ in range(2))
    for platform, told in ((fifo, "is a named pipe (FIFO), expected a platform file"),
                           (Path("/dev/zero"), "is a character device, expected a platform"),
                           (big_file, "more than the 64 MiB a platform file may have")):
        run = perturb(platform)
        lines = run["stderr"].strip().splitlines()
        assert run["status"] == 2, run
        assert len(lines) == 1 and lines[0].startswith("srs-drake perturb: error: "), run
        assert f"{platform}: " in lines[0] and told in lines[0], lines[0]
        assert run["seconds"] - baseline < TIME_LIMIT_S, (platform, run["seconds"], baseline)
        assert run["peak_mb"] < MEMORY_LIMIT_MB, (platform, run["peak_mb"])
        assert not (tmp_path / "out").exists()


_PROBE = """
import json, os, sys, time
from pathlib import Path
import srs_drake.text_files as text_files
from srs_drake.errors import SrsDrakeError
from srs_drake.opensim_tables import read_table
from srs_drake.fit.run import read_activations
from srs_drake.musculoskeletal.model_files import load_model_description
from srs_drake.osim.reader import read_osim
from srs_drake.perturbation.feedback_gains import load_feedback_gains
from srs_drake.perturbation.platform import load_platform_trajectory

def peak_mb():
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024

readers = {
    "platform": load_platform_trajectory,
    "activations": lambda p: read_activations(p, ("soleus_r",)),
    "table": read_table,
    "osim": read_osim,
    "gains": lambda p: load_feedback_gains(p, ("soleus_r",)),
    "model": load_model_description,
}
cases, swapped = json.loads(sys.argv[1]), sys.argv[2]
real_stat = os.stat
results = {"before_mb": peak_mb()}
for name, (reader, path) in cases.items():
    if name == "race":  # the check sees a regular file; a FIFO is there when it is opened
        os.stat = lambda p, *a, **k: real_stat(swapped if str(p) == path else p, *a, **k)
    start = time.monotonic()
    try:
        readers[reader](Path(path))
        message = None
    except SrsDrakeError as err:
        message = str(err)
    finally:
        os.stat = real_stat
    results[name] = {"seconds": time.monotonic() - start, "message": message}
results["peak_mb"] = peak_mb()
print(json.dumps(results))
"""
"""Calls each reader on its bad input in one process, timing each; reports the messages
and the process's peak resident memory (``VmHWM``) before and after."""


def _link(target: Path, link: Path) -> str:
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(target)
    return str(link)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_every_reader_refuses_a_fifo_a_device_and_a_200_mb_file(tmp_path, big_file):
    """Every role: platform CSV and .mot, activations CSV, OpenSim .sto, .osim, gains JSON,
    a model folder's model.json and model.sdf; plus a FIFO swapped in between the check
    and the open (``O_NONBLOCK``: no hang) and 40 MB of short lines (the line limit)."""
    fifo = tmp_path / "a_fifo"
    os.mkfifo(fifo)
    short_lines = tmp_path / "short_lines"
    with short_lines.open("wb") as f:
        for _ in range(20):
            f.write(b"0\n" * 1_000_000)
    cases = {}
    sources = {"fifo": fifo, "zero": Path("/dev/zero"), "big": big_file}
    for kind, target in sources.items():
        for reader, name in (("platform", "p.csv"), ("platform", "p.mot"),
                             ("activations", "a.csv"), ("table", "t.sto"),
                             ("osim", "m.osim"), ("gains", "g.json")):
            cases[f"{kind} {name}"] = (reader, _link(target, tmp_path / kind / name))
        model = tmp_path / kind / "model_json"
        model.mkdir()
        _link(target, model / "model.json")
        cases[f"{kind} model.json"] = ("model", str(model))
        sdf = tmp_path / kind / "model_sdf"
        shutil.copytree(REPO / "models" / "standing2d", sdf)
        (sdf / "model.sdf").unlink()
        _link(target, sdf / "model.sdf")
        cases[f"{kind} model.sdf"] = ("model", str(sdf))
    regular = tmp_path / "regular.csv"
    regular.write_text("time,position\n")
    cases["race"] = ("platform", str(fifo))
    cases["short lines p.csv"] = ("platform", _link(short_lines, tmp_path / "short.csv"))
    cases["short lines t.sto"] = ("table", _link(short_lines, tmp_path / "short.sto"))
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(cases), str(regular)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    results = json.loads(out.stdout)
    told = {"fifo": "is a named pipe (FIFO), expected", "zero": "is a character device, "
            "expected", "big": "190.7 MiB (200000000 bytes), more than the", "race":
            "is a named pipe (FIFO), expected a platform file", "short": "20000000 lines, "
            "more than the"}
    for name, (_, path) in cases.items():
        result = results[name]
        assert result["message"] is not None, name
        assert "\n" not in result["message"], name
        assert f"{path}" in result["message"], (name, result["message"])
        assert told[name.split()[0]] in result["message"], (name, result["message"])
        assert result["seconds"] < TIME_LIMIT_S, (name, result)
    assert results["peak_mb"] < MEMORY_LIMIT_MB, results


def _long_paths(tmp_path: Path) -> dict[str, Path]:
    return {"NAME_MAX": tmp_path / ("a" * 300 + ".csv"),
            "PATH_MAX": tmp_path.joinpath(*["d" * 200] * 25) / "x.csv"}


@pytest.mark.parametrize("limit", ["NAME_MAX", "PATH_MAX"])
@pytest.mark.parametrize("command", [
    "perturb --platform {p}", "perturb --activations {p}", "perturb --feedback {p}",
    "import-osim {p}", "fit --model {p}", "fit --trial {trial} --id {p}"])
def test_a_path_the_os_refuses_is_one_line_naming_it(tmp_path, capfd, command, limit):
    from srs_drake.cli import main

    path = _long_paths(tmp_path)[limit]
    trial = tmp_path / "trial"
    if "{trial}" in command:
        shutil.copytree(TRIAL, trial)
    argv = [word.format(p=path, trial=trial) for word in command.split()]
    code = main([*argv, "--out", str(tmp_path / "out")])
    lines = [line for line in capfd.readouterr().err.splitlines() if line.strip()]
    assert code == 2
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"srs-drake {argv[0]}: error: {path}: the operating system "
                               "refuses this path"), lines[0][:300]
    assert f"({limit})" in lines[0], lines[0][-200:]


def test_a_trial_folder_the_os_refuses_is_named(tmp_path):
    from srs_drake.fit.trial import load_opensim_trial

    for limit, path in _long_paths(tmp_path).items():
        with pytest.raises(SrsDrakeError, match=f"operating system refuses this path.*{limit}"
                           ) as caught:
            load_opensim_trial(path, STANDING2D_MUSCLES, ("hip_flexion_r",))
        assert str(caught.value).startswith(f"{path}: ")


# -- limits --------------------------------------------------------------------------


def test_each_roles_size_limit_is_enforced_before_reading(tmp_path):
    from srs_drake.text_files import SIZE_LIMITS, read_input, size_limit

    for role, limit in SIZE_LIMITS.items():
        path = tmp_path / "sparse"
        with path.open("wb") as f:
            f.truncate(limit + 1)  # sparse: no disk space, no read needed to refuse it
        with pytest.raises(SrsDrakeError, match=f"\\({limit + 1} bytes\\), more than the "):
            read_input(path, role)
        assert size_limit(role) == limit
    at_limit = tmp_path / "at_limit.csv"
    at_limit.write_bytes(b"x" * SIZE_LIMITS["activations file"])
    file = read_input(at_limit, "activations file")
    assert len(file.data) == SIZE_LIMITS["activations file"]
    assert file.sha256 == hashlib.sha256(file.data).hexdigest()


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_reading_stops_at_the_limit_when_the_size_is_not_told():
    """A /proc file's size is 0 to stat; the read still stops past the limit."""
    from srs_drake.text_files import read_input

    with pytest.raises(SrsDrakeError, match="more than the 10 bytes a file may have "
                       "\\(found while reading it"):
        read_input("/proc/self/status", max_bytes=10)
    assert len(read_input("/proc/self/status", max_bytes=1 << 20).data) > 10


def test_line_and_sample_limits(tmp_path, monkeypatch):
    import srs_drake.perturbation.platform as platform
    from srs_drake.text_files import LINE_LIMITS

    path = tmp_path / "p.csv"
    t = np.linspace(0.0, 0.2, 200)
    path.write_text("time,position\n" + "".join(f"{a:.6f},{0.01 * a:.9g}\n" for a in t))
    platform.load_platform_trajectory(path)
    monkeypatch.setattr(platform, "MAX_PLATFORM_SAMPLES", 150)
    with pytest.raises(SrsDrakeError, match="p.csv: 200 samples, more than the 150 a "
                       "platform file may have"):
        platform.load_platform_trajectory(path)
    monkeypatch.setitem(LINE_LIMITS, "platform file", 100)
    with pytest.raises(SrsDrakeError, match="p.csv: 201 lines, more than the 100 a "
                       "platform file may have"):
        platform.load_platform_trajectory(path)


@pytest.mark.parametrize("text", ["[" * 100_000, '{"delay_s": ' + "9" * 5000 + "}"])
def test_json_that_python_cannot_decode_is_the_files_fault(tmp_path, text):
    from srs_drake.musculoskeletal.model_files import load_model_description
    from srs_drake.perturbation.feedback_gains import load_feedback_gains

    gains = tmp_path / "gains.json"
    gains.write_text(text)
    with pytest.raises(SrsDrakeError, match="gains.json: not JSON"):
        load_feedback_gains(gains, ("soleus_r",))
    model = tmp_path / "model"
    shutil.copytree(REPO / "models" / "standing2d", model)
    (model / "model.json").write_text(text)
    with pytest.raises(SrsDrakeError, match="model.json: not .*JSON"):
        load_model_description(model)


# -- the hash of the bytes parsed ----------------------------------------------------


def _scaled_sto(data: bytes, factor: float) -> bytes:
    """The .sto's numbers after the labels, times ``factor`` (time kept)."""
    lines = data.decode().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader") + 2
    rows = [[float(v) for v in line.split()] for line in lines[end:] if line.strip()]
    body = ["\t".join([repr(r[0])] + [repr(v * factor) for v in r[1:]]) for r in rows]
    return ("\n".join(lines[:end] + body) + "\n").encode()


def test_a_trial_file_changed_while_read_records_the_hash_of_the_data_used(tmp_path,
                                                                           monkeypatch):
    """Each time id.sto has been read it is rewritten with other torques, before the bytes
    read are parsed: the record must be of the bytes that gave the trial's torques, not
    of the file as it is afterwards (the old code read the file again to hash it)."""
    import srs_drake.opensim_tables as opensim_files
    from srs_drake.fit.trial import load_opensim_trial
    from srs_drake.musculoskeletal.model_files import load_model_description
    from srs_drake.opensim_tables import read_table

    folder = tmp_path / "trial"
    shutil.copytree(TRIAL, folder)
    real = opensim_files.read_input
    parsed: dict[str, bytes] = {}

    def read_then_change(path, *args, **kwargs):
        file = real(path, *args, **kwargs)
        parsed[Path(path).name] = file.data
        if Path(path).name == "id.sto":
            Path(path).write_bytes(_scaled_sto(file.data, 2.0))
        return file

    monkeypatch.setattr(opensim_files, "read_input", read_then_change)
    description = load_model_description("standing2d")
    coordinates = tuple(c for c in description.free_coordinates if c != "platform_tx")
    trial = load_opensim_trial(folder, STANDING2D_MUSCLES, coordinates)
    records = {Path(r["file"]).name: r["sha256"] for r in trial.meta["files"]}
    assert set(records) <= set(parsed) and "id.sto" in records
    for name, sha in records.items():
        assert sha == hashlib.sha256(parsed[name]).hexdigest(), name
    assert records["id.sto"] != hashlib.sha256((folder / "id.sto").read_bytes()).hexdigest()
    used = tmp_path / "id_used.sto"
    used.write_bytes(parsed["id.sto"])
    monkeypatch.setattr(opensim_files, "read_input", real)
    table = read_table(used)
    for k, c in enumerate(coordinates):
        np.testing.assert_array_equal(trial.id_torques[:, k], table.column(f"{c}_moment"))


def test_read_input_hashes_the_bytes_it_returns(tmp_path):
    from srs_drake.opensim_tables import read_table
    from srs_drake.text_files import read_input

    path = tmp_path / "id.sto"
    shutil.copy(TRIAL / "id.sto", path)
    file = read_input(path, "OpenSim table file")
    assert file.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert read_table(path).sha256 == file.sha256


# -- platform spikes -------------------------------------------------------------------


def _ramp_samples(period: float = 1e-3, until: float = 1.0):
    design = RampAndHold().trajectory(hold_until=until)
    t = np.arange(0.0, until + period / 2, period)
    return t, {"position": np.array([design.value(x)[0, 0] for x in t]),
               "velocity": np.array([design.EvalDerivative(x, 1)[0, 0] for x in t]),
               "acceleration": np.array([design.EvalDerivative(x, 2)[0, 0] for x in t])}


def _platform_csv(path: Path, t, column: str, values) -> Path:
    path.write_text(f"time,{column}\n" + "".join(f"{a:.4f},{b:.12g}\n"
                                                 for a, b in zip(t, values)))
    return path


def test_plausible_platform_data_passes(tmp_path):
    from srs_drake.perturbation.platform import check_platform_motion, load_platform_trajectory

    t, columns = _ramp_samples()
    for column, values in columns.items():
        path = _platform_csv(tmp_path / f"{column}.csv", t, column, values)
        check_platform_motion(load_platform_trajectory(path), path, 0.5)


def test_a_one_sample_4g_acceleration_spike_is_refused_with_its_time(tmp_path):
    """SPEC 4's ramp sampled at 1 kHz with one sample at 4 g (at 0.25 s, in the cruise):
    integration smooths it to about 2.5 g, under the 3 g bound the simulated motion is
    held to, so the file's own samples are checked against the same bound."""
    from srs_drake.perturbation.platform import load_platform_trajectory

    t, columns = _ramp_samples()
    a = columns["acceleration"].copy()
    k = int(np.argmin(np.abs(t - 0.25)))
    a[k] = 4 * G
    path = _platform_csv(tmp_path / "spike.csv", t, "acceleration", a)
    with pytest.raises(SrsDrakeError) as caught:
        load_platform_trajectory(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: column 'acceleration' has 39.23 m/s^2 at 0.25 s in "
                              "the file, more than 3 g (29.43 m/s^2), in a spike of one "
                              "sample"), message
    smoothed = float(message.split("smooths it to ")[1].split(" m/s^2")[0])
    assert 2.0 * G < smoothed < 3.0 * G  # what the old check saw, and let through
    a[k] = 2.9 * G  # within the bound: a spike the 3 g rule allows
    load_platform_trajectory(_platform_csv(tmp_path / "small.csv", t, "acceleration", a))


def test_a_one_interval_4g_velocity_step_is_refused_with_its_time(tmp_path):
    from srs_drake.perturbation.platform import load_platform_trajectory

    t, columns = _ramp_samples()
    v = columns["velocity"].copy()
    k = int(np.argmin(np.abs(t - 0.25)))
    v[k:] += 4 * G * 1e-3  # 4 g for one sampling interval
    path = _platform_csv(tmp_path / "step.csv", t, "velocity", v)
    with pytest.raises(SrsDrakeError, match="column 'velocity' changes by 0.03923 m/s "
                       "between 0.249 and 0.25 s in the file, an acceleration of 39.23 m/s\\^2, "
                       "more than 3 g .* in a spike of one interval"):
        load_platform_trajectory(path)


def test_the_acceleration_checked_is_the_simulated_motions_largest(tmp_path):
    """A position outlier: the refusal gives the spline's largest acceleration, as found on
    a grid 100 times finer than the samples."""
    from srs_drake.perturbation.platform import check_platform_motion, load_platform_trajectory

    t, columns = _ramp_samples()
    x = columns["position"].copy()
    x[int(np.argmin(np.abs(t - 0.4)))] += 2e-5
    path = _platform_csv(tmp_path / "outlier.csv", t, "position", x)
    traj = load_platform_trajectory(path)
    fine = np.linspace(0.0, traj.end_time(), 100_001)
    largest = np.max(np.abs(traj.derivative(2).vector_values(fine)))
    with pytest.raises(SrsDrakeError, match=f"accelerates at {largest:.4g} m/s\\^2 "):
        check_platform_motion(traj, path, 0.5)


# -- encodings -------------------------------------------------------------------------


MINI = MINI_OSIM.format(thigh_wraps="", path_wraps="", extra_forces="", constraints="",
                        knee_type="CustomJoint", moving_body="shank")
DECLARATION = '<?xml version="1.0" encoding="UTF-8" ?>'


def _mini(credits: str, encoding: str | None = None) -> str:
    assert MINI.startswith(DECLARATION)
    text = MINI.replace('<Model name="mini">', f'<Model name="mini"><credits>{credits}'
                        "</credits>", 1)
    if encoding is not None:
        text = text.replace('encoding="UTF-8"', f'encoding="{encoding}"', 1)
    return text


def _same(a, b) -> bool:
    """The same model, whatever file (and so whatever bytes) it was read from."""
    def model(m):
        return repr(dataclasses.replace(m, source="", source_sha256=None))

    return model(a) == model(b)


@pytest.mark.parametrize("declared, codec, bom, credits", [
    ("UTF-16", "utf-16", "", "Müller, Straße, café"),  # Python writes the BOM
    ("UTF-16", "utf-16-be", "\ufeff", "Müller, Straße, café"),
    ("ISO-8859-1", "latin-1", "", "Müller, Straße, café"),
    ("windows-1252", "cp1252", "", "Müller, Straße, café, 5 €"),
    ("UTF-8", "utf-8-sig", "", "Müller, Straße, café"),
    ("Shift_JIS", "shift_jis", "", "筋肉モデル"),
    ("UTF-32", "utf-32", "", "Müller, Straße, café"),
])
def test_an_osim_in_its_declared_encoding_reads_like_the_utf8_one(tmp_path, declared, codec,
                                                                  bom, credits):
    from srs_drake.osim.reader import read_osim

    utf8 = tmp_path / "utf8.osim"
    utf8.write_bytes(_mini(credits).encode("utf-8"))
    other = tmp_path / "other.osim"
    other.write_bytes((bom + _mini(credits, declared)).encode(codec))
    assert utf8.read_bytes() != other.read_bytes()
    reference, model = read_osim(utf8), read_osim(other)
    assert model.credits == credits
    assert _same(model, reference)


def test_import_osim_of_a_utf16_file(tmp_path, capfd):
    from srs_drake.cli import main

    source = tmp_path / "mini16.osim"
    source.write_bytes(_mini("Müller", "UTF-16").encode("utf-16"))
    assert main(["import-osim", str(source), "--out", str(tmp_path / "out")]) == 0, \
        capfd.readouterr().err
    meta = json.loads((tmp_path / "out" / "model.json").read_text())
    assert meta["source_sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()


@pytest.mark.parametrize("data, message", [
    (_mini("x", "no-such-encoding").encode(), "its XML declaration names the encoding "
     "'no-such-encoding', which srs-drake does not know"),
    (_mini("x", "base64").encode(), "its XML declaration names 'base64', which is not a text "
     "encoding"),
    (_mini("Müller").encode("latin-1"), "not a text .osim file (byte {n} is not UTF-8)"),
    (_mini("x", "UTF-16").encode(), "not a text .osim file in UTF-16, the encoding its XML "
     "declaration names"),
    (b"\x00\x01\x02\xff", "not a text .osim file"),
])
def test_an_osim_not_in_its_declared_encoding_is_named(tmp_path, data, message):
    from srs_drake.osim.reader import read_osim

    path = tmp_path / "bad.osim"
    path.write_bytes(data)
    message = message.format(n=data.find(b"\xfc"))
    with pytest.raises(SrsDrakeError) as caught:
        read_osim(path)
    assert str(caught.value).startswith(f"{path}: {message}"), str(caught.value)


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    """The refusal of a FIFO needs no writer: it comes from the check, not from a read."""
    from srs_drake.text_files import read_input

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(SrsDrakeError, match="is a named pipe"):
        read_input(fifo, "platform file")
    assert time.monotonic() - start < TIME_LIMIT_S


def test_other_paths_the_os_refuses_are_named(tmp_path):
    """A loop of symbolic links, a file taken for a folder and a NUL character."""
    from srs_drake.perturbation.platform import load_platform_trajectory

    loop = tmp_path / "loop.csv"
    loop.symlink_to(loop)
    with pytest.raises(SrsDrakeError, match=f"^{loop}: cannot read the platform file \\(its "
                       "symbolic links form a loop\\)$"):
        load_platform_trajectory(loop)
    (tmp_path / "file").write_text("x\n")
    below = tmp_path / "file" / "p.csv"
    with pytest.raises(SrsDrakeError, match=f"^{below}: no such platform file$"):
        load_platform_trajectory(below)
    with pytest.raises(SrsDrakeError, match="a path cannot hold a NUL character"):
        load_platform_trajectory(str(tmp_path / "p\x00.csv"))
