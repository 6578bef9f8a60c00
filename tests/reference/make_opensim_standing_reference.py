"""OpenSim 4.6 reference of the perturbed-standing simulation, and OpenSim-made trials.

Development script: it needs the ``opensim`` package (``pip install opensim``,
made with 4.6), which the package and its default tests do not, and the model
``gait10dof18musc.osim``, which is read from outside the repository and never
copied into it (the OpenSim model built from it lives only in a scratch
folder). It rebuilds the package's ``standing2d`` experiment (SPEC 3-4)
independently in OpenSim and writes to ``tests/fixtures/opensim_standing/``:

``reference.json``
    Provenance and every setting; the posture; the least-effort static
    activations of OpenSim's muscles (minimum sum a^2 holding the posture, solved by
    SNOPT through pydrake here, not by OpenSim's StaticOptimization) and their tendon
    forces, with the balance residuals; and, for a backward and a forward ramp-and-hold platform
    translation, every 1 ms over 0..0.1 s: joint angles, the muscles' tendon
    forces, activations, fiber and MTU lengths, moment arms about the three
    joints and the muscle generalized forces.
``srs_drake/data/opensim_standing_trials/backward/``, ``.../forward/``
    (installed with the package: the study fits them). The same simulations as trial files in
    OpenSim's own formats, for a fit whose data the package did not make: ``ik.mot`` (the
    coordinates, in degrees; the ``Kinematics`` analysis of ``AnalyzeTool``), ``id.sto`` (the
    model's muscle generalized forces as Inverse Dynamics columns ``<coordinate>_moment``,
    written by ``Storage::print``) and the ``MuscleAnalysis`` outputs
    ``trial_MuscleAnalysis_Length.sto`` and ``trial_MuscleAnalysis_MomentArm_<coordinate>.sto``
    of ``AnalyzeTool`` run on the simulated states.

The OpenSim model (``build_model``): gait10dof18musc with the left leg, its
muscles and the pelvis-ground joint removed, the lumbar joint welded at 0, the
right calcaneus welded to ground at its default pose, so that OpenSim re-roots
the tree at the foot (ankle, knee and hip joints are traversed reversed; the
knee stays OpenSim's ``CustomJoint`` with its translation splines). Leg
segment masses and inertias are doubled, the trunk's not. The nine muscles are
``DeGrooteFregly2016Muscle`` with the package's parameters
(``models/standing2d/muscles.json``, forces already doubled) and constant
activations. Ground is the platform's frame: the platform's motion enters as
the fictitious force ``-m a_p(t)`` at every body's center of mass (SPEC 7a),
with ``a_p`` the package's ``RampAndHold`` acceleration written exactly as a
piecewise-polynomial expression. The README in the output folder lists every
choice.

The script checks what it computed (finite values, balance residual, constant
activations, platform acceleration, muscle equilibrium, the trial files
against the simulation) and moves the files into place only when everything
passed. Running it again gives identical files.

Run from the repository root::

    python tests/reference/make_opensim_standing_reference.py [--models-dir DIR]

``DIR`` defaults to ``<repo>/../shared/models``. It takes about 10 s. Besides
``opensim`` it uses pydrake (SNOPT, for the baseline activations) and, for the
platform motion, ``srs_drake.perturbation.platform``.

Timing, for the perturbation benchmark (``timed_integration``): the same model,
baseline and initial state, and the wall-clock time of OpenSim's integration alone
(``Manager.initialize`` and one ``Manager.integrate(0.1)``, no sampling or
analysis), best of ``--repeat`` runs, printed as JSON; no file is written::

    python tests/reference/make_opensim_standing_reference.py --time \
        [--accuracy 1e-3] [--integrator RungeKuttaMerson] [--direction backward] [--repeat 3]

The JSON also holds the integrator's steps and the ankle angle change at 0.1 s,
next to ``reference.json``'s, to show it is the same experiment; a failed
integration is reported in it (``error``), not raised.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim
from opensim_tools import add_muscle_analysis, read_storage_file, run_from_setup_file, time_strings
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions

from srs_drake.perturbation.platform import RampAndHold

REPO = Path(__file__).resolve().parents[2]
OUT_DIR = REPO / "tests" / "fixtures" / "opensim_standing"
TRIALS_DIR = REPO / "srs_drake" / "data" / "opensim_standing_trials"
PACKAGE_MODEL = REPO / "models" / "standing2d"
DEFAULT_MODELS_DIR = REPO.parent / "shared" / "models"
MODEL_FILE = "gait10dof18musc.osim"
SCRIPT = "tests/reference/make_opensim_standing_reference.py"
MODEL_NAME = "standing2d_opensim"  # the OpenSim model built here (never written to the repo)

# The standing model (SPEC 3), as models/build_models.py builds standing2d.
REMOVED_JOINTS = ("ground_pelvis", "hip_l", "knee_l", "ankle_l", "subtalar_l", "mtp_l")
REMOVED_BODIES = ("femur_l", "tibia_l", "talus_l", "calcn_l", "toes_l")
LEG_BODIES = ("femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r")  # mass and inertia x2
MASS_SCALE = 2.0
FOOT = "calcn_r"
FOOT_WELD = "calcn_r_on_platform"
FICTITIOUS = "_platform_fictitious_force"  # suffix of the PrescribedForce names
LUMBAR_JOINT = "back"  # PinJoint of lumbar_extension, welded at 0
JOINTS = {"ankle": "ankle_angle_r", "knee": "knee_angle_r", "hip": "hip_flexion_r"}
COORDINATES = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")  # trial-file order

# Muscles (SPEC 2).
TENDON_STIFFNESS_KT = 35.0  # De Groote's kT, the package's default
# OpenSim 4.6: fT(lT~) = c1 exp(kT (lT~ - c2)) - c3 with c1 = 0.2, c2 = 1, c3 = 0.2
# and kT = ln((1 + c3) / c1) / strain_at_one_norm_force = ln(6) / strain.
OPENSIM_TENDON_C = (0.2, 1.0, 0.2)
TENDON_STRAIN = math.log((1.0 + OPENSIM_TENDON_C[2]) / OPENSIM_TENDON_C[0]) / TENDON_STIFFNESS_KT
MIN_ACTIVATION = 0.01
MAX_ACTIVATION = 0.3
MAX_CONTRACTION_VELOCITY = 10.0  # optimal fiber lengths per second

# Simulation (SPEC 4).
DIRECTIONS = ("backward", "forward")
DURATION = 0.1  # s
RATE = 1000.0  # Hz, samples of every output
REPORT_TIMES = (0.05, 0.1)
INTEGRATOR = "RungeKuttaMerson"
INTEGRATOR_ACCURACY = 1e-9
ACCURACY_CHECK = 0.1  # the simulation is repeated at this times the accuracy, for a check

# Checks.
BALANCE_TOLERANCE = 1e-8  # N m
EQUILIBRIUM_TOLERANCE = 1e-9  # N, tendon force minus fiber force along the tendon
PLATFORM_TOLERANCE = 1e-9  # m/s^2
ID_TOOL_TOLERANCE = 0.1  # N m; differentiation noise of ik.mot's 8 decimals (README)
DENSE_PLATFORM_STEP = 1e-5  # s, grid on which the acceleration expression is checked

TRIAL = "trial"  # AnalyzeTool name: prefix of its output files
TRIAL_FILES = (
    "ik.mot",
    "id.sto",
    f"{TRIAL}_MuscleAnalysis_Length.sto",
    *(f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto" for c in COORDINATES),
)
SIGNIFICANT_DIGITS = 12  # of the numbers in reference.json


def rounded(x):
    """Floats (in nested lists/dicts/arrays) to SIGNIFICANT_DIGITS, for a compact file."""
    if isinstance(x, dict):
        return {k: rounded(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [rounded(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(f"{float(x):.{SIGNIFICANT_DIGITS}g}")
    if isinstance(x, np.integer):
        return int(x)
    return x


def package_inputs() -> tuple[list[dict], dict[str, float]]:
    """The package's standing2d muscle parameters and quiet-standing posture."""
    muscles = json.loads((PACKAGE_MODEL / "muscles.json").read_text())["muscles"]
    posture = json.loads((PACKAGE_MODEL / "model.json").read_text())["standing_posture"]
    return muscles, {c: float(v) for c, v in posture["coordinates_rad"].items()}


