"""Trade-off between torque tracking and effort: a sweep of weights and its corner.

The activation problem is solved for log-spaced weights ``w`` (SPEC units, N^2
m^2 s), from the largest down, each solve warm-started by extrapolating the two
previous solutions' activations and offsets along log w (a secant predictor).
Each point is a reduced-space Levenberg-Marquardt solution (every constraint met
to Newton's tolerance, the objective converged to a relative 1e-4) with the
status that solver reported; points that did not converge are kept in the table
with their status but take no part in the pick. The picked point is then
certified by SNOPT on the full DirectCollocation program. The curve of tracking
error (mean RMSE over the coordinates, N m) against effort (sum of squared
activations) is an L-shaped curve; the chosen solution is its point of highest
curvature (SPEC 5): beyond it, less effort costs a large rise in tracking error.
Curvature is measured in log-log coordinates, each axis scaled to the range the
sweep covers (effort may change by a few percent while the error changes by
decades), as the signed Menger curvature (the inverse radius of the circle
through three points) of each point with the nearest points at least 5 % of the
curve's length before and after it, so that clusters of nearly equal solutions
do not pass for corners; the corner bends toward the L's inside, so the largest
positive value is picked.

With ``solver="snopt"`` or ``"ipopt"`` (both forms; the only choice for time-varying
activations) every point is that Drake solver's own solution of the whole program, the
first from the cold start and each next one warm-started from its neighbour's solution,
and every point carries that solver's status (``FitSolution.report``); there is no
separate certification, so ``certified`` is every point the solver reported success on.

What the counts count (reduced solver): ``TradeOff.failed`` are the points whose
reduced-space solve did not converge (the others are the ``reduced_converged`` of ``summary.json``);
``TradeOff.certified`` are the points SNOPT was run on and accepted, which is the pick
alone (SNOPT never sees the other points). In ``table()`` (``tradeoff.csv``) a point's
``status`` is ``FitSolution.status``: SNOPT's verdict for the certified pick, the reduced
solver's status for every other point; ``snopt_certified`` says which.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from srs_drake.fit.problem import ActivationProblem, FitError, FitSolution

SWEEP_TOLERANCE = 1e-4  # Gauss-Newton stop for the sweep points; SNOPT certifies the pick


@dataclasses.dataclass
class TradeOff:
    solutions: list[FitSolution]  # in order of decreasing weight
    pick: int
    curvature: np.ndarray  # NaN for points that did not converge
    sweep_seconds: float  # every point's reduced solve, the whole sweep
    pick_seconds: float  # the pick's SNOPT certification

    @property
    def chosen(self) -> FitSolution:
        return self.solutions[self.pick]

    @property
    def failed(self) -> list[FitSolution]:
        """The points whose reduced-space solve did not converge (no part in the pick)."""
        return [s for s in self.solutions if not s.converged]

    @property
    def certified(self) -> list[FitSolution]:
        """The points SNOPT was run on and accepted: the pick (module doc); with a Drake
        solver for every point, each point that solver accepted."""
        return [s for s in self.solutions
                if (s.snopt is not None and s.snopt.success)
                or (s.report is not None and s.report.success)]

    def table(self) -> list[dict]:
        rows = []
        for i, s in enumerate(self.solutions):
            rows.append({"weight": s.weight, "effort": s.effort,
                         "tracking_cost": s.tracking_cost,
                         "rmse_mean_Nm": float(np.mean(s.rmse)),
                         "mean_activation": float(np.mean(s.activations)),
                         "curvature": float(self.curvature[i]), "picked": i == self.pick,
                         "status": s.status,
                         "snopt_certified": s.snopt is not None and s.snopt.success,
                         "solver": s.solver,
                         "solver_status": None if s.report is None else s.report.status,
                         "solver_iterations": None if s.report is None
                         else s.report.major_iterations,
                         "reduced_status": s.reduced_status,
                         "reduced_iterations": s.reduced_iterations,
                         "snopt_major_iterations": None if s.snopt is None
                         else s.snopt.major_iterations,
                         "solve_seconds": s.solve_seconds})
        return rows


def default_weights(problem: ActivationProblem, count: int = 20) -> np.ndarray:
    """``count`` log-spaced weights over six decades of the problem's natural scale
    (the torque scale squared times the window), largest first."""
    return problem.cost_scale * np.logspace(0.0, -6.0, count)


def corner(effort: np.ndarray, error: np.ndarray, weights: np.ndarray) -> tuple[int, np.ndarray]:
    """Index of the highest curvature (module doc; interior points only) and the
    curvatures. Points are ordered by decreasing weight."""
    order = np.argsort(weights)[::-1]
    x = np.log(np.maximum(np.asarray(effort, dtype=float)[order], 1e-300))
    y = np.log(np.maximum(np.asarray(error, dtype=float)[order], 1e-300))
    n = x.size
    kappa_sorted = np.zeros(n)
    if n < 3:
        return 0, kappa_sorted
    span_x, span_y = np.ptp(x), np.ptp(y)
    x = (x - x.min()) / span_x if span_x > 0 else np.zeros(n)
    y = (y - y.min()) / span_y if span_y > 0 else np.zeros(n)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    scale = 0.05 * arc[-1]
    for i in range(1, n - 1):
        before = np.flatnonzero(arc[:i] <= arc[i] - scale)
        after = np.flatnonzero(arc[i + 1:] >= arc[i] + scale)
        if before.size == 0 or after.size == 0:
            continue
        j, k = before[-1], i + 1 + after[0]
        ax, ay = x[i] - x[j], y[i] - y[j]
        bx, by = x[k] - x[j], y[k] - y[j]
        sides = np.hypot(ax, ay) * np.hypot(x[k] - x[i], y[k] - y[i]) * np.hypot(bx, by)
        kappa_sorted[i] = 2.0 * (ax * by - ay * bx) / sides if sides > 0 else 0.0
    kappa = np.empty(n)
    kappa[order] = kappa_sorted
    best = int(np.argmax(kappa_sorted)) if kappa_sorted.max() > 0 else \
        int(np.argmax(np.abs(kappa_sorted)))
    return int(order[best]), kappa


TIME_VARYING_POINTS = 8  # time-varying or whole-program solves: fewer points


def sweep(problem: ActivationProblem, weights: np.ndarray | None = None,
          progress=None, max_iterations: int = 50, solver: str = "reduced") -> TradeOff:
    """Solve for every weight (module doc); ``FitError`` when fewer than three points
    converged (no curve to pick from)."""
    if weights is None:
        few = solver != "reduced" or problem.options.time_varying
        weights = default_weights(problem, TIME_VARYING_POINTS if few else 20)
    weights = np.sort(np.asarray(weights, dtype=float))[::-1]
    if solver != "reduced":
        return _sweep_program(problem, weights, progress, solver)
    start = time.perf_counter()
    solutions: list[FitSolution] = []
    good: list[FitSolution] = []  # converged points, the predictor's history
    warm, previous = None, None
    for w in weights:
        if progress:
            progress(f"weight {w:.3g}")
        if len(good) >= 2:
            # Secant predictor along log w from the two previous converged solutions.
            prev, prev2 = good[-1], good[-2]
            ratio = np.log(w / prev.weight) / np.log(prev.weight / prev2.weight)
            warm = (prev.activations + ratio * (prev.activations - prev2.activations),
                    prev.mtu_offset_mm + ratio * (prev.mtu_offset_mm - prev2.mtu_offset_mm))
        sol = problem.solve(float(w), start=warm, certify=False, tolerance=SWEEP_TOLERANCE,
                            previous=previous, max_iterations=max_iterations)
        solutions.append(sol)
        if sol.converged:
            good.append(sol)
            warm, previous = (sol.activations, sol.mtu_offset_mm), sol.march
    sweep_seconds = time.perf_counter() - start
    pick = _pick(problem, solutions, weights)
    start_pick = time.perf_counter()
    solutions[pick] = problem.certify(solutions[pick])
    return TradeOff(solutions, pick, _curvatures(solutions, weights), sweep_seconds,
                    time.perf_counter() - start_pick)


def _sweep_program(problem: ActivationProblem, weights: np.ndarray, progress,
                   solver: str) -> TradeOff:
    """Every point solved by the Drake solver, warm-started from its neighbour."""
    start = time.perf_counter()
    solutions: list[FitSolution] = []
    guess = None
    for w in weights:
        if progress:
            progress(f"weight {w:.3g} ({solver})")
        sol = problem.solve_program(float(w), solver, guess, raise_on_failure=False)
        solutions.append(sol)
        if sol.converged:
            guess = problem.decision_vector(sol)
    pick = _pick(problem, solutions, weights)
    return TradeOff(solutions, pick, _curvatures(solutions, weights),
                    time.perf_counter() - start, 0.0)


def _curvatures(solutions: list[FitSolution], weights: np.ndarray) -> np.ndarray:
    ok = np.array([s.converged for s in solutions])
    idx = np.flatnonzero(ok)
    effort = np.array([solutions[i].effort for i in idx])
    error = np.array([float(np.mean(solutions[i].rmse)) for i in idx])
    kappa = np.full(len(solutions), np.nan)
    kappa[idx] = corner(effort, error, weights[idx])[1]
    return kappa


def _pick(problem: ActivationProblem, solutions: list[FitSolution], weights: np.ndarray) -> int:
    ok = np.array([s.converged for s in solutions])
    if ok.sum() < 3:
        raise FitError(f"trade-off on trial {problem.trial.label}: only {int(ok.sum())} of "
                       f"{len(solutions)} weights converged; no curve to pick from")
    idx = np.flatnonzero(ok)
    effort = np.array([solutions[i].effort for i in idx])
    error = np.array([float(np.mean(solutions[i].rmse)) for i in idx])
    pick_among, _ = corner(effort, error, weights[idx])
    return int(idx[pick_among])
