"""OpenSim Moco's MocoInverse on the walking stance window: the field's reference for the fit.

Development script: it needs the ``opensim`` package (4.6, with Moco and CasADi/IPOPT), which
the package and its default tests do not, and OpenSim's Gait2392 example data of subject01
(CC BY 3.0, the OpenSim authors), read from outside the repository. It writes
``tests/fixtures/mocoinverse_walking/`` (see the README.md there).

The problem (Dembia et al. 2020, "OpenSim Moco", PLoS Comput Biol 16(12): e1008493; the
muscle of De Groote et al. 2016, Ann Biomed Eng 44(10):2922-2936). MocoInverse prescribes the
kinematics and solves, by direct collocation (CasADi + IPOPT)::

    min  int_t0^tf  [ sum_m e_m(t)^2 + w_r sum_j u_j(t)^2 ] dt        (w_r = reserves_weight)
         + 0.01 int sum_m (dF~T_m/dt)^2 dt   (Moco's implicit-derivative regularization)
    s.t. sum_m r_jm(q) F_T,m(t) + u_j(t) F_opt,j + tau_ext,j(t) = ID_j(q, q', q'')  (every j)
         a_m' = f_act(e_m, a_m)       (De Groote 2016 activation dynamics, 15 / 60 ms)
         F_T,m from the implicit tendon-compliance state, with the muscle's force balance
           (a fL(lM~) fV(vM~) + fPE(lM~)) cos(alpha) = fT(lT~)  at every mesh point
         0.01 <= e_m, a_m <= 1,   a_m(t0) = e_m(t0)   (MocoInitialActivationGoal)

where ``u_j`` are the reserve (CoordinateActuator) controls and ``F_opt,j`` their optimal
forces. The model (``subject01_simbody.osim``) is processed the Moco way:

1. every muscle removed except the 43 right-leg muscles of srs-drake's ``subject01_leg3d``
   (``models/subject01_leg3d/muscles.json``, in that order);
2. reserves: a ``CoordinateActuator`` with optimal force ``FITTED_RESERVE_NM`` (1 N m, so
   expensive) on each of the 7 fitted right-leg coordinates, then ``ModOpAddReserves`` with
   ``OTHER_RESERVE`` (strong, nearly free) on every other coordinate (pelvis, left leg,
   lumbar: they carry what the removed muscles and the residuals carry);
3. ``ModOpReplaceMusclesWithDeGrooteFregly2016``; tendon compliance on for every muscle
   (``ignore_tendon_compliance`` false, ``ModOpUseImplicitTendonComplianceDynamicsDGF``);
   fiber damping 0 (``ModOpFiberDampingDGF(0)``: srs-drake's muscle has none); passive fiber
   forces kept (srs-drake's muscle has them: De Groote's curve, zero at lM~ = 0.2, strain
   0.6 at one norm force); tendon strain 0.049 at one norm force, i.e. kT = 35 as srs-drake,
   and activation / deactivation time constants 15 / 60 ms as srs-drake (the replacement
   copies gait2392's Thelen values, strain 0.033 and 10 / 40 ms, which are overridden);
4. ``ModOpAddExternalLoads(subject01_walk1_grf.xml)``: both feet's ground reactions.

Kinematics: ``subject01_walk1_ik.mot`` (0.5 to 4 s, degrees) through a ``TableProcessor``:
``TabOpLowPassFilter(6 Hz)`` (the example's ID filter, as srs-drake's walking ID file),
``TabOpUseAbsoluteStateNames``; MocoInverse converts degrees to radians from the file's
``inDegrees=yes`` header (``processAndConvertToRadians``); window 0.7 to 1.2 s, mesh
interval 0.01 s; ``kinematics_allow_extra_columns`` true.

How it is solved. MocoInverse's own study (``MocoInverse.initialize()``, all its solver
settings: Hermite-Simpson, implicit multibody dynamics, L-BFGS IPOPT, forward finite
differences, random sparsity detection), solved by ``MocoStudy.solve()`` (what
``MocoInverse.solve()`` does, less inserting the prescribed kinematics, which the outputs do
not read), with three settings of this script:

* threads: the solver's ``parallel`` property, ``--threads`` (default 1: serial, ``parallel``
  0; Moco reads 1 as *all cores*), so that the solve uses one core of a shared machine;
  ``OPENSIM_MOCO_PARALLEL`` is set to the same for the rigid-tendon start below;
* the initial guess (``--guess rigid-tendon``, the default). Moco's default guess (the
  bounds' midpoints: activations and excitations 0.5, normalized tendon forces 2.5, reserves
  0) is far from the compliant muscles' equilibrium: IPOPT starts with primal infeasibility
  695, and on 2026-12-21 it was still 0.3 after 73 iterations and 63 minutes, the objective
  up from 5.5 to 4491 (the costly reserves carrying the torques while the tendon forces
  moved). So the guess is made feasible first: (1) the same MocoInverse with rigid tendons
  and no passive fiber force (``rigid_tendon_start``, tolerance ``WARM_START_TOLERANCE``:
  about 20 iterations, a minute; objective 0.8, so the 43 muscles carry the ID torques; with
  passive forces and rigid tendons tfl_r, at lM~ 1.6-2.0, pulls 13 times its maximum
  isometric force and the others cancel it, which the compliant tendon does not need);
  (2) its activations and excitations, and each compliant muscle's normalized tendon force
  from its own equilibrium residual (``DeGrooteFregly2016Muscle.calcEquilibriumResidual``,
  passive force included) along those MTU lengths, speeds and activations
  (``equilibrium_tendon_forces``); (3) every reserve's control corrected by the change in
  the muscles' generalized forces, so the multibody equations hold (``initial_guess``).
  IPOPT then starts at primal infeasibility about 1, the reserves carrying the passive
  torques. ``--guess default`` keeps Moco's guess;
* IPOPT's ``mu_max`` 0.1 (``IPOPT_OPTIONS``, an ``ipopt.opt`` file in the working
  directory; ``--no-ipopt-options`` drops it): L-BFGS IPOPT's adaptive barrier parameter
  otherwise climbs to 10^2-10^3 within tens of iterations, and the objective with it.

The problem solved (objective, constraints, bounds, tolerances) is the same whatever these
settings.

Status (2026-12-25): with these settings the 1e-4 solve still does not converge in a
practical time on this machine (``UNFINISHED_RUN.md`` in the fixture folder). From the
rigid-tendon guess (objective 574, primal infeasibility 1.0) IPOPT reached objective 205 and
infeasibility 0.27 by iteration 50; then the objective rose again, to 405, and the dual
infeasibility to 1e4 by iteration 103 (17 minutes, one thread, about 10 s an iteration),
most steps cut to 1-5 % of IPOPT's direction by the fraction-to-the-boundary rule. The
largest equilibrium residual is med_gas_r's during push-off. Tried in short runs and no
better: IPOPT's monotone barrier (``mu_init`` 0.01: stalls at objective 330),
``limited_memory_max_history`` 50, Moco's ``scale_variables_using_bounds``; an exact
Hessian's setup had not finished after 10 minutes.

Solved at Moco's default convergence tolerance (1e-3) and at 1e-4 (issue 20: the default
stops with activations 10-40 % high on a comparable walking window). ``solve_seconds`` is
``time.perf_counter`` around ``MocoStudy.solve()`` (Moco's problem setup included);
``initial_guess_seconds`` is the rigid-tendon solve (one per call, shared by its
tolerances and recorded with each); building the guess from it (the equilibrium tendon
forces and the generalized forces, seconds) is in neither.

Run from the repository root (see the fixture's README for the times measured)::

    python tests/reference/make_mocoinverse_walking_reference.py [--data-dir DIR] \
        [--tol 1e-3 1e-4] [--threads 1] [--guess rigid-tendon|default]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
OUT_DIR = REPO / "tests" / "fixtures" / "mocoinverse_walking"
DEFAULT_DATA_DIR = REPO.parent / "shared" / "data" / "gait2392_subject01"
MUSCLES_JSON = REPO / "models" / "subject01_leg3d" / "muscles.json"
MODEL_FILE = "subject01_simbody.osim"
IK_FILE = "subject01_walk1_ik.mot"
GRF_FILE = "subject01_walk1_grf.xml"

T_START, T_END = 0.7, 1.2  # s, right stance (foot loaded 0.598-1.428 s)
MESH_INTERVAL = 0.01  # s
LOWPASS_HZ = 6.0  # as tests/reference/make_opensim_walking_trial_files.py (the example's ID)
TOLERANCES = (1e-3, 1e-4)  # Moco's default convergence tolerance, and the converged one
FITTED_COORDINATES = (
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "ankle_angle_r",
    "subtalar_angle_r",
    "mtp_angle_r",
)
FITTED_RESERVE_NM = 1.0  # N m per unit control: costly reserves on the fitted coordinates
OTHER_RESERVE = 1000.0  # N m (N for pelvis_t*) per unit control: strong reserves elsewhere
FIBER_DAMPING = 0.0
TENDON_STRAIN = 0.049  # at one norm force: kT = 35, srs-drake's DEFAULT_TENDON_STIFFNESS
ACTIVATION_TIME_CONSTANT = 0.015  # s, as srs_drake.muscle.activation
DEACTIVATION_TIME_CONSTANT = 0.060  # s
THREADS = 1  # CasADi threads of the solve (Moco's ``parallel``: 0 serial, 1 all cores, N>1 N)
WARM_START_TOLERANCE = 1e-3  # the rigid-tendon MocoInverse that makes the initial guess
NTF_BOUNDS = (0.0, 5.0)  # Moco's bounds on DeGrooteFregly2016's normalized tendon force
IPOPT_OPTIONS = {"mu_max": 0.1}
"""IPOPT options Moco does not expose, given in an ``ipopt.opt`` file in the solve's working
directory (IPOPT reads it; its "List of user-set options" shows them). With L-BFGS IPOPT's
barrier parameter is adaptive and may rise to its default bound (1e3 times the initial mean
complementarity): it reached 10^3.2 in the 2026-12-21 run, pushing the activations off
their bounds and the objective from 5.5 to 6393; capped at 0.1 it stays at or below 0.1.
A solver setting: the problem and its tolerances are unchanged."""


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def package_muscles() -> list[str]:
    """The 43 right-leg muscles of srs-drake's subject01_leg3d, in the package's order."""
    return [m["name"] for m in json.loads(MUSCLES_JSON.read_text())["muscles"]]


def reserve_name(coordinate: str) -> str:
    return f"reserve_{coordinate}"


def build_model(data_dir: Path, muscles: list[str]) -> osim.Model:
    """The processed model (see the module docstring, steps 1-4)."""
    model = osim.Model(str(data_dir / MODEL_FILE))
    forces = model.updForceSet()
    keep = set(muscles)
    for i in reversed(range(forces.getSize())):
        muscle = osim.Muscle.safeDownCast(forces.get(i))
        if muscle is not None and muscle.getName() not in keep:
            forces.remove(i)
    present = [m.getName() for m in model.getMuscles()]
    assert sorted(present) == sorted(muscles), present
    for c in FITTED_COORDINATES:
        actuator = osim.CoordinateActuator(c)
        actuator.setName(reserve_name(c))
        actuator.setOptimalForce(FITTED_RESERVE_NM)
        actuator.setMinControl(-math.inf)
        actuator.setMaxControl(math.inf)
        model.addForce(actuator)
    model.finalizeConnections()

    processor = osim.ModelProcessor(model)
    processor.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    processor.append(osim.ModOpFiberDampingDGF(FIBER_DAMPING))
    processor.append(osim.ModOpUseImplicitTendonComplianceDynamicsDGF())
    # The fitted coordinates have their reserves already: skip them (True).
    processor.append(osim.ModOpAddReserves(OTHER_RESERVE, math.inf, True))
    processor.append(osim.ModOpAddExternalLoads(str(data_dir / GRF_FILE)))
    processed = processor.process()
    for m in processed.getMuscles():
        dgf = osim.DeGrooteFregly2016Muscle.safeDownCast(m)
        assert dgf is not None, m.getName()
        dgf.set_ignore_tendon_compliance(False)
        dgf.set_ignore_passive_fiber_force(False)
        # replaceMuscles copies Thelen's FmaxTendonStrain (0.033) and time constants
        # (10 / 40 ms) of gait2392; srs-drake's muscle has kT = 35 (strain 0.049) and
        # De Groote's 15 / 60 ms.
        dgf.set_tendon_strain_at_one_norm_force(TENDON_STRAIN)
        dgf.set_activation_time_constant(ACTIVATION_TIME_CONSTANT)
        dgf.set_deactivation_time_constant(DEACTIVATION_TIME_CONSTANT)
    processed.finalizeConnections()
    processed.initSystem()
    return processed


def model_settings(model: osim.Model) -> dict:
    """What the processed model's muscles and reserves are (recorded in summary.json)."""
    dgf = [osim.DeGrooteFregly2016Muscle.safeDownCast(m) for m in model.getMuscles()]
    def values(getter):
        return sorted({round(float(getter(m)), 12) for m in dgf})
    reserves = {}
    for f in model.getForceSet():
        ca = osim.CoordinateActuator.safeDownCast(f)
        if ca is not None:
            reserves[ca.get_coordinate()] = {
                "name": ca.getName(),
                "optimal_force": ca.getOptimalForce(),
            }
    return {
        "muscle_class": sorted({m.getConcreteClassName() for m in model.getMuscles()}),
        "n_muscles": len(dgf),
        "ignore_tendon_compliance": values(lambda m: m.get_ignore_tendon_compliance()),
        "tendon_compliance_dynamics_mode": sorted(
            {m.get_tendon_compliance_dynamics_mode() for m in dgf}),
        "ignore_passive_fiber_force": values(lambda m: m.get_ignore_passive_fiber_force()),
        "ignore_activation_dynamics": values(lambda m: m.get_ignore_activation_dynamics()),
        "fiber_damping": values(lambda m: m.get_fiber_damping()),
        "tendon_strain_at_one_norm_force": values(
            lambda m: m.get_tendon_strain_at_one_norm_force()),
        "passive_fiber_strain_at_one_norm_force": values(
            lambda m: m.get_passive_fiber_strain_at_one_norm_force()),
        "active_force_width_scale": values(lambda m: m.get_active_force_width_scale()),
        "max_contraction_velocity": values(lambda m: m.get_max_contraction_velocity()),
        "activation_time_constant": values(lambda m: m.get_activation_time_constant()),
        "deactivation_time_constant": values(lambda m: m.get_deactivation_time_constant()),
        "min_control": values(lambda m: m.getMinControl()),
        "max_control": values(lambda m: m.getMaxControl()),
        "reserves": reserves,
        "external_loads": GRF_FILE,
    }


