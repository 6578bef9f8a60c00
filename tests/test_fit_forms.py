"""The activation problem's two forms, its Drake solvers and the SRS gain identified from data
(issue 20).

References: closed forms (the activation dynamics' partials, the SRS force's linearity in
gamma), the trapezoidal rule, feasibility (a constant activation pattern is a feasible point
of the time-varying program), forward simulation of the fitted muscles (consistency checks),
and the gains the built-in trials were made with (synthetic: the package's own model at
SPEC's gamma = 280.8; OpenSim-made: OpenSim 4.6 muscles without SRS, gamma = 0).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from srs_drake.cli import main
from srs_drake.errors import SrsDrakeError
from srs_drake.fit.problem import ActivationProblem, FitOptions
from srs_drake.fit.run import FitRequest, load_trial, read_activations, run_fit
from srs_drake.muscle import mechanics
from srs_drake.muscle.activation import activation_rate, activation_rate_with_partials
from srs_drake.musculoskeletal.model_files import load_model_description

SPEC_GAMMA = 280.8  # SPEC 2.3, the gain the synthetic trials were made with


@pytest.fixture(scope="module")
def standing():
    return load_model_description("standing2d")


@pytest.fixture(scope="module")
def backward(standing):
    return load_trial(FitRequest(trial="opensim-backward"), standing)


def test_activation_rate_partials_match_central_differences():
    """Closed-form partials of De Groote's activation dynamics against central differences
    over excitations and activations across [0.01, 1], both signs of e - a."""
    e, a = np.meshgrid(np.linspace(0.01, 1.0, 23), np.linspace(0.01, 1.0, 19))
    e, a = e.ravel(), a.ravel()
    rate, d_e, d_a = activation_rate_with_partials(e, a)
    h = 1e-6
    assert rate == pytest.approx(activation_rate(e, a), rel=1e-14, abs=1e-12)
    fd_e = (activation_rate(e + h, a) - activation_rate(e - h, a)) / (2 * h)
    fd_a = (activation_rate(e, a + h) - activation_rate(e, a - h)) / (2 * h)
    assert np.max(np.abs(d_e - fd_e)) < 1e-5 * np.max(np.abs(fd_e))
    assert np.max(np.abs(d_a - fd_a)) < 1e-5 * np.max(np.abs(fd_a))


def test_srs_gamma_partial_is_the_srs_force_per_unit_gain(standing, backward):
    """The SRS force is linear in gamma (SPEC 2.3), so r(2 gamma) - r(gamma) equals
    gamma * d r / d gamma exactly; fibers stretched from their reference by 0.5-4 mm (the
    element resists stretch only)."""
    p = standing.muscle_parameters.variant(srs=True, srs_smoothing_width=1e-4)
    N = p.size
    lmt = backward.mtu_length[0]  # the standing posture
    F = mechanics.static_equilibrium(lmt, np.full(N, 0.1), p)
    lM = mechanics.fiber_length_with_partials(F, lmt, p)[0]
    for shift in (-0.5e-3, -2e-3, -4e-3):
        q = p.with_values(srs_reference_fiber_length=lM + shift,
                          onset_activation=np.full(N, 0.1))
        r1 = mechanics.implicit_residual(F, np.zeros(N), lmt, np.zeros(N), np.full(N, 0.1), q)
        q2 = q.with_values(srs_gamma=2.0 * q.srs_gamma)
        r2 = mechanics.implicit_residual(F, np.zeros(N), lmt, np.zeros(N), np.full(N, 0.1), q2)
        assert r2.residual - r1.residual == pytest.approx(q.srs_gamma * r1.d_srs_gamma,
                                                          rel=1e-10, abs=1e-13)
        assert np.any(np.abs(r1.d_srs_gamma) > 1e-6)


@pytest.fixture(scope="module")
def constant_and_varying(standing, backward):
    """The 30 ms window of opensim-backward: the constant optimum at w = 1 N^2 m^2 s and the
    time-varying optimum (reduced space, certified by SNOPT) at the same effort per unit
    time."""
    constant = ActivationProblem(backward, standing.muscle_parameters, FitOptions(window=0.03))
    c = constant.solve(1.0)
    varying = ActivationProblem(backward, standing.muscle_parameters, FitOptions(
        window=0.03, activations="time-varying", knot_interval=2e-3, onset="isometric"))
    v = varying.solve(1.0 / 0.03)
    return constant, c, varying, v


def test_time_varying_optimum_is_no_worse_than_the_constant_one(constant_and_varying):
    """Constant activations are a feasible point of the time-varying program, where their
    effort w/T * int sum a^2 dt equals the constant form's w sum a^2: the time-varying
    optimum must cost no more. The two forms' knots differ (1 and 2 ms), so the comparison
    allows the trapezoidal rule's difference, 1 %."""
    _, c, varying, v = constant_and_varying
    assert v.status == "converged" and v.solver == "reduced" and v.snopt.success
    assert v.reduced_status == "converged" and v.reduced_iterations > 0
    assert v.activations.shape == (varying.M, varying.N)
    assert v.objective <= 1.01 * c.objective
    # Its effort is the trapezoidal integral of sum a^2.
    w = varying.trapezoid_weights()
    assert v.effort == pytest.approx(float(w @ np.sum(v.activations ** 2, axis=1)), rel=1e-12)
    assert np.all(v.activations >= varying.p.min_activation - 1e-8)
    assert np.all(v.activations <= 1.0 + 1e-8)


