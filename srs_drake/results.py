"""A command's results as one set: all of them in ``--out``, or none.

A command writes its files into a fresh folder beside ``--out`` and, when every
file is written, moves that folder into place as a whole; a failure or an
interrupt leaves ``--out`` as it was. Each set ends with a manifest
(``MANIFEST``: the command, the files, the package version). An existing
``--out`` that is not empty is replaced only with ``overwrite`` and only if it
holds an earlier set (its manifest); otherwise the command is refused before any
computation.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from srs_drake.errors import SrsDrakeError

MANIFEST = "srs-drake-results.json"


def check_output_folder(out: Path, overwrite: bool = False) -> None:
    """Refuse, before any computation, an ``--out`` that cannot receive a result set."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SrsDrakeError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not (out / MANIFEST).is_file():
            raise SrsDrakeError(f"--out {out}: a folder that holds other files (no {MANIFEST});"
                                " choose an empty or new folder")
        if not overwrite:
            raise SrsDrakeError(f"--out {out}: holds earlier results; pass --overwrite to "
                                "replace them as a whole, or choose another folder")
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise SrsDrakeError(f"--out {out}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SrsDrakeError(f"--out {out}: cannot write in {parent}")


@contextlib.contextmanager
def result_set(out: Path, command: str, overwrite: bool = False):
    """Yield a fresh folder to write into; on success it becomes ``out`` (module doc)."""
    from srs_drake import __version__

    out = Path(out)
    check_output_folder(out, overwrite)
    try:  # os.access cannot tell for every file system (/proc, read-only mounts, quotas)
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    except OSError as err:
        raise SrsDrakeError(f"--out {out}: cannot write in {out.parent} "
                            f"({err.strerror or err})") from None
    try:
        yield staging
        files = sorted(str(p.relative_to(staging)) for p in staging.rglob("*") if p.is_file())
        (staging / MANIFEST).write_text(json.dumps(
            {"command": command, "srs_drake_version": __version__, "files": files},
            indent=1) + "\n")
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(staging, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, out)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
