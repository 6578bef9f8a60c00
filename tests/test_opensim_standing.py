"""srs-drake's perturbed standing against an independent OpenSim 4.6 build of it.

Reference: ``fixtures/opensim_standing/reference.json``, made by
``reference/make_opensim_standing_reference.py`` with the ``opensim`` package: the
same one-leg standing model built in OpenSim (DeGrooteFregly2016 muscles with a
compliant tendon, OpenSim's own translating knee, foot welded to the platform,
legs doubled), its own least-effort static activations at the package's posture,
and no-SRS forward and backward translations integrated by OpenSim's Manager.

The OpenSim-made trials (``srs_drake/data/opensim_standing_trials``, built-in trials
``opensim-backward`` and ``opensim-forward``) are that
simulation's MUSCLE generalized forces, MTU lengths and moment arms, written by
OpenSim's own tools: a trial the package's fit did not make, so fitting it is not
circular.
"""

import json
import math

import numpy as np
import pytest
from helpers import FIXTURES

from srs_drake.fit.run import FitRequest, run_fit
from srs_drake.perturbation.simulate import PerturbationOptions, simulate_perturbation, summarize

REF_DIR = FIXTURES / "opensim_standing"
TIMES = {"0.05": "50ms", "0.1": "100ms"}


@pytest.fixture(scope="module")
def ref():
    return json.loads((REF_DIR / "reference.json").read_text())


@pytest.fixture(scope="module")
def runs():
    return {(d, cs): simulate_perturbation(PerturbationOptions(direction=d, srs=False,
                                                               curve_set=cs))
            for d in ("backward", "forward") for cs in (None, "opensim4.6")}


def test_fixture_provenance(ref):
    prov = ref["provenance"]
    assert prov["opensim_version"].startswith("version 4.6")
    assert prov["script"] == "tests/reference/make_opensim_standing_reference.py"
    assert prov["integrator"]["accuracy"] <= 1e-9
    # The platform acceleration OpenSim applied is the package's ramp to round-off.
    for d in ("backward", "forward"):
        assert prov["platform"]["acceleration_error"][d]["max_abs_error_m_s2"] < 1e-12
    # OpenSim's tendon exponent is kT = 35, as the package's (the constants differ).
    assert prov["muscles"]["tendon_stiffness_mapping"]["check"]["implied_kT"] == \
        pytest.approx(35.0)


def test_baseline_activations_match_opensim_static_solution(ref, runs):
    """Least-effort activations within 0.005 of OpenSim's static optimization."""
    theirs = ref["baseline"]["activations"]
    for (d, cs), r in runs.items():
        ours = dict(zip(r.muscle_names, r.baseline.activations))
        diff = {m: ours[m] - theirs[m] for m in theirs}
        print(d, cs or "default", "activation - OpenSim's:",
              ", ".join(f"{m} {v:+.4f}" for m, v in diff.items()))
        assert max(abs(v) for v in diff.values()) < 0.005


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_angle_changes_match_opensim(ref, runs, direction):
    """Every joint's angle change at 50 and 100 ms within 5 % of OpenSim's or 0.01 deg,
    whichever is larger (default curves, no SRS)."""
    theirs = ref["directions"][direction]["angle_change_deg"]
    ours = summarize(runs[(direction, None)])["angle_change_deg"]
    for joint, by_time in theirs.items():
        for t, key in TIMES.items():
            o, r = ours[joint][t], by_time[key]
            print(f"{direction} {joint} {key}: srs-drake {o:+.4f}, OpenSim {r:+.4f} deg "
                  f"({(o - r) / abs(r):+.2%})")
            assert abs(o - r) <= max(0.05 * abs(r), 0.01)


