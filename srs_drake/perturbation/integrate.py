"""Integrating the perturbation Diagram: Radau IIA of order 5 (default) or a Drake integrator.

The perturbed standing model is stiff: a slack muscle at its minimum activation
has a tiny force-velocity damping (tendon-force eigenvalues near -4e4 1/s,
gluteus maximus at the posture), and with SRS every active fiber is held by a
stiff spring in series with its tendon. An explicit method is confined to steps
near 0.07 ms (RK3: about 1500 steps for 100 ms at any accuracy).

``radau5`` (default): the three-stage Radau IIA method of order 5 with
Hairer and Wanner's error estimate for stiff problems (Hairer E, Wanner G,
Solving Ordinary Differential Equations II, 2nd ed., Springer 1996, section
IV.8), as implemented by ``scipy.integrate.solve_ivp(method="Radau")``, on the
Diagram's ``EvalTimeDerivatives`` (finite-difference Jacobian, reused across
steps). Tolerances: ``rtol = accuracy`` and ``atol = accuracy / 100`` on every
state (angles in rad, velocities in rad/s or m/s, normalized tendon forces).
States between steps come from the method's own continuous extension (its
collocation polynomial).

Accuracy and cost, measured by ``python benchmarks/accuracy.py`` (the 100 ms backward
SRS perturbation, standing2d, kT x1): the angle change at 100 ms at accuracy 1e-3
differs from the 1e-6 run's by 4.5e-5 (ankle), 1.1e-4 (knee) and 1.8e-5 (hip), relative;
1e-6 takes 685 derivative evaluations against 373 (1.84x; 72 steps against 18). Its
wall time was 1.6x in the least loaded of three runs on the shared 2-core machine (0.67 s
against 0.43 s, each best of three); under load the ratio scattered from 0.9 to 2.1.

Drake's integrators (``radau3``, ``runge_kutta3``, ... by the names of
``ResetIntegratorFromFlags``) run the Diagram in Drake's ``Simulator``, feedback runs
included: the Simulator performs the delay line's periodic discrete updates itself; the
states on the sample grid come from the integrator's own dense output (Drake's Hermite
interpolation of its steps), the discrete state from a monitor at every step. Measured on this model
(SPEC 7): ``radau3`` at target 1e-4 gives the error of scipy's Radau IIA at 1e-3 in about
2x the time (36 steps); at 1e-6 its steps collapse to about 3e-6 s because it keeps
reusing a Jacobian and iteration matrix formed at a much larger step: with that reuse
switched off (possible only by writing the integrator's private memory, in a diagnostic),
1e-6 takes 158 steps. pydrake 1.51 exposes neither ``set_reuse`` nor the choice of the
Jacobian scheme, and its automatic (AutoDiff) Jacobian crashes with the package's Python
systems. The SRS kink is not the cause: a smoothed law changes nothing.

What the report counts (``Integration.report``): ``derivative_evaluations`` is every
evaluation of the Diagram's time derivatives the integration made (each one
``CalcTimeDerivatives`` of the whole Diagram), on every path:

* radau5: the calls of ``solve_ivp``'s right-hand side, the finite-difference Jacobian's
  included (``jacobian_derivative_evaluations``; scipy's own ``nfev`` leaves them out);
* a Drake integrator: Drake's ``get_num_derivative_evaluations`` (its finite-difference
  Jacobians' included; ``jacobian_derivative_evaluations`` and ``jacobian_evaluations``
  from its statistics, implicit integrators only).

A Diagram with a periodic discrete update (the delay line of a feedback run, every
``sample_period``) is integrated by radau5 with the method of steps: at each sample time
``t_k`` the Diagram's forced discrete updates run on the state there (what Drake's
Simulator does for a periodic update at ``t_k``), then the continuous state is integrated
to ``t_{k+1}`` with the discrete state held; the finite-difference Jacobian of one segment
starts the next (the held input changes little from one sample to the next; a Newton
iteration that stalls on it makes the integrator ask for a fresh one), and so does the
step size.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from srs_drake.errors import BodyFellError, PhysicalOutcomeError, SrsDrakeError
from srs_drake.muscle.validation import MuscleTooShortError

RADAU5 = "radau5"
ABSOLUTE_TOLERANCE_RATIO = 1e-2  # atol = accuracy * this
DRAKE_MINIMUM_STEP = "Error control wants to select step smaller than minimum allowed"
"""The start of the message of Drake's integrators when their step size collapses."""