def kinematics(data_dir: Path) -> osim.TableProcessor:
    table = osim.TableProcessor(str(data_dir / IK_FILE))
    table.append(osim.TabOpLowPassFilter(LOWPASS_HZ))
    table.append(osim.TabOpUseAbsoluteStateNames())
    return table


SOLVER_SETTING_NAMES = (
    "optim_solver", "transcription_scheme", "multibody_dynamics_mode", "num_mesh_intervals",
    "optim_convergence_tolerance", "optim_constraint_tolerance", "optim_hessian_approximation",
    "optim_finite_difference_scheme", "optim_sparsity_detection", "optim_max_iterations",
    "parallel", "interpolate_control_midpoints", "minimize_implicit_auxiliary_derivatives",
    "implicit_auxiliary_derivatives_weight", "enforce_constraint_derivatives")


def solver_settings(solver: osim.MocoCasADiSolver) -> dict:
    """The MocoCasADiSolver settings of the study (MocoInverse sets them in ``initialize``;
    this script sets ``parallel`` and, with ``--max-iterations``, the iteration limit)."""
    out = {}
    for name in SOLVER_SETTING_NAMES:
        getter = getattr(solver, f"get_{name}", None)
        try:
            value = getter() if getter is not None else None
        except RuntimeError:  # an optional property left empty: the solver's default
            value = "(unset: default)"
        out[name] = value if isinstance(value, (bool, int, float, str)) else str(value)
    return out


