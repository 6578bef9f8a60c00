"""A synthetic trial of the whole balance response: a feedback run's torques (issue 20).

``feedback-backward`` / ``feedback-forward``: the standing2d model's forward simulation of
a platform translation with delayed center-of-mass feedback to the muscles' excitations
(``srs_drake.perturbation``), exactly what ``srs-drake perturb --feedback default
--duration 0.6`` runs (the package's default gains, delay 0.1 s sampled every 5 ms, every
coordinate but the ankle held, the designed ramp-and-hold, SRS on, the least-effort
baseline at onset) except for two settings a fit needs: the smooth SRS law of width
``synthetic.SRS_SMOOTHING_WIDTH`` (the fit's law, so a smooth fit can recover the
activations exactly) and integrator accuracy 1e-6 (as ``synthetic.py``; against the CLI's
1e-3, measured on the 600 ms backward run: activations differ by up to 1.3e-4, muscle
torques by up to 0.39 N m).

What the trial holds, on the simulation's own samples:

* ``id_torques``: the muscles' generalized forces ``tau = R^T F_T`` about hip flexion, knee
  and ankle (``MuscleActuation``; the muscles are the only actuators), as
  ``synthetic.py``; the held hip and knee have their muscle torques too (the lock's force
  is not a muscle's);
* ``mtu_length`` and ``moment_arms``: ``MusclePaths`` along the simulated motion
  (``synthetic._paths_along``);
* ``meta["true_activations_over_time"]``: ``{"time": (T,), "activations": (T, N)}``, the
  simulation's activation *states* (the output of ``ActivationDynamics``);
  ``meta["true_excitations_over_time"]`` the excitations the feedback law gave (piecewise
  constant: the delay line holds its sample for 5 ms);
  ``meta["tendon_force_over_time"]`` the tendon forces ``F_T`` [N] the simulation recorded;
* ``meta["activation_dynamics"]``: the forward model's law and constants
  (``srs_drake.muscle.activation``; De Groote et al. 2016 eq. 1-2)::

      da/dt = [ (f + 1/2) / (tau_a (1/2 + 3/2 a)) + (1/2 - f) (1/2 + 3/2 a) / tau_d ] (e - a)
      f     = 1/2 tanh(b (e - a)),    tau_a = 15 ms, tau_d = 60 ms, b = 10

  with the excitation ``e`` held piecewise constant by the delay line (5 ms), clipped to
  ``[a_min, 1]`` by the feedback law (``a_min = 0.01``). De Groote et al. (2016) published
  ``b = 0.1``, which is still the default of OpenSim 4.6's ``DeGrooteFregly2016Muscle``
  (``activation_dynamics_smoothing``; its header recommends 10 for rates closer to the time
  constants); this package uses 10. A fit must use b = 10: replaying the 600 ms forward
  run's excitations through b = 0.1 misses its tibialis anterior activation by 0.028 RMS
  (0.12 at most), more than the fit's 0.02 (``tests/test_response_trial.py``);
* ``meta["srs_onset_activation"]``: the SRS element scales with the activation at onset, not
  the present one (``activation`` module doc, SPEC 2.3).

Sample times: the simulation samples every 1 ms (``PerturbationOptions.sample_period``)
on ``linspace(0, duration, n + 1)`` and adds the report times 50 and 100 ms, which lie on
that grid; a report time that differs from its grid point by a rounding error would be a
second sample a few 1e-17 s away. The trial keeps the samples on the uniform 1 ms grid
(each the simulation's own state, within 1e-9 s of ``k`` ms) and drops any such
near-duplicate: no interpolation. ``duration`` must therefore be a whole number of
milliseconds. (On the default 0.6 s run the simulation's grid is already the uniform
601-point grid.)
"""

from __future__ import annotations

import math

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.fit.synthetic import SRS_SMOOTHING_WIDTH, _paths_along
from srs_drake.fit.trial import Trial
from srs_drake.muscle.activation import (
    ACTIVATION_TIME_CONSTANT,
    DEACTIVATION_TIME_CONSTANT,
    SWITCH_SHARPNESS,
)
from srs_drake.musculoskeletal.plant import load_model
from srs_drake.perturbation.simulate import (
    MAX_DURATION,
    PerturbationOptions,
    muscle_parameters_for,
    simulate_perturbation,
)

