"""Perturbed standing: equilibrium, energy, the prescribed platform, convergence, outputs."""

import json
import math

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from srs_drake.cli import main
from srs_drake.perturbation.baseline import solve_baseline_activations
from srs_drake.perturbation.diagram import build_perturbation_diagram
from srs_drake.perturbation.platform import stationary_platform
from srs_drake.perturbation.simulate import (
    PerturbationOptions,
    muscle_parameters_for,
    posture_geometry,
    simulate_perturbation,
    summarize,
)


@pytest.fixture(scope="module")
def backward_srs():
    return simulate_perturbation(PerturbationOptions(direction="backward", srs=True,
                                                     check_platform_tracking=True))


@pytest.fixture(scope="module")
def backward_plain():
    return simulate_perturbation(PerturbationOptions(direction="backward", srs=False))


def test_standing_still(capsys):
    """No platform motion: the model, with and without SRS, stays in its static
    equilibrium (drift < 1e-8 deg over 100 ms; measured 1.5e-11 and 1.4e-10 deg: the
    baseline balances gravity to 1e-9 N m and the muscles start in equilibrium)."""
    for srs in (True, False):
        r = simulate_perturbation(PerturbationOptions(platform="none", srs=srs))
        drift = {j: abs(r.angle_change_deg(j, 0.1)) for j in r.angles}
        print(f"{'SRS' if srs else 'no SRS'}: drift over 100 ms (deg) {drift}")
        assert max(drift.values()) < 1e-8
        assert abs(r.cop_anterior_of_ankle - r.cop_anterior_of_ankle[0]).max() < 1e-6


def test_energy_conserved_without_muscles():
    """Muscles removed, platform fixed: total energy conserved to 1e-6 over 0.5 s."""
    setup = build_perturbation_diagram("standing2d", None, stationary_platform(1.0),
                                       with_muscles=False)
    plant = setup.plant
    context = setup.diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    posture = setup.model.description.meta["standing_posture"]["coordinates_rad"]
    plant.SetPositions(pc, setup.model.positions(posture))
    energy0 = plant.CalcKineticEnergy(pc) + plant.CalcPotentialEnergy(pc)
    simulator = Simulator(setup.diagram, context)
    integrator = ResetIntegratorFromFlags(simulator, "runge_kutta3", 1e-3)
    integrator.set_target_accuracy(1e-8)
    simulator.AdvanceTo(0.5)
    energy = plant.CalcKineticEnergy(pc) + plant.CalcPotentialEnergy(pc)
    assert plant.CalcKineticEnergy(pc) > 100.0  # the unsupported body has collapsed
    assert abs(energy - energy0) / abs(energy0) < 1e-6
    assert abs(plant.GetPositions(pc)[setup.platform_index]) < 1e-12


def test_platform_acceleration_is_prescribed(backward_srs):
    r = backward_srs
    # Exact up to rounding (measured 5.6e-14 m/s^2): the force is solved, not a spring.
    assert np.max(np.abs(r.platform_acceleration_simulated - r.platform["acceleration"])) < 1e-10
    assert np.max(np.abs(r.platform["acceleration"])) > 4.0


@pytest.fixture(scope="module")
def backward_srs_tight():
    return simulate_perturbation(PerturbationOptions(direction="backward", srs=True,
                                                     integrator_accuracy=1e-6))


def test_default_accuracy_converged_per_joint(backward_srs, backward_srs_tight):
    """Against a run at accuracy 1e-6, every joint's angle change at 50 and 100 ms is
    within 0.5 % or 0.002 deg (exact piecewise SRS law), and at 100 ms within 2e-4
    relative (README: 1.1e-4 measured, the knee; 50 ms: up to 7.2e-4, the hip)."""
    for joint in ("ankle", "knee", "hip"):
        for t in (0.05, 0.1):
            a = backward_srs.angle_change_deg(joint, t)
            b = backward_srs_tight.angle_change_deg(joint, t)
            print(f"{joint} {t * 1e3:g} ms: 1e-3 {a:+.5f}, 1e-6 {b:+.5f} deg "
                  f"({abs(a - b) / abs(b):.3%})")
            assert abs(a - b) <= max(0.005 * abs(b), 0.002), (joint, t)
            if t == 0.1:
                assert abs(a - b) <= 2e-4 * abs(b), joint


def test_tight_accuracy_costs_less_than_ten_times_the_default(backward_srs,
                                                               backward_srs_tight):
    """Integration at 1e-6 within 10x the time of the default 1e-3 (a ratio measured in one
    process, not a timing target), and its cost in derivative evaluations, which does not
    depend on the machine's load: measured 685 against 373, 1.84x (the integrate module
    doc)."""
    ratio = backward_srs_tight.integration_seconds / backward_srs.integration_seconds
    evaluations = [r.integrator["derivative_evaluations"]
                   for r in (backward_srs, backward_srs_tight)]
    print(f"integration 1e-3: {backward_srs.integration_seconds:.3f} s "
          f"({backward_srs.steps} steps); 1e-6: {backward_srs_tight.integration_seconds:.3f} s "
          f"({backward_srs_tight.steps} steps); ratio {ratio:.1f}; derivative evaluations "
          f"{evaluations}")
    assert ratio < 10.0
    assert 1.5 < evaluations[1] / evaluations[0] < 2.5