def moco_parallel(threads: int) -> int:
    """Moco's ``parallel`` value for a thread count (0 is serial; 1 would mean all cores)."""
    return 0 if threads <= 1 else threads


def make_inverse(data_dir: Path, model: osim.Model, tolerance: float | None,
                 max_iterations: int | None = None) -> osim.MocoInverse:
    inverse = osim.MocoInverse()
    inverse.setName("subject01_walk1_mocoinverse")
    inverse.setModel(osim.ModelProcessor(model))
    inverse.setKinematics(kinematics(data_dir))
    inverse.set_initial_time(T_START)
    inverse.set_final_time(T_END)
    inverse.set_mesh_interval(MESH_INTERVAL)
    inverse.set_kinematics_allow_extra_columns(True)
    if tolerance is not None:
        inverse.set_convergence_tolerance(tolerance)
    if max_iterations is not None:
        inverse.set_max_iterations(max_iterations)
    return inverse


def column(table: osim.TimeSeriesTable, label: str) -> np.ndarray:
    return np.asarray(table.getDependentColumn(label).to_numpy(), dtype=float)


def vector(values) -> osim.Vector:
    return osim.Vector([float(v) for v in values])


def reserve_actuators(model: osim.Model) -> list[tuple[str, str, float]]:
    """(control name, coordinate, optimal force) of every CoordinateActuator of the model."""
    out = []
    for f in model.getForceSet():
        ca = osim.CoordinateActuator.safeDownCast(f)
        if ca is not None:
            out.append((f"/forceset/{ca.getName()}", ca.get_coordinate(), ca.getOptimalForce()))
    return out