# --------------------------------------------------------------------------
# The platform acceleration, exactly, as an OpenSim function of time.
# --------------------------------------------------------------------------
def platform_motion(direction: str):
    """The package's ramp-and-hold (position trajectory) and its acceleration as a
    Lepton expression in ``x`` (time): each polynomial piece, in the piece's local
    time, times a window ``step(x - t_k) - step(x - t_k+1)``.

    ``ExpressionBasedFunction`` differentiates only once, so it cannot prescribe
    a coordinate (that needs the second derivative); as the value of a force it is
    exact: the pieces of the acceleration are cubics and their coefficients are
    written with ``repr`` (17 significant digits).
    """
    trajectory = RampAndHold(direction=direction).trajectory(DURATION)
    acceleration = trajectory.derivative(2)
    breaks = trajectory.get_segment_times()
    terms = []
    for i in range(acceleration.get_number_of_segments()):
        coefficients = acceleration.getPolynomial(i, 0, 0).GetCoefficients()
        if not np.any(coefficients):
            continue
        t0, t1 = float(breaks[i]), float(breaks[i + 1])
        u = f"(x-({t0!r}))"
        horner = f"({float(coefficients[-1])!r})"
        for c in reversed(coefficients[:-1]):
            horner = f"({float(c)!r})+{u}*({horner})"
        terms.append(f"(step(x-({t0!r}))-step(x-({t1!r})))*({horner})")
    return trajectory, " + ".join(terms) if terms else "0"


def expression_function(expression: str) -> osim.ExpressionBasedFunction:
    f = osim.ExpressionBasedFunction()
    f.setExpression(expression)
    variables = osim.StdVectorString()
    variables.append("x")
    f.setVariables(variables)
    return f


def platform_acceleration_error(direction: str) -> dict:
    """OpenSim's value of the acceleration expression against the package's
    ``EvalDerivative(t, 2)`` on a dense grid over the window (and 1 ms beyond)."""
    trajectory, expression = platform_motion(direction)
    f = expression_function(expression)
    t = np.arange(0.0, DURATION + 1e-3 + 0.5 * DENSE_PLATFORM_STEP, DENSE_PLATFORM_STEP)
    ours = np.array([f.calcValue(osim.Vector(1, float(tk))) for tk in t])
    theirs = np.array([trajectory.EvalDerivative(float(tk), 2)[0, 0] for tk in t])
    return {"grid_step_s": DENSE_PLATFORM_STEP, "points": int(t.size),
            "max_abs_error_m_s2": float(np.max(np.abs(ours - theirs))),
            "peak_acceleration_m_s2": float(np.max(np.abs(theirs)))}


# --------------------------------------------------------------------------
# The OpenSim model.
# --------------------------------------------------------------------------
def muscle_settings(p: dict) -> dict:
    """Every DeGrooteFregly2016Muscle property set, for one muscle of muscles.json."""
    return {
        "max_isometric_force": float(p["max_isometric_force"]),
        "optimal_fiber_length": float(p["optimal_fiber_length"]),
        "tendon_slack_length": float(p["tendon_slack_length"]),
        "pennation_angle_at_optimal": float(p["pennation_angle_at_optimal"]),
        "max_contraction_velocity": MAX_CONTRACTION_VELOCITY,
        "tendon_strain_at_one_norm_force": TENDON_STRAIN,
        "fiber_damping": 0.0,
        "ignore_tendon_compliance": False,
        "tendon_compliance_dynamics_mode": "explicit",
        "ignore_activation_dynamics": True,
        "ignore_passive_fiber_force": False,
        "passive_fiber_strain_at_one_norm_force": 0.6,
        "active_force_width_scale": 1.0,
    }


def build_model(source: Path, muscles: list[dict], activations, direction: str | None):
    """The standing model in OpenSim (module doc); not yet initialized.

    ``activations``: constant controls of the muscles (their activations, since
    activation dynamics are ignored). ``direction``: the platform motion whose
    fictitious forces are applied, or None for a platform at rest.
    """
    model = osim.Model(str(source))
    model.setName(MODEL_NAME)
    state = model.initSystem()
    X_ground_foot = model.getBodySet().get(FOOT).getTransformInGround(state)

    names = [m["name"] for m in muscles]
    forces = model.updForceSet()
    for i in reversed(range(forces.getSize())):
        if forces.get(i).getName() not in names:
            forces.remove(i)
    joints = model.updJointSet()
    for name in REMOVED_JOINTS:
        joints.remove(joints.getIndex(name))
    bodies = model.updBodySet()
    for name in REMOVED_BODIES:
        bodies.remove(bodies.getIndex(name))

    # Lumbar joint locked at 0: a weld with the pin's frames (the pin at q = 0).
    back = joints.get(LUMBAR_JOINT)
    parent, child = back.get_frames(0), back.get_frames(1)
    weld = osim.WeldJoint(LUMBAR_JOINT, bodies.get("pelvis"), parent.get_translation(),
                          parent.get_orientation(), bodies.get("torso"),
                          child.get_translation(), child.get_orientation())
    joints.remove(joints.getIndex(LUMBAR_JOINT))
    model.addJoint(weld)
    # The foot on the platform (= ground, the platform's frame) at its default pose.
    orientation = X_ground_foot.R().convertRotationToBodyFixedXYZ()
    model.addJoint(osim.WeldJoint(FOOT_WELD, model.getGround(), X_ground_foot.p(), orientation,
                                  bodies.get(FOOT), osim.Vec3(0), osim.Vec3(0)))

    for name in LEG_BODIES:
        body = bodies.get(name)
        body.set_mass(MASS_SCALE * body.get_mass())
        inertia = body.get_inertia()
        body.set_inertia(osim.Vec6(*(MASS_SCALE * inertia.get(i) for i in range(6))))

    osim.DeGrooteFregly2016Muscle.replaceMuscles(model)
    for p in muscles:
        m = osim.DeGrooteFregly2016Muscle.safeDownCast(model.updForceSet().get(p["name"]))
        for key, value in muscle_settings(p).items():
            getattr(m, f"set_{key}")(value)

    controller = osim.PrescribedController()
    controller.setName("constant_activations")
    for p, a in zip(muscles, activations):
        controller.addActuator(model.getMuscles().get(p["name"]))
        controller.prescribeControlForActuator(p["name"], osim.Constant(float(a)))
    model.addController(controller)

    if direction is not None:
        _, expression = platform_motion(direction)
        for body in model.getBodySet():
            force = osim.PrescribedForce(f"{body.getName()}{FICTITIOUS}", body)
            force.setForceIsInGlobalFrame(True)
            force.setPointIsInGlobalFrame(False)
            force.setForceFunctions(
                expression_function(f"-({body.get_mass()!r})*({expression})"),
                osim.Constant(0.0), osim.Constant(0.0))
            com = body.get_mass_center()
            force.setPointFunctions(*(osim.Constant(com.get(i)) for i in range(3)))
            model.addForce(force)
    model.finalizeConnections()
    return model


