"""How a command's process ends, apart from its own result: a closed stdout and the
signals that stop a run, with their exit statuses.

* A closed stdout (``srs-drake paths ... | head -1``) is a normal end: output is dropped
  from then on, the command runs to its end (its results written), and the exit status is
  ``CLOSED_PIPE_STATUS``, 141 = 128 + SIGPIPE, what a shell reports for a writer of a pipe
  closed early.
* SIGINT (Ctrl-C), SIGTERM and SIGHUP end a run the same way: through
  ``results.interrupt``, so a result set is not written and its staging is removed (a
  signal during the final swap takes effect once the set is in place); one line; exit
  status 128 + the signal (130, 143, 129).
"""

from __future__ import annotations

import signal
import sys
import threading

CLOSED_PIPE_STATUS = 141
"""Exit status when stdout's reader went away (``srs-drake paths ... | head -1``): 128 +
SIGPIPE, what a shell reports for any writer of a pipe closed early."""


class ClosedPipeGuard:
    """``sys.stdout`` while a command runs: once the reader of a pipe has gone, output is
    dropped (fd 1 points to /dev/null, so the flush at exit is quiet too) and the command
    runs to its end, its results written; ``main`` then exits with ``CLOSED_PIPE_STATUS``."""

    def __init__(self, stream):
        self.stream = stream
        self.closed_pipe = False

    def closed(self) -> None:
        self.closed_pipe = True
        import os

        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):  # no file descriptor (captured output)
            pass

    def write(self, text: str) -> int:
        if not self.closed_pipe:
            try:
                return self.stream.write(text)
            except BrokenPipeError:
                self.closed()
        return len(text)

    def flush(self) -> None:
        if not self.closed_pipe:
            try:
                self.stream.flush()
            except BrokenPipeError:
                self.closed()

    def __getattr__(self, name):
        return getattr(self.stream, name)


def stdout_closed() -> bool:
    """Whether the reader of stdout has gone (a BrokenPipeError from elsewhere, such as a
    worker's connection, is an internal error like any other)."""
    stream = sys.stdout
    if getattr(stream, "closed_pipe", False):
        return True
    try:
        import select

        poll = select.poll()
        poll.register(getattr(stream, "stream", stream).fileno(), select.POLLOUT)
        return any(event & select.POLLERR for _, event in poll.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP: the run ends as on Ctrl-C (its results not written, its staging
    removed), with exit status 128 + the signal's number."""

    def __init__(self, signum: int, message: str = ""):
        super().__init__(message)
        self.signum = signum


STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
"""The signals that end a run cleanly (SIGINT as Ctrl-C, the others as ``Stopped``)."""


def on_signal(signum: int, frame) -> None:
    from srs_drake import results

    results.interrupt(KeyboardInterrupt() if signum == signal.SIGINT else Stopped(signum))


def import_drake_with_stop_signals_held() -> None:
    """Import pydrake (its ``common`` module, which initializes it) with ``STOP_SIGNALS``
    held: a handler's exception raised inside that initialization makes pydrake log a
    critical line of its own ("Could not initialize pydrake") beside the run's one line.
    Held, a signal is delivered as soon as the import is done and ends the run as any
    other (main thread only; no-op once pydrake is imported)."""
    import sys

    if "pydrake.common" in sys.modules or (
            threading.current_thread() is not threading.main_thread()):
        return
    held = {getattr(signal, n) for n in STOP_SIGNALS if hasattr(signal, n)}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        import pydrake.common  # noqa: F401
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def install_signal_handlers():
    """Handlers for ``STOP_SIGNALS`` (main thread only; a signal ignored by the parent,
    such as SIGHUP under ``nohup``, stays ignored); returns what restores the previous ones."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = {}
    for name in STOP_SIGNALS:
        signum = getattr(signal, name, None)
        if signum is not None and signal.getsignal(signum) is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, on_signal)

    def restore() -> None:
        for signum, handler in previous.items():
            signal.signal(signum, handler)

    return restore


def causes(err: BaseException):
    """``err`` and the exceptions it arose from (``__cause__``, else ``__context__``)."""
    seen = set()
    while err is not None and id(err) not in seen:
        seen.add(id(err))
        yield err
        err = err.__cause__ or err.__context__


def signal_number(err: BaseException) -> int:
    """The signal that ended the run: a ``Stopped``'s, also when a command re-raised it as
    its own interrupt (the sweep's), else SIGINT."""
    return next((e.signum for e in causes(err) if isinstance(e, Stopped)), int(signal.SIGINT))


def interrupted(command: str, err: BaseException) -> int:
    """The one line of a run ended by a signal; its exit status, 128 + the signal."""
    signum = signal_number(err)
    default = ("interrupted" if signum == signal.SIGINT
               else f"interrupted by {signal.Signals(signum).name}")
    message = str(err) if isinstance(err, KeyboardInterrupt) else ""
    print(f"srs-drake {command}: {message or default + '; nothing was written'}",
          file=sys.stderr)
    return 128 + signum