def rigid_tendon_start(data_dir: Path, muscles: list[str]) -> dict:
    """Step 1 of the initial guess: MocoInverse of the same problem with rigid tendons and no
    passive fiber force (``WARM_START_TOLERANCE``), with the MTU lengths and speeds.

    Without passive forces: with rigid tendons gait2392's tfl_r sits at lM~ 1.6-2.0 in this
    window and its passive force reaches 13 times its maximum isometric force (2000 N), which
    the other muscles then cancel; with the compliant tendons it is at most 2 (the tendon
    takes the stretch). That solution is no guide to the compliant one; this one is (its
    objective is 0.8)."""
    model = build_model(data_dir, muscles)
    for m in model.getMuscles():
        dgf = osim.DeGrooteFregly2016Muscle.safeDownCast(m)
        dgf.set_ignore_tendon_compliance(True)
        dgf.set_ignore_passive_fiber_force(True)
    model.finalizeConnections()
    model.initSystem()
    inverse = make_inverse(data_dir, model, WARM_START_TOLERANCE)
    for pattern in (r".*\|tendon_length", r".*\|fiber_length_along_tendon", r".*\|speed"):
        inverse.append_output_paths(pattern)
    start = time.perf_counter()
    result = inverse.solve()  # threads: OPENSIM_MOCO_PARALLEL, set in main()
    seconds = time.perf_counter() - start
    solution = result.getMocoSolution()  # a reference into result: both kept
    solution.unseal()
    study = inverse.initialize()
    forces = osim.StdVectorString()
    for m in muscles:
        forces.append(f"/forceset/{m}")
    return {
        "result": result, "solution": solution, "outputs": result.getOutputs(),
        # Minus the generalized forces of the muscles (MocoStudy's sign), every coordinate.
        "muscle_generalized_forces": study.calcGeneralizedForces(solution, forces),
        "muscle_paths": forces,
        "record": {
            "problem": "the same MocoInverse with every muscle's ignore_tendon_compliance and "
                       "ignore_passive_fiber_force true",
            "convergence_tolerance": WARM_START_TOLERANCE,
            "status": solution.getStatus(), "success": bool(solution.success()),
            "iterations": int(solution.getNumIterations()),
            "objective": float(solution.getObjective()),
            "seconds": round(seconds, 3),
        },
    }


def equilibrium_tendon_forces(model: osim.Model, muscles: list[str], t: np.ndarray,
                              start: dict, activations: np.ndarray) -> np.ndarray:
    """Normalized tendon forces (T, M) that zero each compliant muscle's own equilibrium
    residual (``DeGrooteFregly2016Muscle.calcEquilibriumResidual``, the one the solve
    enforces, passive force included) along the MTU lengths and speeds of ``start`` at the
    given activations, the derivative by a backward difference (zero at t0), by bisection
    on ``NTF_BOUNDS`` (or the least residual on a grid where there is no sign change)."""
    out_t = np.asarray(start["outputs"].getIndependentColumn(), dtype=float)
    F = np.zeros((t.size, len(muscles)))
    for i, m in enumerate(muscles):
        dgf = osim.DeGrooteFregly2016Muscle.safeDownCast(model.getMuscles().get(m))
        p = f"/forceset/{m}|"
        lmt = np.interp(t, out_t, column(start["outputs"], p + "tendon_length")
                        + column(start["outputs"], p + "fiber_length_along_tendon"))
        vmt = np.interp(t, out_t, column(start["outputs"], p + "speed"))
        prev = None
        for k in range(t.size):
            def residual(f, k=k, prev=prev, dgf=dgf, lmt=lmt, vmt=vmt, i=i):
                rate = 0.0 if prev is None else (f - prev) / (t[k] - t[k - 1])
                return dgf.calcEquilibriumResidual(float(lmt[k]), float(vmt[k]),
                                                   float(activations[k, i]), float(f),
                                                   float(rate))
            lo, hi = NTF_BOUNDS
            r_lo, r_hi = residual(lo), residual(hi)
            if r_lo * r_hi > 0:
                grid = np.linspace(lo, hi, 201)
                f = float(grid[int(np.argmin([abs(residual(x)) for x in grid]))])
            else:
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    r_mid = residual(mid)
                    if r_mid * r_lo > 0:
                        lo, r_lo = mid, r_mid
                    else:
                        hi = mid
                f = 0.5 * (lo + hi)
            F[k, i] = f
            prev = f
    return F


def initial_guess(study: osim.MocoStudy, solver: osim.MocoCasADiSolver, model: osim.Model,
                  muscles: list[str], start: dict) -> tuple[osim.MocoTrajectory, dict]:
    """Step 2 of the initial guess: the rigid-tendon solution's activations and excitations;
    normalized tendon forces (and their derivatives) from ``equilibrium_tendon_forces``;
    every reserve's control from the rigid solution's plus the change in the muscles'
    generalized forces (so the guess satisfies the multibody equations: the reserves carry
    the passive torques), the kinematics being prescribed. Nearly feasible: IPOPT's
    primal infeasibility at iteration 0 is about 1 (695 from Moco's default guess)."""
    solver.resetProblem(study.getProblem())
    guess = solver.createGuess()
    rigid = start["solution"]
    t = np.asarray(guess.getTimeMat()).ravel()
    tr = np.asarray(rigid.getTimeMat()).ravel()

    def rigid_on_guess(values) -> np.ndarray:
        return np.interp(t, tr, np.asarray(values).ravel())

    rigid_states = set(rigid.getStateNames())
    for name in guess.getStateNames():
        if name in rigid_states:
            guess.setState(name, vector(rigid_on_guess(rigid.getStateMat(name))))
    for name in guess.getControlNames():
        guess.setControl(name, vector(rigid_on_guess(rigid.getControlMat(name))))
    activations = np.column_stack([
        np.asarray(guess.getStateMat(f"/forceset/{m}/activation")).ravel() for m in muscles])
    F = equilibrium_tendon_forces(model, muscles, t, start, activations)
    for i, m in enumerate(muscles):
        guess.setState(f"/forceset/{m}/normalized_tendon_force", vector(F[:, i]))
        rate = np.zeros(t.size)
        rate[1:] = np.diff(F[:, i]) / np.diff(t)
        guess.setDerivative(f"/forceset/{m}/implicitderiv_normalized_tendon_force",
                            vector(rate))
    # The muscles' generalized forces need the coordinates: a copy with the rigid
    # solution's (prescribed) coordinate states.
    with tempfile.TemporaryDirectory() as folder:
        path = str(Path(folder) / "guess.sto")
        guess.write(path)
        with_coordinates = osim.MocoTrajectory(path)
    coordinates = rigid.exportToStatesTable()
    for label in list(coordinates.getColumnLabels()):
        if not label.startswith("/jointset/"):
            coordinates.removeColumn(label)
    with_coordinates.insertStatesTrajectory(coordinates, False)
    gf_compliant = study.calcGeneralizedForces(with_coordinates, start["muscle_paths"])
    gf_rigid = start["muscle_generalized_forces"]
    t_gf = np.asarray(gf_rigid.getIndependentColumn(), dtype=float)
    labels = set(gf_rigid.getColumnLabels())
    reserves = {}
    for control, coordinate, optimal_force in reserve_actuators(model):
        label = next(f"{coordinate}{s}" for s in ("_moment", "_force") if
                     f"{coordinate}{s}" in labels)
        change = np.interp(t, t_gf, column(gf_compliant, label) - column(gf_rigid, label))
        u = np.asarray(guess.getControlMat(control)).ravel() + change / optimal_force
        guess.setControl(control, vector(u))
        if coordinate in FITTED_COORDINATES:
            reserves[coordinate] = round(float(np.sqrt(np.mean((u * optimal_force) ** 2))), 3)

    record = {
        **start["record"],
        "normalized_tendon_force": "equilibrium of each compliant muscle (passive force "
                                   "included) along the rigid solution's MTU lengths, speeds "
                                   "and activations; derivative by backward difference",
        "reserves": "rigid solution's controls plus the change in the muscles' generalized "
                    "forces",
        "guess_reserve_torque_rms_nm": reserves,
        "guess_max_normalized_tendon_force": {m: round(float(F[:, i].max()), 4)
                                              for i, m in enumerate(muscles)},
    }
    return guess, record