def transform(X) -> np.ndarray:
    """A SimTK Transform as a 4x4 array."""
    out = np.eye(4)
    R, p = X.R(), X.p()
    out[:3, :3] = [[R.get(i, j) for j in range(3)] for i in range(3)]
    out[:3, 3] = [p.get(i) for i in range(3)]
    return out


def check_against_source(source: Path, model, posture: dict[str, float], names) -> dict:
    """The re-rooted model against the source model at the posture: every body's
    pose relative to the foot, MTU lengths and moment arms."""
    original = osim.Model(str(source))
    s0 = original.initSystem()
    set_posture(original, s0, {c.getName(): posture.get(c.getName(), c.getDefaultValue())
                               for c in original.getCoordinateSet()})
    s1 = model.initSystem()
    set_posture(model, s1, posture)
    foot0 = np.linalg.inv(transform(original.getBodySet().get(FOOT).getTransformInGround(s0)))
    foot1 = np.linalg.inv(transform(model.getBodySet().get(FOOT).getTransformInGround(s1)))
    pose_error = max(float(np.max(np.abs(
        foot0 @ transform(original.getBodySet().get(b.getName()).getTransformInGround(s0))
        - foot1 @ transform(b.getTransformInGround(s1))))) for b in model.getBodySet())
    l0, r0 = geometry(original, s0, names)
    l1, r1 = geometry(model, s1, names)
    return {"max_body_pose_error_relative_to_foot": pose_error,
            "max_mtu_length_error_m": float(np.max(np.abs(l1 - l0))),
            "max_moment_arm_error_m": float(np.max(np.abs(r1 - r0))),
            "foot_pose_in_platform_frame": transform(
                model.getBodySet().get(FOOT).getTransformInGround(s1)).tolist()}


def check_tendon_mapping(model, names) -> dict:
    """OpenSim's tendon curve at the chosen strain: fT(1 + strain) = 1 and
    dfT/dlT~(1) = c1 * kT, i.e. OpenSim's exponent is TENDON_STIFFNESS_KT."""
    m = dgf(model, names[0])
    return {"fT_at_one_plus_strain": m.calcTendonForceMultiplier(1.0 + TENDON_STRAIN),
            "fT_at_slack": m.calcTendonForceMultiplier(1.0),
            "implied_kT": m.calcTendonForceMultiplierDerivative(1.0) / OPENSIM_TENDON_C[0]}


def u_indices(model, state) -> list[int]:
    """Where each of COORDINATES sits in the system's u (mobility) vector."""
    out = []
    coordinates = model.getCoordinateSet()
    for c in COORDINATES:
        for other in coordinates:
            other.setSpeedValue(state, 0.0)
        coordinates.get(c).setSpeedValue(state, 1.0)
        out.append(int(np.flatnonzero(state.getU().to_numpy())[0]))
    for other in coordinates:
        other.setSpeedValue(state, 0.0)
    return out


def set_posture(model, state, posture: dict[str, float]) -> None:
    coordinates = model.getCoordinateSet()
    for c in coordinates:
        c.setValue(state, posture[c.getName()], False)
        c.setSpeedValue(state, 0.0)
    model.realizePosition(state)


def dgf(model, name: str) -> osim.DeGrooteFregly2016Muscle:
    return osim.DeGrooteFregly2016Muscle.safeDownCast(model.getMuscles().get(name))


def geometry(model, state, names) -> tuple[np.ndarray, np.ndarray]:
    """MTU lengths (N,) and moment arms (N, K) about COORDINATES at ``state``."""
    coordinates = model.getCoordinateSet()
    work = osim.State(state)
    model.realizePosition(work)
    lengths = np.array([model.getMuscles().get(n).getLength(work) for n in names])
    arms = np.array([[model.getMuscles().get(n).computeMomentArm(work, coordinates.get(c))
                      for c in COORDINATES] for n in names])
    return lengths, arms


def generalized_forces(model, state, index, with_muscles: bool, udot=None) -> np.ndarray:
    """Inverse dynamics: the generalized forces still needed (M udot + C - gravity -
    applied; udot = 0 unless given), with or without the muscles applying force."""
    work = osim.State(state)
    for m in model.getMuscles():
        m.setAppliesForce(work, with_muscles)
    model.realizeVelocity(work)
    udot = osim.Vector(work.getNU(), 0.0) if udot is None else osim.Vector(udot.tolist())
    tau = osim.InverseDynamicsSolver(model).solve(work, udot)
    return np.array([tau.get(i) for i in index])


# --------------------------------------------------------------------------
# Baseline: least-effort static activations (SPEC 4).
# --------------------------------------------------------------------------
def equilibrium_tendon_force(muscle, length: float, activation: float) -> float:
    """Normalized tendon force at static equilibrium (zero MTU and fiber velocity):
    the root of the DGF muscle's own ``calcEquilibriumResidual`` (tendon force minus
    fiber force along the tendon, increasing in the tendon force), by bisection on
    OpenSim's bounds [0, 5] down to adjacent doubles."""
    lo, hi = 0.0, 5.0
    r_lo = muscle.calcEquilibriumResidual(length, 0.0, activation, lo, 0.0)
    r_hi = muscle.calcEquilibriumResidual(length, 0.0, activation, hi, 0.0)
    if not (r_lo < 0.0 < r_hi):
        raise RuntimeError(f"{muscle.getName()}: no static equilibrium in [0, 5] F0")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if muscle.calcEquilibriumResidual(length, 0.0, activation, mid, 0.0) < 0.0:
            lo = mid
        else:
            hi = mid
    return lo if (abs(muscle.calcEquilibriumResidual(length, 0.0, activation, lo, 0.0))
                  <= abs(muscle.calcEquilibriumResidual(length, 0.0, activation, hi, 0.0))) \
        else hi


