"""The SRS gain identified from data: ``srs-drake fit --identify srs_gamma``.

With constant activations the SRS element's force is ``gamma a_b fL s(dl~)`` (SPEC 2.3), so
the trial's torques in the first tens of milliseconds after a perturbation carry
information about gamma. Here gamma becomes a decision variable of the constant activation
problem (``FitOptions(identify=("srs_gamma",))``: one more variable, ``gamma / 1000``, in
every muscle's force balance, bounded to ``SRS_GAMMA_BOUNDS`` = [0, 2000]) at the effort
weight of the fit (the trade-off pick, or the one given).

Because the problem is not convex in gamma, the optimum is found in two steps:

1. **Profile.** For each gamma of ``PROFILE_GRID`` the activations and MTU offsets are
   re-optimized with gamma held (the reduced-space method, each point warm-started from its
   neighbour): the optimal cost ``J*(gamma)`` of the same objective the fit minimizes.
   Brent's method on the profile, inside the bracket of its lowest grid point, refines the
   minimizer.
2. **Joint solve.** The program with gamma free is solved by the fit's solver (SNOPT by
   default) from the profile's optimum, so the reported gamma is that solver's, with its
   own status.

The interval is where the profile stays within ``INTERVAL_FRACTION`` of its minimum,
``J*(gamma) <= (1 + f) J*_min``, found on the grid and refined by bisection at both ends
(``[0, 0]`` at the lower bound means gamma is at 0 to within that fraction; an end at a
bound means the cost does not rise enough before the bound).
"""

from __future__ import annotations

import copy
import dataclasses
import time

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.fit.condensed import MarchError, solve_reduced
from srs_drake.fit.problem import (
    GAMMA_UNIT,
    SRS_GAMMA_BOUNDS,
    ActivationProblem,
    FitError,
    FitSolution,
)

PROFILE_GRID = (0.0, 20.0, 40.0, 70.0, 100.0, 140.0, 200.0, 250.0, 300.0, 350.0, 420.0, 500.0,
                650.0, 800.0, 1000.0, 1300.0, 1600.0, 2000.0)
INTERVAL_FRACTION = 0.05  # the interval: cost within 5 % of its minimum
BRENT_TOLERANCE = 0.5  # gamma, absolute


@dataclasses.dataclass
class Profile:
    gamma: np.ndarray
    cost: np.ndarray  # the optimal objective J*(gamma), N^2 m^2 s
    rmse_mean: np.ndarray  # N m, mean over the coordinates
    status: list[str]  # the reduced solver's, per point

    def table(self) -> list[dict]:
        return [{"srs_gamma": float(g), "objective": float(c), "rmse_mean_Nm": float(r),
                 "status": s} for g, c, r, s in zip(self.gamma, self.cost,
                                                     self.rmse_mean, self.status)]


class _ProfilePoint:
    """Re-optimizes activations and offsets at a held gamma (module doc, step 1)."""

    def __init__(self, problem: ActivationProblem, weight: float, start: FitSolution):
        self.problem, self.weight = problem, weight
        self.warm = (start.activations, start.mtu_offset_mm)
        self.solves = 0

    def __call__(self, gamma: float):
        held = copy.copy(self.problem)  # the reduced method reads only p and the data
        held.p = self.problem.p.with_values(srs_gamma=np.full(self.problem.N, gamma))
        self.solves += 1
        try:
            result = solve_reduced(held, self.weight, *self.warm, tolerance=1e-8,
                                   max_iterations=100)
        except MarchError as err:
            raise FitError(f"profile of srs_gamma at {gamma:g}: {err}") from None
        if result.status == "converged":
            self.warm = (result.activations, result.offset_mm)
        torques = np.einsum("jnk,n,jn->jk", held.arms, held.p.max_isometric_force,
                            result.march.F)
        rmse = float(np.mean(np.sqrt(np.mean((torques - held.id_torques) ** 2, axis=0))))
        return result.objective * held.cost_scale, rmse, result


def profile(problem: ActivationProblem, weight: float, start: FitSolution,
            grid=PROFILE_GRID) -> tuple[Profile, _ProfilePoint]:
    point = _ProfilePoint(problem, weight, start)
    # From the start's gamma outward both ways, so every point is warm-started by a neighbour.
    grid = np.asarray(grid, dtype=float)
    nominal = float(np.max(problem.p.srs_gamma))
    first = int(np.argmin(np.abs(grid - nominal)))
    values: dict[int, tuple] = {}
    for order in (range(first, grid.size), range(first - 1, -1, -1)):
        point.warm = (start.activations, start.mtu_offset_mm)
        for i in order:
            values[i] = point(float(grid[i]))
    cost = np.array([values[i][0] for i in range(grid.size)])
    rmse = np.array([values[i][1] for i in range(grid.size)])
    status = [values[i][2].status for i in range(grid.size)]
    return Profile(grid, cost, rmse, status), point