def test_time_varying_fit_reproduced_by_forward_simulation(constant_and_varying):
    """Consistency check: the muscles simulated forward (Drake radau3) along the optimized
    MTU lengths at the fitted activations (first-order hold between knots, as the
    trapezoidal collocation treats them) reproduce the collocation's tendon forces."""
    from srs_drake.fit.run import consistency_check

    _, _, varying, v = constant_and_varying
    check = consistency_check(varying, v)
    assert check["tendon_force_relative_rms"] < 0.02


def test_forms_and_solvers_are_refused_where_they_do_not_apply(standing, backward):
    with pytest.raises(SrsDrakeError, match="time-varying"):
        FitOptions(window=0.6)
    with pytest.raises(SrsDrakeError, match="at most 2 s"):
        FitOptions(window=2.5, activations="time-varying")
    with pytest.raises(SrsDrakeError, match="activation dynamics need time-varying"):
        FitOptions(activation_dynamics=True)
    with pytest.raises(SrsDrakeError, match="unknown activations form"):
        FitOptions(activations="piecewise")
    with pytest.raises(SrsDrakeError, match="needs constant activations and the SRS model"):
        FitOptions(identify=("srs_gamma",), srs=False)
    assert FitOptions(activations="time-varying").max_activation == 1.0
    assert FitOptions().max_activation == 0.3
    problem = ActivationProblem(backward, standing.muscle_parameters, FitOptions(
        window=0.01, activations="time-varying", knot_interval=5e-3))
    with pytest.raises(SrsDrakeError, match="unknown solver"):
        problem.solve(1.0, solver="cplex")
    with pytest.raises(SrsDrakeError, match="--solver reduced has no activation dynamics"):
        run_fit(FitRequest(trial="opensim-backward", activations="time-varying",
                           activation_dynamics=True, solver="reduced", weight=1.0))
    with pytest.raises(SrsDrakeError, match="isometric or steady onset"):
        run_fit(FitRequest(trial="opensim-backward", activations="time-varying",
                           onset="free", solver="reduced", weight=1.0))