def solve_baseline(model, muscles: list[dict], posture: dict[str, float]) -> dict:
    """minimize sum a^2 s.t. sum_m r_mk F_T,m(a_m) + tau_g,k = 0, a in [0.01, 0.3]."""
    names = [m["name"] for m in muscles]
    state = model.initSystem()
    set_posture(model, state, posture)
    index = u_indices(model, state)
    lengths, arms = geometry(model, state, names)
    # Gravity generalized forces: minus the generalized forces ID needs without muscles.
    gravity = -generalized_forces(model, state, index, with_muscles=False)
    objs = [dgf(model, n) for n in names]
    f0 = np.array([m.get_max_isometric_force() for m in objs])

    def tendon_forces(a):
        return np.array([equilibrium_tendon_force(m, lm, float(ai))
                         for m, lm, ai in zip(objs, lengths, a)])

    def slopes(a, h=1e-7):
        up, dn = np.minimum(a + h, 1.0), a - h
        return (tendon_forces(up) - tendon_forces(dn)) / (up - dn)

    def balance(a):
        return arms.T @ (f0 * tendon_forces(a)) + gravity

    def jacobian(a):
        return arms.T * (f0 * slopes(a))[None, :]

    def constraint(x):
        if x.dtype == object and isinstance(x.flat[0], AutoDiffXd):
            values = ExtractValue(x).ravel()
            return InitializeAutoDiff(balance(values), jacobian(values) @ ExtractGradient(x))
        return balance(np.asarray(x, dtype=float))

    n = len(names)
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "a")
    prog.AddBoundingBoxConstraint(np.full(n, MIN_ACTIVATION), np.full(n, MAX_ACTIVATION), x)
    prog.AddQuadraticCost(2.0 * np.eye(n), np.zeros(n), x)
    prog.AddConstraint(constraint, np.zeros(len(COORDINATES)), np.zeros(len(COORDINATES)), x)
    solver = SnoptSolver()
    options = SolverOptions()
    for key, value in (("Major feasibility tolerance", 1e-12),
                       ("Major optimality tolerance", 1e-10), ("Major iterations limit", 1000)):
        options.SetOption(solver.solver_id(), key, value)
    result = solver.Solve(prog, np.full(n, 0.05), options)
    a = np.clip(result.GetSolution(x), MIN_ACTIVATION, MAX_ACTIVATION)
    # Minimum-norm Newton correction of the activations off their bounds.
    for _ in range(20):
        g = balance(a)
        if np.max(np.abs(g)) < 1e-11:
            break
        free = (a > MIN_ACTIVATION + 1e-12) & (a < MAX_ACTIVATION - 1e-12)
        J = jacobian(a)[:, free]
        a[free] = np.clip(a[free] - J.T @ np.linalg.solve(J @ J.T, g),
                          MIN_ACTIVATION, MAX_ACTIVATION)
    # KKT check: the gradient of the effort lies in the span of the balance
    # Jacobian over the free activations.
    free = (a > MIN_ACTIVATION + 1e-9) & (a < MAX_ACTIVATION - 1e-9)
    J = jacobian(a)
    lam = np.linalg.lstsq(J[:, free].T, 2 * a[free], rcond=None)[0]
    stationarity = float(np.max(np.abs(2 * a[free] - J[:, free].T @ lam)))
    at_lower = ~free & (a < 0.5 * (MIN_ACTIVATION + MAX_ACTIVATION))
    bound_multipliers = (2 * a - J.T @ lam)[at_lower]  # >= 0 at a lower-bound optimum
    return {"names": names, "activations": a, "lengths": lengths, "moment_arms": arms,
            "gravity": gravity, "normalized_tendon_force": tendon_forces(a), "f0": f0,
            "optimizer": {"method": "SNOPT (pydrake MathematicalProgram; the dev venv has no "
                                    "scipy), then a minimum-norm Newton correction of the "
                                    "activations off their bounds",
                          "status": result.get_solution_result().name,
                          "kkt_stationarity": stationarity,
                          "lower_bound_multipliers_min": float(bound_multipliers.min())
                          if bound_multipliers.size else None,
                          "balance_multipliers": lam.tolist()}}


def check_baseline(model, base: dict, posture: dict[str, float]) -> dict:
    """The baseline in the complete model: muscle states at the solution, controls
    from the controller; OpenSim's own residuals and accelerations."""
    names = base["names"]
    state = model.initSystem()
    set_posture(model, state, posture)
    for name, f in zip(names, base["normalized_tendon_force"]):
        dgf(model, name).setNormalizedTendonForce(state, float(f))
    index = u_indices(model, state)
    model.realizeAcceleration(state)
    objs = [dgf(model, n) for n in names]
    activation = np.array([m.getActivation(state) for m in objs])
    tendon = np.array([m.getTendonForce(state) for m in objs])
    fiber = np.array([m.getFiberLength(state) for m in objs])
    residual_eq = np.array([m.getEquilibriumResidual(state) for m in objs])
    dfdt = np.array([m.getStateVariableDerivativeValue(state, "normalized_tendon_force")
                     for m in objs])
    udot = state.getUDot().to_numpy()[index]
    lengths, arms = geometry(model, state, names)
    muscle_torque = arms.T @ tendon
    id_residual = generalized_forces(model, state, index, with_muscles=True)
    # OpenSim's own equilibrium solver (bisection, tolerance 1e-10) for comparison.
    other = osim.State(state)
    model.equilibrateMuscles(other)
    f_equilibrate = np.array([m.getNormalizedTendonForce(other) for m in objs])
    return {"activation": activation, "tendon_force": tendon, "fiber_length": fiber,
            "equilibrium_residual": residual_eq, "tendon_force_rate": dfdt,
            "udot": udot, "muscle_torque": muscle_torque,
            "balance_residual": muscle_torque + base["gravity"], "id_residual": id_residual,
            "equilibrate_difference": f_equilibrate - base["normalized_tendon_force"],
            "lengths": lengths, "arms": arms}


# --------------------------------------------------------------------------
# Forward simulation.
# --------------------------------------------------------------------------
def initial_state(model, base: dict, posture: dict[str, float]):
    """The state at platform onset: the posture at rest, the muscles' tendon forces
    at the baseline's static equilibrium, time 0."""
    state = model.initSystem()
    state.setTime(0.0)
    set_posture(model, state, posture)
    for name, f in zip(base["names"], base["normalized_tendon_force"]):
        dgf(model, name).setNormalizedTendonForce(state, float(f))
    return state


def new_manager(model, accuracy: float = INTEGRATOR_ACCURACY, integrator: str = INTEGRATOR):
    """An ``osim.Manager`` with the given integrator (a ``Manager.IntegratorMethod_``
    name) and accuracy, every other setting OpenSim's default; not yet initialized."""
    manager = osim.Manager(model)
    manager.setIntegratorMethod(getattr(osim.Manager, f"IntegratorMethod_{integrator}"))
    manager.setIntegratorAccuracy(accuracy)
    return manager


def simulate(model, base: dict, posture: dict[str, float], direction: str,
             accuracy: float = INTEGRATOR_ACCURACY) -> dict:
    names = base["names"]
    objs = [dgf(model, n) for n in names]
    state = initial_state(model, base, posture)
    fictitious = [osim.PrescribedForce.safeDownCast(f) for f in model.getForceSet()
                  if f.getConcreteClassName() == "PrescribedForce"]
    masses = np.array([model.getBodySet().get(f.getName().removesuffix(FICTITIOUS)).get_mass()
                       for f in fictitious])
    trajectory, _ = platform_motion(direction)
    coordinates = model.getCoordinateSet()

    manager = new_manager(model, accuracy)
    manager.initialize(state)
    n = int(round(DURATION * RATE)) + 1
    times = np.arange(n) / RATE
    index = u_indices(model, osim.State(state))
    rec = {k: [] for k in ("q", "u", "id_solver", "tendon_force", "activation", "fiber_length",
                           "mtu_length", "moment_arms", "platform_acceleration_applied",
                           "states")}
    state_names = model.getStateVariableNames()
    state_names = [state_names.get(i) for i in range(state_names.getSize())]
    for k, t in enumerate(times):
        if k > 0:
            state = manager.integrate(float(t))
        model.realizeAcceleration(state)
        rec["id_solver"].append(generalized_forces(model, state, index, False,
                                                   state.getUDot().to_numpy()))
        rec["q"].append([coordinates.get(c).getValue(state) for c in COORDINATES])
        rec["u"].append([coordinates.get(c).getSpeedValue(state) for c in COORDINATES])
        rec["tendon_force"].append([m.getTendonForce(state) for m in objs])
        rec["activation"].append([m.getActivation(state) for m in objs])
        rec["fiber_length"].append([m.getFiberLength(state) for m in objs])
        lengths, arms = geometry(model, state, names)
        rec["mtu_length"].append(lengths)
        rec["moment_arms"].append(arms)
        applied = np.array([f.getForceAtTime(float(state.getTime())).get(0)
                            for f in fictitious])
        rec["platform_acceleration_applied"].append(-applied / masses)
        rec["states"].append(model.getStateVariableValues(state).to_numpy().copy())
        assert abs(state.getTime() - t) < 1e-12, (state.getTime(), t)
    out = {k: np.array(v) for k, v in rec.items()}
    out["time"] = times
    out["state_names"] = state_names
    out["steps"] = int(manager.getStatesTable().getNumRows())  # states the Manager recorded
    out["muscle_generalized_forces"] = np.einsum("tnk,tn->tk", out["moment_arms"],
                                                 out["tendon_force"])
    out["platform_acceleration_package"] = np.array(
        [trajectory.EvalDerivative(float(t), 2)[0, 0] for t in times])
    out["platform_position_package"] = np.array(
        [trajectory.value(float(t))[0, 0] for t in times])
    return out


