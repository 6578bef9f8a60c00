"""SNOPT through Drake, with the solver's own report: exit code and iteration counts.

Drake's ``SnoptSolverDetails`` gives SNOPT's ``info`` (exit code) but not its
iteration counts. SNOPT writes them to its print file ("No. of major
iterations", "No. of iterations", the latter counting minor iterations);
``solve`` asks for a print file in a temporary folder through Drake's
``CommonSolverOption.kPrintFileName``, reads the counts, and deletes it.
"""

from __future__ import annotations

import dataclasses
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.solvers import CommonSolverOption, SnoptSolver, SolverOptions

_MAJOR = re.compile(r"No\. of major iterations\s+(\d+)")
_MINOR = re.compile(r"No\. of iterations\s+(\d+)")
_EXIT = re.compile(r"SNOPT[A-Z]? EXIT\s+(\d+)\s+--\s+(.*)")


@dataclasses.dataclass(frozen=True)
class SolverReport:
    """What a solver said about one solve (SNOPT here, IPOPT in ``srs_drake.ipopt``)."""

    success: bool  # Drake's MathematicalProgramResult.is_success()
    status: str  # Drake's SolutionResult name
    exit_code: int  # SNOPT's INFO (1: optimality conditions satisfied); IPOPT's status
    exit_message: str  # the solver's EXIT line, e.g. "finished successfully"
    major_iterations: int | None  # SNOPT's major / IPOPT's iterations; None if unreported
    minor_iterations: int | None  # SNOPT's minor iterations; None for IPOPT
    seconds: float  # wall time of the Solve call
    solver: str = "SNOPT"

    @property
    def optimal(self) -> bool:
        """The solver's own optimality verdict, stricter than Drake's success: SNOPT's
        INFO 1 ("optimality conditions satisfied"; Drake also reports INFO 3, "requested
        accuracy could not be achieved", as success), IPOPT's status 0 ("Solve_Succeeded";
        Drake also accepts 1, "Solved_To_Acceptable_Level")."""
        return self.success and self.exit_code == (1 if self.solver == "SNOPT" else 0)

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "optimal": self.optimal}


SnoptReport = SolverReport


def solve_with_print_file(solver, prog, guess: np.ndarray, options: SolverOptions,
                          name: str):
    """``solver.Solve`` with its print file in a temporary folder (Drake's
    ``CommonSolverOption.kPrintFileName``); returns ``(result, the file's text, wall
    seconds of the Solve call)``, the folder deleted."""
    with tempfile.TemporaryDirectory(prefix=f"srs_drake_{name}_") as folder:
        print_file = Path(folder) / f"{name}.out"
        options.SetOption(CommonSolverOption.kPrintFileName, str(print_file))
        start = time.perf_counter()
        result = solver.Solve(prog, guess, options)
        seconds = time.perf_counter() - start
        text = print_file.read_text(errors="replace") if print_file.exists() else ""
    return result, text, seconds


def solve(prog, guess: np.ndarray, settings: tuple = ()):
    """Solve ``prog`` with SNOPT from ``guess``; ``settings`` are (name, value) SNOPT options.

    Returns ``(MathematicalProgramResult, SnoptReport)``.
    """
    solver = SnoptSolver()
    options = SolverOptions()
    for key, value in settings:
        options.SetOption(solver.solver_id(), key, value)
    result, text, seconds = solve_with_print_file(solver, prog, guess, options, "snopt")
    majors = _MAJOR.findall(text)
    minors = _MINOR.findall(text)
    exits = _EXIT.findall(text)
    report = SnoptReport(
        success=bool(result.is_success()),
        status=result.get_solution_result().name,
        exit_code=int(result.get_solver_details().info),
        exit_message=exits[-1][1].strip() if exits else "",
        major_iterations=int(majors[-1]) if majors else None,
        minor_iterations=int(minors[-1]) if minors else None,
        seconds=seconds,
    )
    return result, report