def solve(data_dir: Path, model: osim.Model, tolerance: float | None,
          max_iterations: int | None = None, threads: int = THREADS,
          start: dict | None = None, muscles: list[str] | None = None) -> tuple[dict, dict]:
    """One MocoInverse solve: MocoInverse's own study (``initialize``), its solver's
    ``parallel`` set for ``threads``, and the initial guess built from ``start`` (the
    rigid-tendon solve) or, without it, Moco's default guess."""
    inverse = make_inverse(data_dir, model, tolerance, max_iterations)
    settings = {
        "initial_time": inverse.get_initial_time(),
        "final_time": inverse.get_final_time(),
        "mesh_interval": inverse.get_mesh_interval(),
        "convergence_tolerance": inverse.get_convergence_tolerance(),
        "constraint_tolerance": inverse.get_constraint_tolerance(),
        "max_iterations": (inverse.get_max_iterations()
                           if inverse.getPropertyByName("max_iterations").size() else None),
        "reserves_weight": inverse.get_reserves_weight(),
        "minimize_sum_squared_activations": inverse.get_minimize_sum_squared_activations(),
        "kinematics_allow_extra_columns": inverse.get_kinematics_allow_extra_columns(),
        "threads": threads,
    }
    study = inverse.initialize()
    solver = osim.MocoCasADiSolver.safeDownCast(study.updSolver())
    solver.set_parallel(moco_parallel(threads))
    settings["solver"] = solver_settings(solver)
    if start is not None:
        guess, settings["initial_guess"] = initial_guess(study, solver, model, muscles, start)
        solver.setGuess(guess)
    else:
        settings["initial_guess"] = "Moco's default (bounds' midpoints; reserves zero)"
    begin = time.perf_counter()
    solution = study.solve()  # as MocoInverse.solve(), which adds the kinematics only
    seconds = time.perf_counter() - begin
    solution.unseal()  # read a failed solution too
    return settings, {"seconds": seconds, "solution": solution, "study": study}


def tables(solution, muscles: list[str], model: osim.Model) -> dict:
    t = np.asarray(solution.getTimeMat()).ravel()
    act = np.column_stack([
        np.asarray(solution.getStateMat(f"/forceset/{m}/activation")).ravel() for m in muscles
    ])
    exc = np.column_stack([
        np.asarray(solution.getControlMat(f"/forceset/{m}")).ravel() for m in muscles
    ])
    f0 = np.array([model.getMuscles().get(m).getMaxIsometricForce() for m in muscles])
    ntf = np.column_stack([
        np.asarray(solution.getStateMat(f"/forceset/{m}/normalized_tendon_force")).ravel()
        for m in muscles
    ])
    controls = np.column_stack([
        np.asarray(solution.getControlMat(f"/forceset/{reserve_name(c)}")).ravel()
        for c in FITTED_COORDINATES
    ])
    return {
        "time": t,
        "activation": act,
        "excitation": exc,
        "tendon_force": ntf * f0,
        "reserve_control": controls,
        "reserve_torque": controls * FITTED_RESERVE_NM,
    }


def write_csv(path: Path, time_s: np.ndarray, names: list[str], values: np.ndarray,
              fmt: str) -> None:
    lines = [",".join(["time", *names])]
    for k in range(time_s.size):
        lines.append(",".join([f"{time_s[k]:.6f}", *(format(v, fmt) for v in values[k])]))
    path.write_text("\n".join(lines) + "\n")


def machine() -> dict:
    try:
        # --all: plain nproc honours OMP_NUM_THREADS, which a one-core run sets to 1.
        nproc = int(subprocess.run(["nproc", "--all"], capture_output=True, text=True).stdout)
    except (OSError, ValueError):
        nproc = None
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "nproc": nproc,
        "os_cpu_count": os.cpu_count(),
        "cpu": cpu,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "thread_environment": {k: os.environ.get(k) for k in
                               ("OPENSIM_MOCO_PARALLEL", "OMP_NUM_THREADS",
                                "OPENBLAS_NUM_THREADS")},
    }


def run_record(settings: dict, seconds: float, sol, tab: dict, muscles: list[str]) -> dict:
    """One solve's statuses, times and the summaries of its tables."""
    t = tab["time"]
    duration = t[-1] - t[0]
    # Means over time by the trapezoid rule on the mesh times.
    rms = np.sqrt(np.trapezoid(tab["reserve_torque"] ** 2, t, axis=0) / duration)
    mean_act = np.trapezoid(tab["activation"], t, axis=0) / duration
    guess = settings.get("initial_guess")
    guess_seconds = guess.get("seconds", 0.0) if isinstance(guess, dict) else 0.0
    return {
        "settings": settings,
        "threads": settings.get("threads"),
        "solve_seconds": round(seconds, 3),
        "initial_guess_seconds": round(guess_seconds, 3),
        "solve_plus_initial_guess_seconds": round(seconds + guess_seconds, 3),
        "solver_duration_seconds": round(float(sol.getSolverDuration()), 3),
        "status": sol.getStatus(),
        "success": bool(sol.success()),
        "iterations": int(sol.getNumIterations()),
        "objective": float(sol.getObjective()),
        "objective_terms": {
            n: float(sol.getObjectiveTerm(n)) for n in sol.getObjectiveTermNames()
        },
        "n_times": int(t.size),
        "mean_activation": {m: round(float(v), 6) for m, v in zip(muscles, mean_act)},
        "max_activation": {
            m: round(float(v), 6) for m, v in zip(muscles, tab["activation"].max(0))
        },
        "reserve_torque_rms_nm": {
            c: round(float(v), 6) for c, v in zip(FITTED_COORDINATES, rms)
        },
        "reserve_torque_max_abs_nm": {
            c: round(float(v), 6)
            for c, v in zip(FITTED_COORDINATES, np.abs(tab["reserve_torque"]).max(0))
        },
    }