class IntegrationError(PhysicalOutcomeError):
    """The integrator stopped before the end of the simulation on the stiff dynamics: its
    step size fell below what it can take, or its Newton iteration reached a non-finite
    state (a physical outcome, ``errors`` module doc)."""


@dataclasses.dataclass(frozen=True)
class Integration:
    """States on the sample grid and what the integrator reported. ``seconds``: the wall
    time of the integrator's own call(s), nothing before or after them: ``solve_ivp`` (each
    segment's, with a delay line) on the radau5 path, ``Simulator.Initialize`` and
    ``AdvanceTo`` on Drake's. ``report["derivative_evaluations"]``: every evaluation of the
    Diagram's time derivatives the integration made (module doc). ``discrete_states``: with
    a periodic discrete update, what the discrete state held at each sample time (the value
    after the update at that time), else None."""

    times: np.ndarray  # the sample grid
    states: np.ndarray  # (num states, len(times))
    seconds: float  # the integrator's calls only (class doc)
    steps: int  # accepted steps
    report: dict  # scheme, tolerances, counts from the integrator
    discrete_states: np.ndarray | None = None  # (num discrete, len(times))


def integrate(diagram, context, duration: float, grid: np.ndarray, scheme: str = RADAU5,
              accuracy: float = 1e-3, max_step: float = 1e-2, scratch=None,
              sample_period: float | None = None, jacobian=None) -> Integration:
    """Integrate from ``context`` (its time, state and parameters at onset) to ``duration``
    after it and return the states at the times of ``grid`` after onset (module doc).
    ``context`` is left at the end. ``scratch``: a Context of ``diagram`` to evaluate
    derivatives in on the radau5 path (made if None). ``sample_period``: the period of the
    Diagram's discrete update (a delay line), None if it has none. ``jacobian``: on the
    radau5 path, a factory ``jacobian(rhs) -> J(t, x)`` of the dynamics' Jacobian, its
    derivatives evaluated by ``rhs`` (``TimeDerivatives``); None: forward differences over
    every state (scipy's own without a delay line)."""
    grid = np.asarray(grid, dtype=float)
    if sample_period is not None and not (np.isfinite(sample_period) and sample_period > 0):
        raise SrsDrakeError(f"sampling period must be positive, got {sample_period!r}")
    if scheme == RADAU5:
        return _integrate_radau5(diagram, context, duration, grid, accuracy, max_step,
                                 scratch, sample_period, jacobian)
    return _integrate_drake(diagram, context, duration, grid, scheme, accuracy, max_step,
                            sample_period)


def _report(scheme: str, method: str, accuracy_settings: dict, max_step: float, steps: int,
            evaluations: int, **counts) -> dict:
    """The integrator's report, the same keys on every path (module doc)."""
    return {"scheme": scheme, "method": method, **accuracy_settings, "max_step_s": max_step,
            "steps": int(steps), "derivative_evaluations": int(evaluations),
            **{k: int(v) for k, v in counts.items() if v is not None}}


