"""The activation problem of SPEC 5 by direct collocation.

For a trial window ``[t0, tf]`` with knots every ``h``::

    minimize   integral sum_k (T_ID,k - T_k)^2 dt + w sum_m a_m^2
    subject to T_k(t_j) = sum_m d_mk(t_j) F0_m F~T_m(t_j)
               muscle dynamics at every knot, SRS with reference at t0
               a_min <= a_m <= 0.3,   |lMT_m - recorded lMT_m| <= 0.5 mm
               onset state at t0: fibers isometric (``onset="isometric"``, the default:
               quiet standing before a perturbation) or tendon force steady, the fibers
               moving with the MTUs (``onset="steady"``: walking and other moving trials)

Formulation (De Groote et al. 2016, formulation 3: implicit, tendon force as
state and its derivative as control). ``DirectCollocation`` collocates the
linear system ``d/dt [F~T, dl] = [dF~T/dt, dl']`` (states: normalized tendon
forces and the MTU-length offsets from the recording, in mm; controls: their
rates), and the muscle physics enters as per-knot constraints
``mechanics.implicit_residual(F~T, dF~T/dt, lMT, vMT, a) = 0`` whose Jacobian
is diagonal in each muscle (analytic partials, vectorized over muscles; the
sparsity is declared with ``SetGradientSparsityPattern``). The SRS reference
``lM_ref`` is a decision variable tied to the fiber length at t0, the onset
activation equals the constant activation, and the SRS law is the smooth one
(width 1e-4 by default) so the problem is differentiable. Activations are
bounded below by the muscles' minimum activation ``a_min`` (0.01, OpenSim's
``minimum_activation`` of these muscles): below it the contractile element
does not respond (``mechanics``), which would put a kink in the problem. The
perturbation's baseline activations use the same bound.

For this linear system DirectCollocation's Hermite-Simpson defect with
first-order-hold inputs equals ``3/(2h) [x_k+1 - x_k - h/2 (u_k + u_k+1)]``,
a linear function of the knot values; evaluating it through the generic
(AutoDiffXd, dense) ``DirectCollocationConstraint`` costs far more than the
whole problem otherwise (SPEC 7), so those constraints are replaced by the
identical linear equalities, scaled by 1/h (``tests/test_fit.py`` checks the
equivalence). The torque error is a convex quadratic in the tendon forces.

Scaling: torques by the trial's largest ID torque, time by the window, so the
tracking term is a mean squared relative torque error; the weight ``w`` is
reported in SPEC units (N^2 m^2 s).

Solver: SNOPT (shipped with Drake), chosen over IPOPT, which here has no
exact Hessian and only the SPRAL linear solver (SPEC 7). A solve that does
not report success raises ``FitError``.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.planning import DirectCollocation
from pydrake.systems.primitives import LinearSystem

from srs_drake import snopt
from srs_drake.errors import SrsDrakeError, shown
from srs_drake.fit.condensed import MarchError, ReducedResult, solve_reduced
from srs_drake.fit.trial import Trial
from srs_drake.muscle import mechanics
from srs_drake.muscle.parameters import MuscleParameters
from srs_drake.muscle.validation import check_no_push

MM = 1e-3


STATIC_WEIGHT_FLOOR = 1e-4  # times the cost scale
COMPRESSION_TOLERANCE = 1e-8  # normalized tendon force: below -1e-8 a muscle pushes
SNOPT_SETTINGS = (
    ("Major optimality tolerance", 1e-4),
    ("Major feasibility tolerance", 1e-6),
    ("Iterations limit", 100000),
    ("Superbasics limit", 20000),
)


ONSETS = ("isometric", "steady")
MAX_WINDOW = 0.5  # s: longer windows are refused (minutes of solving, synthetic trials grow)
MOVING_ONSET_SPEED = 0.01  # of vmax lM0: an isometric onset warns above this MTU speed


class FitError(SrsDrakeError):
    """The optimizer did not converge: no result."""


REDUCED_SOLVER = "Levenberg-Marquardt (reduced space)"


@dataclasses.dataclass(frozen=True)
class FitOptions:
    window: float = 0.05  # s after the trial's first sample
    knot_interval: float = 1e-3  # s
    srs: bool = True
    tendon_stiffness_scale: float = 1.0
    max_activation: float = 0.3
    mtu_length_tolerance: float = 0.5e-3  # m
    srs_smoothing_width: float = 1e-4
    major_iterations_limit: int = 3000
    curve_set: str | None = None  # None: the model's
    start: float | None = None  # s, the window's start in the trial's time; None: its first
    onset: str = "isometric"  # or "steady" (module doc)

    def __post_init__(self) -> None:
        for name in ("window", "knot_interval", "tendon_stiffness_scale", "max_activation",
                     "mtu_length_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SrsDrakeError(f"{name} must be positive, got {shown(value)}")
        if self.onset not in ONSETS:
            raise SrsDrakeError(f"unknown onset {self.onset!r}; use {' or '.join(ONSETS)}")
        if self.window > MAX_WINDOW:
            raise SrsDrakeError(f"window {self.window:g} s: at most {MAX_WINDOW:g} s (SPEC 5 fits "
                                "the first 50 or 100 ms; longer windows run for minutes)")
        if self.max_activation > 1.0:
            raise SrsDrakeError(f"max_activation must be at most 1, got "
                                f"{shown(self.max_activation)}")
        if self.start is not None and not math.isfinite(self.start):
            raise SrsDrakeError(f"start must be a finite time (s), got {shown(self.start)}")
        if self.knot_interval > self.window:
            raise SrsDrakeError(f"window {self.window:g} s: shorter than one collocation "
                                f"interval ({self.knot_interval:g} s)")


@dataclasses.dataclass
class FitSolution:
    """One solution of the activation problem, with what each solver reported.

    ``status`` is ``"converged"`` when the point was certified and SNOPT reported success, or,
    for an uncertified point, when the reduced-space solver converged. ``reduced_*`` describe
    the reduced-space Levenberg-Marquardt solve (``condensed``); ``snopt`` is the
    certification's report (``snopt.SnoptReport``: exit code, major and minor iterations), None
    for an uncertified point. ``solve_seconds`` covers this point's reduced solve plus its
    certification.
    """

    weight: float  # SPEC units, N^2 m^2 s
    activations: np.ndarray
    times: np.ndarray  # knots
    tendon_force: np.ndarray  # (M, N) N
    normalized_tendon_force: np.ndarray
    mtu_length: np.ndarray  # (M, N) m, optimized
    mtu_velocity: np.ndarray
    torques: np.ndarray  # (M, K) simulated
    id_torques: np.ndarray  # (M, K)
    srs_reference: np.ndarray
    status: str
    reduced_status: str
    reduced_iterations: int
    reduced_seconds: float
    snopt: snopt.SnoptReport | None
    solve_seconds: float
    tracking_cost: float  # integral of squared torque error, N^2 m^2 s
    effort: float  # sum a^2
    mtu_offset_mm: np.ndarray
    march: object = dataclasses.field(repr=False, default=None)

    @property
    def rmse(self) -> np.ndarray:
        return np.sqrt(np.mean((self.torques - self.id_torques) ** 2, axis=0))

    @property
    def objective(self) -> float:
        return self.tracking_cost + self.weight * self.effort

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def min_tendon_force(self) -> np.ndarray:
        """Each muscle's smallest tendon force over the knots [N]."""
        return self.tendon_force.min(axis=0)

    def solver_report(self) -> dict:
        """The solvers' own words, each under its own name (summary.json)."""
        return {
            "status": self.status,
            "reduced_space": {"solver": REDUCED_SOLVER, "status": self.reduced_status,
                              "iterations": self.reduced_iterations,
                              "seconds": self.reduced_seconds},
            "snopt": None if self.snopt is None else self.snopt.as_dict(),
            "solve_seconds": self.solve_seconds,
        }


