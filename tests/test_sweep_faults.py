"""Sweeps under cluster faults (issue 18, item 3): a Dask scheduler or every worker killed
mid-sweep (SIGKILL, after k rows are on disk) ends the sweep in bounded time with one
line, every finished row saved, ``summary.json`` at ``complete: false`` and a folder the
same command completes; an address that is not a scheduler is refused in time; a sweep
that could run no cell writes no ``sweep.json``; a folder in use is refused to a second
sweep and to ``--overwrite``; a row is on disk before the progress counts it.

Every cluster here is on 127.0.0.1: ``dask scheduler`` and ``dask worker`` subprocesses
(each in its own session, so SIGKILL of its group takes its nanny and worker together)
or an in-process ``LocalCluster``."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, HTTPServer

import pyarrow.parquet as pq
import pytest

from srs_drake.cli import main
from srs_drake.errors import SrsDrakeError
from srs_drake.sweep import run, store

PARAMS = ["--param", "srs_gamma=0,100,200", "--param", "direction=forward,backward"]
SLOW_CELLS = ["--duration", "0.3", *PARAMS]
"""Six cells of about 0.5 s each on one worker: slow enough to kill the cluster between
two of them."""
CELLS = 6


@contextlib.contextmanager
def _bounded(seconds: float):
    """Ctrl-C to this (main) thread after ``seconds``: a sweep that would hang is ended
    as interrupted (exit 130), so the test fails instead of waiting forever."""
    import _thread

    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _saved(out) -> int:
    """Rows on disk now (results.parquet is replaced whole by a rename: never half)."""
    try:
        return pq.read_metadata(out / store.PARQUET).num_rows
    except (FileNotFoundError, OSError):
        return 0


def _rows(out) -> dict:
    return {r["cell"]: r for r in pq.read_table(out / store.PARQUET).to_pylist()}


def _summary(out) -> dict:
    return json.loads((out / store.SUMMARY).read_text())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _error_lines(err: str) -> list[str]:
    """The lines of stderr that are not the progress bar's."""
    return [line for line in re.split(r"[\r\n]", err)
            if line.strip() and not re.match(r"srs-drake sweep:\s+\d+%\|", line)]


def _last_progress(err: str) -> int:
    """The progress bar's last count of finished cells."""
    counts = re.findall(r"\|\s*(\d+)/\d+ \[", err)
    return int(counts[-1]) if counts else 0


class DaskProcesses:
    """``dask scheduler`` / ``dask worker`` subprocesses on 127.0.0.1, each its own
    process group; all killed at the end."""

    def __init__(self, tmp_path):
        self.tmp_path = tmp_path
        self.procs: list[subprocess.Popen] = []

    def _start(self, args) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-m", "dask", *args],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        self.procs.append(proc)
        return proc

    def scheduler(self, port: int) -> subprocess.Popen:
        """A scheduler at ``tcp://127.0.0.1:port``, once it listens."""
        file = self.tmp_path / f"scheduler-{len(self.procs)}.json"
        proc = self._start(["scheduler", "--host", "127.0.0.1", "--port", str(port),
                            "--no-dashboard", "--scheduler-file", str(file)])
        deadline = time.monotonic() + 60
        while not (file.exists() and file.read_text().strip()):
            assert proc.poll() is None and time.monotonic() < deadline, "no scheduler"
            time.sleep(0.05)
        return proc

    def workers(self, address: str, n: int) -> list[subprocess.Popen]:
        """``n`` single-thread workers, once the scheduler has them all."""
        from distributed import Client

        procs = [self._start(["worker", address, "--nthreads", "1", "--no-dashboard"])
                 for _ in range(n)]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(n, timeout=60)
        return procs

    @staticmethod
    def kill(proc: subprocess.Popen) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                self.kill(proc)


@pytest.fixture
def dask_processes(tmp_path):
    processes = DaskProcesses(tmp_path)
    yield processes
    processes.close()


def _kill_after(out, rows: int, procs) -> dict:
    """Kill ``procs`` (SIGKILL to each group) once ``rows`` rows are on disk, from a
    thread; the returned dict gets ``at`` (monotonic time of the kill) and ``saved``."""
    killed: dict = {}

    def watch() -> None:
        deadline = time.monotonic() + 120
        while _saved(out) < rows and time.monotonic() < deadline:
            time.sleep(0.02)
        killed["saved"] = _saved(out)
        killed["at"] = time.monotonic()
        for proc in procs:
            DaskProcesses.kill(proc)

    threading.Thread(target=watch, daemon=True).start()
    return killed


