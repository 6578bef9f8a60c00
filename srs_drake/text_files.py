"""Reading a user's text file: every way it can fail becomes one error naming the file.

A missing path, a folder where a file is expected, a file the user may not read
and bytes that are not text (UTF-8, the encoding OpenSim and spreadsheet CSV
exports write) are mistakes in the input, so they are reported as
:class:`~srs_drake.errors.SrsDrakeError` with the path and what was expected.
"""

from __future__ import annotations

from pathlib import Path

from srs_drake.errors import SrsDrakeError


def read_text(path: str | Path, what: str = "file",
              error: type[SrsDrakeError] = SrsDrakeError) -> str:
    """The text of ``path``; ``what`` names the file's role in the messages
    (e.g. ``"platform file"``), ``error`` is the class raised (a parser's own)."""
    path = Path(path)
    article = "an" if what[:1].lower() in "aeiou." else "a"
    if not path.exists():
        raise error(f"{path}: no such {what}")
    if path.is_dir():
        raise error(f"{path}: is a folder, expected {article} {what}")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise error(f"{path}: cannot read the {what} ({err.strerror or err})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise error(f"{path}: not a text {what} (byte {err.start} is not UTF-8)") \
            from None
    if "\x00" in text:
        raise error(f"{path}: not a text {what} (it holds NUL bytes)")
    return text