def provenance(data_dir: Path, model: osim.Model, muscles: list[str]) -> dict:
    return {
        "generated_by": "tests/reference/make_mocoinverse_walking_reference.py",
        "opensim_version": osim.GetVersionAndDate(),
        "machine": machine(),
        "source": {
            "model": MODEL_FILE,
            "model_sha256": sha256(data_dir / MODEL_FILE),
            "kinematics": IK_FILE,
            "kinematics_sha256": sha256(data_dir / IK_FILE),
            "external_loads": GRF_FILE,
            "external_loads_sha256": sha256(data_dir / GRF_FILE),
            "external_loads_data": "subject01_walk1_grf.mot",
            "external_loads_data_sha256": sha256(data_dir / "subject01_walk1_grf.mot"),
            "package_muscles": "models/subject01_leg3d/muscles.json",
            "package_muscles_sha256": sha256(MUSCLES_JSON),
        },
        "window": [T_START, T_END],
        "kinematics_processing": {
            "operators": [f"TabOpLowPassFilter({LOWPASS_HZ:g})", "TabOpUseAbsoluteStateNames"],
            "degrees_to_radians": "MocoInverse's processAndConvertToRadians, from the file's "
                                  "inDegrees=yes header",
            "lowpass_hz": LOWPASS_HZ,
        },
        "model_processing": [
            "remove every muscle not in models/subject01_leg3d/muscles.json",
            f"CoordinateActuator reserve_<c> (optimal force {FITTED_RESERVE_NM:g} N m, "
            f"controls unbounded) on {', '.join(FITTED_COORDINATES)}",
            "ModOpReplaceMusclesWithDeGrooteFregly2016",
            f"ModOpFiberDampingDGF({FIBER_DAMPING:g})",
            "ModOpUseImplicitTendonComplianceDynamicsDGF",
            f"ModOpAddReserves({OTHER_RESERVE:g}, inf, skipCoordinatesWithExistingActuators=true)",
            f"ModOpAddExternalLoads({GRF_FILE})",
            "every DeGrooteFregly2016Muscle: ignore_tendon_compliance false, "
            "ignore_passive_fiber_force false, "
            f"tendon_strain_at_one_norm_force {TENDON_STRAIN:g}, "
            f"activation_time_constant {ACTIVATION_TIME_CONSTANT:g} s, "
            f"deactivation_time_constant {DEACTIVATION_TIME_CONSTANT:g} s",
        ],
        "model": model_settings(model),
        "muscles": muscles,
        "fitted_coordinates": list(FITTED_COORDINATES),
        "files": {
            "activations_<tag>.csv": "time [s], activation of each muscle at every mesh time",
            "reserves_<tag>.csv": "time [s], reserve torque [N m] = control x optimal force "
                                  f"({FITTED_RESERVE_NM:g} N m) of each fitted coordinate",
            "tendon_forces_<tag>.csv": "time [s], tendon force [N] = normalized_tendon_force x "
                                       "max_isometric_force",
        },
        "runs": {},
    }