def test_modelling_differences_are_measured(ref, runs):
    """What remains between the two, and its sources (printed for the record):

    - the tendon and passive curves: the ``opensim4.6`` curve set swaps OpenSim's in;
      the rest is the knee, a fixed-axis hinge in the plant (MTU geometry is exact,
      the dynamics are not), which changes the knee's gravity torque at the posture.
    """
    rows = []
    for d in ("backward", "forward"):
        theirs = ref["directions"][d]["angle_change_deg"]
        for cs in (None, "opensim4.6"):
            ours = summarize(runs[(d, cs)])["angle_change_deg"]
            worst = max(abs(ours[j][t] - theirs[j][k]) / abs(theirs[j][k])
                        for j in theirs for t, k in TIMES.items())
            rows.append((d, cs or "degroote2016", worst))
            assert worst < 0.05
    for d, cs, worst in rows:
        print(f"{d}, curves {cs}: largest relative angle-change difference {worst:.2%}")
    # With OpenSim's curves the baseline still differs: the hinge knee's gravity torque.
    theirs = np.array(list(ref["baseline"]["activations"].values()))
    same_curves = runs[("backward", "opensim4.6")].baseline.activations
    assert np.max(np.abs(same_curves - theirs)) > 1e-4
    gravity_knee = runs[("backward", None)].baseline.gravity_torques[1]
    print(f"knee gravity torque at the posture: srs-drake {gravity_knee:+.3f} N m "
          "(hinge knee); OpenSim -4.419 N m (translating knee, reference script output)")


def test_tendon_forces_stay_close_to_opensim(ref, runs):
    """Each muscle's tendon force at onset within 6 N of OpenSim's (the vasti differ most,
    5.3 N: the knee's gravity torque above), and its change over the 100 ms within 10 %
    of OpenSim's largest change or 2 N."""
    for d in ("backward", "forward"):
        r = runs[(d, None)]
        t_ref = np.array(ref["directions"][d]["time"])
        for i, m in enumerate(r.muscle_names):
            theirs = np.array(ref["directions"][d]["tendon_force_N"][m])
            ours = np.interp(t_ref, r.time, r.tendon_force[:, i])
            change_ours, change_theirs = ours - ours[0], theirs - theirs[0]
            worst = np.max(np.abs(change_ours - change_theirs))
            print(f"{d} {m}: onset {ours[0]:.1f} vs {theirs[0]:.1f} N; largest change "
                  f"{np.max(np.abs(change_theirs)):.1f} N, difference of changes {worst:.2f} N")
            assert abs(ours[0] - theirs[0]) < 6.0, (d, m)
            assert worst < max(0.1 * np.max(np.abs(change_theirs)), 2.0), (d, m)


# -- the OpenSim-made trials: a fit that is not circular -----------------------------------


@pytest.fixture(scope="module")
def opensim_fits():
    out = {}
    for d in ("backward", "forward"):
        for srs in (False, True):
            out[(d, srs)] = run_fit(FitRequest(trial=f"opensim-{d}",
                                               model="standing2d", window=0.1, srs=srs,
                                               weight=0.0, check_consistency=False))
    return out


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_no_srs_fit_recovers_opensim_activations(ref, opensim_fits, direction):
    """The no-SRS fit of an OpenSim-made trial recovers OpenSim's activations within
    0.005 for every muscle above 0.02 (the rest sit at the 0.01 floor)."""
    fit = opensim_fits[(direction, False)]
    assert fit.solution.converged and fit.solution.snopt.success
    true = ref["baseline"]["activations"]
    assert fit.trial.meta["true_activations"] == pytest.approx(true)
    found = dict(zip(fit.trial.muscles, fit.solution.activations))
    for m, a in true.items():
        print(f"{direction} {m}: fitted {found[m]:.4f}, OpenSim {a:.4f}")
        if a > 0.02:
            assert abs(found[m] - a) < 0.005, m


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_srs_fits_the_opensim_trial_worse(opensim_fits, direction):
    """OpenSim's muscles have no SRS: the SRS model fits their torques worse than the
    plain Hill model (the other direction of the synthetic, SRS-made trials' check)."""
    plain = float(np.mean(opensim_fits[(direction, False)].solution.rmse))
    srs = float(np.mean(opensim_fits[(direction, True)].solution.rmse))
    print(f"{direction}: mean torque RMSE no SRS {plain:.4f} N m, SRS {srs:.4f} N m")
    assert plain < srs
    assert math.isfinite(srs)