def _integrate_radau5(diagram, context, duration, grid, accuracy, max_step, scratch,
                      period, jacobian_factory=None) -> Integration:
    from scipy.integrate import solve_ivp

    t0 = context.get_time()
    x = context.get_continuous_state_vector().CopyToVector()
    eval_context = scratch if scratch is not None else diagram.CreateDefaultContext()
    eval_context.SetTimeStateAndParametersFrom(context)
    rhs = TimeDerivatives(diagram, eval_context)
    atol = accuracy * ABSOLUTE_TOLERANCE_RATIO
    states = np.empty((x.size, grid.size))
    sampled = period is not None
    segments = int(np.ceil(duration / period - 1e-9)) if sampled else 1
    ends = t0 + (np.minimum(np.arange(segments + 1) * period, duration) if sampled
                 else np.array([0.0, duration]))
    held = discrete = None
    if sampled:
        discrete = diagram.AllocateDiscreteVariables()
        held = np.empty((context.get_discrete_state_vector().size(), grid.size))
    jacobian = None  # scipy's own forward differences
    if jacobian_factory is not None or sampled:
        jacobian = _ReusedJacobian(rhs, None if jacobian_factory is None
                                   else jacobian_factory(rhs))
    counts = {"steps": 0, "nlu": 0, "njev": 0, "nfev": 0}
    first_step = None
    seconds = 0.0  # the solve_ivp calls only
    for k in range(segments):
        ta, tb = ends[k], ends[k + 1]
        if sampled:
            context.SetTime(ta)
            context.SetContinuousState(x)
            diagram.CalcForcedDiscreteVariableUpdate(context, discrete)
            context.SetDiscreteState(discrete)
            eval_context.SetTimeStateAndParametersFrom(context)
            jacobian.reuse_next = True
        start = time.perf_counter()
        sol = solve_ivp(rhs, (ta, tb), x, method="Radau", rtol=accuracy, atol=atol,
                        max_step=max_step, dense_output=True, jac=jacobian,
                        first_step=None if first_step is None else min(first_step, tb - ta))
        seconds += time.perf_counter() - start
        if sol.status != 0:
            raise rhs.stopped(f"Radau IIA (order 5) stopped at t = {sol.t[-1]:.6g} s: "
                              f"{sol.message}")
        inside = (t0 + grid >= ta - 1e-12) & ((t0 + grid < tb - 1e-12) | (k == segments - 1))
        states[:, inside] = sol.sol(t0 + grid[inside])
        if sampled:
            held[:, inside] = context.get_discrete_state_vector().CopyToVector()[:, None]
        steps = np.diff(sol.t)
        # Try the whole next segment in one step; the error control shortens it if need be.
        first_step = float(max(steps.max() * 10.0, period)) if sampled else None
        for key, value in (("steps", steps.size), ("nlu", sol.nlu), ("njev", sol.njev),
                           ("nfev", sol.nfev)):
            counts[key] += int(value)
        x = sol.y[:, -1]
    context.SetTime(t0 + duration)
    context.SetContinuousState(x)
    method = ("Radau IIA order 5 (scipy.integrate.solve_ivp, method='Radau'; Hairer and "
              "Wanner 1996)" + (" between the delay line's sample times (method of steps)"
                                if sampled else ""))
    settings = {"rtol": accuracy, "atol": atol,
                **({"sample_period_s": period, "segments": segments} if sampled else {})}
    if jacobian is not None:
        jacobian_calls, jacobians = jacobian.calls, jacobian.computed
    else:  # scipy's nfev leaves out the calls of its finite-difference Jacobian
        jacobian_calls, jacobians = rhs.calls - counts["nfev"], counts["njev"]
    report = _report(RADAU5, method, settings, max_step, counts["steps"], rhs.calls,
                     jacobian_derivative_evaluations=jacobian_calls,
                     jacobian_evaluations=jacobians, lu_decompositions=counts["nlu"],
                     nonfinite_derivative_evaluations=rhs.nonfinite)
    return Integration(grid, states, seconds, counts["steps"], report, held)


