"""Exact OpenSim joint kinematics, for building and checking Drake models.

OpenSim's ``CustomJoint`` places its child offset frame M in its parent
offset frame F as ``X_FM(q) = [R1 R2 R3 | t]``: the three rotations compose
body-fixed (each about its axis in the frame left by the previous ones), and
the translation ``t = sum_i f_i(q) a_i`` is expressed in F. A ``PinJoint``
rotates about the z axis of F; a ``WeldJoint`` is the identity. Slider, Planar,
Universal and Free joints are read as the CustomJoints they equal
(``reader.FIXED_AXIS_JOINTS``); a joint recorded with a ``problem`` has no
kinematics here. (Checked
against OpenSim 4.6 body transforms by ``tests/test_osim_kinematics.py``.)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.osim.model import Joint, OsimModel


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about a unit axis."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def transform(R=None, p=None) -> np.ndarray:
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    if p is not None:
        X[:3, 3] = p
    return X


def inverse(X: np.ndarray) -> np.ndarray:
    R, p = X[:3, :3], X[:3, 3]
    return transform(R.T, -R.T @ p)


def axis_value(axis, q: Mapping[str, float]) -> float:
    """The value of a TransformAxis' function at the joint's coordinates."""
    if not axis.coordinates:
        return float(axis.function.value(0.0))
    if len(axis.coordinates) > 1:
        raise SrsDrakeError(f"transform axis {axis.name} couples several coordinates "
                            f"{axis.coordinates}")
    return float(axis.function.value(q[axis.coordinates[0]]))


def joint_transform(joint: Joint, q: Mapping[str, float]) -> np.ndarray:
    """``X_FM(q)`` of one joint (module doc); an error for a joint srs-drake cannot model."""
    if joint.problem is not None:
        raise SrsDrakeError(joint.problem)
    if joint.kind == "WeldJoint":
        return np.eye(4)
    if joint.kind == "PinJoint":
        return transform(rotation_about([0, 0, 1], q[joint.coordinates[0]]))
    R = np.eye(3)
    t = np.zeros(3)
    for axis in joint.axes:
        value = axis_value(axis, q)
        if axis.is_rotation:
            R = R @ rotation_about(axis.axis, value)
        else:
            t = t + value * axis.axis
    return transform(R, t)


def coordinate_values(model: OsimModel, overrides: Mapping[str, float] | None = None
                      ) -> dict[str, float]:
    """Every coordinate at its default value, with ``overrides`` applied."""
    q = {name: c.default_value for name, c in model.coordinates.items()}
    if overrides:
        unknown = set(overrides) - set(q)
        if unknown:
            raise SrsDrakeError(f"unknown coordinate(s) {sorted(unknown)}; known: {', '.join(q)}")
        q.update(overrides)
    return q


def body_poses_in_ground(model: OsimModel, q: Mapping[str, float]) -> dict[str, np.ndarray]:
    """``X_GB`` of every body reachable from ground, by OpenSim's kinematics (through joints
    srs-drake can model: bodies beyond another joint type are left out)."""
    poses = {"ground": np.eye(4)}
    pending = [j for j in model.joints if j.problem is None]
    while pending:
        progressed = False
        for joint in list(pending):
            if joint.parent.body in poses:
                X_GP = poses[joint.parent.body]
                X = X_GP @ joint.parent.transform() @ joint_transform(joint, q) @ inverse(
                    joint.child.transform())
                poses[joint.child.body] = X
                pending.remove(joint)
                progressed = True
        if not progressed:
            break
    return poses


def with_couplers(model: OsimModel, q: Mapping[str, float]) -> dict[str, float]:
    """``q`` with the dependent coordinate of each enforced one-coordinate
    ``CoordinateCouplerConstraint`` set to ``scale_factor * f(q_independent)``, as OpenSim's
    constraint holds it (``CoordinateCouplerConstraint.cpp``); coordinates missing from
    ``q`` take their default values."""
    out = coordinate_values(model, {k: v for k, v in q.items() if k in model.coordinates})
    for c in model.constraints:
        if (c.is_coupler and c.enforced and c.function is not None
                and len(c.independent) == 1):
            out[c.dependent] = c.scale_factor * float(c.function.value(out[c.independent[0]]))
    return out