README_HEAD = """# MocoInverse on subject01's walking stance: a reference for the time-varying fit

OpenSim Moco's `MocoInverse` (Dembia et al. 2020, "OpenSim Moco: Musculoskeletal optimal
control", PLoS Comput Biol 16(12): e1008493) on OpenSim's Gait2392 example subject01,
walking trial 1, {t0:g} to {t1:g} s (right stance: the right foot is loaded 0.598 to
1.428 s), mesh interval {mesh:g} s, with the 43 right-leg muscles of srs-drake's
`subject01_leg3d` as DeGrooteFregly2016 muscles (De Groote et al. 2016, Ann Biomed Eng
44:2922) with compliant tendons. Issue 20, item 6: the time-varying fit is compared with
the converged run (convergence tolerance 1e-4); the default 1e-3 run is kept to show how
far an unconverged MocoInverse is. Written by
`tests/reference/make_mocoinverse_walking_reference.py` (this file too, from
`summary.json`); do not edit by hand. Regenerate with

```bash
python tests/reference/make_mocoinverse_walking_reference.py [--data-dir DIR] [--tol 1e-3 1e-4]
```

from the repository root with an interpreter that has the `opensim` package (4.6, with
Moco); `DIR` defaults to `<repo>/../shared/data/gait2392_subject01`. Each `--tol` is one
solve; several calls may write this folder (the runs are merged into `summary.json`).
`--readme-only` rewrites this file from `summary.json`.

## Source, licence and attribution

Model `subject01_simbody.osim` (sha256 `{model_sha}`), kinematics
`subject01_walk1_ik.mot`, ground reactions `subject01_walk1_grf.xml` / `.mot`: OpenSim's
Gait2392 example (opensim-models, `Pipelines/Gait2392_Simbody`), Creative Commons
Attribution 3.0 (CC BY 3.0), (c) the OpenSim authors (Delp et al. 1990 and 2007; gait2392
by D.G. Thelen, A. Seth, F.C. Anderson and S.L. Delp). The files here are derived from them
by OpenSim Moco (Apache License 2.0, the OpenSim and Moco authors) and are distributed under
CC BY 3.0 with the same attribution. OpenSim `{version}`.

## The problem as solved

* Model processing (in order): {processing}.
* Muscles as solved: {muscle_settings}.
* Reserves: `CoordinateActuator`s with optimal force {fitted_f:g} N m on the 7 fitted
  coordinates ({fitted}), so that a reserve torque tau costs (tau / 1 N m)^2: 1 N m
  costs as much as one fully excited muscle; {other_f:g} (N m, or N for `pelvis_t*`) on the 16 other
  coordinates (pelvis, left leg, lumbar), nearly free: they carry what the removed muscles
  and the pelvis residuals carry. All controls unbounded.
* Kinematics: {kin}; MocoInverse converts degrees to radians from the file's
  `inDegrees=yes`, prescribes the coordinates with splines (`PositionMotion`), and
  differentiates them. `kinematics_allow_extra_columns` true. The filter warns that the IK
  times (printed with 8 decimals) are not uniform and resamples at 0.01666666 s, as the ID
  tool does.
* Objective (MocoInverse's own): integral of the squared excitations plus reserves weight
  {rw:g} times the squared reserve controls, plus Moco's 0.01-weighted squared implicit
  tendon-force derivatives; the initial activations are tied to the initial excitations.
  CasADi + IPOPT, Hermite-Simpson transcription (mesh points and midpoints: the tables
  have both, every {half:g} s), implicit multibody dynamics, forward finite differences.
* Minimum activation and excitation {amin}, as srs-drake's muscles (0.01).
* Threads and initial guess (settings of the script, not of the problem): {guess_text}

## Files

* `activations_<tag>.csv`: `time` [s] and the activation of each of the 43 muscles
  (srs-drake's order) at every mesh time and midpoint;
* `reserves_<tag>.csv`: `time` [s] and the reserve torque [N m] (control x {fitted_f:g} N m)
  of each fitted coordinate;
* `tendon_forces_<tag>.csv`: `time` [s] and each muscle's tendon force [N] (normalized
  tendon force x max isometric force);
* `summary.json`: provenance, machine, settings and, per run, status, iterations, times,
  objective, mean and peak activation per muscle, RMS and peak reserve torque per
  coordinate.

`<tag>` is `tol1e-3` (Moco's default convergence tolerance) or `tol1e-4`.

## Runs

Machine: {machine}. Solve time is `time.perf_counter()` around `MocoStudy.solve()` of
MocoInverse's study (Moco's problem setup included); the initial guess's rigid-tendon
MocoInverse is timed apart ("guess"). The machine was
shared with other jobs (another engineer's benchmarks and tests on the other core), so
these times are above an idle machine's.

| run | started (UTC) | threads | status | success | iterations | solve [s] | guess [s] | objective|
|---|---|---|---|---|---|---|---|---|
{run_rows}

Unfinished `tol1e-4` runs (not in the table; `UNFINISHED_RUN.md` has their logs' tails):
2026-12-21, Moco's default guess, the solver's `parallel` unset (every core) on a machine
at load average 4 to 10, stopped after 73 IPOPT iterations in 63 minutes (primal
infeasibility 0.32, objective 4491, barrier parameter up to 10^3.2); 2026-12-25, one
thread, the rigid-tendon guess and `mu_max` 0.1 (the script's docstring), stopped as
`UNFINISHED_RUN.md` says.
"""


def write_readme(summary: dict) -> None:
    """README.md of the fixture from ``summary.json``'s content."""
    runs = summary.get("runs", {})
    model = summary["model"]
    rows = []
    for tag, r in runs.items():
        rows.append(f"| `{tag}` | {r.get('started_utc', '')} | {r.get('threads', '')} | "
                    f"{r['status']} | {r['success']} | {r['iterations']} | "
                    f"{r['solve_seconds']:.1f} | {r.get('initial_guess_seconds', 0.0):.1f} | "
                    f"{r['objective']:.6g} |")
    if not rows:
        rows.append("| (no run has finished yet) | | | | | | | | |")
    guesses = {json.dumps(r["settings"].get("initial_guess"), sort_keys=True)
               for r in runs.values()}
    first = next(iter(runs.values()), None)
    if first is None:
        guess_text = "no run yet."
    else:
        g = first["settings"].get("initial_guess")
        threads = sorted({str(r.get("threads")) for r in runs.values()})
        guess_text = f"{', '.join(threads)} thread(s) (the solver's `parallel` property); "
        if isinstance(g, dict):
            guess_text += (
                "initial guess from a rigid-tendon MocoInverse without passive fiber force "
                f"(tolerance {g['convergence_tolerance']:g}: {g['status']}, "
                f"{g['iterations']} iterations, objective {g['objective']:.4g}), with each "
                "compliant muscle's normalized tendon force solved from its equilibrium "
                "residual along those MTU lengths, speeds and activations and the reserves "
                "corrected by the change in the muscles' generalized forces (the script's "
                "docstring)")
        else:
            guess_text += f"initial guess: {g}"
        guess_text += "." if len(guesses) == 1 else " (the runs differ: see `summary.json`)."
    muscle_settings = ", ".join(
        f"{k} {v[0] if isinstance(v, list) and len(v) == 1 else v}"
        for k, v in model.items() if k not in ("reserves", "external_loads", "muscle_class"))
    m = summary["machine"]
    text = README_HEAD.format(
        t0=summary["window"][0], t1=summary["window"][1],
        mesh=runs[next(iter(runs))]["settings"]["mesh_interval"] if runs else MESH_INTERVAL,
        model_sha=summary["source"]["model_sha256"], version=summary["opensim_version"],
        processing="; ".join(f"`{x}`" for x in summary["model_processing"]),
        muscle_settings=muscle_settings, fitted_f=FITTED_RESERVE_NM, other_f=OTHER_RESERVE,
        fitted=", ".join(summary["fitted_coordinates"]),
        kin=", ".join(f"`{x}`" for x in summary["kinematics_processing"]["operators"]),
        rw=next(iter(runs.values()))["settings"]["reserves_weight"] if runs else 1.0,
        half=MESH_INTERVAL / 2, amin=model["min_control"][0],
        machine=f"{m['nproc']} CPUs ({m['cpu']}), {m['platform']}, Python {m['python']}",
        run_rows="\n".join(rows), guess_text=guess_text)
    tags = list(runs)
    if tags:
        muscles = summary["muscles"]
        head = "| muscle | " + " | ".join(f"mean a `{t}`" for t in tags)
        head += " | " + " | ".join(f"peak a `{t}`" for t in tags) + " |"
        lines = ["## Mean activation per muscle (time average over the window)", "", head,
                 "|---|" + "---|" * (2 * len(tags))]
        for name in muscles:
            lines.append(f"| {name} | " + " | ".join(
                f"{runs[t]['mean_activation'][name]:.4f}" for t in tags) + " | " + " | ".join(
                f"{runs[t]['max_activation'][name]:.4f}" for t in tags) + " |")
        lines += ["", "## Reserve torques on the fitted coordinates [N m]", "",
                  "| coordinate | " + " | ".join(f"RMS `{t}`" for t in tags) + " | "
                  + " | ".join(f"peak abs `{t}`" for t in tags) + " |",
                  "|---|" + "---|" * (2 * len(tags))]
        for c in summary["fitted_coordinates"]:
            lines.append(f"| {c} | " + " | ".join(
                f"{runs[t]['reserve_torque_rms_nm'][c]:.4f}" for t in tags) + " | " + " | ".join(
                f"{runs[t]['reserve_torque_max_abs_nm'][c]:.4f}" for t in tags) + " |")
        text += "\n" + "\n".join(lines) + "\n"
    (OUT_DIR / "README.md").write_text(text)