class _ReusedJacobian:
    """The Jacobian for ``solve_ivp``'s ``jac``: ``compute(t, y)`` (None: forward
    differences over every state of ``rhs``), handed back once, unchanged, when
    ``reuse_next`` is set (the first call of the next segment of the method of steps),
    computed afresh otherwise. ``calls``: the evaluations it made; ``computed``: the
    Jacobians it computed."""

    def __init__(self, rhs: TimeDerivatives, compute=None):
        self.rhs = rhs
        self.compute = compute if compute is not None else self._forward_differences
        self.J: np.ndarray | None = None
        self.reuse_next = False
        self.calls = 0
        self.computed = 0

    def __call__(self, t, y):
        if self.reuse_next and self.J is not None:
            self.reuse_next = False
            return self.J
        before = self.rhs.calls
        self.J = self.compute(t, y)
        self.computed += 1
        self.calls += self.rhs.calls - before
        return self.J

    def _forward_differences(self, t, y):
        f0 = self.rhs(t, y)
        J = np.empty((y.size, y.size))
        h = 1e-8 * np.maximum(np.abs(y), 1e-3)  # forward differences, sqrt(eps) scale
        for j in range(y.size):
            yj = y.copy()
            yj[j] += h[j]
            J[:, j] = (self.rhs(t, yj) - f0) / h[j]
        return J


class TimeDerivatives:
    """``f(t, x)``: the Diagram's continuous-state derivatives, evaluated in
    ``eval_context`` (its discrete state and parameters as they are there), one
    ``EvalTimeDerivatives`` per call after setting the time and state (so one
    ``CalcTimeDerivatives`` of the Diagram each), counted in ``calls``.

    What stops the integration: a muscle-tendon unit too short for its tendon is the
    body's fall (``BodyFellError``); a non-finite state (the Newton iteration diverged)
    an ``IntegrationError``. Any other error propagates as it is. Derivatives that are not
    finite at a finite state go back to the integrator, which rejects that trial step
    (scipy's Radau does); they are counted in ``nonfinite``, and a solve that then stops
    is not a physical outcome but a ``FloatingPointError`` (``stopped``): the muscle
    model's guards keep its derivatives finite, so they point to a bug."""

    def __init__(self, diagram, eval_context):
        self.diagram, self.eval_context = diagram, eval_context
        self.calls = 0
        self.nonfinite = 0
        self.first_nonfinite_time: float | None = None

    def __call__(self, t, x):
        if not np.all(np.isfinite(x)):
            raise IntegrationError(f"at t = {t:.4g} s of the simulation: the integrator's "
                                   "Newton iteration reached a non-finite state")
        self.eval_context.SetTime(t)
        self.eval_context.SetContinuousState(x)
        self.calls += 1
        try:
            xdot = self.diagram.EvalTimeDerivatives(self.eval_context).CopyToVector()
        except MuscleTooShortError as err:
            raise BodyFellError(f"at t = {t:.4g} s of the simulation the body has fallen: "
                                f"{err}") from None
        if not np.all(np.isfinite(xdot)):
            self.nonfinite += 1
            if self.first_nonfinite_time is None:
                self.first_nonfinite_time = float(t)
        return xdot

    def stopped(self, message: str) -> Exception:
        """The error for a solve that stopped early (class doc)."""
        if self.nonfinite:
            return FloatingPointError(
                f"{message}, after {self.nonfinite} evaluation(s) of the Diagram's time "
                f"derivatives that were not finite at a finite state (the first at t = "
                f"{self.first_nonfinite_time:.6g} s): not a physical outcome")
        return IntegrationError(message)


def _integrate_drake(diagram, context, duration, grid, scheme, accuracy, max_step,
                     period) -> Integration:
    simulator = Simulator(diagram, context)
    integrator = ResetIntegratorFromFlags(simulator, scheme, max_step)
    integrator.set_target_accuracy(accuracy)
    steps_seen = _StepRecord(diagram)
    simulator.set_monitor(steps_seen)
    t0 = context.get_time()
    start = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(t0 + duration)
    except MuscleTooShortError as err:
        raise BodyFellError(f"at t = {context.get_time():.4g} s of the simulation the body "
                            f"has fallen: {err}") from None
    except RuntimeError as err:
        if not str(err).startswith(DRAKE_MINIMUM_STEP):
            raise
        raise IntegrationError(f"Drake {scheme} stopped at t = {context.get_time():.6g} s: "
                               f"{err}") from None
    seconds = time.perf_counter() - start
    states, held = steps_seen.sample(t0 + grid, period is not None)
    statistics = dict(integrator.GetStatisticsSummary())
    counts = {name: statistics.get(key) for key, name in (
        ("integrator_num_derivative_evaluations_for_jacobian",
         "jacobian_derivative_evaluations"),
        ("integrator_num_jacobian_evaluations", "jacobian_evaluations"))}  # implicit only
    drake_calls = int(integrator.get_num_derivative_evaluations())
    method = (f"Drake {scheme} (Simulator), cubic Hermite interpolation between its steps"
              + ("; the delay line's periodic updates by the Simulator" if period else ""))
    settings = {"target_accuracy": accuracy, **({"sample_period_s": period} if period else {})}
    steps = integrator.get_num_steps_taken()
    report = _report(scheme, method, settings, max_step, steps,
                     drake_calls + steps_seen.evaluations,
                     integrator_derivative_evaluations=drake_calls,
                     interpolation_derivative_evaluations=steps_seen.evaluations, **counts)
    return Integration(grid, states, seconds, int(steps), report, held)