def _brent(point: _ProfilePoint, lo: float, hi: float) -> float:
    from scipy.optimize import minimize_scalar

    result = minimize_scalar(lambda g: point(g)[0], bounds=(lo, hi), method="bounded",
                             options={"xatol": BRENT_TOLERANCE})
    return float(result.x)


def _edge(point: _ProfilePoint, inside: float, outside: float, level: float) -> float:
    """Bisection for where the profile crosses ``level`` between an inside and an outside
    gamma."""
    for _ in range(12):
        mid = 0.5 * (inside + outside)
        if point(mid)[0] <= level:
            inside = mid
        else:
            outside = mid
        if abs(outside - inside) < 1.0:
            break
    return inside


def _interval(point: _ProfilePoint, prof: Profile, gamma_star: float,
              level: float) -> tuple[float, float]:
    """Where the profile stays at or below ``level`` around ``gamma_star``: from the grid
    point nearest it on each side whose cost exceeds the level, bisection to the crossing;
    a side without such a point ends at the grid's bound."""
    above = prof.cost > level
    below_side = np.flatnonzero(above & (prof.gamma < gamma_star))
    above_side = np.flatnonzero(above & (prof.gamma > gamma_star))
    low = float(prof.gamma[0]) if below_side.size == 0 else _edge(
        point, gamma_star, float(prof.gamma[below_side[-1]]), level)
    high = float(prof.gamma[-1]) if above_side.size == 0 else _edge(
        point, gamma_star, float(prof.gamma[above_side[0]]), level)
    return min(low, gamma_star), max(high, gamma_star)


def identify(problem: ActivationProblem, solution: FitSolution, name: str = "srs_gamma",
             solver: str = "reduced", progress=None) -> FitSolution:
    """Identify ``name`` at ``solution``'s weight (module doc); returns the joint solution
    with ``identified`` = {srs_gamma, srs_gamma_interval, interval_fraction, profile, ...}."""
    if name != "srs_gamma":
        raise SrsDrakeError(f"cannot identify {name!r}; identifiable: srs_gamma")
    start_time = time.perf_counter()
    if progress:
        progress(f"profile of the optimal cost over srs_gamma ({len(PROFILE_GRID)} points)")
    prof, point = profile(problem, solution.weight, solution)
    best = int(np.argmin(prof.cost))
    lo = prof.gamma[max(best - 1, 0)]
    hi = prof.gamma[min(best + 1, prof.gamma.size - 1)]
    gamma_star = _brent(point, float(lo), float(hi)) if hi > lo else float(prof.gamma[best])
    cost_star, _, at_star = point(gamma_star)
    if cost_star > prof.cost[best]:
        gamma_star, cost_star = float(prof.gamma[best]), float(prof.cost[best])
        _, _, at_star = point(gamma_star)
    level = (1.0 + INTERVAL_FRACTION) * cost_star
    low, high = _interval(point, prof, gamma_star, level)
    profile_seconds = time.perf_counter() - start_time

    if progress:
        progress(f"joint solve with srs_gamma free (from {gamma_star:.4g})")
    joint = ActivationProblem(problem.trial, problem.parameters,
                              dataclasses.replace(problem.options, identify=("srs_gamma",)))
    joint.warnings = problem.warnings
    guess = joint.full_vector(at_star.activations, at_star.offset_mm, at_star.march)
    joint.prog.SetDecisionVariableValueInVector(joint.gamma, [gamma_star / GAMMA_UNIT], guess)
    drake_solver = "snopt" if solver == "reduced" else solver
    final = joint.solve_program(solution.weight, drake_solver, guess,
                                certification=drake_solver == "snopt")
    final.identified = {
        "srs_gamma": final.identified["srs_gamma"],
        "srs_gamma_profile_minimum": gamma_star,
        "srs_gamma_interval": [low, high],
        "interval_fraction": INTERVAL_FRACTION,
        "bounds": list(SRS_GAMMA_BOUNDS),
        "weight": solution.weight,
        "nominal_srs_gamma": float(np.max(problem.p.srs_gamma)),
        "objective_at_nominal": solution.objective,
        "objective_identified": final.objective,
        "profile": prof.table(),
        "profile_solves": point.solves,
        "profile_seconds": profile_seconds,
        "joint_solver": final.report.as_dict() if final.report else None,
        "method": "profile of the optimal cost by the reduced-space method (gamma held), "
                  "Brent's method in the lowest bracket, then the program with gamma free "
                  f"solved by {final.report.solver if final.report else drake_solver}",
    }
    final.solve_seconds = solution.solve_seconds + time.perf_counter() - start_time
    final.start = "the profile's optimum (srs_drake.fit.identify)"
    return final
