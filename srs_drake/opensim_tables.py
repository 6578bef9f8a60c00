"""Read OpenSim's table files: ``.mot`` and ``.sto`` (Storage format, version 1).

The format (OpenSim documentation, "Storage (.sto) Files" and "Motion (.mot)
Files"; written by OpenSim's ``Storage::print``): a name line, ``key=value``
header lines (``version``, ``nRows``, ``nColumns``, ``inDegrees``), free
description lines, a line ``endheader``, a tab-separated row of column labels
starting with ``time``, then one row of numbers per time. OpenSim's newer
``STOFileAdapter`` (``version=3``) writes the same layout with more header keys.
Errors name the file and, where it applies, the column.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.text_files import decode_text, read_input, text_lines


class TrialFileError(SrsDrakeError):
    """A trial file that is missing, malformed, or inconsistent with the others."""


@dataclasses.dataclass(frozen=True)
class OpenSimTable:
    path: Path
    name: str
    header: dict[str, str]
    labels: tuple[str, ...]  # without "time"
    time: np.ndarray
    data: np.ndarray  # (rows, columns)
    sha256: str = ""  # of the very bytes parsed (read once, ``text_files.read_input``)

    @property
    def in_degrees(self) -> bool:
        return self.header["indegrees"].lower() in ("yes", "true")

    def column(self, label: str) -> np.ndarray:
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise TrialFileError(f"{self.path}: missing column {label!r} (columns: "
                                 f"{', '.join(self.labels)})") from None

    def has(self, label: str) -> bool:
        return label in self.labels


def read_table(path: str | Path, require_in_degrees: bool = True,
               what: str = "OpenSim table file") -> OpenSimTable:
    """Parse a ``.mot``/``.sto`` file (module doc). The file is read once and bounded
    (``text_files.read_input`` and ``text_lines``; ``what``, its role in the messages, sets
    the size and line limits) and the table's ``sha256`` is of the bytes parsed."""
    path = Path(path)
    file = read_input(path, what, TrialFileError)
    sha256 = file.sha256
    lines = text_lines(decode_text(file, what, TrialFileError), path, what, TrialFileError)
    del file  # the text holds what is parsed; the bytes need not stay in memory beside it
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise TrialFileError(f"{path}: no 'endheader' line (not an OpenSim .sto/.mot file)") \
            from None
    header = {}
    for line in lines[:end]:
        key, sep, value = line.partition("=")
        if sep:
            header[key.strip().lower()] = value.strip()
    if require_in_degrees and "indegrees" not in header:
        raise TrialFileError(f"{path}: the header has no 'inDegrees' line, so the angle units "
                             "are unknown")
    if "indegrees" in header and header["indegrees"].lower() not in ("yes", "no", "true",
                                                                     "false"):
        raise TrialFileError(f"{path}: inDegrees={header['indegrees']!r}; expected yes or no")
    if end + 1 >= len(lines):
        raise TrialFileError(f"{path}: no column labels after 'endheader'")
    labels = lines[end + 1].split("\t") if "\t" in lines[end + 1] else lines[end + 1].split()
    labels = [label.strip() for label in labels if label.strip()]
    if not labels or labels[0].lower() != "time":
        raise TrialFileError(f"{path}: the first column must be 'time', got "
                             f"{labels[0] if labels else 'nothing'!r}")
    seen = set()
    for label in labels:
        if label in seen:
            raise TrialFileError(f"{path}: column {label!r} appears twice")
        seen.add(label)
    data = np.empty((max(len(lines) - end - 2, 0), len(labels)))  # filled row by row
    rows = 0
    for number, line in enumerate(lines[end + 2:], start=end + 3):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != len(labels):
            raise TrialFileError(f"{path}: line {number} has {len(fields)} values for "
                                 f"{len(labels)} columns")
        try:
            data[rows] = [float(v) for v in fields]
        except ValueError:
            raise TrialFileError(f"{path}: line {number} holds a value that is not a number") \
                from None
        rows += 1
    if rows < 2:
        raise TrialFileError(f"{path}: fewer than two rows of data")
    data = data[:rows]
    for j, label in enumerate(labels):
        bad = ~np.isfinite(data[:, j])
        if bad.any():
            raise TrialFileError(f"{path}: column {label!r} is not finite at time "
                                 f"{data[int(np.flatnonzero(bad)[0]), 0]:g}")
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise TrialFileError(f"{path}: column 'time' does not increase after {t[k]:g}")
    return OpenSimTable(path, lines[0].strip(), header, tuple(labels[1:]), t, data[:, 1:],
                        sha256)