class _StepRecord:
    """The Simulator's monitor: at the end of every step (and at the start), the time, the
    continuous and discrete state and the time derivatives there (one evaluation of the
    Diagram, counted in ``evaluations``), for the cubic Hermite interpolation of each step
    onto the sample grid (``sample``): recorded outputs, no pass over the Diagram afterwards
but the derivative at a step's start where a periodic update changed it."""

    def __init__(self, diagram):
        self.diagram = diagram
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.discrete: list[np.ndarray] = []
        self.rates: list[np.ndarray] = []
        self.evaluations = 0
        self._scratch = None

    def __call__(self, ctx):
        self.times.append(ctx.get_time())
        self.states.append(ctx.get_continuous_state_vector().CopyToVector())
        self.discrete.append(ctx.get_discrete_state_vector().CopyToVector()
                             if ctx.num_discrete_state_groups() else np.zeros(0))
        self.rates.append(self.diagram.EvalTimeDerivatives(ctx).CopyToVector())
        self.evaluations += 1
        if self._scratch is None:
            self._scratch = self.diagram.CreateDefaultContext()
            self._scratch.SetTimeStateAndParametersFrom(ctx)
        return EventStatus.Succeeded()

    def _rate(self, t, x, d) -> np.ndarray:
        self._scratch.SetTime(t)
        self._scratch.SetContinuousState(x)
        self._scratch.SetDiscreteState(d)
        self.evaluations += 1
        return self.diagram.EvalTimeDerivatives(self._scratch).CopyToVector()

    def sample(self, times: np.ndarray, sampled: bool):
        """States at ``times`` (cubic Hermite on each step, with the derivatives of the
        discrete state held over that step: a periodic update at a step's start changes
        the derivative there, evaluated afresh) and the discrete state held at each (the
        value the step after it started with; the last step's at the end)."""
        t = np.asarray(self.times)
        keep = np.concatenate([np.diff(t) > 1e-15, [True]])  # the last record at a time
        t = t[keep]
        X = np.asarray(self.states)[keep].T
        D = np.asarray(self.discrete)[keep].T
        R = np.asarray(self.rates)[keep].T
        if t.size < 2:
            return (np.repeat(X[:, :1], times.size, axis=1),
                    D[:, [0] * times.size] if sampled else None)
        start_rates = R[:, :-1].copy()  # at each step's start, with the step's held value
        changed = np.flatnonzero(np.any(D[:, 1:] != D[:, :-1], axis=0))
        for j in changed:
            start_rates[:, j] = self._rate(t[j], X[:, j], D[:, j + 1])
        j = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 2)
        h = t[j + 1] - t[j]
        s = np.clip((times - t[j]) / h, 0.0, 1.0)
        h10, h01, h11 = s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        # h00 = 1 - h01, written so that a state that does not change stays exactly as is
        states = (X[:, j] + h01 * (X[:, j + 1] - X[:, j])
                  + h * (h10 * start_rates[:, j] + h11 * R[:, j + 1]))
        return states, (D[:, j + 1] if sampled else None)