def _check_stopped(out, err: str, message: str) -> int:
    """The checks common to a sweep that lost its cluster: one error line holding
    ``message`` and the count of rows on disk, which the progress did not pass, and a
    ``complete: false`` summary with those counts. Returns the rows on disk."""
    lines = _error_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("srs-drake sweep: error: ") and message in lines[0], lines[0]
    saved = len(_rows(out))
    assert f"after {saved} of {CELLS} cells (saved in {out}); the {CELLS - saved} left " \
        "resume with the same command" in lines[0]
    assert _last_progress(err) <= saved  # counted only once on disk
    summary = _summary(out)
    assert summary["complete"] is False and summary["done"] == saved
    assert summary["stopped"] in lines[0]
    assert not store.lock_path(out).exists()  # released however the sweep ended
    return saved


def _check_resumed(out, before: dict) -> None:
    rows = _rows(out)
    summary = _summary(out)
    assert len(rows) == CELLS and all(r["status"] == "ok" for r in rows.values())
    assert summary["complete"] and summary["resumed_from_earlier_run"] == len(before)
    assert summary["ran_this_time"] == CELLS - len(before)
    for cell, row in before.items():  # the saved cells were not run again
        assert rows[cell]["seconds"] == row["seconds"]


@pytest.mark.slow  # 12-20 s (a lost cluster: the slow set's three sweep-fault tests)
def test_a_scheduler_killed_mid_sweep_ends_it_and_the_same_command_resumes(
        tmp_path, dask_processes, capfd):
    """SIGKILL of the scheduler after 2 rows are on disk: the sweep ends within 15 s (Dask
    cancels every future when the connection drops), with one line naming the
    scheduler and the counts; the same command, once a scheduler is back at the same
    address, runs only the missing cells."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = dask_processes.scheduler(port)
    workers = dask_processes.workers(address, 1)
    out = tmp_path / "sweep"
    argv = ["sweep", *SLOW_CELLS, "--scheduler", address, "--out", str(out)]
    killed = _kill_after(out, 2, [scheduler])
    with _bounded(90):
        assert main(argv) == 2
    ended = time.monotonic()
    assert ended - killed["at"] < 15
    err = capfd.readouterr().err
    saved = _check_stopped(out, err, f"the Dask scheduler at {address} went away")
    assert 2 <= saved < CELLS and saved >= killed["saved"]
    before = _rows(out)
    for proc in workers:
        dask_processes.kill(proc)
    dask_processes.scheduler(port)
    dask_processes.workers(address, 1)
    with _bounded(90):
        assert main(argv) == 0
    _check_resumed(out, before)


@pytest.mark.slow  # 15-35 s
@pytest.mark.parametrize("no_worker_seconds", [3.0, pytest.param(None, id="default")])
def test_every_worker_killed_mid_sweep_ends_it_and_the_same_command_resumes(
        tmp_path, dask_processes, capfd, monkeypatch, no_worker_seconds):
    """SIGKILL of both workers after 2 rows are on disk: with no worker for
    ``NO_WORKER_SECONDS`` (3 s here; the default, 20 s, in the slow case) the sweep ends
    with one line; a new worker and the same command finish it."""
    if no_worker_seconds is not None:
        monkeypatch.setattr(run, "NO_WORKER_SECONDS", no_worker_seconds)
    limit = run.NO_WORKER_SECONDS
    assert limit + run.WORKER_CHECK_SECONDS < 60
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask_processes.scheduler(port)
    workers = dask_processes.workers(address, 2)
    out = tmp_path / "sweep"
    argv = ["sweep", *SLOW_CELLS, "--scheduler", address, "--out", str(out)]
    killed = _kill_after(out, 2, workers)
    with _bounded(90):
        assert main(argv) == 2
    waited = time.monotonic() - killed["at"]
    assert limit <= waited < limit + 10
    err = capfd.readouterr().err
    saved = _check_stopped(out, err, f"no Dask worker was connected to the scheduler at "
                                     f"{address} for {limit:g} s")
    assert 2 <= saved < CELLS and saved >= killed["saved"]
    before = _rows(out)
    dask_processes.workers(address, 1)
    with _bounded(90):
        assert main(argv) == 0
    _check_resumed(out, before)


class _Quiet(BaseHTTPRequestHandler):
    def do_GET(self):  # noqa: N802 - http.server's name
        self.send_response(200)
        self.end_headers()
        self.wfile.write(b"<html>not a scheduler</html>")

    def log_message(self, *args):
        pass


@contextlib.contextmanager
def _server(kind: str):
    """A server on 127.0.0.1 that is not a Dask scheduler: ``silent`` accepts and says
    nothing; ``http`` answers HTTP."""
    if kind == "http":
        server = HTTPServer(("127.0.0.1", 0), _Quiet)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            yield server.server_address[1]
        finally:
            server.shutdown()
            server.server_close()
        return
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    accepted = []

    def accept() -> None:
        with contextlib.suppress(OSError):
            while True:
                accepted.append(listener.accept()[0])

    threading.Thread(target=accept, daemon=True).start()
    try:
        yield listener.getsockname()[1]
    finally:
        listener.close()
        for conn in accepted:
            conn.close()


@pytest.mark.parametrize("kind, answer_seconds", [("silent", None), ("http", 1.0)])
def test_an_address_that_is_not_a_scheduler_is_refused_in_time(tmp_path, capfd, monkeypatch,
                                                                 kind, answer_seconds):
    """A server that accepts and says nothing (at the default timeouts) and one that
    answers HTTP (the answer timeout shortened to 1 s, the same code path) are each refused
    within ANSWER_SECONDS of connecting, with one line; nothing is written, the lock is
    gone."""
    if answer_seconds is not None:
        monkeypatch.setattr(run, "ANSWER_SECONDS", answer_seconds)
    out = tmp_path / "new" / "sweep"
    with _server(kind) as port:
        address = f"tcp://127.0.0.1:{port}"
        start = time.monotonic()
        with _bounded(30):
            assert main(["sweep", "--param", "srs_gamma=0", "--scheduler", address, "--out",
                         str(out)]) == 2
        took = time.monotonic() - start
    assert run.ANSWER_SECONDS <= took < run.ANSWER_SECONDS + 3
    lines = _error_lines(capfd.readouterr().err)
    assert lines == [f"srs-drake sweep: error: --scheduler {address}: not a Dask scheduler: "
                     "something accepted the connection but gave no Dask handshake within "
                     f"{run.ANSWER_SECONDS:g} s"]
    assert not (tmp_path / "new").exists()  # not the folder, its parent or a lock


@contextlib.contextmanager
def _answering(payload: bytes, close: bool):
    """A server on 127.0.0.1 that sends ``payload`` to each connection, then closes it
    (``close``) or keeps it open."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    kept = []

    def accept() -> None:
        with contextlib.suppress(OSError):
            while True:
                conn = listener.accept()[0]
                conn.sendall(payload)
                if close:
                    conn.close()
                else:
                    kept.append(conn)

    threading.Thread(target=accept, daemon=True).start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        listener.close()
        for conn in kept:
            conn.close()