# --------------------------------------------------------------------------
# Trial files (SPEC 5) in OpenSim's formats.
# --------------------------------------------------------------------------
def write_states(sim: dict, path: Path) -> None:
    table = osim.TimeSeriesTable()
    table.setColumnLabels(sim["state_names"])
    for t, row in zip(sim["time"], sim["states"]):
        table.appendRow(float(t), osim.RowVector(row.tolist()))
    table.addTableMetaDataString("inDegrees", "no")
    osim.STOFileAdapter.write(table, str(path))


def write_inverse_dynamics(sim: dict, path: Path) -> None:
    """The muscle generalized forces as an InverseDynamicsTool-style file."""
    storage = osim.Storage()
    storage.setName("Inverse Dynamics Generalized Forces")
    labels = osim.ArrayStr()
    labels.append("time")
    for c in COORDINATES:
        labels.append(f"{c}_moment")
    storage.setColumnLabels(labels)
    for t, row in zip(sim["time"], sim["muscle_generalized_forces"]):
        storage.append(float(t), osim.Vector(row.tolist()))
    storage.setInDegrees(False)
    storage.printToFile(str(path), "w")


def run_analyze_tool(model_path: Path, states_path: Path, work: Path) -> None:
    """AnalyzeTool (from its setup file, as ``opensim-cmd run-tool`` runs it) with
    the Kinematics and MuscleAnalysis analyses on the simulated states."""
    tool = osim.AnalyzeTool()
    tool.setName(TRIAL)
    tool.setModelFilename(str(model_path))
    tool.setStatesFileName(str(states_path))
    tool.setInitialTime(0.0)
    tool.setFinalTime(DURATION)
    tool.setSolveForEquilibrium(False)  # the states hold the tendon forces
    tool.setResultsDir(str(work / "analyze"))
    kinematics = osim.Kinematics()
    kinematics.setName("Kinematics")
    kinematics.setInDegrees(True)
    tool.getAnalysisSet().cloneAndAppend(kinematics)
    add_muscle_analysis(tool, COORDINATES)
    run_from_setup_file(tool, work)


def run_inverse_dynamics(model_path: Path, work: Path) -> Path:
    """InverseDynamicsTool on ``ik.mot`` without the muscles (the fictitious platform
    forces and gravity stay): a check that ``id.sto`` is the inverse dynamics."""
    model = osim.Model(str(model_path))  # kept referenced: the tool does not own it
    tool = osim.InverseDynamicsTool()
    tool.setName(TRIAL)
    tool.setModel(model)
    tool.setCoordinatesFileName(str(work / "ik.mot"))
    tool.setLowpassCutoffFrequency(-1.0)  # no filtering
    tool.setStartTime(0.0)
    tool.setEndTime(DURATION)
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(str(work / "analyze"))
    tool.setOutputGenForceFileName("inverse_dynamics_tool.sto")
    if not tool.run():
        raise RuntimeError("InverseDynamicsTool failed")
    return work / "analyze" / "inverse_dynamics_tool.sto"



def make_trial(model_path: Path, sim: dict, names, work: Path) -> dict:
    """Write one trial folder's files into ``work``; check them against ``sim``."""
    states = work / "states.sto"
    write_states(sim, states)
    run_analyze_tool(model_path, states, work)
    analyze = work / "analyze"
    os.replace(analyze / f"{TRIAL}_Kinematics_q.sto", work / "ik.mot")
    for name in TRIAL_FILES[2:]:
        os.replace(analyze / name, work / name)
    write_inverse_dynamics(sim, work / "id.sto")

    files = {name: read_storage_file(work / name) for name in TRIAL_FILES}
    n = sim["time"].size
    times = time_strings(files["ik.mot"][3])
    for name, (header, labels, data, raw) in files.items():
        assert time_strings(raw) == times, f"{name}: time column differs from ik.mot"
        assert data.shape == (n, len(labels)), (name, data.shape)
        assert np.all(np.isfinite(data)), f"{name}: non-finite values"
        assert np.allclose(data[:, 0], sim["time"], atol=1e-12, rtol=0), name
        assert f"inDegrees={'yes' if name == 'ik.mot' else 'no'}" in header, name
    _, labels, data, _ = files["ik.mot"]
    q_error = max(float(np.max(np.abs(data[:, labels.index(c)]
                                      - np.degrees(sim["q"][:, j]))))
                  for j, c in enumerate(COORDINATES))
    _, labels, data, _ = files["id.sto"]
    id_error = float(np.max(np.abs(data[:, [labels.index(f"{c}_moment") for c in COORDINATES]]
                                   - sim["muscle_generalized_forces"])))
    _, labels, data, _ = files[f"{TRIAL}_MuscleAnalysis_Length.sto"]
    length_error = float(np.max(np.abs(data[:, [labels.index(m) for m in names]]
                                       - sim["mtu_length"])))
    arm_error = 0.0
    moment_sum_error = 0.0
    for j, c in enumerate(COORDINATES):
        _, labels, data, _ = files[f"{TRIAL}_MuscleAnalysis_MomentArm_{c}.sto"]
        arm_error = max(arm_error, float(np.max(np.abs(
            data[:, [labels.index(m) for m in names]] - sim["moment_arms"][:, :, j]))))
        # MuscleAnalysis's own muscle moments (r * tendon force from the states).
        _, labels, data, _ = read_storage_file(analyze / f"{TRIAL}_MuscleAnalysis_Moment_{c}.sto")
        total = data[:, [labels.index(m) for m in names]].sum(axis=1)
        moment_sum_error = max(moment_sum_error, float(np.max(np.abs(
            total - sim["muscle_generalized_forces"][:, j]))))
    # OpenSim's InverseDynamicsTool on ik.mot (GCV splines; their end effects spoil
    # the first and last rows, left out as in make_opensim_trial_files.py).
    _, labels, data, _ = read_storage_file(run_inverse_dynamics(model_path, work))
    tool = data[:, [labels.index(f"{c}_moment") for c in COORDINATES]]
    inner = slice(2, -2)
    id_tool_error = np.max(np.abs(tool[inner] - sim["muscle_generalized_forces"][inner]),
                           axis=0)
    change = np.ptp(sim["muscle_generalized_forces"], axis=0)
    checks = {"inverse_dynamics_tool_vs_id_sto_max_error_Nm": dict(zip(COORDINATES,
                                                                      id_tool_error)),
              "id_sto_change_over_window_Nm": dict(zip(COORDINATES, change)),
              "ik_mot_max_error_deg": q_error, "id_sto_max_error_Nm": id_error,
              "length_max_error_m": length_error, "moment_arm_max_error_m": arm_error,
              "muscle_analysis_moment_sum_vs_id_sto_max_error_Nm": moment_sum_error}
    # Storage::print writes 8 decimals.
    assert q_error < 1e-7 and id_error < 1e-7 and length_error < 1e-7, checks
    assert arm_error < 1e-7 and moment_sum_error < 1e-6, checks
    assert np.all(id_tool_error < ID_TOOL_TOLERANCE), checks
    return checks