def test_smooth_srs_law_error_against_piecewise(backward_srs_tight):
    """The smooth SRS law of the activation problem (width 1e-4) against the exact law in a
    forward simulation (both at 1e-6): the knee's 100 ms angle change differs by 2.6 %
    (README; measured 2.59 %), the largest of the three joints."""
    smooth = simulate_perturbation(PerturbationOptions(
        direction="backward", srs=True, integrator_accuracy=1e-6, srs_smoothing_width=1e-4))
    worst = 0.0
    for joint in ("ankle", "knee", "hip"):
        a = smooth.angle_change_deg(joint, 0.1)
        b = backward_srs_tight.angle_change_deg(joint, 0.1)
        rel = abs(a - b) / abs(b)
        worst = max(worst, rel)
        print(f"{joint} 100 ms: smooth (w = 1e-4) {a:+.5f}, piecewise {b:+.5f} deg ({rel:.2%})")
        if joint == "knee":
            knee = rel
    assert knee == worst
    assert 0.0255 <= knee < 0.0265


def test_perturbation_diagram_converts_to_autodiff():
    """ToAutoDiffXd() works, and the Jacobian of the time derivatives it gives matches
    central differences of the float Diagram."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    from srs_drake.perturbation.platform import RampAndHold

    setup = build_perturbation_diagram("standing2d", None, RampAndHold().trajectory(0.1))
    diagram = setup.diagram
    ad = diagram.ToAutoDiffXd()
    context = diagram.CreateDefaultContext()
    posture = setup.model.description.meta["standing_posture"]["coordinates_rad"]
    setup.plant.SetPositions(setup.plant.GetMyMutableContextFromRoot(context),
                             setup.model.positions(posture))
    setup.activation_source.get_mutable_source_value(
        setup.activation_source.GetMyMutableContextFromRoot(context)).set_value(
        np.full(9, 0.05))
    x0 = context.get_continuous_state_vector().CopyToVector()
    x0[-9:] = 0.1
    context.SetTime(0.03)
    context.SetContinuousState(x0)
    xdot = diagram.EvalTimeDerivatives(context).CopyToVector()
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    ad_context.SetContinuousState(InitializeAutoDiff(x0).ravel())
    ad_xdot = ad.EvalTimeDerivatives(ad_context).CopyToVector()
    np.testing.assert_allclose(ExtractValue(ad_xdot).ravel(), xdot, rtol=1e-12, atol=1e-9)
    J = ExtractGradient(ad_xdot)
    fd = np.zeros_like(J)
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = 1e-7
        context.SetContinuousState(x0 + e)
        up = diagram.EvalTimeDerivatives(context).CopyToVector()
        context.SetContinuousState(x0 - e)
        fd[:, i] = (up - diagram.EvalTimeDerivatives(context).CopyToVector()) / 2e-7
    assert np.max(np.abs(J - fd)) < 1e-6 * np.max(np.abs(fd))


def test_no_muscle_pushes_in_the_grid():
    """No muscle has a negative tendon force at onset or at any sample of the 8 grid cells."""
    from srs_drake.perturbation.grid import run_grid

    for r in run_grid():
        assert np.all(r.baseline.tendon_force >= 0.0), r.options.label()
        assert r.tendon_force.min() >= 0.0, r.options.label()
        summary = summarize(r)
        # The summary's minimum is the samples' own, muscle by muscle.
        assert list(summary["min_tendon_force_N"].values()) == r.tendon_force.min(axis=0).tolist()
        assert summary["curve_set"] == "degroote2016"


def test_a_pushing_muscle_is_an_error():
    """With the printed 2016 curves a slack muscle would push: an error naming it, not a
    number."""
    with pytest.raises(ValueError, match="muscle 'glut_max_r'.*pushes"):
        simulate_perturbation(PerturbationOptions(curve_set="degroote2016_printed",
                                                  duration=0.01))


def test_baseline_activations_balance_gravity_with_least_effort():
    options = PerturbationOptions()
    params = muscle_parameters_for("standing2d", options)
    setup = build_perturbation_diagram("standing2d", params, stationary_platform())
    posture = setup.model.description.meta["standing_posture"]["coordinates_rad"]
    lMT, R, tau_g, _ = posture_geometry(setup, posture)
    coords = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
    cols = [setup.model.velocity_index(c) for c in coords]
    base = solve_baseline_activations(params, lMT, R[:, cols], tau_g[cols], coords)
    assert base.max_residual < 1e-9
    assert np.all(base.activations >= params.min_activation) and np.all(base.activations <= 0.3)
    soleus = params.index("soleus_r")
    assert base.activations[soleus] > 0.02  # plantarflexors hold the forward-leaning body
    # Local optimality: moving along the balance constraint's null space (free muscles)
    # never lowers the effort.
    from srs_drake.muscle import mechanics

    def balance(a):
        F = mechanics.static_equilibrium(lMT, a, params)
        return R[:, cols].T @ (params.max_isometric_force * F) + tau_g[cols]

    free = base.activations > params.min_activation
    J = np.column_stack([(balance(base.activations + 1e-6 * np.eye(9)[i])
                          - balance(base.activations - 1e-6 * np.eye(9)[i])) / 2e-6
                         for i in range(9)])[:, free]
    null = np.linalg.svd(J)[2][len(coords):].T
    for k in range(null.shape[1]):
        for step in (1e-3, -1e-3):
            trial = base.activations.copy()
            trial[free] += step * null[:, k]
            assert np.sum(trial ** 2) >= base.effort - 1e-12
    # A posture the muscles cannot hold within a tiny bound fails clearly.
    with pytest.raises(ValueError,
                       match="posture cannot be held .* activations in \\[0.01, 0.02\\]"):
        solve_baseline_activations(params, lMT, R[:, cols], tau_g[cols], coords, upper=0.02)


def test_cop_starts_under_the_center_of_mass(backward_srs):
    posture = backward_srs.posture
    assert backward_srs.cop_anterior_of_ankle[0] == pytest.approx(0.045, abs=1e-9)
    assert posture["knee_angle_r"] == pytest.approx(math.radians(-5))
    # The COP stays on the foot (heel about 5 cm behind, toes 20 cm in front of the ankle).
    assert -0.05 < backward_srs.cop_anterior_of_ankle.min()
    assert backward_srs.cop_anterior_of_ankle.max() < 0.2


def test_srs_stiffens_the_response_to_a_backward_translation(backward_srs, backward_plain):
    """Backward platform motion dorsiflexes the ankle and stretches the active plantarflexors;
    their SRS halves the ankle's excursion and dominates the change in muscle force."""
    srs, plain = summarize(backward_srs), summarize(backward_plain)
    assert srs["angle_change_deg"]["ankle"]["0.1"] > 0  # dorsiflexion
    assert srs["angle_change_deg"]["ankle"]["0.1"] < 0.7 * plain["angle_change_deg"]["ankle"]["0.1"]
    assert srs["srs_share_of_force_change"]["0.1"] > 0.5
    assert plain["srs_share_of_force"]["0.1"] == 0.0
    assert srs["ankle_stiffness_mgh"] > 1.0 > plain["ankle_stiffness_mgh"]
    # Angles change by well under a degree in the first 50 ms (SPEC 1).
    assert all(abs(v["0.05"]) < 1.0 for v in srs["angle_change_deg"].values())


