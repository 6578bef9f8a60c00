"""Helpers shared by the OpenSim reference scripts (development only; needs ``opensim``)."""

from __future__ import annotations

from pathlib import Path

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