# --------------------------------------------------------------------------
# Main.
# --------------------------------------------------------------------------
def angle_changes(sim: dict) -> dict:
    out = {}
    for joint, c in JOINTS.items():
        j = COORDINATES.index(c)
        out[joint] = {f"{int(round(t * 1e3))}ms": math.degrees(
            sim["q"][int(round(t * RATE)), j] - sim["q"][0, j]) for t in REPORT_TIMES}
    return out


def direction_record(sim: dict, names) -> dict:
    per_muscle = {
        key: {m: sim[key][:, i] for i, m in enumerate(names)}
        for key in ("tendon_force", "activation", "fiber_length", "mtu_length")}
    return {
        "time": sim["time"],
        "angles_rad": {joint: sim["q"][:, COORDINATES.index(c)] for joint, c in JOINTS.items()},
        "angular_velocity_rad_s": {joint: sim["u"][:, COORDINATES.index(c)]
                                   for joint, c in JOINTS.items()},
        "angle_change_deg": angle_changes(sim),
        "tendon_force_N": per_muscle["tendon_force"],
        "activation": per_muscle["activation"],
        "fiber_length_m": per_muscle["fiber_length"],
        "mtu_length_m": per_muscle["mtu_length"],
        "moment_arm_m": {m: {c: sim["moment_arms"][:, i, j] for j, c in enumerate(COORDINATES)}
                         for i, m in enumerate(names)},
        "muscle_generalized_force_Nm": {c: sim["muscle_generalized_forces"][:, j]
                                        for j, c in enumerate(COORDINATES)},
        "platform_position_m": sim["platform_position_package"],
        "platform_acceleration_m_s2": sim["platform_acceleration_package"],
        "manager_states_recorded": sim["steps"],
        "accuracy_check": sim["accuracy_check"],
        "inverse_dynamics_solver_max_error_Nm": sim["id_solver_error"],
    }


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def quiet_opensim() -> None:
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    osim.Logger.setLevelString("error")  # the model's missing .vtp meshes


def check_package_parameters(source: Path, muscles: list[dict]) -> None:
    """muscles.json against the OpenSim file (forces doubled there)."""
    original = osim.Model(str(source))
    for p in muscles:
        m = original.getMuscles().get(p["name"])
        assert math.isclose(p["max_isometric_force"], 2.0 * m.getMaxIsometricForce()), p["name"]
        assert math.isclose(p["optimal_fiber_length"], m.getOptimalFiberLength()), p["name"]
        assert math.isclose(p["tendon_slack_length"], m.getTendonSlackLength()), p["name"]
        assert math.isclose(p["pennation_angle_at_optimal"],
                            m.getPennationAngleAtOptimalFiberLength()), p["name"]


def least_effort_baseline(source: Path, muscles: list[dict], posture: dict[str, float]) -> dict:
    """The baseline (platform at rest): ``solve_baseline`` on the model at 0.05 activations."""
    static_model = build_model(source, muscles, np.full(len(muscles), 0.05), None)
    return solve_baseline(static_model, muscles, posture)