FEEDBACK_TRIAL_NAMES = ("feedback-forward", "feedback-backward")
DIRECTIONS = ("forward", "backward")
SAMPLE_STEP = 1e-3
"""s: the trial's uniform sampling interval (the simulation's own samples, module doc)."""
INTEGRATOR_ACCURACY = 1e-6
"""The integrator accuracy of the trial's simulation (``synthetic.py``'s)."""
FITTED_COORDINATES = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
ACTIVATION_DYNAMICS_LAW = (
    "da/dt = [(f + 1/2) / (tau_a (1/2 + 3/2 a)) + (1/2 - f) (1/2 + 3/2 a) / tau_d] (e - a), "
    "f = 1/2 tanh(b (e - a)) (De Groote et al. 2016 eq. 1-2; srs_drake.muscle.activation)")


def feedback_trial_direction(name: str) -> str:
    """``forward`` or ``backward`` for a name of ``FEEDBACK_TRIAL_NAMES``."""
    if name not in FEEDBACK_TRIAL_NAMES:
        raise SrsDrakeError(f"unknown feedback-response trial {name!r}; known: "
                            f"{', '.join(FEEDBACK_TRIAL_NAMES)}")
    return name.split("-", 1)[1]


def _check_request(direction, duration, model) -> int:
    """The number of 1 ms intervals of ``duration``, after refusing what cannot be built."""
    if not isinstance(direction, str) or direction not in DIRECTIONS:
        raise SrsDrakeError(f"feedback-response trial: unknown platform direction "
                            f"{direction!r}; use 'forward' or 'backward' (trials "
                            f"{', '.join(FEEDBACK_TRIAL_NAMES)})")
    if model != "standing2d":
        raise SrsDrakeError(f"feedback-response trials exist for standing2d (the model the "
                            f"feedback simulation runs), not {model!r}")
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise SrsDrakeError(f"feedback-response trial: duration must be a number of seconds, "
                            f"got {duration!r}") from None
    if not (math.isfinite(duration) and 0 < duration <= MAX_DURATION):
        raise SrsDrakeError(f"feedback-response trial: duration {duration!r} s must be in "
                            f"(0, {MAX_DURATION:g}] s")
    n = int(round(duration / SAMPLE_STEP))
    if n < 1 or abs(n * SAMPLE_STEP - duration) > 1e-9:
        raise SrsDrakeError(f"feedback-response trial: duration {duration!r} s must be a whole "
                            f"number of milliseconds (the trial is sampled every "
                            f"{SAMPLE_STEP * 1e3:g} ms on the simulation's own samples)")
    return n


def _on_grid(time: np.ndarray, n: int) -> np.ndarray:
    """Indices of the simulation's samples on the uniform 1 ms grid (module doc)."""
    target = np.arange(n + 1) * SAMPLE_STEP
    index = np.searchsorted(time, target - 1e-9)
    index = np.minimum(index, time.size - 1)
    if np.any(np.abs(time[index] - target) > 1e-9):
        k = int(np.argmax(np.abs(time[index] - target)))
        raise SrsDrakeError(f"feedback-response trial: the simulation has no sample at "
                            f"{target[k]:g} s (nearest {time[index[k]]!r} s)")
    return index


