"""Whole-response simulations: activation dynamics in the perturbation Diagram, held
coordinates, COM kinematics, and delayed COM feedback runs (issue 12)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from srs_drake.errors import SrsDrakeError
from srs_drake.musculoskeletal.posture import whole_body_com
from srs_drake.perturbation.balance_response import recovery_time
from srs_drake.perturbation.feedback_gains import load_feedback_gains
from srs_drake.perturbation.runner import PerturbationRunner
from srs_drake.perturbation.simulate import PerturbationOptions


@pytest.fixture(scope="module")
def runner():
    return PerturbationRunner()


@pytest.fixture(scope="module")
def backward_feedback(runner):
    return runner.run(PerturbationOptions(duration=0.3, feedback="default"))


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_activation_dynamics_at_constant_excitation_reproduce_todays_runs(runner, direction,
                                                                        monkeypatch):
    """Excitation held at the activation keeps it exactly (da/dt = 0 at e = a), so the
    chain excitation -> ActivationDynamics -> muscles must give today's run (a consistency
    check: the same muscles with and without the chain). Compared
    under Drake's radau3, whose error control takes the largest weighted state error (an
    added state without error leaves every step as it was): to 1e-9 deg (README). Under the
    default Radau5 (scipy) the error norm is the root mean square over all states, so 9
    more states change the step sizes; the difference is then of the integration's
    tolerance: within 7e-4 deg at accuracy 1e-3 (README; measured 6.6e-4 deg forward,
    8.9e-5 deg backward). The activation state itself, at every sample of the run, and the
    activation the muscles receive, are the baseline activations exactly."""
    import srs_drake.perturbation.runner as runner_module

    runs = []
    integrate = runner_module.integrate

    def recording(*args, **kwargs):
        runs.append(integrate(*args, **kwargs))
        return runs[-1]

    monkeypatch.setattr(runner_module, "integrate", recording)
    chained = PerturbationRunner(excitation_dynamics=True)
    setup = chained.setup
    for scheme, bound in (("radau3", 1e-9), ("radau5", 7e-4)):
        options = PerturbationOptions(direction=direction, integrator=scheme)
        today = runner.run(options)
        runs.clear()
        new = chained.run(options)
        worst = max(math.degrees(np.abs(today.angles[j] - new.angles[j]).max())
                    for j in today.angles)
        assert worst < bound, (scheme, worst)
        # The activation state stayed at the baseline: its trace over the run's samples.
        (run,) = runs
        assert run.times.size == today.time.size and run.times[-1] == pytest.approx(0.1)
        scratch = setup.diagram.CreateDefaultContext()
        scratch.SetTimeStateAndParametersFrom(chained.context)
        act_context = setup.activation_dynamics.GetMyContextFromRoot(scratch)
        muscle_context = setup.muscles.GetMyContextFromRoot(scratch)
        for k in range(run.times.size):
            scratch.SetContinuousState(run.states[:, k])
            activation = setup.activation_dynamics.get_output_port().Eval(act_context)
            received = setup.muscles.GetInputPort("activation").Eval(muscle_context)
            np.testing.assert_array_equal(activation, new.baseline.activations)
            np.testing.assert_array_equal(received, new.baseline.activations)


def test_held_coordinates_stay_where_they_are(runner):
    """The prescribed force keeps the held coordinates' acceleration zero: starting at
    rest, they do not move (exact up to the integration's rounding: 1e-10 rad, README),
    while the platform's acceleration is the prescribed one to round-off (1e-12 m/s^2;
    measured 2e-14) and the ankle moves."""
    held = ("knee_angle_r", "hip_flexion_r")
    result = runner.run(PerturbationOptions(hold=held, check_platform_tracking=True))
    for short in ("knee", "hip"):
        assert np.abs(result.angles[short] - result.angles[short][0]).max() < 1e-10
    assert abs(math.degrees(result.angles["ankle"][-1] - result.angles["ankle"][0])) > 0.1
    tracking = result.platform_acceleration_simulated - result.platform["acceleration"]
    assert np.abs(tracking).max() < 1e-12


def test_without_the_hold_the_knee_buckles(runner):
    """Why feedback runs hold the knee and hip (README "Ankle strategy"): the default
    backward feedback run with ``hold=()`` takes the knee 25 deg past its posture toward
    hyperextension (positive knee angle) by 0.3 s (measured 24.6 deg; held as what rounds
    to 25)."""
    result = runner.run(PerturbationOptions(duration=0.3, feedback="default", hold=()))
    assert result.feedback["held"] == ()
    knee = np.degrees(result.angles["knee"] - result.angles["knee"][0])
    assert result.time[-1] == pytest.approx(0.3)
    assert 24.5 <= knee[-1] < 25.5 and knee[-1] == knee.max()


def test_hold_names_are_checked(runner):
    with pytest.raises(SrsDrakeError, match="cannot hold 'knee'"):
        runner.run(PerturbationOptions(hold=("knee",)))


def test_com_kinematics_against_body_poses_and_differences(runner):
    """ComKinematics' x against the COM summed from the body poses
    (``posture.whole_body_com``) minus the platform's position, at a moving state; its
    velocity against a central difference of x along the velocity, its acceleration
    against a central difference of the velocity along (v, vdot)."""
    setup, context, _ = runner.setup_for(0.005, ())
    plant, com = setup.plant, setup.com_kinematics
    model = setup.model
    com_ctx = com.GetMyMutableContextFromRoot(context)
    com.set_reference(com_ctx, 0.0)
    rng = np.random.default_rng(4)
    q = model.positions(runner.posture) + 0.05 * rng.standard_normal(plant.num_positions())
    v = rng.standard_normal(plant.num_velocities())
    vdot = rng.standard_normal(plant.num_velocities())
    standalone = com.CreateDefaultContext()

    def evaluate(qq, vv, aa):
        com.GetInputPort("plant_state").FixValue(standalone, np.r_[qq, vv])
        com.GetInputPort("generalized_acceleration").FixValue(standalone, aa)
        return com.get_output_port().Eval(standalone).copy()

    x, xd, xdd = evaluate(q, v, vdot)
    plant_ctx = plant.CreateDefaultContext()
    plant.SetPositions(plant_ctx, q)
    platform = q[model.position_index("platform_tx")]
    assert x == pytest.approx(whole_body_com(model, plant_ctx)[0] - platform, abs=1e-12)
    h = 1e-6
    # q and v have the same layout here (revolute and prismatic joints only)
    x_plus, x_minus = evaluate(q + h * v, v, vdot)[0], evaluate(q - h * v, v, vdot)[0]
    assert xd == pytest.approx((x_plus - x_minus) / (2 * h), rel=1e-6)
    v_plus = evaluate(q + h * v, v + h * vdot, vdot)[1]
    v_minus = evaluate(q - h * v, v - h * vdot, vdot)[1]
    assert xdd == pytest.approx((v_plus - v_minus) / (2 * h), rel=1e-5)


def test_feedback_answers_after_the_delay_with_the_right_muscles(backward_feedback):
    """A backward platform translation sways the body forward (COM anterior relative to
    the platform): the plantarflexors' excitation rises, the dorsiflexor's does not; and
    nothing changes before the delay (0.1 s) has passed, plus one sampling period."""
    result = backward_feedback
    fb = result.feedback
    names = list(result.muscle_names)
    soleus, tib = names.index("soleus_r"), names.index("tib_ant_r")
    e0 = result.baseline.activations
    before = result.time < 0.1 - 1e-9
    assert np.array_equal(fb["excitation"][before], np.tile(e0, (before.sum(), 1)))
    assert fb["com"][result.index_at(0.1), 0] > 0.005  # 5 mm anterior by 100 ms
    late = result.time > 0.11
    assert np.all(fb["excitation"][late, soleus] > e0[soleus] + 0.005)
    assert np.all(fb["excitation"][:, tib] == e0[tib])
    # activation follows the excitation with a lag: below it while excitation rises
    k = result.index_at(0.13)
    assert e0[soleus] < fb["activation"][k, soleus] < fb["excitation"][k, soleus]


def test_feedback_delay_is_the_one_set(runner):
    """In the Diagram, the law sees the COM kinematics of one delay earlier, sampled:
    at every sample time ``t``, the delayed signal is the COM's at ``t_k - delay`` with
    ``t_k`` the last sampling time at or before ``t`` (a lag of the delay plus at most
    one sampling period), and zero (the rest before onset) before the delay."""
    delay = 0.15
    result = runner.run(PerturbationOptions(duration=0.25, feedback="default",
                                            feedback_delay=delay))
    fb = result.feedback
    period = fb["gains"].sample_period
    t = result.time
    last = round(t[-1] / period) - 1  # the run's end closes the last sampling interval
    sampled = np.minimum(np.floor(t / period + 1e-9), last) * period - delay
    early = sampled < -1e-12
    assert np.all(fb["delayed_com"][early] == 0.0)
    source = np.array([result.index_at(s) for s in sampled[~early]])
    assert np.allclose(t[source], sampled[~early], atol=1e-12)  # on the sample grid
    assert np.allclose(fb["delayed_com"][~early], fb["com"][source], rtol=1e-9, atol=1e-12)
    lag = t[~early] - t[source]
    assert np.all((lag >= delay - 1e-9) & (lag < delay + period + 1e-9))


def test_summary_measures(runner, backward_feedback):
    """The summary's COM excursion against the COM computed independently from the run's
    plant positions (``posture.whole_body_com`` minus the platform's position, relative to
    onset): its peak is the sample of largest |x|, with its sign, and its time. The sign
    is checked on a closed-form trace whose largest excursion is negative (-1.5 cm at
    0.225 s, against +0.5 cm at 0.075 s)."""
    from srs_drake.perturbation.balance_response import com_excursion
    from srs_drake.perturbation.simulate import summarize

    result = backward_feedback
    summary = summarize(result)
    fb = summary["feedback"]
    model = runner.setup.model
    plant_context = model.plant.CreateDefaultContext()
    platform = model.position_index("platform_tx")
    x = np.empty(result.time.size)
    for k, q in enumerate(result.positions):
        model.plant.SetPositions(plant_context, q)
        x[k] = whole_body_com(model, plant_context)[0] - q[platform]
    x -= x[0]
    np.testing.assert_allclose(result.feedback["com"][:, 0], x, rtol=0, atol=1e-12)
    k = int(np.argmax(x)) if x.max() >= -x.min() else int(np.argmin(x))
    assert x[k] > 0.01  # a backward translation sways the body forward
    assert fb["com_excursion_m"]["peak"] == pytest.approx(x[k], abs=1e-12)
    assert fb["com_excursion_m"]["time_of_peak"] == result.time[k]
    t = np.round(np.linspace(0.0, 0.3, 301), 12)
    closed_form = 0.01 * np.sin(2 * np.pi * t / 0.3) - 0.005
    assert com_excursion(t, closed_form) == {"peak": pytest.approx(-0.015, abs=1e-15),
                                             "time_of_peak": pytest.approx(0.225)}
    assert fb["held_coordinates"] == ["hip_flexion_r", "knee_angle_r"]
    heel, toe = runner_support(runner)
    assert fb["base_of_support_m"]["heel"] == heel and fb["base_of_support_m"]["toe"] == toe
    json.dumps(summary)


def runner_support(runner):
    """Heel (calcaneus origin) and toes joint along x relative to the ankle axis at the
    posture, from the plant's body poses (balance_response's rule): about 5 cm behind and
    20 cm in front of the ankle for standing2d."""
    from srs_drake.musculoskeletal.posture import ankle_axis_point

    model = runner.setup.model
    plant = model.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model.positions(runner.posture))
    ankle = ankle_axis_point(model, context)[0]
    heel = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("calcn_r")).translation()[0]
    toe = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("toes_r")).translation()[0]
    assert -0.1 < heel - ankle < 0 < toe - ankle < 0.3
    return float(heel - ankle), float(toe - ankle)


def test_recovery_time():
    t = np.linspace(0, 1, 11)
    assert recovery_time(t, np.array([0, 1, 5, 3, 0.5, 0.2, 0, 0, 0, 0, 0]) * 0.01) == 0.4
    assert recovery_time(t, np.array([0, 1, 5, 3, 0.5, 0.2, 0, 0, 0, 0, 2]) * 0.01) is None


def test_gains_file_round_trip_and_errors(tmp_path, runner, backward_feedback):
    names = backward_feedback.muscle_names
    gains = backward_feedback.feedback["gains"]
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(gains.as_dict()))
    loaded = load_feedback_gains(path, names)
    assert np.array_equal(loaded.gains, gains.gains)
    assert np.array_equal(loaded.signs, gains.signs)
    assert loaded.delay == gains.delay and loaded.sample_period == gains.sample_period
    cases = {
        '{"muscles": {"soleus": {"sway": "forward"}}}': "unknown muscle 'soleus'",
        '{"muscles": {"soleus_r": {"sway": "up"}}}': "'sway' must be",
        '{"muscles": {"soleus_r": {"sway": "forward", "position": -1}}}': "position must be",
        '{"muscles": {"soleus_r": {"sway": "forward", "gain": 1}}}': "unknown keys",
        '{"delay_s": "x", "muscles": {}}': "delay_s must be a number",
        '{"muscles": {}, "sample_period_s": 0.5}': "must be in \\[0.5, 10\\] ms",
        '{"muscles": {}, "sample_period_s": 1e-5}': "must be in \\[0.5, 10\\] ms",
        '[1, 2]': "expected an object",
        '{"muscles": {}': "not JSON",
    }
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(SrsDrakeError, match=message):
            load_feedback_gains(path, names)
    path.write_text('{"delay_s": 0.5, "muscles": {}}')
    with pytest.raises(SrsDrakeError, match="longer than 0.3 s"):
        runner.run(PerturbationOptions(feedback=str(path)))


def test_feedback_options_are_checked():
    with pytest.raises(SrsDrakeError, match="need feedback"):
        PerturbationOptions(feedback_gain_scale=2.0)
    with pytest.raises(SrsDrakeError, match="feedback_delay"):
        PerturbationOptions(feedback="default", feedback_delay=0.5)
    with pytest.raises(SrsDrakeError, match="unknown integrator 'radau4'; use radau5, "):
        PerturbationOptions(feedback="default", integrator="radau4")


def test_bisection_brackets_a_known_threshold():
    """The bisection's logic on a known threshold (a stand-in for the simulations): the
    COM holds for gain scales >= 0.3141 and delays <= 0.1837 s."""
    from srs_drake.sweep.bisection import Bisection

    def row(holds):
        return {"status": "ok", "feedback.com_within_base_of_support": float(holds),
                "feedback.com_excursion_m.peak": 0.05, "error": ""}

    gain = Bisection("feedback_gain_scale", "backward", True, 1.0, 0.0, 1 / 64)
    delay = Bisection("feedback_delay", "backward", True, 0.1, 0.3, 0.005, step=0.005)
    for search, holds in ((gain, lambda v: v >= 0.3141), (delay, lambda v: v <= 0.1837)):
        while (value := search.pending()) is not None:
            search.record(value, row(holds(value)))
    g, d = gain.result(), delay.result()
    assert g["falls_at"] < 0.3141 <= g["holds_at"] and g["tolerance"] <= 1 / 128
    assert d["holds_at"] <= 0.1837 < d["falls_at"]
    assert d["holds_at"] == pytest.approx(0.180) and d["falls_at"] == pytest.approx(0.185)
    assert d["value"] == pytest.approx(0.1825) and d["tolerance"] == pytest.approx(0.0025)
    # A nominal end that falls, or another end that holds, is reported, not bisected.
    open_ended = Bisection("feedback_gain_scale", "forward", False, 1.0, 0.0, 1 / 64)
    open_ended.record(1.0, row(True))
    open_ended.record(0.0, row(True))
    assert open_ended.pending() is None and open_ended.result()["bound"] == "below"
    failed = Bisection("feedback_delay", "forward", False, 0.1, 0.3, 0.005, step=0.005)
    failed.record(0.1, {"status": "fell", "error": "BodyFellError: at t = 0.3 s the body "
                                         "has fallen"})
    assert failed.result()["bound"] == "nominal falls"


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_sampling_period_and_accuracy_effects(tmp_path, runner, direction):
    """The delay line's 5 ms sampling against 1 ms, and the integrator's accuracy 1e-3
    against 1e-5, on the default 600 ms run: the peak COM excursion changes by 0.4-0.5 %
    (README; held as [0.35 %, 0.55 %), what rounds to that range; measured 0.40 %
    backward, 0.51 % forward) and by less than 0.015 % (measured 0.005 % backward,
    0.014 % forward; the README's 0.005 % is the backward run's)."""
    options = PerturbationOptions(duration=0.6, feedback="default", direction=direction)
    nominal = runner.run(options)
    spec = nominal.feedback["gains"].as_dict()
    spec.pop("source")
    spec["sample_period_s"] = 0.001
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(spec))
    fine = runner.run(PerturbationOptions(duration=0.6, feedback=str(path),
                                          direction=direction))
    tight = runner.run(PerturbationOptions(duration=0.6, feedback="default",
                                           direction=direction, integrator_accuracy=1e-5))

    def peak(r):
        return r.feedback["measures"]["com_excursion_m"]["peak"]

    sampling = abs(peak(nominal) / peak(fine) - 1)
    accuracy = abs(peak(nominal) / peak(tight) - 1)
    print(f"{direction}: 5 ms vs 1 ms sampling {sampling:.3%}, accuracy 1e-3 vs 1e-5 "
          f"{accuracy:.4%}")
    assert 0.0035 <= sampling < 0.0055
    assert accuracy < 1.5e-4


@pytest.mark.parametrize("args", [["--direction", "backward"],
                                  pytest.param(["--direction", "forward", "--no-srs"],
                                               marks=pytest.mark.slow)])
def test_perturb_feedback_command(tmp_path, args):
    """``srs-drake perturb --feedback default --duration 0.6``: the summary's balance
    measures and the traces in kinematics.csv."""
    from srs_drake.cli import main
    from srs_drake.stretch_output import read_stretch_csv as read_csv_columns  # any CSV

    out = tmp_path / "run"
    assert main(["perturb", "--feedback", "default", "--duration", "0.6", *args,
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    fb = summary["feedback"]
    assert set(fb["com_excursion_m"]) == {"peak", "time_of_peak"}
    assert 0.1 < fb["com_excursion_m"]["time_of_peak"] <= 0.6
    sign = 1.0 if "backward" in args else -1.0  # a backward platform sways the body forward
    assert sign * fb["com_excursion_m"]["peak"] > 0.01
    assert set(fb["recovery"]) == {"band_m", "time_s", "recovered"}
    assert summary["options"]["srs"] is ("--no-srs" not in args)
    assert fb["held_coordinates"] == ["hip_flexion_r", "knee_angle_r"]
    columns = read_csv_columns(out / "kinematics.csv")
    assert columns["time"][-1] == pytest.approx(0.6)
    for name in ("com_displacement_m", "delayed_com_displacement_m", "soleus_r_excitation",
                 "soleus_r_activation", "srs_share_of_force"):
        assert name in columns
    k = int(np.argmax(np.abs(columns["com_displacement_m"])))
    assert columns["com_displacement_m"][k] == pytest.approx(fb["com_excursion_m"]["peak"])


def test_feedback_off_is_todays_run_within_the_integration_tolerance(runner):
    """Feedback with every gain at zero and nothing held, 100 ms: the excitation stays at
    the baseline, so the run is today's up to the integration (the activation states
    join the error norm and the integrator restarts every 5 ms): within 7e-4 deg, the
    README's difference of the 1e-3 accuracy (measured 5.2e-4 deg; the exact equality of
    the chain is the radau3 test above)."""
    today = runner.run(PerturbationOptions())
    off = runner.run(PerturbationOptions(feedback="default", feedback_gain_scale=0.0,
                                         hold=()))
    assert np.array_equal(off.feedback["excitation"],
                          np.tile(off.baseline.activations, (off.time.size, 1)))
    worst = max(math.degrees(np.abs(today.angles[j] - off.angles[j]).max())
                for j in today.angles)
    assert worst < 7e-4


def test_default_gains_are_the_closed_form(runner):
    """README "Default gains": the agonists add ``K_P = 1.3 m g h`` of ankle torque per rad
    of sway, i.e. ``1.3 m g`` per m of COM displacement (``m`` the mass above the ankle:
    tibia, femur, pelvis, torso), shared as one excitation over the set's ankle torque per
    unit activation; the velocity gain is ``0.3 s`` times it, the acceleration gain
    ``tau^2 / 2`` at ``tau = 0.1 s``. Soleus and gastrocnemius answer forward sway, the
    tibialis anterior backward, no other muscle. The README's example gains file gives
    the soleus's: 1.48, 0.44, 0.0074."""
    from srs_drake.perturbation.simulate import muscle_parameters_for

    options = PerturbationOptions(feedback="default")
    params = muscle_parameters_for("standing2d", options)
    gains = runner.feedback_gains(options, params)
    names = list(params.names)
    plant = runner.setup.plant
    context = plant.CreateDefaultContext()
    mass = sum(plant.GetBodyByName(b).get_mass(context)
               for b in ("tibia_r", "femur_r", "pelvis", "torso"))
    assert mass == pytest.approx(75.1646 - 2.5 - 0.2 - 0.4332)  # all but the foot
    torque = runner.ankle_torque_per_activation(params)
    expected_signs = {"gastroc_r": 1.0, "soleus_r": 1.0, "tib_ant_r": -1.0}
    np.testing.assert_array_equal(gains.signs, [expected_signs.get(m, 0.0) for m in names])
    for sway, agonists in ((1.0, ["gastroc_r", "soleus_r"]), (-1.0, ["tib_ant_r"])):
        capacity = sum(torque[names.index(m)] for m in agonists)
        k_p = 1.3 * mass * 9.80665 / capacity
        for m in agonists:
            assert gains.signs[names.index(m)] == sway
            np.testing.assert_allclose(gains.gains[names.index(m)],
                                       [k_p, 0.3 * k_p, 0.1 ** 2 / 2 * k_p], rtol=1e-12)
    assert np.all(gains.gains[gains.signs == 0] == 0.0)
    soleus = gains.gains[names.index("soleus_r")]
    np.testing.assert_allclose(soleus, [1.48, 0.44, 0.0074], rtol=0.01)
    assert gains.delay == 0.1 and gains.sample_period == 0.005