def test_cli_writes_a_time_varying_table_that_perturb_refuses(tmp_path, capsys):
    out = tmp_path / "tv"
    assert main(["fit", "--trial", "opensim-backward", "--activations", "time-varying",
                 "--window", "0.02", "--mesh-interval", "0.005", "--weight", "10",
                 "--onset", "isometric", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "reduced space converged" in text and "SNOPT exit 1" in text
    lines = (out / "activations.csv").read_text().splitlines()
    names = load_model_description("standing2d").muscle_names
    assert lines[0].split(",") == ["time", *names]
    assert len(lines) == 1 + 5  # knots 0, 5, 10, 15, 20 ms
    assert (out / "tendon_forces.csv").exists() and (out / "activations.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["activations_form"] == "time-varying"
    assert summary["solver"]["solver"] == "Levenberg-Marquardt (reduced space)"
    assert summary["solver"]["snopt"]["success"] is True
    assert summary["effort_term"] == "integral of sum a^2 dt"
    assert set(summary["activations"]["mean"]) == set(names)
    with pytest.raises(SrsDrakeError, match="time-varying activations"):
        read_activations(out / "activations.csv", names)


@pytest.mark.parametrize("trial, check", [
    pytest.param("synthetic-backward", lambda g: abs(g - SPEC_GAMMA) <= 0.1 * SPEC_GAMMA,
                 marks=pytest.mark.slow),
    ("opensim-backward", lambda g: g <= 0.1 * SPEC_GAMMA),
])
def test_identified_srs_gamma(trial, check):
    """``--identify srs_gamma`` on the 50 ms windows at the trade-off pick: within 10 % of
    the gain a synthetic trial was made with, at most a tenth of it on OpenSim's (no SRS)."""
    outcome = run_fit(FitRequest(trial=trial, window=0.05, identify="srs_gamma",
                                 check_consistency=False))
    ident = outcome.solution.identified
    assert outcome.solution.report.success and outcome.solution.report.solver == "SNOPT"
    assert check(ident["srs_gamma"]), ident["srs_gamma"]
    low, high = ident["srs_gamma_interval"]
    assert low <= ident["srs_gamma"] <= high
    costs = [r["objective"] for r in ident["profile"]]
    assert min(costs) >= ident["objective_identified"] * (1 - 1e-6)
    assert ident["objective_identified"] <= ident["objective_at_nominal"] * (1 + 1e-9)


def test_time_varying_reduced_jacobian_matches_central_differences(standing, backward):
    """The reduced time-varying problem's torque-tracking Jacobian (sensitivities of the
    march in every knot's activation and the offsets) against central differences."""
    from srs_drake.fit.condensed_varying import residuals

    problem = ActivationProblem(backward, standing.muscle_parameters, FitOptions(
        window=0.02, activations="time-varying", knot_interval=5e-3, onset="steady"))
    M, N = problem.M, problem.N
    rng = np.random.default_rng(0)
    a = 0.08 + 0.01 * rng.random((M, N))
    off = 0.2 * rng.standard_normal(N)
    _, _, J, _, _ = residuals(problem, a, off, 3.0)
    x = np.column_stack([a.T, off]).ravel()
    h = 1e-6
    fd = np.zeros_like(J)
    for i in range(x.size):
        cols = []
        for sign in (1.0, -1.0):
            theta = x.copy()
            theta[i] += sign * h
            theta = theta.reshape(N, M + 1)
            cols.append(residuals(problem, theta[:, :M].T, theta[:, M], 3.0)[0])
        fd[:, i] = (cols[0] - cols[1]) / (2 * h)
    assert np.max(np.abs(J - fd)) < 1e-6 * np.max(np.abs(fd))


def test_time_varying_snopt_from_the_cold_start_is_no_better_than_the_reduced_optimum(
        constant_and_varying):
    """SNOPT alone on the same time-varying program, from the cold start, ends feasible
    (its own success) at a cost no lower than the reduced-space optimum's (measured: 6x
    higher at SNOPT's 1e-4 tolerance; at 1e-8 it stops in numerical difficulties: the
    README's "Solvers")."""
    _, _, varying, v = constant_and_varying
    s = varying.solve(1.0 / 0.03, solver="snopt")
    assert s.solver == "snopt" and s.report.solver == "SNOPT" and s.report.success
    assert s.report.major_iterations > 0 and s.start == "cold"
    assert s.objective >= v.objective * (1 - 1e-6)


def test_ipopt_report_counts_its_own_iterations():
    """``srs_drake.ipopt.solve`` reads IPOPT's iteration count from its output file: an
    iteration limit of 3 stops at 3 iterations with IPOPT's 'Maximum Number of Iterations
    Exceeded'; from the same start without a limit it finds Rosenbrock's minimum (1, 1)."""
    from pydrake.solvers import MathematicalProgram

    from srs_drake import ipopt

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddCost((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2)
    result, free = ipopt.solve(prog, np.array([-1.2, 1.0]))
    assert free.success and free.optimal and free.solver == "IPOPT"
    assert free.major_iterations > 3 and free.minor_iterations is None
    assert result.GetSolution(x) == pytest.approx([1.0, 1.0], abs=1e-6)
    _, limited = ipopt.solve(prog, np.array([-1.2, 1.0]), (("max_iter", 3),))
    assert not limited.success and limited.major_iterations == 3
    assert "Maximum Number of Iterations" in limited.exit_message


def test_moco_trial_emg_is_read_with_its_channel_mapping():
    """The Moco walking trial's EMG (``srs_drake/data/moco_walk_right_stance``): every
    channel of ``emg_muscles.json`` maps to muscles of ``rajagopal_leg``, the envelopes cover
    the trial's window, and a fit whose activations follow a channel's envelope correlates
    with it at r = 1 (Pearson's r is invariant to scale and offset)."""
    from types import SimpleNamespace

    from srs_drake.fit.run import data_folder, emg_correlations, load_emg

    muscles = load_model_description("rajagopal_leg").muscle_names
    emg = load_emg(data_folder("moco_walk_right_stance"), muscles)
    assert set(emg["by_channel"]) >= {"soleus", "gastrocnemius", "tibialis_anterior"}
    assert emg["by_channel"]["gastrocnemius"] == ["gasmed_r", "gaslat_r"]
    assert emg["basis"]["soleus"] == "moco_example"
    assert emg["time"][0] == pytest.approx(0.48) and emg["time"][-1] == pytest.approx(0.88)
    times = np.linspace(0.5, 0.85, 36)
    fitted = np.full((times.size, len(muscles)), 0.02)
    soleus = np.interp(times, emg["time"], emg["channels"]["soleus_r"])
    fitted[:, muscles.index("soleus_r")] = 0.01 + 0.5 * soleus
    r = emg_correlations(SimpleNamespace(times=times, activations=fitted), emg, muscles)
    assert r["soleus"]["r"] == pytest.approx(1.0, abs=1e-12)
    assert r["soleus"]["muscles"] == ["soleus_r"]


def test_time_varying_tradeoff_sweep_reports_every_points_solver():
    """A time-varying trade-off sweep: 8 weights, each point with its reduced solver's own
    status and iterations, the pick certified by SNOPT (its exit code in the table)."""
    outcome = run_fit(FitRequest(trial="opensim-backward", window=0.03, mesh_interval=5e-3,
                                 activations="time-varying", onset="isometric",
                                 check_consistency=False))
    rows = outcome.tradeoff.table()
    assert len(rows) == 8
    assert all(r["solver"] == "reduced" and r["reduced_status"] in
               ("converged", "iteration_limit", "stalled") for r in rows)
    assert all(r["reduced_iterations"] >= 1 for r in rows)
    picked = [r for r in rows if r["picked"]]
    assert len(picked) == 1 and picked[0]["snopt_certified"]
    assert outcome.solution.snopt.exit_code == 1


def test_correlations_with_a_reference_skip_quiet_muscles():
    """``study_whole_trials.correlations``: Pearson r per muscle against a reference on its
    own time grid (interpolated onto the knots), r = 1 for a scaled copy and -1 for a
    mirrored one, muscles at or below the 0.05 mean-activation floor left out."""
    from srs_drake.study_whole_trials import correlations

    t_ref = np.linspace(0.0, 1.0, 101)
    wave = 0.3 + 0.2 * np.sin(2 * np.pi * t_ref)
    reference = {"time": t_ref, "activations": {"a": wave, "b": 0.6 - wave,
                                                "quiet": np.full(101, 0.02)}}
    knots = np.linspace(0.0, 1.0, 11)
    fitted = np.column_stack([2.0 * np.interp(knots, t_ref, wave),
                              np.interp(knots, t_ref, wave), np.full(11, 0.03)])
    r = correlations(knots, fitted, ["a", "b", "quiet"], reference)
    assert set(r) == {"a", "b"}
    assert r["a"] == pytest.approx(1.0, abs=1e-12) and r["b"] == pytest.approx(-1.0, abs=1e-12)
