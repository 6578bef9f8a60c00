"""One perturbed-standing Diagram, run for many parameter sets.

``PerturbationRunner(model)`` builds the Diagram of a model once; ``run(options)``
sets everything a cell may change in the Context (the muscle parameters, the
platform's trajectory, the baseline activations and the balance force) and
integrates. What does not change between cells is computed once per runner: the
posture's geometry (MTU lengths, moment arms, gravity forces, at the posture and at
the 0.1 deg dorsiflexion of the stiffness measure), the weight moment ``mgh`` and,
per muscle-parameter set, the least-effort baseline. ``simulate_perturbation`` is
a fresh runner's ``run``, so a sweep's cell and ``srs-drake perturb`` compute the
same numbers.

Scaled baselines (``activation_scale = s``, for sensitivity studies): the muscles
hold ``s`` times the least-effort activations, and the torque they then miss to
hold the posture, ``-(R^T F(s a) + tau_g)`` on the balanced coordinates, is applied
as a constant generalized force (``balance_generalized_force``), standing for the
support that the rest of the body would give. At ``s = 1`` that force is zero and
the cell is the plain perturbation.
"""

from __future__ import annotations

import time

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle import mechanics
from srs_drake.muscle.equilibrium import equilibrate
from srs_drake.muscle.validation import MusclePushesError, check_no_push
from srs_drake.perturbation.balance_response import balance_summary, base_of_support
from srs_drake.perturbation.baseline import BaselineActivations, solve_baseline_activations
from srs_drake.perturbation.diagram import PLATFORM_JOINT, build_perturbation_diagram
from srs_drake.perturbation.feedback_gains import (
    FeedbackGains,
    default_gains,
    load_feedback_gains,
)
from srs_drake.perturbation.integrate import RADAU5, integrate
from srs_drake.perturbation.jacobian import StructuredJacobian
from srs_drake.perturbation.measures import measure_run
from srs_drake.perturbation.options import (
    JOINTS,
    MAX_FEEDBACK_DELAY,
    REPORT_TIMES,
    STIFFNESS_ROTATION,
    PerturbationOptions,
    muscle_parameters_for,
    platform_trajectory,
)
from srs_drake.perturbation.platform import RampAndHold
from srs_drake.perturbation.result import PerturbationResult
from srs_drake.perturbation.standing import (
    mass_above_ankle,
    mgh_above_ankle,
    posture_geometry,
    warn_if_out_of_balance,
)

RAMP_SEGMENTS = 8
"""Segments of the designed ramp-and-hold (seven phases and the hold)."""


