"""The activation problem of SPEC 5 by direct collocation, in two forms.

For a trial window ``[t0, tf]`` with knots every ``h``::

    minimize   integral sum_k (T_ID,k - T_k)^2 dt + effort
    subject to T_k(t_j) = sum_m d_mk(t_j) F0_m F~T_m(t_j)
               muscle dynamics at every knot, SRS with reference at t0
               a_min <= a <= a_max,   |lMT_m - recorded lMT_m| <= 0.5 mm
               onset state at t0: fibers isometric (``onset="isometric"``: quiet standing
               before a perturbation), tendon force steady, the fibers moving with the
               MTUs (``onset="steady"``: walking and other moving trials), or free
               (``onset="free"``, as MocoInverse leaves it; SNOPT and IPOPT only)

**Forms** (``FitOptions.activations``):

- *constant* (SPEC 5, the paper's): one activation per muscle for the window, effort
  ``w sum_m a_m^2`` (w in N^2 m^2 s), ``a_max`` 0.3 by default, windows up to 0.5 s, knots
  every 1 ms. For the first 50-100 ms after a perturbation.
- *time-varying* (De Groote et al. 2016's muscle redundancy solver): an activation per
  muscle and knot, effort ``w int sum_m a_m^2 dt`` (w in N^2 m^2), ``a_max`` 1 by default,
  windows up to 2 s (a gait cycle), knots every 10 ms. With ``activation_dynamics`` the
  activations are states driven by excitations through the forward model's activation
  dynamics (``muscle.activation``: De Groote 2016 eq. 1-2, 15/60 ms), one constraint per
  muscle and knot, and the effort is ``w int sum_m e_m^2 dt``. For whole trials.

In both, the SRS element scales with the activation at the window's start (``a_0``) and
its reference is the fiber length there, as the forward simulations define them (SPEC
2.3): a later rise of activation does not stiffen it.

Formulation (De Groote et al. 2016, formulation 3: implicit, tendon force as
state and its derivative as control). ``DirectCollocation`` collocates the
linear system ``d/dt [F~T (, a)] = [dF~T/dt (, da/dt)]`` (states: normalized tendon
forces, and activations with activation dynamics; controls: their rates), and the muscle
physics enters as per-knot constraints
``mechanics.implicit_residual(F~T, dF~T/dt, lMT, vMT, a) = 0`` whose Jacobian
is diagonal in each muscle (analytic partials, vectorized over muscles; the
sparsity is declared with ``SetGradientSparsityPattern``). The MTU-length offsets from the
recording (mm) are one variable per muscle. The SRS reference
``lM_ref`` is a decision variable tied to the fiber length at t0, the onset
activation is the activation at t0, and the SRS law is the smooth one
(width 1e-4 by default) so the problem is differentiable. Activations are
bounded below by the muscles' minimum activation ``a_min`` (0.01, OpenSim's
``minimum_activation`` of these muscles): below it the contractile element
does not respond (``mechanics``), which would put a kink in the problem. The
perturbation's baseline activations use the same bound. With
``FitOptions.identify=("srs_gamma",)`` the SRS gain is one more variable (``gamma/1000``,
in ``[0, 2000]``) of every force balance (``srs_drake.fit.identify``).

For this linear system DirectCollocation's Hermite-Simpson defect with
first-order-hold inputs equals ``3/(2h) [x_k+1 - x_k - h/2 (u_k + u_k+1)]``,
a linear function of the knot values; evaluating it through the generic
(AutoDiffXd, dense) ``DirectCollocationConstraint`` costs far more than the
whole problem otherwise (SPEC 7), so those constraints are replaced by the
identical linear equalities, scaled by 1/h (``tests/test_fit.py`` checks the
equivalence). The torque error is a convex quadratic in the tendon forces.

Scaling: torques by the trial's largest ID torque, time by the window, so the
tracking term is a mean squared relative torque error; the weight ``w`` is
reported in SPEC units.

**Solvers** (``solve(weight, solver=...)``; the solution names the one that found it):

- ``"reduced"`` (default where it applies: no activation dynamics, isometric or steady
  onset): the reduced-space Levenberg-Marquardt of ``condensed`` (constant) or
  ``condensed_varying`` (time-varying) finds the optimum from the cold activations, and
  SNOPT certifies it on the whole program (``SNOPT_SETTINGS``). A solve SNOPT does not
  accept raises ``FitError``.
- ``"snopt"``, ``"ipopt"``: Drake's solver on the whole program from the **cold start**
  (``cold_guess``: activations ``COLD_ACTIVATION`` = 0.1, tendon forces of the static
  equilibrium at that activation along the recorded MTU lengths, their rates by finite
  differences, offsets 0, the SRS reference at the fiber length there), with
  ``SNOPT_PROGRAM_SETTINGS`` or ``IPOPT_SETTINGS`` (this IPOPT build: SPRAL with mc64
  scaling, limited-memory Hessian; ``srs_drake.ipopt``).

Measured (issue 20, on the study's 8 windows): both Drake solvers reach the reduced
optimum where the fit leaves a real torque error; on near-exact fits (optimal scaled cost
below about 1e-5: a model fitting the data it made) their quasi-Newton Hessians stall
short of it, where the reduced method's Gauss-Newton uses the least-squares structure.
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

from srs_drake import ipopt, snopt
from srs_drake.errors import SrsDrakeError, shown
from srs_drake.fit.condensed import MarchError, ReducedResult, solve_reduced
from srs_drake.fit.condensed_varying import solve_reduced_varying
from srs_drake.fit.trial import Trial
from srs_drake.muscle import mechanics
from srs_drake.muscle.activation import ACTIVATION_TIME_CONSTANT, activation_rate_with_partials
from srs_drake.muscle.parameters import MuscleParameters
from srs_drake.muscle.validation import check_no_push

MM = 1e-3


VARYING_TOLERANCE = 1e-4  # the time-varying reduced solve's stop (relative decrease)
STATIC_WEIGHT_FLOOR = 1e-4  # times the cost scale
COMPRESSION_TOLERANCE = 1e-8  # normalized tendon force: below -1e-8 a muscle pushes
SNOPT_SETTINGS = (
    ("Major optimality tolerance", 1e-4),
    ("Major feasibility tolerance", 1e-6),
    ("Iterations limit", 100000),
    ("Superbasics limit", 20000),
)
# A whole-program solve (``--solver snopt|ipopt``) needs tighter tolerances than the
# certification of a reduced-space optimum: at 1e-4 a cold SNOPT start stopped 1-500 %
# above the optimum, whose scaled objective is 1e-2 to 1e-13 (measured on the study's
# trials, /work/probe/cold_start of issue 20; module doc, "Solvers").
SNOPT_PROGRAM_SETTINGS = (
    ("Major optimality tolerance", 1e-8),
    ("Major feasibility tolerance", 1e-8),
    ("Iterations limit", 100000),
    ("Superbasics limit", 20000),
)
IPOPT_SETTINGS = (
    ("obj_scaling_factor", 100.0),  # "Optimal Solution Found" where 1 stops "Acceptable"
)


ONSETS = ("isometric", "steady", "free")
FORMS = ("constant", "time-varying")
MAX_WINDOW = {"constant": 0.5, "time-varying": 2.0}  # s (constant: SPEC 5's 50-100 ms)
DEFAULT_KNOT_INTERVAL = {"constant": 1e-3, "time-varying": 1e-2}  # s
DEFAULT_MAX_ACTIVATION = {"constant": 0.3, "time-varying": 1.0}  # SPEC 5; [a_min, 1]
MOVING_ONSET_SPEED = 0.01  # of vmax lM0: an isometric onset warns above this MTU speed
COLD_ACTIVATION = 0.1  # the cold start's activations (module doc, "Cold start")
NOMINAL_ACTIVATION = 0.05  # the SRS reference variable is in mm from its fiber length
IDENTIFIABLE = ("srs_gamma",)
SRS_GAMMA_BOUNDS = (0.0, 2000.0)  # the identified gain's bounds (issue 20)
GAMMA_UNIT = 1000.0  # the program's variable is gamma / GAMMA_UNIT, of order one
TENDON_FORCE_RATE_BOUND = {"constant": 200.0, "time-varying": 1000.0}  # 1/s, |dF~T/dt|


class FitError(SrsDrakeError):
    """The optimizer did not converge: no result."""


REDUCED_SOLVER = "Levenberg-Marquardt (reduced space)"
SOLVERS = ("reduced", "snopt", "ipopt")
SOLVER_NAMES = {"reduced": REDUCED_SOLVER, "snopt": "SNOPT", "ipopt": "IPOPT"}


@dataclasses.dataclass(frozen=True)
class FitOptions:
    window: float = 0.05  # s after the window's start
    knot_interval: float | None = None  # s; None: DEFAULT_KNOT_INTERVAL of the form
    srs: bool = True
    tendon_stiffness_scale: float = 1.0
    max_activation: float | None = None  # None: DEFAULT_MAX_ACTIVATION of the form
    mtu_length_tolerance: float = 0.5e-3  # m
    srs_smoothing_width: float = 1e-4
    major_iterations_limit: int = 3000
    curve_set: str | None = None  # None: the model's
    start: float | None = None  # s, the window's start in the trial's time; None: its first
    onset: str = "isometric"  # or "steady", "free" (module doc)
    activations: str = "constant"  # or "time-varying" (module doc)
    activation_dynamics: bool = False  # time-varying only: excitations as controls
    identify: tuple[str, ...] = ()  # "srs_gamma": a decision variable (constant form, SRS)

    def __post_init__(self) -> None:
        if self.activations not in FORMS:
            raise SrsDrakeError(f"unknown activations form {self.activations!r}; use "
                                f"{' or '.join(FORMS)}")
        if self.knot_interval is None:
            object.__setattr__(self, "knot_interval", DEFAULT_KNOT_INTERVAL[self.activations])
        if self.max_activation is None:
            object.__setattr__(self, "max_activation",
                               DEFAULT_MAX_ACTIVATION[self.activations])
        for name in ("window", "knot_interval", "tendon_stiffness_scale", "max_activation",
                     "mtu_length_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SrsDrakeError(f"{name} must be positive, got {shown(value)}")
        if self.onset not in ONSETS:
            raise SrsDrakeError(f"unknown onset {self.onset!r}; use {', '.join(ONSETS)}")
        limit = MAX_WINDOW[self.activations]
        if self.window > limit:
            why = ("SPEC 5 fits the first 50 or 100 ms; use --activations time-varying for "
                   "whole trials" if self.activations == "constant" else "a whole gait cycle")
            raise SrsDrakeError(f"window {self.window:g} s: at most {limit:g} s for "
                                f"{self.activations} activations ({why})")
        if self.activation_dynamics and self.activations != "time-varying":
            raise SrsDrakeError("activation dynamics need time-varying activations "
                                "(--activations time-varying)")
        for name in self.identify:
            if name not in IDENTIFIABLE:
                raise SrsDrakeError(f"cannot identify {name!r}; identifiable: "
                                    f"{', '.join(IDENTIFIABLE)}")
            if self.time_varying or not self.srs:
                raise SrsDrakeError(f"identifying {name} needs constant activations and the "
                                    "SRS model")
        if self.max_activation > 1.0:
            raise SrsDrakeError(f"max_activation must be at most 1, got "
                                f"{shown(self.max_activation)}")
        if self.start is not None and not math.isfinite(self.start):
            raise SrsDrakeError(f"start must be a finite time (s), got {shown(self.start)}")
        if self.knot_interval > self.window:
            raise SrsDrakeError(f"window {self.window:g} s: shorter than one collocation "
                                f"interval ({self.knot_interval:g} s)")

    @property
    def time_varying(self) -> bool:
        return self.activations == "time-varying"


@dataclasses.dataclass
class FitSolution:
    """One solution of the activation problem, with what each solver reported.

    ``solver`` names the solver that found the point (``SOLVERS``). With ``"reduced"``,
    ``status`` is ``"converged"`` when the point was certified and SNOPT reported success, or,
    for an uncertified point, when the reduced-space solver converged; ``reduced_*`` describe
    the reduced-space Levenberg-Marquardt solve (``condensed``) and ``snopt`` is the
    certification's report (``snopt.SolverReport``: exit code, major and minor iterations), None
    for an uncertified point. With ``"snopt"`` or ``"ipopt"`` the program was solved from the
    cold start by that solver alone: ``report`` is its own report, ``status`` is
    ``"converged"`` when it reported success, and the ``reduced_*`` fields are empty.
    ``solve_seconds`` covers everything this point's solvers did.

    Constant form: ``activations`` is (N,) and ``effort`` is sum a^2; time-varying form:
    ``activations`` (and ``excitations`` with activation dynamics) are (knots, N) and
    ``effort`` is the trapezoidal integral of sum a^2 (or of sum e^2) over the window [s].
    """

    weight: float  # constant: N^2 m^2 s; time-varying: N^2 m^2 (module doc)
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
    solver: str = "reduced"
    report: snopt.SolverReport | None = None  # the Drake solver's own, for snopt and ipopt
    excitations: np.ndarray | None = None  # (knots, N), activation dynamics only
    identified: dict | None = None  # parameters solved for with the activations
    start: str = "cold"  # where a Drake solver started: "cold" (cold_guess) or what else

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

    @property
    def time_varying(self) -> bool:
        return self.activations.ndim == 2

    def solver_report(self) -> dict:
        """The solvers' own words, each under its own name (summary.json)."""
        if self.solver != "reduced":
            return {"status": self.status, "solver": SOLVER_NAMES[self.solver],
                    SOLVER_NAMES[self.solver]: None if self.report is None
                    else self.report.as_dict(),
                    "start": ("cold (ActivationProblem.cold_guess)" if self.start == "cold"
                              else self.start),
                    "solve_seconds": self.solve_seconds}
        return {
            "status": self.status, "solver": REDUCED_SOLVER,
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
        self.parameters = parameters  # the model's, before the options' variant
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

        self.tv = options.time_varying
        self.dynamics = options.activation_dynamics
        n_states = 2 * N if self.dynamics else N
        system = LinearSystem(np.zeros((n_states, n_states)), np.eye(n_states),
                              np.zeros((0, n_states)), np.zeros((0, n_states)))
        self._system = system
        self.dircol = dircol = DirectCollocation(system, system.CreateDefaultContext(), M, h, h)
        prog = self.prog = dircol.prog()
        self._replace_dynamics_constraints(n_states)
        X = np.column_stack([dircol.state(j) for j in range(M)])  # (states, M) variables
        U = np.column_stack([dircol.input(j) for j in range(M)])
        self.F, self.dF = X[:N], U[:N]
        self.offset = prog.NewContinuousVariables(N, "mtu_offset_mm")
        if self.dynamics:
            # Activations are states, their rates controls; the excitations enter through
            # the activation dynamics, one constraint per muscle over the knots.
            self.a, self.da = X[N:], U[N:]
            self.e = prog.NewContinuousVariables(N, M, "e")
        elif self.tv:
            self.a, self.da, self.e = prog.NewContinuousVariables(N, M, "a"), None, None
        else:
            self.a, self.da, self.e = prog.NewContinuousVariables(N, "a"), None, None
        # SRS reference, in mm from the fiber length of a static equilibrium at t0.
        self.lref = prog.NewContinuousVariables(N, "lM_ref_mm")
        self.gamma = None
        if "srs_gamma" in options.identify:
            self.gamma = prog.NewContinuousVariables(1, "srs_gamma_per_1000")
            prog.AddBoundingBoxConstraint(SRS_GAMMA_BOUNDS[0] / GAMMA_UNIT,
                                          SRS_GAMMA_BOUNDS[1] / GAMMA_UNIT, self.gamma)
        a_guess = np.full(N, NOMINAL_ACTIVATION)
        F_eq = mechanics.static_equilibrium(self.lmt_rec[0], a_guess, p)
        self.lref_nominal = mechanics.fiber_length_with_partials(F_eq, self.lmt_rec[0], p)[0]
        tol_mm = options.mtu_length_tolerance / MM
        a_low = p.min_activation if self.a.ndim == 1 else np.repeat(p.min_activation, M)
        prog.AddBoundingBoxConstraint(a_low, np.full(a_low.size, options.max_activation),
                                      self.a.ravel())
        if self.e is not None:
            prog.AddBoundingBoxConstraint(a_low, np.full(a_low.size, options.max_activation),
                                          self.e.ravel())
            prog.AddBoundingBoxConstraint(-1e3, 1e3, self.da.ravel())
        prog.AddBoundingBoxConstraint(0.0, 5.0, self.F.ravel())  # a muscle never pushes
        prog.AddBoundingBoxConstraint(-tol_mm, tol_mm, self.offset)
        rate = TENDON_FORCE_RATE_BOUND[options.activations]
        prog.AddBoundingBoxConstraint(-rate, rate, self.dF.ravel())
        prog.AddBoundingBoxConstraint(-50.0, 50.0, self.lref)
        self._add_residuals()
        if self.dynamics:
            self._add_activation_dynamics()
        self._add_onset_constraints()
        self._add_tracking_cost()
        self._effort_binding = None

    # -- construction ------------------------------------------------------
    def _replace_dynamics_constraints(self, n: int) -> None:
        """Swap DirectCollocation's dense dynamics constraints for the equivalent linear
        ones (module doc)."""
        prog, dircol, h = self.prog, self.dircol, self.h
        for binding in list(prog.GetAllConstraints()):
            if type(binding.evaluator()).__name__ == "DirectCollocationConstraint":
                prog.RemoveConstraint(binding)
        eye = np.eye(n)
        A = np.hstack([-eye / h, eye / h, -0.5 * eye, -0.5 * eye])
        for k in range(self.M - 1):
            vars_k = np.concatenate([dircol.state(k), dircol.state(k + 1), dircol.input(k),
                                     dircol.input(k + 1)])
            prog.AddLinearEqualityConstraint(A, np.zeros(n), vars_k)

    def _activation_columns(self, m: int) -> np.ndarray:
        """Muscle m's activation variables: one (constant form) or one per knot."""
        return np.atleast_1d(self.a[m])

    def _add_residuals(self) -> None:
        """One constraint per muscle over all knots: its Jacobian is diagonal in each of
        the muscle's knot variables plus columns for the activation (constant form; the
        onset activation, time-varying), lM_ref and the offset, and the binding stays
        small (Drake passes each binding a dense identity gradient)."""
        N, M, p = self.N, self.M, self.p
        na = 1 if self.a.ndim == 1 else M
        ng = 0 if self.gamma is None else 1
        for m in range(N):
            variables = np.concatenate([self.F[m], self.dF[m], self._activation_columns(m),
                                        [self.offset[m], self.lref[m]],
                                        [] if self.gamma is None else self.gamma])
            pm = p.select([self.trial.muscles[m]])  # (1,) fields broadcast over the knots
            lmt_rec, vmt_rec = self.lmt_rec[:, m].copy(), self.vmt_rec[:, m].copy()
            lref0 = self.lref_nominal[m]

            def residual(x, pm=pm, lmt_rec=lmt_rec, vmt_rec=vmt_rec, lref0=lref0):
                is_ad = x.dtype == object
                v = ExtractValue(x).ravel() if is_ad else np.asarray(x, dtype=float)
                F, dF, a = v[:M], v[M:2 * M], v[2 * M:2 * M + na]
                off, lref_mm = v[2 * M + na], v[2 * M + na + 1]
                changes = {"srs_reference_fiber_length": np.array([lref0 + MM * lref_mm]),
                           "onset_activation": a[:1].copy()}
                if ng:
                    changes["srs_gamma"] = np.array([GAMMA_UNIT * v[-1]])
                pj = pm.with_values(**changes)
                r = mechanics.implicit_residual(F, dF, lmt_rec + MM * off, vmt_rec,
                                                np.broadcast_to(a, (M,)), pj)
                if not is_ad:
                    return r.residual
                J = np.zeros((M, 2 * M + na + 2 + ng))
                rows = np.arange(M)
                J[rows, rows] = r.d_tendon_force
                J[rows, M + rows] = r.d_tendon_force_rate
                if na == 1:
                    J[:, 2 * M] = r.d_activation + r.d_onset_activation
                else:
                    J[rows, 2 * M + rows] = r.d_activation
                    J[:, 2 * M] += r.d_onset_activation
                J[:, 2 * M + na] = MM * r.d_mtu_length
                J[:, 2 * M + na + 1] = MM * r.d_reference
                if ng:
                    J[:, -1] = GAMMA_UNIT * r.d_srs_gamma
                grad = ExtractGradient(x)
                if grad.shape[1] != grad.shape[0] or not _is_identity(grad):
                    J = J @ grad
                return InitializeAutoDiff(r.residual, J).ravel()

            binding = self.prog.AddConstraint(
                residual, np.zeros(M), np.zeros(M), variables,
                description=f"force balance of {self.trial.muscles[m]}")
            pattern = [(j, j) for j in range(M)] + [(j, M + j) for j in range(M)]
            if na == 1:
                pattern += [(j, 2 * M) for j in range(M)]
            else:
                pattern += [(j, 2 * M + j) for j in range(M)]
                pattern += [(j, 2 * M) for j in range(1, M)]
            pattern += [(j, 2 * M + na + c) for j in range(M) for c in range(2 + ng)]
            binding.evaluator().SetGradientSparsityPattern(pattern)

    def _add_activation_dynamics(self) -> None:
        """``tau_a (da/dt - f(e, a)) = 0`` at every knot, one constraint per muscle, with
        ``f`` the forward model's activation dynamics (``activation.activation_rate``,
        De Groote et al. 2016 eq. 1-2) and its analytic partials; scaled by tau_a so that
        it is of order one."""
        M = self.M
        tau = ACTIVATION_TIME_CONSTANT
        for m in range(self.N):
            variables = np.concatenate([self.da[m], self.e[m], self.a[m]])

            def dynamics(x):
                is_ad = x.dtype == object
                v = ExtractValue(x).ravel() if is_ad else np.asarray(x, dtype=float)
                da, e, a = v[:M], v[M:2 * M], v[2 * M:]
                rate, d_e, d_a = activation_rate_with_partials(e, a)
                value = tau * (da - rate)
                if not is_ad:
                    return value
                J = np.zeros((M, 3 * M))
                rows = np.arange(M)
                J[rows, rows] = tau
                J[rows, M + rows] = -tau * d_e
                J[rows, 2 * M + rows] = -tau * d_a
                grad = ExtractGradient(x)
                if grad.shape[1] != grad.shape[0] or not _is_identity(grad):
                    J = J @ grad
                return InitializeAutoDiff(value, J).ravel()

            binding = self.prog.AddConstraint(
                dynamics, np.zeros(M), np.zeros(M), variables,
                description=f"activation dynamics of {self.trial.muscles[m]}")
            binding.evaluator().SetGradientSparsityPattern(
                [(j, b * M + j) for j in range(M) for b in range(3)])

    def _add_onset_constraints(self) -> None:
        """At t0 the SRS reference is the fiber length; the fibers are isometric
        (``isometric``), the tendon force steady (``steady``) or free (``free``)."""
        N, p = self.N, self.p
        onset = self.options.onset
        isometric = 1.0 if onset == "isometric" else 0.0
        rows1 = 0 if onset == "free" else N
        variables = np.concatenate([self.F[:, 0], self.dF[:, 0], self.offset, self.lref])

        def onset_value(x):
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
            value = np.concatenate([g1[:rows1], g2])
            if not is_ad:
                return value
            J = np.zeros((rows1 + N, 4 * N))
            i = np.arange(N)
            if rows1:
                J[i, i] = -kT * vmt * isometric
                J[i, N + i] = lTs
            J[rows1 + i, i] = -dlM_dF
            J[rows1 + i, 2 * N + i] = -dlM_dl * MM
            J[rows1 + i, 3 * N + i] = MM
            grad = ExtractGradient(x)
            if grad.shape[1] != grad.shape[0] or not _is_identity(grad):
                J = J @ grad
            return InitializeAutoDiff(value, J).ravel()

        rows = rows1 + N
        binding = self.prog.AddConstraint(
            onset_value, np.zeros(rows), np.zeros(rows), variables,
            description=f"{onset} onset and SRS reference at t0")
        pattern = [(m, b * N + m) for m in range(rows1) for b in (0, 1)]
        pattern += [(rows1 + m, b * N + m) for m in range(N) for b in (0, 2, 3)]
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
        """The effort term: constant form ``w sum a^2``; time-varying ``w int sum a^2 dt``
        (of the excitations with activation dynamics), by the trapezoidal rule."""
        if self._effort_binding is not None:
            self.prog.RemoveCost(self._effort_binding)
        scaled = weight / self.cost_scale
        if not self.tv:
            self._effort_binding = self.prog.AddQuadraticCost(
                2.0 * scaled * np.eye(self.N), np.zeros(self.N), self.a)
            return
        effort = self.e if self.dynamics else self.a
        c = np.tile(self.trapezoid_weights(), self.N)  # effort.ravel() is muscle-major
        self._effort_binding = self.prog.AddQuadraticCost(
            np.diag(2.0 * scaled * c), np.zeros(c.size), effort.ravel())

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
        prog.SetDecisionVariableValueInVector(self.a, a if a.ndim == 1 else a.T, x)
        prog.SetDecisionVariableValueInVector(self.offset, offset_mm, x)
        prog.SetDecisionVariableValueInVector(self.lref, (march.lref - self.lref_nominal) / MM, x)
        for k in range(self.M - 1):
            prog.SetDecisionVariableValueInVector(self.dircol.time_step(k), [self.h], x)
        if self.gamma is not None:
            prog.SetDecisionVariableValueInVector(
                self.gamma, [float(np.max(self.p.srs_gamma)) / GAMMA_UNIT], x)
        return x

    def cold_guess(self) -> np.ndarray:
        """The stated cold start of ``--solver snopt|ipopt`` (module doc, "Cold start"):
        activations (and excitations) ``COLD_ACTIVATION`` at every knot, tendon forces of
        the static equilibrium at that activation along the recorded MTU lengths, their
        rates by finite differences, MTU offsets 0, the SRS reference at the fiber length
        of that equilibrium at t0. Nothing from any other solve."""
        prog, p = self.prog, self.p
        a = np.clip(np.full(self.N, COLD_ACTIVATION), p.min_activation,
                    self.options.max_activation)
        F = np.array([mechanics.static_equilibrium(self.lmt_rec[j], a, p)
                      for j in range(self.M)])  # (M, N); once per solve, not per iteration
        dF = np.gradient(F, self.h, axis=0)
        x = np.zeros(prog.num_vars())
        prog.SetDecisionVariableValueInVector(self.F, F.T, x)
        prog.SetDecisionVariableValueInVector(self.dF, dF.T, x)
        if self.a.ndim == 1:
            prog.SetDecisionVariableValueInVector(self.a, a, x)
        else:
            prog.SetDecisionVariableValueInVector(self.a, np.tile(a[:, None], self.M), x)
        if self.e is not None:
            prog.SetDecisionVariableValueInVector(self.e, np.tile(a[:, None], self.M), x)
        lM0 = mechanics.fiber_length_with_partials(F[0], self.lmt_rec[0], p)[0]
        prog.SetDecisionVariableValueInVector(self.lref, (lM0 - self.lref_nominal) / MM, x)
        for k in range(self.M - 1):
            prog.SetDecisionVariableValueInVector(self.dircol.time_step(k), [self.h], x)
        if self.gamma is not None:
            prog.SetDecisionVariableValueInVector(
                self.gamma, [float(np.max(self.p.srs_gamma)) / GAMMA_UNIT], x)
        return x

    def solve(self, weight: float, start: tuple[np.ndarray, np.ndarray] | None = None,
              certify: bool = True, tolerance: float = 1e-5, previous=None,
              max_iterations: int = 50, solver: str = "reduced",
              guess: np.ndarray | None = None) -> FitSolution:
        """Solve for one effort weight (SPEC units).

        ``solver="snopt"`` or ``"ipopt"``: that Drake solver solves the whole program from
        ``guess`` (a decision vector; default the cold start, ``cold_guess``) and is the one
        the solution names (``solve_program``). ``solver="reduced"`` (constant form only):
        ``start``: (activations, offsets in mm) of a neighbouring solution, else the static
        activations at t0; ``previous``: that solution's march (``FitSolution.march``), the
        collocation Newton's guess. The reduced-space Levenberg-Marquardt (``condensed``)
        finds the optimum; its point, completed to every DirectCollocation variable, starts
        the full program, which SNOPT then certifies (and polishes) at its tolerances. With
        ``certify=False`` that last step is skipped (the point satisfies every constraint to
        Newton's tolerance by construction; a trade-off sweep certifies the solution it
        picks). ``tolerance``: the reduced solver's stop, on the relative decrease of the
        objective its model predicts. Uncertified, the returned status is the reduced
        solver's; certified, it is ``converged`` when SNOPT reports success (``FitError``
        otherwise), the reduced solver's status kept beside it.
        """
        if solver not in SOLVERS:
            raise SrsDrakeError(f"unknown solver {solver!r}; use {', '.join(SOLVERS)}")
        if solver != "reduced":
            return self.solve_program(weight, solver, guess)
        if self.dynamics:
            raise SrsDrakeError("the reduced-space method has no activation dynamics; use "
                                "--solver snopt or ipopt with --activation-dynamics")
        start_time = time.perf_counter()
        self._set_weight(weight)
        if start is None:
            # The cold activations, not the static fit at t0: from the static fit's
            # soleus-dominated pattern the reduced solve ended 45-95 % above the optimum
            # on opensim-backward's 50 ms SRS window; from 0.1 at or below it on all 12
            # study windows and weights measured (and faster: no static solve).
            a0 = np.clip(np.full(self.N, COLD_ACTIVATION), self.p.min_activation,
                         self.options.max_activation)
            off0 = np.zeros(self.N)
            if self.tv:
                a0 = np.tile(a0, (self.M, 1))
        else:
            a0, off0 = start
        try:
            if self.tv:
                reduced = solve_reduced_varying(
                    self, weight, a0, off0, tolerance=min(tolerance, VARYING_TOLERANCE),
                    previous=previous, max_iterations=max(max_iterations, 100))
            else:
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

    def solver_settings(self, solver: str, certification: bool = False) -> tuple:
        """The options each solver is given (module doc, "Solvers"): SNOPT certifying a
        reduced-space optimum, or SNOPT and IPOPT solving the whole program."""
        limit = self.options.major_iterations_limit
        if certification or (solver == "snopt" and self.tv):
            # Time-varying programs have thousands of superbasics: at 1e-8 SNOPT ended in
            # numerical difficulties after 70 s on a 30 ms window it solves in 2 s at 1e-4.
            return SNOPT_SETTINGS + (("Major iterations limit", limit),)
        if solver == "snopt":
            return SNOPT_PROGRAM_SETTINGS + (("Major iterations limit", limit),)
        return IPOPT_SETTINGS + (("max_iter", limit),)

    def solve_program(self, weight: float, solver: str = "snopt",
                      guess: np.ndarray | None = None, raise_on_failure: bool = True,
                      certification: bool = False) -> FitSolution:
        """The whole DirectCollocation program solved by SNOPT or IPOPT from ``guess``
        (default ``cold_guess()``). ``FitError`` when the solver does not report success,
        unless ``raise_on_failure`` is False (a sweep keeps the point with its status).
        ``certification``: SNOPT's certification settings, for a guess at an optimum."""
        self._set_weight(weight)
        x0 = self.cold_guess() if guess is None else guess
        run = snopt.solve if solver == "snopt" else ipopt.solve
        result, report = run(self.prog, x0, self.solver_settings(solver, certification))
        name = SOLVER_NAMES[solver]
        if not report.success and raise_on_failure:
            raise FitError(f"{name} did not converge for weight {weight:g} on trial "
                           f"{self.trial.label}: {report.status} ({name} exit code "
                           f"{report.exit_code}: {report.exit_message})")
        solution = self.solution_from(result, weight)
        return dataclasses.replace(
            solution, status="converged" if report.success else report.status,
            solver=solver, report=report, solve_seconds=report.seconds,
            reduced_status="", reduced_iterations=0, reduced_seconds=0.0,
            start="cold" if guess is None else "warm (a given decision vector)")

    def solution_from(self, result, weight: float, march=None) -> FitSolution:
        """The FitSolution of a MathematicalProgramResult (statuses left empty)."""
        F = result.GetSolution(self.F).T
        a = result.GetSolution(self.a)
        e = None if self.e is None else result.GetSolution(self.e).T
        solution = self._make_solution(
            weight, a if a.ndim == 1 else a.T, result.GetSolution(self.offset), F,
            self.lref_nominal + MM * result.GetSolution(self.lref), march, excitations=e)
        if self.gamma is not None:
            solution.identified = {"srs_gamma": GAMMA_UNIT * float(result.GetSolution(
                self.gamma)[0])}
        return solution

    def decision_vector(self, solution: FitSolution) -> np.ndarray:
        """The decision vector of a solution of this program (a warm start for the
        neighbouring point of a sweep); the tendon-force rates from the trapezoidal defect's
        inverse are not kept, so they are taken by finite differences."""
        prog = self.prog
        x = self.cold_guess()
        F = solution.normalized_tendon_force
        prog.SetDecisionVariableValueInVector(self.F, F.T, x)
        prog.SetDecisionVariableValueInVector(self.dF, np.gradient(F, self.h, axis=0).T, x)
        a = solution.activations
        prog.SetDecisionVariableValueInVector(self.a, a if a.ndim == 1 else a.T, x)
        if self.e is not None and solution.excitations is not None:
            prog.SetDecisionVariableValueInVector(self.e, solution.excitations.T, x)
            prog.SetDecisionVariableValueInVector(self.da, np.gradient(a, self.h, axis=0).T,
                                                  x)
        prog.SetDecisionVariableValueInVector(self.offset, solution.mtu_offset_mm, x)
        prog.SetDecisionVariableValueInVector(
            self.lref, (solution.srs_reference - self.lref_nominal) / MM, x)
        return x

    def certify(self, solution: FitSolution) -> FitSolution:
        """Solve the full DirectCollocation program with SNOPT from a reduced-space
        solution; ``FitError`` if SNOPT does not report success."""
        self._set_weight(solution.weight)
        guess = self.full_vector(solution.activations, solution.mtu_offset_mm, solution.march)
        result, report = snopt.solve(self.prog, guess,
                                     self.solver_settings("snopt", certification=True))
        if not report.success:
            raise FitError(f"SNOPT did not converge for weight {solution.weight:g} on trial "
                           f"{self.trial.label}: {report.status} (SNOPT exit code "
                           f"{report.exit_code}: {report.exit_message})")
        certified = self.solution_from(result, solution.weight, solution.march)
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

    def _make_solution(self, weight, a, off, F, lref, march, excitations=None) -> FitSolution:
        p = self.p
        # A muscle never pushes; SNOPT may leave F~T a round-off below its bound of 0.
        check_no_push(np.where(F >= -COMPRESSION_TOLERANCE, 0.0, F) * p.max_isometric_force,
                      self.trial.muscles,
                      f"fit of trial {self.trial.label}, weight {weight:g}", self.times)
        torques = np.einsum("jnk,n,jn->jk", self.arms, p.max_isometric_force, F)
        c = self.trapezoid_weights()
        if a.ndim == 1:
            effort = float(np.sum(a ** 2))
        else:
            effort = float(c @ np.sum((a if excitations is None else excitations) ** 2, axis=1))
        return FitSolution(
            weight=weight, activations=a, times=self.times,
            tendon_force=F * p.max_isometric_force, normalized_tendon_force=F,
            mtu_length=self.lmt_rec + MM * off[None, :], mtu_velocity=self.vmt_rec,
            torques=torques, id_torques=self.id_torques, srs_reference=lref,
            status="", reduced_status="", reduced_iterations=0, reduced_seconds=0.0,
            snopt=None, solve_seconds=0.0,
            tracking_cost=float(np.sum(c[:, None] * (torques - self.id_torques) ** 2)),
            effort=effort, mtu_offset_mm=off, march=march, excitations=excitations)


def _is_identity(grad: np.ndarray) -> bool:
    """Drake's solvers pass the identity as the gradient of the binding's variables;
    a cheap test (diagonal ones, total sum n) avoids a dense product with it."""
    n = grad.shape[0]
    return bool(np.all(np.diagonal(grad) == 1.0) and grad.sum() == n)