@pytest.mark.parametrize("payload, close, said", [
    (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", True,
     "not a Dask scheduler: what it sent is not Dask's protocol"),
    (b"SSH-2.0-OpenSSH_9.6\r\n", False, "not a Dask scheduler: what it sent is not Dask's "
     "protocol"),
    (b"", True, "not a Dask scheduler: it closed the connection without answering in Dask's "
     "protocol"),
], ids=["http-then-close", "banner", "closes"])
def test_a_server_that_answers_otherwise_is_refused_at_once(payload, close, said):
    """Refused with what it did. A server that closes at once may instead be seen by Dask's
    connect, which retries a closed handshake until the answer timeout: then it is refused
    as silent, within that timeout (which of the two depends on the race between its close
    and Dask's first read)."""
    with _answering(payload, close) as address:
        start = time.monotonic()
        with _bounded(30), pytest.raises(SrsDrakeError) as caught:
            run.check_scheduler(address)
        took = time.monotonic() - start
    message = str(caught.value)
    if payload == b"" and "gave no Dask handshake" in message:
        assert took < run.ANSWER_SECONDS + 2
        assert message == (f"--scheduler {address}: not a Dask scheduler: something accepted "
                           f"the connection but gave no Dask handshake within "
                           f"{run.ANSWER_SECONDS:g} s")
    else:
        # at once: well before the answer timeout (a loaded machine takes seconds)
        assert took < 0.8 * run.ANSWER_SECONDS
        assert message == f"--scheduler {address}: {said}"


def test_the_help_states_the_timeouts():
    """``sweep --help`` gives the refusal and no-worker times that run.py uses."""
    import argparse

    from srs_drake.sweep.commands import add_sweep_commands

    parser = argparse.ArgumentParser()
    add_sweep_commands(parser.add_subparsers())
    text = " ".join(parser._subparsers._group_actions[0].choices["sweep"].format_help().split())
    assert f"accepts a connection within {run.CONNECT_SECONDS:g} s" in text
    assert f"answers as a Dask scheduler within {run.ANSWER_SECONDS:g} s more" in text
    assert f"every worker for {run.NO_WORKER_SECONDS:g} s" in text


