"""Quiet-standing posture of a standing model and its gravity torques (SPEC 4).

In quiet standing the trunk is upright and the whole-body center of mass lies
3 to 6 cm anterior of the ankle joint, so that the ankle plantarflexors
carry the gravity torque. ``solve_standing_posture`` finds the ankle and hip
angles that put the trunk upright and the center of mass a given distance in
front of the ankle axis, at a chosen knee angle.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.musculoskeletal.plant import MusculoskeletalModel

NON_BODY_LINKS = ("platform",)


@dataclasses.dataclass(frozen=True)
class StandingPosture:
    coordinates: dict[str, float]  # rad
    com_anterior_of_ankle_m: float
    trunk_lean_rad: float  # forward lean of the trunk's long axis from vertical
    com_height_m: float

    def describe(self) -> str:
        angles = ", ".join(f"{k} {math.degrees(v):+.2f} deg" for k, v in self.coordinates.items())
        return (f"{angles}; center of mass {self.com_anterior_of_ankle_m * 100:.1f} cm anterior "
                f"of the ankle, {self.com_height_m:.3f} m high; trunk lean "
                f"{math.degrees(self.trunk_lean_rad):+.2f} deg")


def _body_masses_and_coms(model: MusculoskeletalModel, context):
    plant = model.plant
    masses, coms = [], []
    for index in plant.GetBodyIndices(plant.GetModelInstanceByName(model.description.name)):
        body = plant.get_body(index)
        if body.name() in NON_BODY_LINKS:
            continue
        m = body.get_mass(context)
        if m == 0.0:
            continue
        X = plant.EvalBodyPoseInWorld(context, body)
        masses.append(m)
        coms.append(X.multiply(body.CalcCenterOfMassInBodyFrame(context)))
    return np.array(masses), np.array(coms)


def whole_body_com(model: MusculoskeletalModel, context) -> np.ndarray:
    """Center of mass of the body segments (the platform excluded), in world."""
    m, p = _body_masses_and_coms(model, context)
    return (m[:, None] * p).sum(axis=0) / m.sum()


def ankle_axis_point(model: MusculoskeletalModel, context, ankle: str = "ankle_angle_r"):
    joint = model.joint(ankle)
    return model.plant.CalcRelativeTransform(
        context, model.plant.world_frame(), joint.frame_on_parent()).translation()


def trunk_lean(model: MusculoskeletalModel, context, trunk: str = "torso") -> float:
    """Angle of the trunk's long (OpenSim y) axis from vertical, forward positive [rad]."""
    plant = model.plant
    up = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(trunk)).rotation().matrix()[:, 1]
    return math.atan2(up[0], up[2])


def evaluate_posture(model: MusculoskeletalModel, coordinates: Mapping[str, float],
                     ankle: str = "ankle_angle_r", trunk: str = "torso") -> StandingPosture:
    plant = model.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model.positions(coordinates))
    com = whole_body_com(model, context)
    a = ankle_axis_point(model, context, ankle)
    return StandingPosture(dict(coordinates), float(com[0] - a[0]), trunk_lean(model, context,
                                                                               trunk),
                           float(com[2]))


def solve_standing_posture(model: MusculoskeletalModel, *, knee: float = math.radians(-5.0),
                           com_anterior_of_ankle: float = 0.045,
                           coordinates=("ankle_angle_r", "knee_angle_r", "hip_flexion_r"),
                           trunk: str = "torso") -> StandingPosture:
    """Ankle and hip angles for an upright trunk and the given COM offset (Newton)."""
    ankle, knee_name, hip = coordinates
    x = np.array([0.0, 0.0])

    def residual(v):
        post = evaluate_posture(model, {ankle: v[0], knee_name: knee, hip: v[1]}, ankle, trunk)
        return np.array([post.com_anterior_of_ankle_m - com_anterior_of_ankle,
                         post.trunk_lean_rad])

    for _ in range(30):
        r = residual(x)
        if np.max(np.abs(r)) < 1e-12:
            break
        J = np.empty((2, 2))
        for k in range(2):
            dx = np.zeros(2)
            dx[k] = 1e-7
            J[:, k] = (residual(x + dx) - residual(x - dx)) / 2e-7
        x = x - np.linalg.solve(J, r)
    else:
        raise SrsDrakeError(f"model {model.name}: no standing posture found with the center of "
                            f"mass {com_anterior_of_ankle * 100:.1f} cm anterior of the ankle")
    return evaluate_posture(model, {ankle: float(x[0]), knee_name: knee, hip: float(x[1])},
                            ankle, trunk)


def gravity_torques(model: MusculoskeletalModel, coordinates: Mapping[str, float]
                    ) -> dict[str, float]:
    """Generalized gravity force on each free coordinate at a pose [N m or N]."""
    plant = model.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model.positions(coordinates))
    tau = plant.CalcGravityGeneralizedForces(context)
    return {c: float(tau[model.velocity_index(c)]) for c in model.free_coordinates()}