class ActivationProblem:
    """The program for one trial window; ``solve(weight)`` for any weight (module doc)."""

    def __init__(self, trial: Trial, parameters: MuscleParameters, options: FitOptions):
        if tuple(parameters.names) != tuple(trial.muscles):
            raise SrsDrakeError(f"muscle parameters {list(parameters.names)} do not match the "
                                f"trial's muscles {list(trial.muscles)}")
        self.trial, self.options = trial, options
        low = int(np.argmax(parameters.min_activation))
        if options.max_activation <= parameters.min_activation[low]:
            raise SrsDrakeError(f"max_activation {options.max_activation:g} is below the minimum "
                                f"activation {parameters.min_activation[low]:g} of muscle "
                                f"{parameters.names[low]!r}: no activation fits between them")
        self.p = p = parameters.variant(
            srs=options.srs, tendon_stiffness_scale=options.tendon_stiffness_scale,
            srs_smoothing_width=options.srs_smoothing_width, curve_set=options.curve_set)
        h = options.knot_interval
        M = int(round(options.window / h)) + 1
        t0 = trial.time[0] if options.start is None else float(options.start)
        times = t0 + h * np.arange(M)
        # A window that starts or ends within a hundredth of a sample of the trial's ends
        # fits it (OpenSim's times are rounded to the file's digits).
        tolerance = 0.01 * float(np.median(np.diff(trial.time)))
        if times[0] < trial.time[0] - tolerance or times[-1] > trial.time[-1] + tolerance:
            raise SrsDrakeError(
                f"trial {trial.label} covers {float(trial.time[0])!r} to "
                f"{float(trial.time[-1])!r} s; the window {options.window:g} s from {t0!r} s "
                f"needs {float(times[0])!r} to {float(times[-1])!r} s")
        times = np.clip(times, trial.time[0], trial.time[-1])
        data = trial.resample(times)
        self.times, self.M, self.h = times, M, h
        self.lmt_rec = data.mtu_length
        self.vmt_rec = trial.mtu_velocity(times)
        self.warnings: list[str] = []
        if options.onset == "isometric":
            speed = np.abs(self.vmt_rec[0]) / (parameters.max_contraction_velocity
                                               * parameters.optimal_fiber_length)
            moving = [f"{m} {1e3 * v:.1f} mm/s" for m, v, s_ in
                      zip(trial.muscles, self.vmt_rec[0], speed) if s_ > MOVING_ONSET_SPEED]
            if moving:
                message = (f"trial {trial.label}: the MTUs move at the window's start "
                           f"({', '.join(moving)}; above {MOVING_ONSET_SPEED:g} vmax lM0), but "
                           "the onset is isometric (fibers at rest): use onset 'steady' "
                           "(--onset steady) for a moving trial")
                self.warnings.append(message)
                warnings.warn(message, UserWarning, stacklevel=2)
        self.arms = data.moment_arms  # (M, N, K)
        self.id_torques = data.id_torques  # (M, K)
        N, K = trial.mtu_length.shape[1], len(trial.coordinates)
        self.N, self.K = N, K
        self.torque_scale = float(max(np.max(np.abs(self.id_torques)), 1.0))
        self.cost_scale = self.torque_scale ** 2 * options.window

        system = LinearSystem(np.zeros((N, N)), np.eye(N), np.zeros((0, N)), np.zeros((0, N)))
        self._system = system
        self.dircol = dircol = DirectCollocation(system, system.CreateDefaultContext(), M, h, h)
        prog = self.prog = dircol.prog()
        self._replace_dynamics_constraints()
        self.F = np.column_stack([dircol.state(j) for j in range(M)])  # (N, M) variables
        self.dF = np.column_stack([dircol.input(j) for j in range(M)])
        self.offset = prog.NewContinuousVariables(N, "mtu_offset_mm")
        self.a = prog.NewContinuousVariables(N, "a")
        # SRS reference, in mm from the fiber length of a static equilibrium at t0.
        self.lref = prog.NewContinuousVariables(N, "lM_ref_mm")
        a_guess = np.full(N, 0.05)
        F_eq = mechanics.static_equilibrium(self.lmt_rec[0], a_guess, p)
        self.lref_nominal = mechanics.fiber_length_with_partials(F_eq, self.lmt_rec[0], p)[0]
        tol_mm = options.mtu_length_tolerance / MM
        prog.AddBoundingBoxConstraint(p.min_activation, np.full(N, options.max_activation),
                                      self.a)
        prog.AddBoundingBoxConstraint(0.0, 5.0, self.F.ravel())  # a muscle never pushes
        prog.AddBoundingBoxConstraint(-tol_mm, tol_mm, self.offset)
        prog.AddBoundingBoxConstraint(-200.0, 200.0, self.dF.ravel())
        prog.AddBoundingBoxConstraint(-50.0, 50.0, self.lref)
        self._add_residuals()
        self._add_onset_constraints()
        self._add_tracking_cost()
        self._effort_binding = None

    # -- construction ------------------------------------------------------
    def _replace_dynamics_constraints(self) -> None:
        """Swap DirectCollocation's dense dynamics constraints for the equivalent linear
        ones (module doc)."""
        prog, dircol, h = self.prog, self.dircol, self.h
        for binding in list(prog.GetAllConstraints()):
            if type(binding.evaluator()).__name__ == "DirectCollocationConstraint":
                prog.RemoveConstraint(binding)
        n = self.N
        eye = np.eye(n)
        A = np.hstack([-eye / h, eye / h, -0.5 * eye, -0.5 * eye])
        for k in range(self.M - 1):
            vars_k = np.concatenate([dircol.state(k), dircol.state(k + 1), dircol.input(k),
                                     dircol.input(k + 1)])
            prog.AddLinearEqualityConstraint(A, np.zeros(n), vars_k)

    def _add_residuals(self) -> None:
        """One constraint per muscle over all knots: its Jacobian is diagonal in each of
        the muscle's knot variables plus three columns for a, lM_ref and the offset, and
        the binding stays small (Drake passes each binding a dense identity gradient)."""
        N, M, p = self.N, self.M, self.p
        for m in range(N):
            variables = np.concatenate([self.F[m], self.dF[m],
                                        [self.offset[m], self.a[m], self.lref[m]]])
            pm = p.select([self.trial.muscles[m]])  # (1,) fields broadcast over the knots
            lmt_rec, vmt_rec = self.lmt_rec[:, m].copy(), self.vmt_rec[:, m].copy()
            lref0 = self.lref_nominal[m]

            def residual(x, pm=pm, lmt_rec=lmt_rec, vmt_rec=vmt_rec, lref0=lref0):
                is_ad = x.dtype == object
                v = ExtractValue(x).ravel() if is_ad else np.asarray(x, dtype=float)
                F, dF = v[:M], v[M:2 * M]
                off, a, lref_mm = v[2 * M], v[2 * M + 1], v[2 * M + 2]
                pj = pm.with_values(srs_reference_fiber_length=np.array([lref0 + MM * lref_mm]),
                                    onset_activation=np.array([a]))
                r = mechanics.implicit_residual(F, dF, lmt_rec + MM * off, vmt_rec,
                                                np.full(M, a), pj)
                if not is_ad:
                    return r.residual
                J = np.zeros((M, 2 * M + 3))
                rows = np.arange(M)
                J[rows, rows] = r.d_tendon_force
                J[rows, M + rows] = r.d_tendon_force_rate
                J[:, 2 * M] = MM * r.d_mtu_length
                J[:, 2 * M + 1] = r.d_activation + r.d_onset_activation
                J[:, 2 * M + 2] = MM * r.d_reference
                grad = ExtractGradient(x)
                if grad.shape[1] != grad.shape[0] or not _is_identity(grad):
                    J = J @ grad
                return InitializeAutoDiff(r.residual, J).ravel()

            binding = self.prog.AddConstraint(
                residual, np.zeros(M), np.zeros(M), variables,
                description=f"force balance of {self.trial.muscles[m]}")
            pattern = [(j, j) for j in range(M)] + [(j, M + j) for j in range(M)]
            pattern += [(j, 2 * M + c) for j in range(M) for c in range(3)]
            binding.evaluator().SetGradientSparsityPattern(pattern)

    def _add_onset_constraints(self) -> None:
        """At t0 the fibers are isometric and the SRS reference is their length."""
        N, p = self.N, self.p
        isometric = 1.0 if self.options.onset == "isometric" else 0.0
        variables = np.concatenate([self.F[:, 0], self.dF[:, 0], self.offset, self.lref])

        def onset(x):
            is_ad = x.dtype == object
            v = ExtractValue(x).ravel() if is_ad else np.asarray(x, dtype=float)
            F, dF, off, lref_mm = (v[i * N:(i + 1) * N] for i in range(4))
            lref = self.lref_nominal + MM * lref_mm
            lmt, vmt = self.lmt_rec[0] + MM * off, self.vmt_rec[0]
            lM, dlM_dF, dlM_dl = mechanics.fiber_length_with_partials(F, lmt, p)
            kT, lTs = p.tendon_stiffness, p.tendon_slack_length
            # Isometric fiber: the tendon stretches with the MTU, dF~T/dt = fT' vMT / lTs
            # (times lTs: d g1/dF~T = -kT vMT, d g1/d(dF~T/dt) = lTs). Steady: dF~T/dt = 0.
            g1 = lTs * (dF - mechanics.tendon_force_rate(F, vmt, p)[0] * isometric)
            g2 = lref - lM
            value = np.concatenate([g1, g2])
            if not is_ad:
                return value
            J = np.zeros((2 * N, 4 * N))
            i = np.arange(N)
            J[i, i] = -kT * vmt * isometric
            J[i, N + i] = lTs
            J[N + i, i] = -dlM_dF
            J[N + i, 2 * N + i] = -dlM_dl * MM
            J[N + i, 3 * N + i] = MM
            grad = ExtractGradient(x)
            if grad.shape[1] != grad.shape[0] or not _is_identity(grad):
                J = J @ grad
            return InitializeAutoDiff(value, J).ravel()

        binding = self.prog.AddConstraint(onset, np.zeros(2 * N), np.zeros(2 * N), variables,
                                          description="isometric fibers and SRS reference at t0")
        pattern = [(m, b * N + m) for m in range(N) for b in (0, 1)]
        pattern += [(N + m, b * N + m) for m in range(N) for b in (0, 2, 3)]
        binding.evaluator().SetGradientSparsityPattern(pattern)

    def _torque_matrix(self, j: int) -> np.ndarray:
        """(K, N): torques at knot j from normalized tendon forces."""
        return self.arms[j].T * self.p.max_isometric_force[None, :]

    def trapezoid_weights(self) -> np.ndarray:
        c = np.full(self.M, self.h)
        c[0] = c[-1] = 0.5 * self.h
        return c

    def _add_tracking_cost(self) -> None:
        c = self.trapezoid_weights()
        for j in range(self.M):
            s = math.sqrt(c[j] / self.cost_scale)
            self.prog.Add2NormSquaredCost(s * self._torque_matrix(j), s * self.id_torques[j],
                                    self.F[:, j])

    def _set_weight(self, weight: float) -> None:
        if self._effort_binding is not None:
            self.prog.RemoveCost(self._effort_binding)
        scaled = weight / self.cost_scale
        self._effort_binding = self.prog.AddQuadraticCost(2.0 * scaled * np.eye(self.N),
                                                          np.zeros(self.N), self.a)

    # -- solving -------------------------------------------------------------
    def static_activations(self, weight: float) -> np.ndarray:
        """Activations whose static-equilibrium torques best match the ID torques at t0
        (same effort weight), by bounded Gauss-Newton (``condensed``).

        The start of the window is quiet standing in the trials this problem is made
        for, so this is close to the answer; the problem is not convex (SRS, the
        force-length curve), and a start far from it can end in a worse local optimum.
        """
        a0 = np.clip(np.full(self.N, 0.05), self.p.min_activation, self.options.max_activation)
        # Some effort weight even when the problem has none: with more muscles than
        # torques the static fit alone is degenerate; least effort picks a posture-like
        # pattern without co-contraction.
        static_weight = max(weight, STATIC_WEIGHT_FLOOR * self.cost_scale)
        return solve_reduced(self, static_weight, a0, np.zeros(self.N), static=True).activations

    def full_vector(self, a: np.ndarray, offset_mm: np.ndarray, march) -> np.ndarray:
        """The DirectCollocation decision vector of a reduced-space point."""
        x = np.zeros(self.prog.num_vars())
        prog = self.prog
        for j in range(self.M):
            prog.SetDecisionVariableValueInVector(self.F[:, j], march.F[j], x)
            prog.SetDecisionVariableValueInVector(self.dF[:, j], march.dF[j], x)
        prog.SetDecisionVariableValueInVector(self.a, a, x)
        prog.SetDecisionVariableValueInVector(self.offset, offset_mm, x)
        prog.SetDecisionVariableValueInVector(self.lref, (march.lref - self.lref_nominal) / MM, x)
        for k in range(self.M - 1):
            prog.SetDecisionVariableValueInVector(self.dircol.time_step(k), [self.h], x)
        return x

    def solve(self, weight: float, start: tuple[np.ndarray, np.ndarray] | None = None,
              certify: bool = True, tolerance: float = 1e-5, previous=None,
              max_iterations: int = 50) -> FitSolution:
        """Solve for one effort weight (SPEC units); ``start``: (activations, offsets in
        mm) of a neighbouring solution, else the static activations at t0; ``previous``:
        that solution's march (``FitSolution.march``), the collocation Newton's guess.

        The reduced-space Levenberg-Marquardt (``condensed``) finds the optimum; its
        point, completed to every DirectCollocation variable, starts the full program,
        which SNOPT then certifies (and polishes) at its tolerances. With
        ``certify=False`` that last step is skipped (the point satisfies every
        constraint to Newton's tolerance by construction; a trade-off sweep certifies
        the solution it picks). ``tolerance``: the reduced solver's stop, on the
        relative decrease of the objective its model predicts. Uncertified, the returned
        status is the reduced solver's; certified, it is ``converged`` when SNOPT reports
        success (``FitError`` otherwise), the reduced solver's status kept beside it.
        """
        start_time = time.perf_counter()
        self._set_weight(weight)
        if start is None:
            a0, off0 = self.static_activations(weight), np.zeros(self.N)
        else:
            a0, off0 = start
        try:
            reduced = solve_reduced(self, weight, a0, off0, tolerance=tolerance,
                                    previous=previous, max_iterations=max_iterations)
        except MarchError as err:
            raise FitError(f"trial {self.trial.label}, weight {weight:g}: {err}") from None
        reduced_seconds = time.perf_counter() - start_time
        solution = self._reduced_solution(weight, reduced, reduced_seconds)
        if not certify:
            return solution
        # SNOPT is the judge: a reduced solve that stopped at its iteration limit (a
        # flat valley at w = 0) still hands SNOPT a feasible point; both statuses are kept.
        return self.certify(solution)

    def certify(self, solution: FitSolution) -> FitSolution:
        """Solve the full DirectCollocation program with SNOPT from a reduced-space
        solution; ``FitError`` if SNOPT does not report success."""
        self._set_weight(solution.weight)
        settings = SNOPT_SETTINGS + (("Major iterations limit",
                                      self.options.major_iterations_limit),)
        guess = self.full_vector(solution.activations, solution.mtu_offset_mm, solution.march)
        result, report = snopt.solve(self.prog, guess, settings)
        if not report.success:
            raise FitError(f"SNOPT did not converge for weight {solution.weight:g} on trial "
                           f"{self.trial.label}: {report.status} (SNOPT exit code "
                           f"{report.exit_code}: {report.exit_message})")
        F = np.array([result.GetSolution(self.F[:, j]) for j in range(self.M)])
        certified = self._make_solution(
            solution.weight, result.GetSolution(self.a), result.GetSolution(self.offset), F,
            self.lref_nominal + MM * result.GetSolution(self.lref), solution.march)
        return dataclasses.replace(
            certified, status="converged", reduced_status=solution.reduced_status,
            reduced_iterations=solution.reduced_iterations,
            reduced_seconds=solution.reduced_seconds, snopt=report,
            solve_seconds=solution.reduced_seconds + report.seconds)

    def _reduced_solution(self, weight, reduced: ReducedResult, seconds) -> FitSolution:
        m = reduced.march
        solution = self._make_solution(weight, reduced.activations, reduced.offset_mm, m.F,
                                       m.lref, m)
        return dataclasses.replace(
            solution, status=reduced.status, reduced_status=reduced.status,
            reduced_iterations=reduced.iterations, reduced_seconds=seconds,
            solve_seconds=seconds)

    def _make_solution(self, weight, a, off, F, lref, march) -> FitSolution:
        p = self.p
        # A muscle never pushes; SNOPT may leave F~T a round-off below its bound of 0.
        check_no_push(np.where(F >= -COMPRESSION_TOLERANCE, 0.0, F) * p.max_isometric_force,
                      self.trial.muscles,
                      f"fit of trial {self.trial.label}, weight {weight:g}", self.times)
        torques = np.einsum("jnk,n,jn->jk", self.arms, p.max_isometric_force, F)
        c = self.trapezoid_weights()
        return FitSolution(
            weight=weight, activations=a, times=self.times,
            tendon_force=F * p.max_isometric_force, normalized_tendon_force=F,
            mtu_length=self.lmt_rec + MM * off[None, :], mtu_velocity=self.vmt_rec,
            torques=torques, id_torques=self.id_torques, srs_reference=lref,
            status="", reduced_status="", reduced_iterations=0, reduced_seconds=0.0,
            snopt=None, solve_seconds=0.0,
            tracking_cost=float(np.sum(c[:, None] * (torques - self.id_torques) ** 2)),
            effort=float(np.sum(a ** 2)), mtu_offset_mm=off, march=march)


def _is_identity(grad: np.ndarray) -> bool:
    """Drake's solvers pass the identity as the gradient of the binding's variables;
    a cheap test (diagonal ones, total sum n) avoids a dense product with it."""
    n = grad.shape[0]
    return bool(np.all(np.diagonal(grad) == 1.0) and grad.sum() == n)