def test_feedback_diagram_converts_to_autodiff(runner, backward_feedback):
    """Every new system is a TemplateSystem: the feedback Diagram (held coordinates
    included) converts to AutoDiffXd, and its state Jacobian at the end of a run matches
    central differences of the float Diagram."""
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    setup, context, _ = runner.setup_for(0.005, tuple(backward_feedback.feedback["held"]))
    assert context.get_time() > 0  # the Context the run left at its end
    ad = setup.diagram.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    x = context.get_continuous_state_vector().CopyToVector()
    ad_context.SetContinuousState(InitializeAutoDiff(x).ravel())
    J = ExtractGradient(ad.EvalTimeDerivatives(ad_context).CopyToVector())
    scratch = setup.diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(context)

    def f(state):
        scratch.SetContinuousState(state)
        return setup.diagram.EvalTimeDerivatives(scratch).CopyToVector()

    # a plant position; soleus and rectus femoris activations (above a_min: the muscles'
    # max(a, a_min) has a kink there, where differences and AutoDiff take different sides)
    for j in (0, x.size - 2, x.size - 5):
        h = 1e-7 * max(1.0, abs(x[j]))
        e = np.zeros_like(x)
        e[j] = h
        assert np.allclose(J[:, j], (f(x + e) - f(x - e)) / (2 * h), rtol=1e-4, atol=1e-3)