def timed_integration(direction: str = "backward", accuracy: float = 1e-3,
                      integrator: str = INTEGRATOR, models_dir: Path = DEFAULT_MODELS_DIR,
                      repeat: int = 3) -> dict:
    """OpenSim's wall-clock time to integrate the 0.1 s perturbation, for a benchmark.

    The model, baseline and initial state are made as ``main`` makes them (untimed).
    Timed: only ``Manager.initialize(state)`` and one ``Manager.integrate(0.1)`` on a
    fresh copy of the initial state and a fresh Manager (``new_manager``: OpenSim's
    defaults but the integrator and accuracy), without the 1 ms sampling or any
    analysis of ``simulate``; the best of ``repeat`` runs. ``steps``: the integrator's
    successful steps in the best run (the Manager records the state after each: its
    states table less the initial row; Python cannot reach the SimTK integrator's own
    counters). The ankle angle change at 0.1 s checks the experiment against
    ``reference.json`` (``directions.<d>.angle_change_deg.ankle.100ms``, made at
    accuracy 1e-9, integrating to every 1 ms sample), whose value is
    ``reference_ankle_angle_change_deg_at_0.1`` when the fixture exists.

    When the integrator fails (SimTK raises), the result says so rather than raising:
    ``seconds`` is None, ``error`` the message's first lines, ``failed_at_s`` the
    time of the last step taken, ``seconds_to_failure`` the time spent.
    """
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}, not {direction!r}")
    if not hasattr(osim.Manager, f"IntegratorMethod_{integrator}"):
        raise ValueError(f"OpenSim has no integrator {integrator!r}")
    source = (Path(models_dir) / MODEL_FILE).resolve()
    if not source.is_file():
        raise FileNotFoundError(f"model not found: {source}")
    quiet_opensim()
    muscles, posture = package_inputs()
    check_package_parameters(source, muscles)
    base = least_effort_baseline(source, muscles, posture)
    model = build_model(source, muscles, base["activations"], direction)
    state0 = initial_state(model, base, posture)
    ankle = model.getCoordinateSet().get(JOINTS["ankle"])
    ankle0 = ankle.getValue(state0)
    out = {"seconds": None, "all_seconds": [], "integrator": integrator,
           "accuracy": accuracy, "steps": None, "direction": direction,
           "duration_s": DURATION, "opensim_version": osim.GetVersionAndDate(),
           "ankle_angle_change_deg_at_0.1": None}
    fixture = OUT_DIR / "reference.json"
    if fixture.is_file():
        reference = json.loads(fixture.read_text())
        out["reference_ankle_angle_change_deg_at_0.1"] = (
            reference["directions"][direction]["angle_change_deg"]["ankle"]["100ms"])
    runs = []
    for _ in range(max(1, int(repeat))):
        state = osim.State(state0)
        manager = new_manager(model, accuracy, integrator)
        tic = time.perf_counter()
        try:
            manager.initialize(state)
            final = manager.integrate(DURATION)
        except RuntimeError as error:
            seconds = time.perf_counter() - tic
            table = manager.getStatesTable()
            rows = int(table.getNumRows())
            out.update(error="\n".join(str(error).splitlines()[:4]),
                       failed_at_s=float(table.getIndependentColumn()[rows - 1]) if rows else 0.0,
                       seconds_to_failure=seconds, steps=max(rows - 1, 0))
            return out
        seconds = time.perf_counter() - tic
        assert abs(final.getTime() - DURATION) < 1e-12, final.getTime()
        runs.append((seconds, int(manager.getStatesTable().getNumRows()) - 1,
                     math.degrees(ankle.getValue(final) - ankle0)))
    best = min(range(len(runs)), key=lambda i: runs[i][0])
    out.update({"seconds": runs[best][0], "all_seconds": [r[0] for r in runs],
                "steps": runs[best][1], "ankle_angle_change_deg_at_0.1": runs[best][2]})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models-dir", type=Path, default=DEFAULT_MODELS_DIR,
                        help=f"directory holding {MODEL_FILE} (default: {DEFAULT_MODELS_DIR})")
    timing = parser.add_argument_group(
        "timing (--time): print timed_integration's result as JSON, write no file")
    timing.add_argument("--time", action="store_true",
                        help="time OpenSim's integration of the 0.1 s perturbation instead")
    timing.add_argument("--accuracy", type=float, default=1e-3,
                        help="integrator accuracy (default: 1e-3)")
    timing.add_argument("--integrator", default=INTEGRATOR,
                        choices=sorted(n.removeprefix("IntegratorMethod_")
                                       for n in dir(osim.Manager)
                                       if n.startswith("IntegratorMethod_")),
                        help=f"osim.Manager integrator method (default: {INTEGRATOR})")
    timing.add_argument("--direction", choices=DIRECTIONS, default="backward",
                        help="platform direction (default: backward)")
    timing.add_argument("--repeat", type=int, default=3,
                        help="timed runs, the best reported (default: 3)")
    args = parser.parse_args()
    source = (args.models_dir / MODEL_FILE).resolve()
    if not source.is_file():
        parser.error(f"model not found: {source}")
    if args.time:
        print(json.dumps(timed_integration(args.direction, args.accuracy, args.integrator,
                                           args.models_dir, args.repeat), indent=1))
        return
    quiet_opensim()
    start = time.perf_counter()
    muscles, posture = package_inputs()
    names = [m["name"] for m in muscles]
    check_package_parameters(source, muscles)
    base = least_effort_baseline(source, muscles, posture)
    model0 = build_model(source, muscles, base["activations"], None)
    check = check_baseline(model0, base, posture)
    check["source"] = check_against_source(source, model0, posture, names)
    for key in ("max_body_pose_error_relative_to_foot", "max_mtu_length_error_m",
                "max_moment_arm_error_m"):
        assert check["source"][key] < 1e-12, check["source"]
    check["tendon"] = check_tendon_mapping(model0, names)
    assert abs(check["tendon"]["fT_at_one_plus_strain"] - 1.0) < 1e-12, check["tendon"]
    assert abs(check["tendon"]["implied_kT"] - TENDON_STIFFNESS_KT) < 1e-9, check["tendon"]
    assert np.max(np.abs(check["balance_residual"])) < BALANCE_TOLERANCE, check
    assert np.max(np.abs(check["id_residual"])) < BALANCE_TOLERANCE, check
    assert np.max(np.abs(check["equilibrium_residual"])) < EQUILIBRIUM_TOLERANCE, check
    assert np.allclose(check["activation"], base["activations"], rtol=0, atol=1e-15)
    assert np.max(np.abs(check["equilibrate_difference"])) < 1e-8, check

    platform_errors = {d: platform_acceleration_error(d) for d in DIRECTIONS}
    for d, e in platform_errors.items():
        assert e["max_abs_error_m_s2"] < PLATFORM_TOLERANCE, (d, e)

    OUT_DIR.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".make-", dir=OUT_DIR))
    cwd = os.getcwd()
    try:
        results, trial_checks = {}, {}
        for d in DIRECTIONS:
            model = build_model(source, muscles, base["activations"], d)
            sim = simulate(model, base, posture, d)
            tighter = simulate(model, base, posture, d, ACCURACY_CHECK * INTEGRATOR_ACCURACY)
            sim["accuracy_check"] = {
                "accuracy": ACCURACY_CHECK * INTEGRATOR_ACCURACY,
                "max_angle_difference_deg": float(np.degrees(np.max(np.abs(
                    tighter["q"] - sim["q"])))),
                "max_tendon_force_difference_N": float(np.max(np.abs(
                    tighter["tendon_force"] - sim["tendon_force"])))}
            assert sim["accuracy_check"]["max_angle_difference_deg"] < 1e-6, sim["accuracy_check"]
            for key in ("q", "u", "tendon_force", "activation", "fiber_length", "mtu_length",
                        "moment_arms"):
                assert np.all(np.isfinite(sim[key])), (d, key)
            assert np.all(sim["activation"] == base["activations"][None, :]), d
            # Inverse dynamics of the simulated motion (exact accelerations, muscles
            # off) must be the muscle generalized forces.
            sim["id_solver_error"] = float(np.max(np.abs(sim["id_solver"]
                                                         - sim["muscle_generalized_forces"])))
            assert sim["id_solver_error"] < BALANCE_TOLERANCE, (d, sim["id_solver_error"])
            applied_error = float(np.max(np.abs(sim["platform_acceleration_applied"]
                                                - sim["platform_acceleration_package"][:, None])))
            assert applied_error < PLATFORM_TOLERANCE, (d, applied_error)
            platform_errors[d]["simulation_applied_max_abs_error_m_s2"] = applied_error
            trial_dir = work / f"trial_{d}"
            trial_dir.mkdir()
            model_path = work / f"standing_{d}.osim"  # scratch only: derived from the .osim
            model.printToXML(str(model_path))
            trial_checks[d] = make_trial(model_path, sim, names, trial_dir)
            os.chdir(cwd)  # the tools may change it
            results[d] = sim
        reference = make_reference(source, muscles, posture, base, check, results,
                                   platform_errors, trial_checks)
        (work / "reference.json").write_text(json.dumps(rounded(reference), indent=1) + "\n")
        TRIALS_DIR.mkdir(parents=True, exist_ok=True)
        for d in DIRECTIONS:
            final = TRIALS_DIR / d
            staged = work / f"trial_{d}_final"
            staged.mkdir()
            for name in TRIAL_FILES:
                os.replace(work / f"trial_{d}" / name, staged / name)
            if final.exists():
                shutil.rmtree(final)
            os.replace(staged, final)
        truth = {"description": "Least-effort static activations of the OpenSim 4.6 model "
                 "that made these trials (constant over each trial): minimum sum of squared "
                 "activations holding the posture with the equilibrium tendon forces of "
                 "OpenSim's DeGrooteFregly2016 muscles, solved by SNOPT (pydrake) in the "
                 "generating script, not by OpenSim's StaticOptimization",
                 "script": "tests/reference/make_opensim_standing_reference.py",
                 "opensim_version": osim.GetVersionAndDate(),
                 "activations": rounded(dict(zip(names, base["activations"].tolist())))}
        staged_truth = work / "activations.json"
        staged_truth.write_text(json.dumps(truth, indent=1) + "\n")
        os.replace(staged_truth, TRIALS_DIR / "activations.json")
        os.replace(work / "reference.json", OUT_DIR / "reference.json")
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    print(f"baseline activations: {np.round(base['activations'], 5).tolist()}")
    for d in DIRECTIONS:
        print(f"{d}: angle changes [deg] {rounded(angle_changes(results[d]))}, "
              f"{results[d]['steps']} states recorded")
    print(f"wrote {OUT_DIR / 'reference.json'} and {TRIALS_DIR}/backward, forward "
          f"({time.perf_counter() - start:.0f} s)")