def feedback_response_trial(direction: str = "backward", duration: float = 0.6,
                            model: str = "standing2d", *, feedback: str = "default",
                            feedback_gain_scale: float = 1.0,
                            feedback_delay: float | None = None,
                            srs_smoothing_width: float = SRS_SMOOTHING_WIDTH,
                            integrator_accuracy: float = INTEGRATOR_ACCURACY) -> Trial:
    """The feedback-response trial (module doc) of a ``direction`` platform translation.

    ``feedback``, ``feedback_gain_scale`` and ``feedback_delay`` are ``srs-drake perturb``'s
    ``--feedback``, ``--feedback-gain-scale`` and ``--feedback-delay`` (their CLI defaults
    here); ``duration`` [s] a whole number of milliseconds, at most
    ``simulate.MAX_DURATION``. A direction other than ``forward``/``backward``, another
    model or such a duration is an ``SrsDrakeError`` before anything is simulated."""
    n = _check_request(direction, duration, model)
    options = PerturbationOptions(
        direction=direction, srs=True, duration=n * SAMPLE_STEP, sample_period=SAMPLE_STEP,
        srs_smoothing_width=srs_smoothing_width, integrator_accuracy=integrator_accuracy,
        feedback=feedback, feedback_gain_scale=feedback_gain_scale,
        feedback_delay=feedback_delay)
    sim = simulate_perturbation(options)
    k = _on_grid(sim.time, n)
    time = sim.time[k]
    standing = load_model("standing2d")
    coords = FITTED_COORDINATES
    torques = np.column_stack([sim.generalized_muscle_forces[k, standing.velocity_index(c)]
                               for c in coords])
    q, v = sim.positions[k], sim.velocities[k]
    lengths, arms = _paths_along(standing, q, v, coords)
    fb = sim.feedback
    gains = fb["gains"]
    min_activation = muscle_parameters_for("standing2d", options).min_activation
    if tuple(sim.muscle_names) != tuple(standing.description.muscle_names):
        raise SrsDrakeError("feedback-response trial: the simulation's muscles "
                            f"{sim.muscle_names} are not the model's "
                            f"{standing.description.muscle_names}")
    meta = {
        "simulation": f"{sim.options.label()}, delayed COM feedback ({gains.source} gains, "
                      f"delay {gains.delay:g} s sampled every {gains.sample_period * 1e3:g} "
                      f"ms), held {', '.join(fb['held']) or 'nothing'}, SRS law smooth "
                      f"(width {srs_smoothing_width:g}), integrator accuracy "
                      f"{integrator_accuracy:g}",
        "model": model,
        "direction": direction,
        "true_activations_over_time": {"time": time.copy(),
                                       "activations": fb["activation"][k].copy()},
        "true_excitations_over_time": {"time": time.copy(),
                                       "excitations": fb["excitation"][k].copy()},
        "tendon_force_over_time": {"time": time.copy(), "tendon_force": sim.tendon_force[k]},
        "onset_activations": dict(zip(sim.muscle_names, sim.baseline.activations.tolist())),
        "srs_onset_activation": "the SRS element scales with the activation at onset "
                                "(MuscleParameters.onset_activation), not the present one",
        "srs_smoothing_width": srs_smoothing_width,
        "activation_dynamics": {
            "law": ACTIVATION_DYNAMICS_LAW,
            "activation_time_constant_s": ACTIVATION_TIME_CONSTANT,
            "deactivation_time_constant_s": DEACTIVATION_TIME_CONSTANT,
            "switch_sharpness_b": SWITCH_SHARPNESS,
            "min_activation": dict(zip(sim.muscle_names,
                                       np.asarray(min_activation, dtype=float).tolist())),
            "excitation": "piecewise constant, held for the delay line's sample period",
        },
        "feedback": {"gains": gains.as_dict(), "held": tuple(fb["held"]),
                     "sample_period_s": gains.sample_period, "delay_s": gains.delay},
        "integrator": sim.integrator,
        "simulation_seconds": sim.total_seconds,
        "integration_seconds": sim.integration_seconds,
    }
    kinematics = {c: q[:, standing.position_index(c)] for c in standing.free_coordinates()}
    platform = {key: value[k] for key, value in sim.platform.items()}
    description = (f"synthetic: standing2d forward simulation with delayed feedback, "
                   f"{direction} platform translation, {time[-1] * 1e3:.0f} ms, SRS on "
                   f"(smooth law), activations from the COM feedback law through activation "
                   f"dynamics ({gains.source} gains, delay {gains.delay:g} s)")
    return Trial(name=f"feedback-{direction}", synthetic=True, description=description,
                 time=time, coordinates=coords, id_torques=torques,
                 muscles=standing.description.muscle_names, mtu_length=lengths,
                 moment_arms=arms, kinematics=kinematics, platform=platform, meta=meta)