def test_nothing_listening_and_a_worker_address_are_refused(tmp_path, monkeypatch):
    """Nothing at the address: ``cannot connect`` after CONNECT_SECONDS (1 s here), Dask's
    retries meanwhile; a worker's address: ``a Dask Worker``, at once."""
    from distributed import LocalCluster

    monkeypatch.setattr(run, "CONNECT_SECONDS", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.monotonic()
    with pytest.raises(SrsDrakeError, match=re.escape(
            f"--scheduler {address}: cannot connect (nothing accepted a connection there "
            "within 1 s)")):
        run.check_scheduler(address)
    assert 1 <= time.monotonic() - start < 3
    with LocalCluster(n_workers=1, processes=False, dashboard_address=":0") as cluster:
        assert run.check_scheduler(cluster.scheduler_address)["type"] == "Scheduler"
        worker = next(iter(cluster.scheduler_info["workers"]))
        with pytest.raises(SrsDrakeError, match="not a Dask scheduler \\(a Dask Worker\\)"):
            run.check_scheduler(worker)


def test_no_sweep_json_when_no_cell_could_run(tmp_path, monkeypatch, capfd):
    """A scheduler without workers (none joins within WORKER_JOIN_SECONDS, 1 s here): a
    new folder is not made; a folder of another design given with --overwrite is left
    exactly as it was (its sweep.json is still its own)."""
    from distributed import LocalCluster

    monkeypatch.setattr(run, "WORKER_JOIN_SECONDS", 1.0)
    out = tmp_path / "sweep"
    other = tmp_path / "other"
    store.prepare_folder(other, {"design": {"parameters": ["activation_scale"]}}, "new")
    kept = (other / store.DESIGN).read_text()
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        for folder, extra in ((out, []), (other, ["--overwrite"])):
            assert main(["sweep", "--param", "srs_gamma=0", "--scheduler", address,
                         "--out", str(folder), *extra]) == 2
            assert _error_lines(capfd.readouterr().err) == [
                f"srs-drake sweep: error: --scheduler {address}: no Dask worker joined "
                "within 1 s; nothing was written"]
    assert not out.exists() and (other / store.DESIGN).read_text() == kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other"]  # no lock left


def _cells_held_open(monkeypatch, release: threading.Event):
    """In-process workers whose cells wait for ``release`` (a fake runner): a sweep that
    stays running as long as the test wants."""
    from srs_drake.perturbation import simulate
    from srs_drake.sweep import cells as cells_module

    class Held:
        def run(self, options):
            release.wait(60)
            return options

    monkeypatch.setattr(cells_module.CellRunner, "runner", lambda self, model: Held())
    monkeypatch.setattr(simulate, "summarize", lambda result: result)
    monkeypatch.setattr(cells_module, "measures", lambda result: {"x": 1.0})


def test_a_folder_in_use_is_refused_to_a_second_sweep_and_to_overwrite(
        tmp_path, monkeypatch, capfd):
    """While a sweep runs into a folder, a second sweep of the same design, one of
    another design and --overwrite each fail at once with one line naming the folder and
    the running sweep's pid; the running sweep then finishes with its own design and rows."""
    from distributed import LocalCluster

    from srs_drake.sweep.cells import SAMPLE_PERIOD
    from srs_drake.sweep.design import grid

    release = threading.Event()
    _cells_held_open(monkeypatch, release)
    out = tmp_path / "sweep"
    design = grid({"srs_gamma": [0.0, 100.0, 200.0]})
    base = {"duration": 0.1, "srs": True, "sample_period": SAMPLE_PERIOD}  # the CLI's
    with LocalCluster(n_workers=1, processes=False, dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        first: dict = {}

        def running() -> None:
            try:
                first["report"] = run.run_sweep(design, ["srs_gamma"], out, base=base,
                                                scheduler=address, progress=False)
            except BaseException as err:  # noqa: BLE001 - reported by the test below
                first["error"] = err

        thread = threading.Thread(target=running)
        thread.start()
        try:
            deadline = time.monotonic() + 60
            while not (out / store.DESIGN).exists():  # started: its cells are running
                assert time.monotonic() < deadline and thread.is_alive(), first
                time.sleep(0.02)
            pid = os.getpid()
            held = f"--out {out}: another sweep is running into this folder (pid {pid} on "
            for extra in (["--param", "srs_gamma=0,100,200"],  # the same design
                          ["--param", "srs_gamma=0,100,200", "--param", "direction=forward"],
                          ["--param", "srs_gamma=5", "--overwrite"]):
                start = time.monotonic()
                with _bounded(30):
                    assert main(["sweep", *extra, "--duration", "0.1", "--scheduler",
                                 address, "--out", str(out)]) == 2
                assert time.monotonic() - start < 2  # at once: no cluster is asked
                lines = _error_lines(capfd.readouterr().err)
                assert len(lines) == 1 and lines[0].startswith(
                    f"srs-drake sweep: error: {held}"), lines
                if "--overwrite" in extra:
                    assert "--overwrite does not replace a sweep that is running" in lines[0]
            assert json.loads((out / store.DESIGN).read_text())["design"]["cells"] == design
        finally:
            release.set()
            thread.join(60)
    assert "error" not in first and first["report"].done == 3
    rows = _rows(out)
    assert sorted(r["srs_gamma"] for r in rows.values()) == [0.0, 100.0, 200.0]
    assert json.loads((out / store.DESIGN).read_text())["design"]["cells"] == design
    assert not store.lock_path(out).exists()


def test_a_killed_holders_lock_is_stale_recognisable_and_taken_over(tmp_path):
    """A process holding a sweep folder's lock is SIGKILLed: its lock file stays, names
    its pid and can be locked (stale); the next sweep takes it over, and removes it when
    it ends. While the holder lived, the lock was refused with its pid."""
    out = tmp_path / "sweep"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from srs_drake.sweep.store import lock_folder; "
         f"lock = lock_folder({str(out)!r}, 'srs-drake sweep --out x'); print('held', "
         "flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(SrsDrakeError, match=f"pid {holder.pid} on .*: srs-drake sweep "
                                                "--out x\\); wait for it to end"):
            store.lock_folder(out)
    finally:
        holder.kill()
        holder.wait(30)
    path = store.lock_path(out)
    assert json.loads(path.read_text())["pid"] == holder.pid  # stale, and says whose
    import fcntl

    with open(path) as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # no process holds it any more
    with store.lock_folder(out, "second") as lock:
        assert json.loads(path.read_text())["pid"] == os.getpid() == lock.record["pid"]
    assert not path.exists() and not out.exists()


@pytest.mark.parametrize("flush_seconds", [0.0, 5.0])
def test_a_row_is_on_disk_before_the_progress_counts_it(tmp_path, monkeypatch, flush_seconds):
    """Each time the progress bar moves, the results file on disk already holds every
    row it counts (eight cells on two in-process workers; also with rewrites at most
    every 5 s, where the rows after the first batch wait for the end, then are written
    and counted); a task that raises on its worker instead of returning a row is a
    failed row with that error."""
    import tqdm
    from distributed import LocalCluster

    from srs_drake.perturbation import simulate
    from srs_drake.sweep import cells as cells_module
    from srs_drake.sweep.design import grid

    class Quick:
        def run(self, options):
            time.sleep(0.05)
            return options

    monkeypatch.setattr(cells_module.CellRunner, "runner", lambda self, model: Quick())
    monkeypatch.setattr(simulate, "summarize", lambda result: result)
    monkeypatch.setattr(cells_module, "measures", lambda result: {"x": 1.0})
    real_run = run.CellWorkerPlugin.run

    def crash_on_7(self, cell):
        if cell["srs_gamma"] == 7.0:
            raise MemoryError("the worker ran out of memory")
        return real_run(self, cell)

    monkeypatch.setattr(run.CellWorkerPlugin, "run", crash_on_7)
    out = tmp_path / "sweep"
    seen = []

    class Checked(tqdm.tqdm):
        def update(self, n=1):
            seen.append((self.n + n, _saved(out)))
            return super().update(n)

    monkeypatch.setattr(tqdm, "tqdm", Checked)
    design = grid({"srs_gamma": [float(g) for g in range(8)]})
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        report = run.run_sweep(design, ["srs_gamma"], out, scheduler=cluster.scheduler_address,
                               flush_seconds=flush_seconds)
    assert seen and seen[-1][0] == 8
    assert all(counted <= on_disk for counted, on_disk in seen), seen
    rows = {r["srs_gamma"]: r for r in _rows(out).values()}
    assert (report.done, report.failed) == (7, 1)
    assert rows[7.0]["status"] == "failed"
    assert rows[7.0]["error"].startswith("MemoryError: the worker ran out of memory")