def make_reference(source, muscles, posture, base, check, results, platform_errors,
                   trial_checks) -> dict:
    names = base["names"]
    a = base["activations"]
    model = build_model(source, muscles, a, None)
    bodies = {}
    for body in model.getBodySet():
        com, inertia = body.get_mass_center(), body.get_inertia()
        bodies[body.getName()] = {"mass_kg": body.get_mass(),
                                  "mass_center_m": [com.get(i) for i in range(3)],
                                  "inertia_kg_m2": [inertia.get(i) for i in range(6)]}
    return {
        "description": "OpenSim 4.6 reference of the package's perturbed-standing forward "
                       "simulation without SRS (SPEC 3-4): standing2d rebuilt in OpenSim, "
                       "DeGrooteFregly2016Muscle muscles at constant least-effort activations, "
                       "ramp-and-hold platform translations backward and forward. Angles in "
                       "rad (changes in deg), lengths in m, forces in N, torques in N m, "
                       "time in s from platform onset.",
        "provenance": {
            "opensim_version": osim.GetVersionAndDate(),
            "script": SCRIPT,
            "source_model": MODEL_FILE,
            "source_model_sha256": file_sha256(source),
            "package_inputs": ["models/standing2d/muscles.json (muscle parameters)",
                               "models/standing2d/model.json (standing_posture)",
                               "srs_drake.perturbation.platform.RampAndHold (platform motion)"],
            "model": {
                "bodies": bodies,
                "removed_joints": list(REMOVED_JOINTS),
                "removed_bodies": list(REMOVED_BODIES),
                "lumbar": f"joint '{LUMBAR_JOINT}' (PinJoint of lumbar_extension) replaced by "
                          "a WeldJoint with the same parent and child frames (lumbar at 0)",
                "foot_weld": f"WeldJoint '{FOOT_WELD}': ground (the platform's frame) to "
                             f"{FOOT} at the body's pose in ground in the source model's "
                             "default state (all coordinates at their defaults, pelvis_ty "
                             "0.95 m), as build_models.py welds calcn_r to the platform; "
                             "OpenSim's graph maker then roots the tree at the foot and "
                             "traverses ankle_r, knee_r and hip_r reversed",
                "knee": "OpenSim's own knee_r CustomJoint (translation splines of the knee "
                        "angle), not the package's best-fit hinge",
                "mass_scale": {b: MASS_SCALE for b in LEG_BODIES},
                "mass_scale_applies_to": "mass and all six inertia components",
                "gravity": [0.0, -9.80665, 0.0],
                "coordinates": list(COORDINATES),
                "check_against_source_model": check["source"],
            },
            "muscles": {
                "class": "DeGrooteFregly2016Muscle (made by "
                         "DeGrooteFregly2016Muscle.replaceMuscles from the file's "
                         "Millard2012EquilibriumMuscles, then every property below set)",
                "properties": {p["name"]: muscle_settings(p) for p in muscles},
                "tendon_stiffness_mapping": {
                    "package_kT": TENDON_STIFFNESS_KT,
                    "opensim_formula": "fT = 0.2 exp(kT (lT~ - 1)) - 0.2, kT = ln(6) / "
                                       "tendon_strain_at_one_norm_force",
                    "tendon_strain_at_one_norm_force": TENDON_STRAIN,
                    "check": check["tendon"],
                    "why": "the strain that makes OpenSim's own exponent kT equal to 35, so "
                           "that the tendon stiffness dfT/dlT~ = kT (fT + c3) has the same "
                           "exponential rate as the package's curve; OpenSim's curve "
                           "constants (c2 = 1, c3 = 0.2) differ from De Groote's (0.995, "
                           "0.25): at the same kT the OpenSim tendon is 0.2*35 = 7 (F0/lTs) "
                           "less stiff at equal force than 35 (fT + 0.25), and reaches F0 at "
                           "5.12 % strain instead of 4.74 %. Matching the strain at F0 instead "
                           "(0.04736) would give OpenSim kT = 37.8.",
                },
                "activation": "constant: ignore_activation_dynamics = true, so activation "
                              "is the control, given by a PrescribedController with one "
                              "Constant function per muscle",
                "minimum_activation": "DeGrooteFregly2016Muscle has no minimum_activation "
                                      f"property; the baseline bounds activations to "
                                      f"[{MIN_ACTIVATION}, {MAX_ACTIVATION}] (0.01 is the "
                                      "source file's Millard minimum_activation)",
                "passive_fiber_force": "OpenSim's default DGF curve (strain 0.6 at F0, zero "
                                       "at normalized length 0.2)",
            },
            "platform": {
                "prescription": "simulated in the platform's frame (SPEC 7a): ground is the "
                                "platform, and a PrescribedForce -m a_p(t) along ground x at "
                                "every body's center of mass (force in ground, point in the "
                                "body) carries the platform acceleration; no platform body",
                "acceleration_function": "ExpressionBasedFunction: the package's "
                                         "RampAndHold(direction).trajectory(0.1) second "
                                         "derivative, each cubic piece in its local time "
                                         "with 17-digit coefficients, windowed by step()",
                "why_not_a_prescribed_coordinate": "OpenSim prescribes a coordinate through "
                                                   "a Function's first and second "
                                                   "derivatives; ExpressionBasedFunction "
                                                   "differentiates only once and OpenSim has "
                                                   "no exact piecewise-polynomial Function",
                "acceleration_error": platform_errors,
            },
            "integrator": {"manager": "osim.Manager", "method": INTEGRATOR,
                           "accuracy": INTEGRATOR_ACCURACY,
                           "other_settings": "OpenSim defaults",
                           "sampling": "Manager.integrate called at every 1 ms sample (the "
                                       "integrator stops there; no interpolation)",
                           "check": "each simulation repeated at accuracy "
                                    f"{ACCURACY_CHECK * INTEGRATOR_ACCURACY:g}; differences "
                                    "in directions.<d>.accuracy_check"},
            "baseline_optimizer": base["optimizer"],
            "trial_checks": trial_checks,
        },
        "posture_rad": {c: posture[c] for c in COORDINATES},
        "muscles": names,
        "coordinates": list(COORDINATES),
        "baseline": {
            "activations": {m: a[i] for i, m in enumerate(names)},
            "normalized_tendon_force": {m: base["normalized_tendon_force"][i]
                                        for i, m in enumerate(names)},
            "tendon_force_N": {m: check["tendon_force"][i] for i, m in enumerate(names)},
            "fiber_length_m": {m: check["fiber_length"][i] for i, m in enumerate(names)},
            "mtu_length_m": {m: base["lengths"][i] for i, m in enumerate(names)},
            "moment_arm_m": {m: {c: base["moment_arms"][i, j] for j, c in enumerate(COORDINATES)}
                             for i, m in enumerate(names)},
            "gravity_generalized_force_Nm": {c: base["gravity"][j]
                                             for j, c in enumerate(COORDINATES)},
            "muscle_generalized_force_Nm": {c: check["muscle_torque"][j]
                                            for j, c in enumerate(COORDINATES)},
            "balance_residual_Nm": {c: check["balance_residual"][j]
                                    for j, c in enumerate(COORDINATES)},
            "inverse_dynamics_residual_Nm": {c: check["id_residual"][j]
                                             for j, c in enumerate(COORDINATES)},
            "coordinate_acceleration_rad_s2": {c: check["udot"][j]
                                               for j, c in enumerate(COORDINATES)},
            "equilibrium_residual_N": {m: check["equilibrium_residual"][i]
                                       for i, m in enumerate(names)},
            "normalized_tendon_force_rate_1_s": {m: check["tendon_force_rate"][i]
                                                 for i, m in enumerate(names)},
            "equilibrate_muscles_difference": {m: check["equilibrate_difference"][i]
                                               for i, m in enumerate(names)},
            "effort": float(a @ a),
            "problem": "minimize sum a^2 over a in [0.01, 0.3]^9 subject to "
                       "sum_m r_mk F_T,m(a_m) + tau_g,k = 0 at ankle, knee and hip; F_T,m at "
                       "static equilibrium (root of the DGF muscle's calcEquilibriumResidual "
                       "at zero velocity), r from Muscle.computeMomentArm, tau_g from "
                       "InverseDynamicsSolver at rest without muscles",
        },
        "directions": {d: direction_record(results[d], names) for d in DIRECTIONS},
    }


if __name__ == "__main__":
    main()