def test_cli_perturb_writes_files(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["perturb", "--direction", "forward", "--no-srs", "--duration", "0.05",
                 "--tendon-stiffness-scale", "2", "--figure", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("angle_change_deg", "cop_anterior_m", "srs_share_of_force",
                "srs_share_of_force_change", "ankle_stiffness_mgh", "integrator",
                "integration_seconds", "total_seconds"):
        assert key in summary
    assert set(summary["angle_change_deg"]) == {"ankle", "knee", "hip"}
    assert set(summary["angle_change_deg"]["ankle"]) == {"0.05"}
    assert summary["options"]["tendon_stiffness_scale"] == 2.0
    header = (out / "kinematics.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["time", "platform_position_m", "platform_velocity_m_per_s",
                          "platform_acceleration_m_per_s2"]
    assert "ankle_angle_r_deg" in header and "cop_anterior_of_ankle_m" in header
    assert (out / "perturb.png").stat().st_size > 10_000


def test_cli_perturb_bad_input(tmp_path, capsys):
    assert main(["perturb", "--direction", "up", "--out", str(tmp_path / "a")]) == 2
    assert "unknown direction 'up'" in capsys.readouterr().err
    bad = tmp_path / "platform.csv"
    bad.write_text("time,position\n0,0\n0.1,nan\n")
    assert main(["perturb", "--platform", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "platform.csv" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_measured_platform_file(tmp_path):
    t = np.linspace(0, 0.2, 201)
    x = -0.02 * (t / 0.2) ** 3
    path = tmp_path / "measured.csv"
    path.write_text("time,position\n" + "\n".join(f"{a},{b}" for a, b in zip(t, x)) + "\n")
    r = simulate_perturbation(PerturbationOptions(platform=str(path), duration=0.05))
    assert r.platform["position"][-1] == pytest.approx(x[50], abs=1e-6)
    assert r.angle_change_deg("ankle", 0.05) > 0
