"""The quantities of a run, measured from its sampled states in one pass over the Diagram.

At every sample time the Diagram's Context gets the sampled continuous state (and, in a
feedback run, the discrete state the delay line held then), and the outputs are read from
the systems' ports: the muscles' generalized force, each muscle's tendon force and its
SRS, active and passive fiber components along the tendon (``F cos(alpha)``), the weld's
reaction (the center of pressure), the platform's motion and, with feedback, the COM
signal, its delayed copy, the excitations and the activations. A new measure is one more
port read here and one more field of ``PerturbationResult``.
"""

from __future__ import annotations

import numpy as np

from srs_drake.musculoskeletal.posture import ankle_axis_point
from srs_drake.perturbation.integrate import Integration
from srs_drake.perturbation.options import FOOT_WELD, JOINTS, PerturbationOptions
from srs_drake.perturbation.result import PerturbationResult


def center_of_pressure_x(plant, plant_context, weld) -> float:
    """x of the point on the platform surface (the weld frame's height) where the weld's
    sagittal moment vanishes: ``x_J - M_y / F_z`` of its reaction in world (SPEC 7)."""
    reaction = plant.get_reaction_forces_output_port().Eval(plant_context)[int(weld.index())]
    X_WJ = plant.CalcRelativeTransform(plant_context, plant.world_frame(),
                                       weld.frame_on_child())
    f_W = X_WJ.rotation().multiply(reaction.translational())
    m_W = X_WJ.rotation().multiply(reaction.rotational())
    return float(X_WJ.translation()[0] - m_W[1] / f_W[2])


def measure_run(setup, context, run: Integration, options: PerturbationOptions, params,
                eval_context, feedback: bool = False) -> PerturbationResult:
    """The run's ``PerturbationResult`` (module doc), measured in ``eval_context`` (a
    scratch Context of the Diagram; its parameters are copied from ``context``). The
    baseline, posture and timing fields are the caller's to fill."""
    model, plant = setup.model, setup.plant
    eval_context.SetTimeStateAndParametersFrom(context)
    plant_ctx = plant.GetMyContextFromRoot(eval_context)
    muscle_ctx = setup.muscles.GetMyContextFromRoot(eval_context)
    act_ctx = setup.actuation.GetMyContextFromRoot(eval_context)
    source_ctx = setup.platform_source.GetMyContextFromRoot(eval_context)
    weld = plant.GetJointByName(FOOT_WELD)
    nq, nv = plant.num_positions(), plant.num_velocities()
    t, n_t, n = run.times, run.times.size, params.size
    X = np.empty((nq + nv, n_t))
    torque = np.zeros((n_t, nv))
    cop = np.zeros(n_t)
    accel_sim = np.zeros(n_t) if options.check_platform_tracking else None
    comps = {k: np.zeros((n_t, n)) for k in ("tendon", "srs", "active", "passive")}
    platform = np.zeros((n_t, 3))
    traces = None
    if feedback:
        traces = {"com": np.zeros((n_t, 3)), "delayed_com": np.zeros((n_t, 3)),
                  "excitation": np.zeros((n_t, n)), "activation": np.zeros((n_t, n))}
        com_ctx = setup.com_kinematics.GetMyContextFromRoot(eval_context)
        delay_ctx = setup.delay.GetMyContextFromRoot(eval_context)
        law_ctx = setup.feedback.GetMyContextFromRoot(eval_context)
        dyn_ctx = setup.activation_dynamics.GetMyContextFromRoot(eval_context)
    muscles = setup.muscles
    p_index = setup.platform_index
    for k in range(n_t):
        eval_context.SetTime(t[k])
        eval_context.SetContinuousState(run.states[:, k])
        if run.discrete_states is not None:
            eval_context.SetDiscreteState(run.discrete_states[:, k])
        X[:, k] = plant.GetPositionsAndVelocities(plant_ctx)
        torque[k] = setup.actuation.GetOutputPort("generalized_force").Eval(act_ctx)
        cos_a = np.cos(muscles.GetOutputPort("pennation_angle").Eval(muscle_ctx))
        comps["tendon"][k] = muscles.GetOutputPort("tendon_force").Eval(muscle_ctx)
        comps["srs"][k] = muscles.GetOutputPort("srs_force").Eval(muscle_ctx) * cos_a
        comps["active"][k] = muscles.GetOutputPort("active_fiber_force").Eval(muscle_ctx) * cos_a
        comps["passive"][k] = muscles.GetOutputPort("passive_fiber_force").Eval(
            muscle_ctx) * cos_a
        cop[k] = (center_of_pressure_x(plant, plant_ctx, weld)
                  - ankle_axis_point(model, plant_ctx)[0])
        if accel_sim is not None:  # a whole derivative evaluation per sample: opt-in
            accel_sim[k] = plant.EvalTimeDerivatives(plant_ctx).CopyToVector()[nq + p_index]
        platform[k] = setup.platform_source.get_output_port().Eval(source_ctx)
        if traces is not None:
            traces["com"][k] = setup.com_kinematics.get_output_port().Eval(com_ctx)
            traces["delayed_com"][k] = setup.delay.get_output_port().Eval(delay_ctx)
            traces["excitation"][k] = setup.feedback.get_output_port().Eval(law_ctx)
            traces["activation"][k] = setup.activation_dynamics.get_output_port().Eval(dyn_ctx)
    if traces is not None:
        com_x = setup.com_kinematics.GetMyContextFromRoot(context)
        traces["com_reference_m"] = float(com_x.get_numeric_parameter(0).GetAtIndex(0))
    angles = {short: X[model.position_index(name)] for short, name in JOINTS.items()}
    torques = {short: torque[:, model.velocity_index(name)] for short, name in JOINTS.items()}
    nan = float("nan")
    return PerturbationResult(
        options=options, coordinates=dict(JOINTS), time=t, positions=X[:nq].T.copy(),
        velocities=X[nq:].T.copy(), angles=angles, torques=torques,
        generalized_muscle_forces=torque,
        platform={"position": platform[:, 0], "velocity": platform[:, 1],
                  "acceleration": platform[:, 2]},
        platform_acceleration_simulated=accel_sim, cop_anterior_of_ankle=cop,
        muscle_names=params.names, tendon_force=comps["tendon"], srs_force_along=comps["srs"],
        active_force_along=comps["active"], passive_force_along=comps["passive"],
        baseline=None, posture={}, ankle_stiffness_nm_per_rad=nan, ankle_stiffness_mgh=nan,
        mgh=nan, integration_seconds=nan, total_seconds=nan, steps=run.steps,
        curve_set=params.curve_set, integrator=run.report, feedback=traces)