class PerturbationRunner:
    """The Diagram of ``model`` and the Context it runs every cell in (module doc).
    ``platform_segments``: the most segments a cell's platform trajectory may have.
    ``excitation_dynamics``: the held activations pass through ``ActivationDynamics``
    (as excitations) on their way to the muscles; held at the activation, the
    excitation keeps it exactly (a check of the chain that feedback runs use)."""

    def __init__(self, model: str = "standing2d", platform_segments: int = RAMP_SEGMENTS,
                 excitation_dynamics: bool = False):
        self.model_name = model
        self.setup = build_perturbation_diagram(model, None, RampAndHold().trajectory(0.1),
                                                platform_segments=platform_segments,
                                                excitation_dynamics=excitation_dynamics)
        self.context = self.setup.diagram.CreateDefaultContext()
        self.eval_context = self.setup.diagram.CreateDefaultContext()
        description = self.setup.model.description
        info = description.meta.get("standing_posture")
        if not info:
            raise SrsDrakeError(f"model {model} has no standing posture in its model.json")
        self.posture = dict(info["coordinates_rad"])
        self.geometry = posture_geometry(self.setup, self.posture)
        rotated = dict(self.posture)
        rotated[JOINTS["ankle"]] = self.posture[JOINTS["ankle"]] + STIFFNESS_ROTATION
        self.rotated_geometry = posture_geometry(self.setup, rotated)
        self.mgh = mgh_above_ankle(self.setup, self.posture)
        self.balanced = tuple(c for c in self.setup.model.free_coordinates()
                              if c != PLATFORM_JOINT)
        self._columns = [self.setup.model.velocity_index(c) for c in self.balanced]
        self._baselines: dict[bytes, BaselineActivations] = {}
        self._platform_segments = platform_segments
        self._setups: dict[tuple, tuple] = {}  # other Diagrams, by (period, held)

    def hold_for(self, options: PerturbationOptions) -> tuple[str, ...]:
        """The coordinates ``options`` holds still: by default, with feedback, all but the
        ankle. The feedback law acts on the COM through the ankle, as in Welch and Ting's
        inverted pendulum on a moving cart; the knee and hip of the standing model have no
        feedback of their own and buckle without it. Sorted: the order does not matter."""
        if options.hold is not None:
            return tuple(sorted(options.hold))
        if options.feedback is None:
            return ()
        return tuple(sorted(c for c in self.balanced if c != JOINTS["ankle"]))

    def setup_for(self, period: float | None, held: tuple[str, ...]):
        """The Diagram (with its run and scratch Contexts) for a delay line sampled every
        ``period`` s (None: no feedback) and coordinates ``held``, built once."""
        if period is None and not held:
            return self.setup, self.context, self.eval_context
        key = (period, held)
        if key not in self._setups:
            setup = build_perturbation_diagram(
                self.model_name, None, RampAndHold().trajectory(0.1),
                platform_segments=self._platform_segments,
                feedback=None if period is None else (period, MAX_FEEDBACK_DELAY), held=held)
            self._setups[key] = (setup, setup.diagram.CreateDefaultContext(),
                                 setup.diagram.CreateDefaultContext())
        return self._setups[key]

    def ankle_torque_per_activation(self, params) -> np.ndarray:
        """Each muscle's ankle torque per unit activation at the posture, isometric:
        ``|r| F0 fL(lM) cos(alpha)`` with the fiber at its static equilibrium for the
        least-effort baseline (N m)."""
        lMT, R, _, _ = self.geometry
        a = self.least_effort(params).activations
        F = mechanics.static_equilibrium(lMT, a, params)
        g = mechanics.geometry(F, lMT, params)
        fl = mechanics.fiber_elements(g.fiber_length, params,
                                      reference="captured").active_force_length
        k = self.setup.model.velocity_index(JOINTS["ankle"])
        return np.abs(R[:, k]) * params.max_isometric_force * fl * g.cos_pennation

    def feedback_gains(self, options: PerturbationOptions, params) -> FeedbackGains:
        """The gains of ``options`` (the package's default or a file), scaled and with the
        delay ``options`` asks for."""
        from pathlib import Path

        if options.feedback == "default":
            plant = self.setup.plant
            mass = mass_above_ankle(self.setup.model)
            g = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
            gains = default_gains(params.names, self.ankle_torque_per_activation(params), mass, g)
        else:
            gains = load_feedback_gains(Path(options.feedback), params.names)
        if gains.delay > MAX_FEEDBACK_DELAY:
            raise SrsDrakeError(f"feedback gains ({gains.source}): delay {gains.delay:g} s is "
                                f"longer than {MAX_FEEDBACK_DELAY:g} s")
        if options.feedback_gain_scale != 1.0:
            gains = gains.scaled(options.feedback_gain_scale)
        if options.feedback_delay is not None:
            gains = gains.with_delay(options.feedback_delay)
        return gains

    # -- pieces of a cell ----------------------------------------------------------------
    def least_effort(self, params) -> BaselineActivations:
        """The least-effort baseline of ``params``, solved once per parameter set. The SRS
        constants are left out of the key: at the isometric onset the SRS element sits at
        its reference and carries no force, so the baseline does not depend on them."""
        key = params.replace(srs_gamma=0.0, srs_delta=1.0).as_key()
        if key not in self._baselines:
            lMT, R, tau_g, _ = self.geometry
            self._baselines[key] = solve_baseline_activations(
                params, lMT, R[:, self._columns], tau_g[self._columns], self.balanced)
        return self._baselines[key]

    def baseline(self, params, options: PerturbationOptions) -> tuple[BaselineActivations,
                                                                        np.ndarray]:
        """The cell's baseline activations and the constant balance force (nv)."""
        lMT, R, tau_g, _ = self.geometry
        nv = self.setup.plant.num_velocities()
        balance = np.zeros(nv)
        if options.activations is None and options.activation_scale == 1.0:
            return self.least_effort(params), balance
        if options.activations is not None:
            act = np.asarray(options.activations, dtype=float)
            if act.shape != (params.size,):
                raise SrsDrakeError(f"activations: expected {params.size} values, one per "
                                    f"muscle ({', '.join(params.names)}), got {act.shape}")
            how = "given"
        else:
            act = options.activation_scale * self.least_effort(params).activations
            if np.any(act > 1.0):
                m = params.names[int(np.argmax(act))]
                raise SrsDrakeError(f"activation_scale {options.activation_scale:g} takes "
                                    f"muscle {m!r} above activation 1")
            how = f"least effort x {options.activation_scale:g}"
        F = mechanics.static_equilibrium(lMT, act, params, names=params.names)
        muscle_torques = R[:, self._columns].T @ (params.max_isometric_force * F)
        baseline = BaselineActivations(act, F, params.max_isometric_force * F, self.balanced,
                                       muscle_torques, tau_g[self._columns], how, how)
        if options.activations is not None:
            warn_if_out_of_balance(baseline, self.model_name)
        else:
            balance[self._columns] = -(muscle_torques + tau_g[self._columns])
        return baseline, balance

    def ankle_stiffness(self, params, activations) -> float:
        """Static ankle stiffness ``-d tau_ankle / d theta`` [N m/rad] for a 0.1 deg
        dorsiflexion with activations held: each muscle goes to a new static equilibrium
        with its SRS reference kept at the posture."""
        lMT0, R0, _, _ = self.geometry
        lMT1, R1, _, _ = self.rotated_geometry
        F0 = mechanics.static_equilibrium(lMT0, activations, params)
        lM0 = mechanics.geometry(F0, lMT0, params).fiber_length
        held = params.replace(srs_reference_fiber_length=lM0, onset_activation=activations)
        F1 = mechanics.static_equilibrium(lMT1, activations, held, capture_reference=False)
        k = self.setup.model.velocity_index(JOINTS["ankle"])
        tau0 = R0[:, k] @ (params.max_isometric_force * F0)
        tau1 = R1[:, k] @ (params.max_isometric_force * F1)
        return float(-(tau1 - tau0) / STIFFNESS_ROTATION)

    # -- a cell -------------------------------------------------------------------------
    def run(self, options: PerturbationOptions, trajectory=None) -> PerturbationResult:
        """One forward simulation (``simulate_perturbation``'s doc), with the linear
        algebra on one thread: the stiff integration amplifies the last-bit differences
        between BLAS thread counts (6e-8 deg at 100 ms), and Dask workers run BLAS on one
        thread, so every process computes the same numbers. scipy's BLAS (the radau5
        path's LU factorizations) is loaded first: a library loaded inside the block is not
        limited, so the first run of a process would otherwise factorize on every thread
        (measured: its ankle angle change at 100 ms differed from every later run's by
        2e-9 deg)."""
        from threadpoolctl import threadpool_limits

        if options.integrator == RADAU5:
            import scipy.linalg  # noqa: F401  (loads scipy's BLAS before the limit)
        with threadpool_limits(limits=1, user_api="blas"):
            return self._run(options, trajectory)

    def _run(self, options: PerturbationOptions, trajectory=None) -> PerturbationResult:
        total_start = time.perf_counter()
        if options.model != self.model_name:
            raise SrsDrakeError(f"this runner holds model {self.model_name}, not "
                                f"{options.model}")
        params = muscle_parameters_for(options.model, options)
        gains = None if options.feedback is None else self.feedback_gains(options, params)
        held = self.hold_for(options)
        setup, context, scratch = self.setup_for(
            None if gains is None else gains.sample_period, held)
        if trajectory is None:  # the caller may have read and checked it already
            trajectory = platform_trajectory(options)
        baseline, balance = self.baseline(params, options)
        setup.diagram.SetDefaultContext(context)  # state and parameters, not the time
        context.SetTime(0.0)
        lMT, _, _, q0 = self.geometry
        setup.platform_source.set_trajectory(
            setup.platform_source.GetMyMutableContextFromRoot(context), trajectory)
        setup.activation_source.get_mutable_source_value(
            setup.activation_source.GetMyMutableContextFromRoot(context)).set_value(
            baseline.activations)
        setup.balance_source.get_mutable_source_value(
            setup.balance_source.GetMyMutableContextFromRoot(context)).set_value(balance)
        muscle_context = setup.muscles.GetMyMutableContextFromRoot(context)
        setup.muscles.set_parameters(muscle_context, params)
        setup.plant.SetPositions(setup.plant.GetMyMutableContextFromRoot(context), q0)
        equilibrate(setup.muscles, muscle_context, activation=baseline.activations,
                    mtu_length=lMT)
        if setup.activation_dynamics is not None:
            setup.activation_dynamics.set_activation(
                setup.activation_dynamics.GetMyMutableContextFromRoot(context),
                baseline.activations)
        if gains is not None:
            _start_feedback(setup, context, gains, baseline.activations, params)
        n = int(round(options.duration / options.sample_period))
        grid = np.unique(np.concatenate([np.linspace(0.0, options.duration, n + 1),
                                         [t for t in REPORT_TIMES if t <= options.duration]]))
        run = integrate(setup.diagram, context, options.duration, grid, options.integrator,
                        options.integrator_accuracy, options.max_step, scratch=scratch,
                        sample_period=None if gains is None else gains.sample_period,
                        jacobian=lambda rhs: StructuredJacobian(setup, rhs))
        result = measure_run(setup, context, run, options, params, scratch,
                             feedback=gains is not None)
        result.baseline, result.posture = baseline, self.posture
        if gains is not None:
            result.feedback["gains"] = gains
            result.feedback["held"] = held
            info = setup.model.description.meta["standing_posture"]
            result.feedback["measures"] = balance_summary(
                result, float(info["com_anterior_of_ankle_m"]),
                base_of_support(setup.model, self.posture))
        check_no_push(result.tendon_force, params.names, f"perturbation ({options.label()})",
                      result.time, error=MusclePushesError)
        result.integration_seconds = run.seconds
        result.ankle_stiffness_nm_per_rad = self.ankle_stiffness(params, baseline.activations)
        result.mgh = self.mgh
        result.ankle_stiffness_mgh = result.ankle_stiffness_nm_per_rad / result.mgh
        result.balance_generalized_force = {c: float(balance[i]) for c, i in
                                            zip(self.balanced, self._columns)}
        result.total_seconds = time.perf_counter() - total_start
        return result


