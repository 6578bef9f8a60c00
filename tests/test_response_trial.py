"""The feedback-response trial (``srs_drake.fit.response_trial``; issue 20, item 4).

The fast tests share one short, coarse trial (200 ms, integrator accuracy 1e-3: the
simulation's build and post-processing dominate, about 3 s on an idle 2-core machine);
the trial the fit is checked on (600 ms, accuracy 1e-6, both directions; 8-9 s each idle)
is in the ``slow`` tests.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from srs_drake.errors import SrsDrakeError
from srs_drake.fit.response_trial import (
    FEEDBACK_TRIAL_NAMES,
    FITTED_COORDINATES,
    SAMPLE_STEP,
    _on_grid,
    feedback_response_trial,
    feedback_trial_direction,
)
from srs_drake.muscle.activation import (
    ACTIVATION_TIME_CONSTANT,
    DEACTIVATION_TIME_CONSTANT,
    SWITCH_SHARPNESS,
    activation_rate,
)

FAST_DURATION = 0.2  # s: the activations have risen for 95 ms by then (delay 0.1 s + 5 ms)
FIT_TOLERANCE = 0.02
"""RMS activation error within which the time-varying fit must recover the trial's
activations (issue 20). A muscle whose activation stays within this RMS of its onset value
would pass with constant activations, so a trial that tests a time-varying fit needs
responding muscles that deviate from onset by more (measured: 0.050 RMS for gastrocnemius
and soleus at 200 ms backward; 0.114 over 600 ms backward, 0.329 for tibialis anterior
over 600 ms forward)."""
AGONISTS = {"backward": ("gastroc_r", "soleus_r"), "forward": ("tib_ant_r",)}
"""The muscles the default gains excite: a backward platform translation sways the body
forward (the plantarflexors answer), a forward one backward (the dorsiflexor answers)."""


@pytest.fixture(scope="module")
def fast_trial():
    return feedback_response_trial("backward", FAST_DURATION, integrator_accuracy=1e-3)


_SLOW: dict = {}


def slow_trial(direction: str):
    """The default trial (600 ms, accuracy 1e-6) of ``direction``, built once a session."""
    if direction not in _SLOW:
        _SLOW[direction] = feedback_response_trial(direction)
    return _SLOW[direction]


def _activations(trial) -> np.ndarray:
    return trial.meta["true_activations_over_time"]["activations"]


def replay_activations(trial, b: float = SWITCH_SHARPNESS) -> np.ndarray:
    """The activation ODE (De Groote 2016 eq. 1-2, ``activation_rate``, the time constants
    the trial's meta gives) driven by the trial's recorded excitations, which the delay line
    holds constant over each sample period ``[k P, (k + 1) P)`` (the endpoint belongs to
    the last period), from the recorded activations at onset; tight tolerances."""
    info = trial.meta["activation_dynamics"]
    tau_a, tau_d = info["activation_time_constant_s"], info["deactivation_time_constant_s"]
    t = trial.meta["true_excitations_over_time"]["time"]
    e = trial.meta["true_excitations_over_time"]["excitations"]
    a = _activations(trial)
    period = trial.meta["feedback"]["sample_period_s"]
    segment = np.floor(t / period + 1e-9).astype(int)
    last = int(np.ceil(t[-1] / period - 1e-9)) - 1
    segment = np.minimum(segment, last)
    out = np.empty_like(a)
    x = a[0].copy()
    for s in range(last + 1):
        rows = np.flatnonzero(segment == s)
        if rows.size == 0:
            continue
        held = e[rows[0]]
        sol = solve_ivp(lambda _, y, held=held: activation_rate(held, y, tau_a, tau_d, b),
                        (s * period, min((s + 1) * period, t[-1])), x, method="LSODA",
                        rtol=1e-10, atol=1e-12, dense_output=True)
        out[rows] = sol.sol(t[rows]).T
        x = sol.y[:, -1]
    return out


# -- refused before anything is simulated ------------------------------------------------


@pytest.mark.parametrize("direction", ["sideways", "Backward", "", None, 3])
def test_bad_directions_are_refused_with_a_message(direction):
    with pytest.raises(SrsDrakeError, match="use 'forward' or 'backward'") as err:
        feedback_response_trial(direction)
    assert "feedback-backward" in str(err.value)


@pytest.mark.parametrize("duration", [0.0, -0.1, float("nan"), 2.5, 0.6005, 1e-4, "long"])
def test_bad_durations_are_refused(duration):
    with pytest.raises(SrsDrakeError, match="duration"):
        feedback_response_trial("backward", duration)


def test_other_models_are_refused():
    with pytest.raises(SrsDrakeError, match="standing2d"):
        feedback_response_trial("backward", 0.6, model="leg3d")


def test_trial_names():
    assert FEEDBACK_TRIAL_NAMES == ("feedback-forward", "feedback-backward")
    assert [feedback_trial_direction(n) for n in FEEDBACK_TRIAL_NAMES] == ["forward",
                                                                           "backward"]
    with pytest.raises(SrsDrakeError, match="feedback-forward, feedback-backward"):
        feedback_trial_direction("synthetic-backward")


def test_the_grid_drops_a_report_time_that_misses_its_grid_point_by_a_rounding_error():
    grid = np.linspace(0.0, 0.2, 201)
    time = np.unique(np.r_[grid, np.nextafter(grid[50], 1.0)])  # 0.05 s twice, 1 ulp apart
    assert time.size == 202
    index = _on_grid(time, 200)
    assert index.size == 201 and np.all(np.diff(index) > 0)
    np.testing.assert_allclose(np.diff(time[index]), SAMPLE_STEP, rtol=0, atol=1e-12)
    with pytest.raises(SrsDrakeError, match="no sample at"):
        _on_grid(np.linspace(0.0, 0.2, 101), 200)  # 2 ms samples


# -- the trial ----------------------------------------------------------------------------


def test_shapes_names_and_grid(fast_trial):
    tr = fast_trial
    T, N, K = 201, 9, 3
    assert tr.name == "feedback-backward" and tr.synthetic
    assert tr.description.startswith("synthetic: standing2d forward simulation with delayed "
                                     "feedback")
    assert tr.coordinates == FITTED_COORDINATES
    assert tr.time.shape == (T,) and tr.time[0] == 0.0
    np.testing.assert_allclose(np.diff(tr.time), SAMPLE_STEP, rtol=0, atol=1e-12)
    assert abs(tr.time[-1] - FAST_DURATION) < 1e-12
    assert tr.id_torques.shape == (T, K)
    assert tr.mtu_length.shape == (T, N) and tr.moment_arms.shape == (T, N, K)
    for key, field in (("true_activations_over_time", "activations"),
                       ("true_excitations_over_time", "excitations"),
                       ("tendon_force_over_time", "tendon_force")):
        assert tr.meta[key][field].shape == (T, N)
        np.testing.assert_array_equal(tr.meta[key]["time"], tr.time)
    a = _activations(tr)
    assert np.all(np.isfinite(a)) and a.min() >= 0.01 - 1e-12 and a.max() <= 1.0
    assert set(tr.kinematics) >= set(FITTED_COORDINATES)
    assert set(tr.platform) == {"position", "velocity", "acceleration"}
    # The hold of the feedback runs (every coordinate but the ankle) is the CLI's default.
    assert tr.meta["feedback"]["held"] == ("hip_flexion_r", "knee_angle_r")
    assert np.ptp(tr.kinematics["knee_angle_r"]) < 1e-8  # measured 2.2e-11 rad (integrator)
    assert np.ptp(tr.kinematics["ankle_angle_r"]) > 1e-3
    info = tr.meta["activation_dynamics"]
    assert (info["activation_time_constant_s"], info["deactivation_time_constant_s"],
            info["switch_sharpness_b"]) == (ACTIVATION_TIME_CONSTANT,
                                            DEACTIVATION_TIME_CONSTANT, SWITCH_SHARPNESS)


def test_torques_are_the_moment_arms_times_the_recorded_tendon_forces(fast_trial):
    """Consistency check (not an independent check of the physics): the torques (the
    Diagram's ``MuscleActuation`` output, ``R^T F_T`` with the moment arms at the
    integrator's state) equal the trial's moment arms (``MusclePaths`` recomputed at the
    sampled states) times the tendon forces the simulation recorded, muscles and
    coordinates in the trial's orders. Measured: 1.4e-14 N m of torques up to 101 N m."""
    tr = fast_trial
    force = tr.meta["tendon_force_over_time"]["tendon_force"]
    assert force.min() > 0  # muscles pull
    np.testing.assert_allclose(np.einsum("tnk,tn->tk", tr.moment_arms, force), tr.id_torques,
                               rtol=0, atol=1e-9)


def test_feedback_changes_the_activations_after_the_delay(fast_trial):
    """The agonists' activations deviate from their onset values by more than the fit's
    tolerance (``FIT_TOLERANCE``, why); nothing moves before the delay line delivers its
    first sample after onset (delay 0.1 s + one 5 ms sample), and the muscles without
    feedback keep their onset activations."""
    tr = fast_trial
    a = _activations(tr)
    deviation = a - a[0]
    rms = np.sqrt(np.mean(deviation ** 2, axis=0))
    agonists = [tr.muscles.index(m) for m in AGONISTS["backward"]]
    others = [i for i in range(len(tr.muscles)) if i not in agonists]
    assert np.all(rms[agonists] > FIT_TOLERANCE), rms
    assert np.all(np.ptp(a[:, agonists], axis=0) > 0.1)  # measured 0.121 and 0.120
    assert np.abs(deviation[:, others]).max() < 1e-12
    before = tr.time <= 0.105 + 1e-9
    assert np.abs(deviation[before]).max() < 1e-12
    onset = tr.meta["onset_activations"]
    np.testing.assert_allclose(a[0], [onset[m] for m in tr.muscles], rtol=0, atol=1e-12)


def test_activations_are_the_forward_models_activation_dynamics_of_the_excitations(fast_trial):
    """The recorded activation states follow the law and constants of the trial's meta
    (b = 10) from the recorded excitations: measured 5.8e-6 at integrator accuracy 1e-3
    (1.3e-7 at 1e-6). The published b = 0.1 misses them by 4.6e-3 within 200 ms, so the
    check tells the two apart."""
    a = _activations(fast_trial)
    assert np.abs(replay_activations(fast_trial) - a).max() < 1e-4
    assert np.abs(replay_activations(fast_trial, b=0.1) - a).max() > 1e-3


# -- the trial the fit is checked on (slow) ------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_the_600_ms_trial(direction):
    """The default trial: 601 samples 1 ms apart; the agonists' activations deviate from
    onset by more than the fit's tolerance (measured RMS: 0.114 and 0.114 backward, 0.329
    forward; ranges 0.151, 0.151 and 0.426), the other muscles stay at onset; torques
    equal moment arms times tendon forces (consistency check); the activations follow the
    meta's activation dynamics within 1e-5 (measured 1.3e-7 backward, 4.0e-7 forward).
    Forward, De Groote 2016's published b = 0.1 misses the activations by more than the
    fit's tolerance (measured 0.028 RMS on tibialis anterior): a fit must use b = 10."""
    tr = slow_trial(direction)
    assert tr.name == f"feedback-{direction}"
    assert tr.time.size == 601
    np.testing.assert_allclose(np.diff(tr.time), SAMPLE_STEP, rtol=0, atol=1e-12)
    a = _activations(tr)
    deviation = a - a[0]
    agonists = [tr.muscles.index(m) for m in AGONISTS[direction]]
    others = [i for i in range(len(tr.muscles)) if i not in agonists]
    assert np.all(np.sqrt(np.mean(deviation[:, agonists] ** 2, axis=0)) > 5 * FIT_TOLERANCE)
    assert np.abs(deviation[:, others]).max() < 1e-12
    force = tr.meta["tendon_force_over_time"]["tendon_force"]
    np.testing.assert_allclose(np.einsum("tnk,tn->tk", tr.moment_arms, force), tr.id_torques,
                               rtol=0, atol=1e-9)
    assert np.abs(replay_activations(tr) - a).max() < 1e-5
    if direction == "forward":
        published = replay_activations(tr, b=0.1) - a
        assert np.sqrt(np.mean(published[:, agonists] ** 2)) > FIT_TOLERANCE
