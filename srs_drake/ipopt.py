"""IPOPT through Drake, with the solver's own report: status and iteration count.

Drake's ``IpoptSolverDetails`` gives IPOPT's return status but not its iteration
count. IPOPT writes it to its output file ("Number of Iterations....: N");
``solve`` asks for one in a temporary folder through Drake's
``CommonSolverOption.kPrintFileName`` (console output off), reads the count and
the ``EXIT:`` line, and deletes it.

Settings fixed here because of this build of IPOPT (SPEC 7): the only linear
solver is SPRAL, whose default scaling was pathologically slow on these programs
(``spral_scaling=mc64`` is not), and Drake supplies no exact Hessian, so IPOPT runs
with its limited-memory quasi-Newton approximation.
"""

from __future__ import annotations

import re

import numpy as np
from pydrake.solvers import IpoptSolver, SolverOptions

from srs_drake.snopt import SolverReport, solve_with_print_file

_ITERATIONS = re.compile(r"Number of Iterations\.*:\s*(\d+)")
_EXIT = re.compile(r"EXIT:\s*(.*)")

BUILD_SETTINGS = (
    ("linear_solver", "spral"),
    ("spral_scaling", "mc64"),
    ("hessian_approximation", "limited-memory"),
)


def solve(prog, guess: np.ndarray, settings: tuple = ()):
    """Solve ``prog`` with IPOPT from ``guess``; ``settings`` are (name, value) IPOPT options
    added to (and overriding) ``BUILD_SETTINGS``.

    Returns ``(MathematicalProgramResult, SolverReport)``; the report's
    ``major_iterations`` is IPOPT's iteration count (it has no minor iterations).
    """
    solver = IpoptSolver()
    options = SolverOptions()
    for key, value in (*BUILD_SETTINGS, *settings):
        options.SetOption(solver.solver_id(), key, value)
    options.SetOption(solver.solver_id(), "print_level", 0)
    options.SetOption(solver.solver_id(), "file_print_level", 3)
    result, text, seconds = solve_with_print_file(solver, prog, guess, options, "ipopt")
    iterations = _ITERATIONS.findall(text)
    exits = _EXIT.findall(text)
    report = SolverReport(
        success=bool(result.is_success()),
        status=result.get_solution_result().name,
        exit_code=int(result.get_solver_details().status),
        exit_message=exits[-1].strip() if exits else "",
        major_iterations=int(iterations[-1]) if iterations else None,
        minor_iterations=None,
        seconds=seconds,
        solver="IPOPT",
    )
    return result, report