def main() -> None:
    global OUT_DIR
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--tol", type=float, nargs="+", default=list(TOLERANCES))
    parser.add_argument("--max-iterations", type=int, default=None,
                        help="IPOPT's iteration limit (default: none, as MocoInverse's)")
    parser.add_argument("--readme-only", action="store_true",
                        help="only rewrite README.md from summary.json")
    parser.add_argument("--save-solutions", type=Path, default=None,
                        help="also write Moco's whole solution tables (.sto) to this folder")
    parser.add_argument("--threads", type=int, default=THREADS,
                        help=f"CasADi threads of each solve (default {THREADS}: serial)")
    parser.add_argument("--guess", choices=("rigid-tendon", "default"), default="rigid-tendon",
                        help="initial guess: from a rigid-tendon MocoInverse (default) or "
                             "Moco's own default guess")
    parser.add_argument("--no-ipopt-options", action="store_true",
                        help=f"do not give IPOPT {IPOPT_OPTIONS} (ipopt.opt)")
    parser.add_argument("--out-dir", type=Path, default=OUT_DIR,
                        help="folder written (default: the fixture folder)")
    args = parser.parse_args()
    OUT_DIR = args.out_dir.resolve()
    if args.save_solutions is not None:  # before the chdir below
        args.save_solutions = args.save_solutions.resolve()
    # The rigid-tendon start is solved by MocoInverse.solve(), which reads the thread count
    # from the environment (the main solves set the solver's property).
    os.environ["OPENSIM_MOCO_PARALLEL"] = str(moco_parallel(args.threads))
    data_dir = args.data_dir.resolve()
    for name in (MODEL_FILE, IK_FILE, GRF_FILE):
        if not (data_dir / name).is_file():
            parser.error(f"not found: {data_dir / name}")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")

    muscles = package_muscles()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    summary_path = OUT_DIR / "summary.json"
    if args.readme_only:
        if not summary_path.is_file():  # no run yet: the provenance alone
            summary = provenance(data_dir, build_model(data_dir, muscles), muscles)
            summary_path.write_text(json.dumps(summary, indent=1) + "\n")
        write_readme(json.loads(summary_path.read_text()))
        return
    runs = {}
    if summary_path.is_file():  # keep the runs of other tolerances from an earlier call
        runs = json.loads(summary_path.read_text()).get("runs", {})
    cwd = os.getcwd()
    work = Path(tempfile.mkdtemp(prefix="mocoinverse-"))
    os.chdir(work)  # Moco or CasADi may write scratch files; IPOPT reads ipopt.opt here
    ipopt_options = {} if args.no_ipopt_options else dict(IPOPT_OPTIONS)
    if ipopt_options:
        (work / "ipopt.opt").write_text(
            "".join(f"{k} {v}\n" for k, v in ipopt_options.items()))
    try:
        model = build_model(data_dir, muscles)
        summary = provenance(data_dir, model, muscles)
        start = None
        if args.guess == "rigid-tendon":
            print("initial guess: rigid-tendon MocoInverse ...", flush=True)
            start = rigid_tendon_start(data_dir, muscles)
            r = start["record"]
            print(f"  {r['status']} after {r['iterations']} iterations, {r['seconds']:.1f} s, "
                  f"objective {r['objective']:.6g}", flush=True)
        for tol in args.tol:
            tag = f"tol{tol:.0e}".replace("e-0", "e-")
            print(f"solving with convergence tolerance {tol:g} ({args.threads} thread(s)) ...",
                  flush=True)
            started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            settings, out = solve(data_dir, model, tol, args.max_iterations, args.threads,
                                  start, muscles)
            sol = out["solution"]
            if args.save_solutions is not None:
                args.save_solutions.mkdir(parents=True, exist_ok=True)
                sol.write(str(args.save_solutions.resolve() / f"solution_{tag}.sto"))
            tab = tables(sol, muscles, model)
            runs[tag] = run_record(settings, out["seconds"], sol, tab, muscles)
            runs[tag]["started_utc"] = started
            runs[tag]["ipopt_options_file"] = ipopt_options
            runs[tag]["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            # Written after every solve: a later failure keeps this one.
            write_csv(OUT_DIR / f"activations_{tag}.csv", tab["time"], muscles,
                      tab["activation"], ".6f")
            write_csv(OUT_DIR / f"reserves_{tag}.csv", tab["time"],
                      [f"{c}_torque_nm" for c in FITTED_COORDINATES], tab["reserve_torque"],
                      ".6f")
            write_csv(OUT_DIR / f"tendon_forces_{tag}.csv", tab["time"], muscles,
                      tab["tendon_force"], ".3f")
            # Merged with the file as it is now: another call (other tolerances) may be
            # writing the same folder.
            if summary_path.is_file():
                runs = {**json.loads(summary_path.read_text()).get("runs", {}), tag: runs[tag]}
            summary["runs"] = dict(sorted(runs.items()))
            summary_path.write_text(json.dumps(summary, indent=1) + "\n")
            write_readme(summary)
            print(f"  {tag}: {sol.getStatus()} after {sol.getNumIterations()} iterations, "
                  f"{out['seconds']:.1f} s, objective {sol.getObjective():.6g}", flush=True)
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    for p in sorted(OUT_DIR.iterdir()):
        print(f"wrote {p} ({p.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
