"""Helpers shared by the OpenSim reference scripts (development only; needs ``opensim``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import opensim as osim


def add_muscle_analysis(tool, coordinates) -> None:
    """Append a ``MuscleAnalysis`` with moment arms about ``coordinates`` to an AnalyzeTool."""
    analysis = osim.MuscleAnalysis()
    analysis.setName("MuscleAnalysis")
    coords = osim.ArrayStr()
    for c in coordinates:
        coords.append(c)
    analysis.setCoordinates(coords)
    analysis.setComputeMoments(True)  # also switches the moment-arm files on
    tool.getAnalysisSet().cloneAndAppend(analysis)


def run_from_setup_file(tool, work: Path) -> None:
    """Run an AnalyzeTool the way the command line does: from its setup file."""
    setup = work / "analyze_setup.xml"
    tool.printToXML(str(setup))
    if not osim.AnalyzeTool(str(setup), True).run():
        raise RuntimeError("AnalyzeTool failed")


def is_rotational(coordinate) -> bool:
    return coordinate.getMotionType() == 1  # Coordinate::Rotational


def read_storage_file(path: Path):
    """Read a written .sto/.mot as plain text, as a test would: (header lines before
    'endheader', column labels, data, raw data lines)."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    labels = lines[end + 1].split("\t")
    rows = [line for line in lines[end + 2:] if line.strip()]
    data = np.array([[float(x) for x in row.split("\t")] for row in rows])
    return lines[:end], labels, data, rows


def time_strings(rows) -> list[str]:
    """The time column of ``read_storage_file``'s raw rows, as written."""
    return [row.split("\t")[0].strip() for row in rows]