def _start_feedback(setup, context, gains: FeedbackGains, baseline, params) -> None:
    """The feedback's parameters and the delay line's history at onset: the body at rest
    in its posture, so the delayed COM displacement, velocity and acceleration are zero."""
    law_context = setup.feedback.GetMyMutableContextFromRoot(context)
    setup.feedback.set_law(law_context, baseline=baseline, gains=gains.gains,
                           signs=gains.signs, min_activation=params.min_activation)
    delay_context = setup.delay.GetMyMutableContextFromRoot(context)
    setup.delay.set_delay(delay_context, gains.delay)
    setup.delay.fill(delay_context, np.zeros(3))
    com_context = setup.com_kinematics.GetMyMutableContextFromRoot(context)
    setup.com_kinematics.set_reference(com_context, 0.0)
    x_onset = setup.com_kinematics.get_output_port().Eval(com_context)[0]
    setup.com_kinematics.set_reference(com_context, x_onset)


def simulate_perturbation(options: PerturbationOptions) -> PerturbationResult:
    """One forward simulation (``PerturbationRunner.run``), by a fresh runner.
    ``CompressiveForceError`` if any muscle's tendon force is negative at any sample (a
    muscle never pushes)."""
    start = time.perf_counter()
    trajectory = platform_trajectory(options)  # a bad platform file before any build
    segments = trajectory.get_number_of_segments()
    runner = PerturbationRunner(options.model, platform_segments=max(segments, RAMP_SEGMENTS))
    result = runner.run(options, trajectory)
    result.total_seconds = time.perf_counter() - start  # the Diagram's build included
    return result
