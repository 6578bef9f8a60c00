"""What the standing posture of a model fixes before any run: the posture's muscle
geometry and gravity forces, the weight moment above the ankle, the balance check of given
activations. Computed once per model by the experiment (``runner``)."""

from __future__ import annotations

import warnings

import numpy as np

from srs_drake.musculoskeletal.posture import ankle_axis_point
from srs_drake.perturbation.baseline import BaselineActivations
from srs_drake.perturbation.options import JOINTS

BALANCE_WARNING_NM = 1.0
"""Given activations whose muscle torques miss gravity's by more than this on a coordinate
[N m] leave the posture out of balance before the platform moves: a warning names it."""


def warn_if_out_of_balance(baseline: BaselineActivations, model_name: str) -> str | None:
    """Warn (``warnings.warn``) when given activations do not hold the standing posture:
    the residual ``tau_muscles + tau_gravity`` per coordinate, in N m."""
    residual = baseline.muscle_torques + baseline.gravity_torques
    off = np.flatnonzero(np.abs(residual) > BALANCE_WARNING_NM)
    if off.size == 0:
        return None
    message = (f"the given activations leave model {model_name}'s standing posture out of "
               f"balance by " + ", ".join(f"{baseline.coordinates[i]} {residual[i]:+.2f} N m"
                                          for i in off)
               + f" (more than {BALANCE_WARNING_NM:g} N m): the body starts to fall before the "
               "platform moves")
    warnings.warn(message, UserWarning, stacklevel=2)
    return message


def posture_geometry(setup, posture):
    """MTU lengths, moment arms (N x nv) and gravity forces at the posture."""
    model, plant = setup.model, setup.plant
    q = model.positions(posture)
    paths_context = setup.paths.CreateDefaultContext()
    setup.paths.get_input_port().FixValue(paths_context,
                                          np.r_[q, np.zeros(plant.num_velocities())])
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    return (setup.paths.GetOutputPort("mtu_length").Eval(paths_context).copy(),
            setup.paths.moment_arm_matrix(paths_context).copy(),
            plant.CalcGravityGeneralizedForces(plant_context), q)


def bodies_above_ankle(model) -> list:
    """The plant's bodies that the ankle joint moves (those outboard of it in the tree: the
    foot stands on the platform), read from the model, with mass."""
    plant = model.plant
    ankle = model.joint(JOINTS["ankle"])
    moved = plant.GetBodiesKinematicallyAffectedBy([ankle.index()])
    context = plant.CreateDefaultContext()
    bodies = [plant.get_body(i) for i in moved]
    return [b for b in bodies if b.get_mass(context) > 0.0]


def mass_above_ankle(model) -> float:
    """kg: the mass the ankle joint moves (``bodies_above_ankle``)."""
    context = model.plant.CreateDefaultContext()
    return float(sum(b.get_mass(context) for b in bodies_above_ankle(model)))


def mgh_above_ankle(setup, posture) -> float:
    """Weight of the body above the ankle (``bodies_above_ankle``) times its COM height
    above the ankle axis, at ``posture``."""
    model, plant = setup.model, setup.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model.positions(posture))
    ankle = ankle_axis_point(model, context)
    g = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
    mass, moment = 0.0, 0.0
    for body in bodies_above_ankle(model):
        m = body.get_mass(context)
        com = plant.EvalBodyPoseInWorld(context, body).multiply(
            body.CalcCenterOfMassInBodyFrame(context))
        mass += m
        moment += m * (com[2] - ankle[2])
    return mass * g * (moment / mass)
