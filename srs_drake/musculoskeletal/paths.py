"""``MusclePaths``: muscle-tendon lengths, velocities and moment arms from the plant state.

::

    plant_state [q; v] -> | MusclePaths | -> mtu_length   [m]    (N)
                                          -> mtu_velocity [m/s]  (N)
                                          -> moment_arms  [m]    (N x nv, row-major)

A muscle's path is the polyline through its active points, each fixed in a
plant body frame: fixed points; conditional points, active while their
coordinate is within their range (widened by OpenSim's 1e-5); moving points, whose
location in the body
is a function of coordinates (each coordinate clamped to its range first, as
OpenSim does). With ``p_k`` the active points in world and ``J_k`` their
translational velocity Jacobians with respect to ``v``::

    lMT = sum_k |p_k+1 - p_k|,   u_k = (p_k+1 - p_k) / |p_k+1 - p_k|,
    mtu_velocity = sum_k u_k^T (J_k+1 - J_k) v,
    moment_arms = -sum_k' u_k^T (J_k+1 - J_k)

with ``k'`` the segments whose ends lie on different bodies: OpenSim's moment arm
(``GeometryPath::produceForces``) applies no force along a segment within one body, so a
moving point's motion on its body along such a segment is in the speed, not in the
moment arm. Otherwise the moment arm is ``-dlMT/dq`` for a revolute coordinate
(``v = qdot``), OpenSim's definition. A moving point adds ``R_WB dp_B/dq_c`` to its
Jacobian column of coordinate ``c``.

Wrap objects (``path_wrapping``): a muscle with a ``PathWrapSet`` gets OpenSim's wrap
points and arcs, its length, speed and moment arms from ``path_wrapping.wrapped_geometry``;
a muscle whose path wraps over nothing at a pose keeps the straight-line values above, to
the last bit. Each wrap object's frame enters as four extra layout points on its body
(origin and unit-axis tips), moved with the body like any point.

Joints that the plant approximates (a knee whose translations follow its angle, a
CustomJoint with spline rotations, the weld standing in for a coupler's dependent
coordinate; see ``srs_drake.osim.drake_model``) differ from OpenSim's by a rigid motion
``E(q) = [R_E | delta]`` of the bodies beyond them, expressed in the joint's plant-parent
body P and driven by one plant coordinate. Every point on those bodies (path points and
wrap-frame points) is mapped by it, outermost correction first:
``p_P = R_E p_P_plant + delta``, with the Jacobian corrected to match
(``srs_drake.musculoskeletal.corrections``), so muscle geometry is exactly OpenSim's.
Kinematics come from the plant itself (``CalcPointsPositions``,
``CalcJacobianTranslationalVelocity``), one call of each per body, on a scratch plant
Context kept in a cache entry of this system's Context (its outputs depend only on the
input port).

Scalar types: float and AutoDiffXd (through ``TemplateSystem``); the
AutoDiffXd version evaluates an AutoDiffXd copy of the plant.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle._ops import float_values
from srs_drake.musculoskeletal.corrections import (  # noqa: F401 (HingeCorrection: API)
    HingeCorrection,
    apply_correction,
    bind_corrections,
)
from srs_drake.musculoskeletal.model_files import ModelDescription
from srs_drake.musculoskeletal.path_wrapping import WrapLayout, wrapped_geometry
from srs_drake.scratch import declare_scratch_context, scratch_context
from srs_drake.templates import instantiate

OPENSIM_GROUND = "ground"  # a path point's or wrap object's body: OpenSim's ground
# OpenSim's ConditionalPathPoint::isActive: range[0] - 1e-5 <= q <= range[1] + 1e-5
CONDITIONAL_TOLERANCE = 1e-5
# R_W,ground: OpenSim's ground (y up) in Drake's world (z up), as the SDF places it
GROUND_IN_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


class _PathLayout:
    """Index arrays describing all path points, grouped by body (floats only)."""

    def __init__(self, plant, description: ModelDescription):
        self.n_muscles = len(description.muscle_names)
        points = description.points
        self.point_bodies = [p.body for p in points]
        self.n_points = len(points)
        self.muscle_of = np.array([p.muscle for p in points])
        self.locations = np.array([p.location for p in points], dtype=float)
        # Wrap objects' frames enter as extra points on their bodies (path_wrapping doc).
        muscle_points = [np.flatnonzero(self.muscle_of == m) for m in range(self.n_muscles)]
        self.wraps = WrapLayout(description.wrap_objects, description.muscle_wraps,
                                muscle_points, self.n_points)
        self.n_path_points = self.n_points
        frame_points = self.wraps.frame_points()
        if frame_points:
            self.point_bodies += [body for body, _ in frame_points]
            self.locations = np.vstack([self.locations, [loc for _, loc in frame_points]])
            self.muscle_of = np.concatenate([self.muscle_of,
                                             np.full(len(frame_points), -1)])
            self.n_points += len(frame_points)
        self.wraps.point_bodies = self.point_bodies
        names = sorted(set(self.point_bodies))
        self.body_index = np.array([names.index(b) for b in self.point_bodies])
        self.nq, self.nv = plant.num_positions(), plant.num_velocities()
        coords = {c.name: c for c in description.coordinates}

        def coordinate_slot(name):
            """(q index, v index) of a free coordinate, or the locked value."""
            c = coords[name]
            if c.locked or not plant.HasJointNamed(name):
                return None, None, c.value_if_locked
            joint = plant.GetJointByName(name)
            return joint.position_start(), joint.velocity_start(), None

        self.bodies = []
        for name in sorted(set(self.point_bodies)):
            idx = np.array([i for i, b in enumerate(self.point_bodies) if b == name])
            moving = [i for i in idx if i < self.n_path_points and points[i].kind == "moving"]
            if name == OPENSIM_GROUND:
                if moving:
                    raise SrsDrakeError(f"model {description.name}: a moving path point on "
                                        "ground is not supported")
                # OpenSim's ground is fixed in the world, rotated +90 deg about x (the SDF's
                # opensim_ground frame, which Drake attaches to the model's canonical link,
                # so it is not used): locations in world, once.
                self.locations[idx] = self.locations[idx] @ GROUND_IN_WORLD.T
                self.bodies.append((None, idx, moving))
                continue
            if not plant.HasBodyNamed(name):
                raise SrsDrakeError(f"model {description.name}: a muscle path or wrap object "
                                    f"names body {name!r}, which the plant does not have")
            self.bodies.append((plant.GetBodyByName(name), idx, moving))
        couplings = {c["name"]: Coupling(c["coupled"])
                     for c in description.meta.get("coordinates", ()) if c.get("coupled")}

        def slot(name):
            """(q index, v index, locked value, coupling) of a point's coordinate: a
            coupler's dependent coordinate is its function of the independent one's slot
            (a constant where that one is locked)."""
            coupling = couplings.get(name)
            if coupling is None:
                return (*coordinate_slot(name), None)
            qi, vi, fixed = coordinate_slot(coupling.independent)
            if qi is None:
                return None, None, coupling.value(fixed), None
            return qi, vi, None, coupling

        self.conditional = []  # (point, q index or None, locked value, lo, hi, coupling)
        self.moving = []  # (point, axis, function, q index, v index, locked, lo, hi)
        for i, p in enumerate(points):
            if p.kind == "conditional":
                qi, _, fixed, coupling = slot(p.coordinate)
                self.conditional.append((i, qi, fixed, p.range[0], p.range[1], coupling))
            elif p.kind == "moving":
                for axis, (name, fn, rng) in enumerate(zip(p.moving_coordinates, p.functions,
                                                           p.coordinate_ranges)):
                    qi, vi, fixed, coupling = slot(name)
                    if coupling is not None:  # clamped on the dependent's range, inside
                        fn, rng = CoupledFunction(fn, coupling, rng), (-np.inf, np.inf)
                    self.moving.append((i, axis, fn, qi, vi, fixed, rng[0], rng[1]))
        # (correction, parent body, q index, v index, points), outermost first
        self.corrections = bind_corrections(plant, description.geometry_corrections,
                                            self.point_bodies, coordinate_slot)

        self._segments: dict[bytes, tuple] = {}

    def active_mask(self, q_values: np.ndarray) -> np.ndarray:
        mask = np.ones(self.n_points, dtype=bool)
        mask[self.n_path_points:] = False  # wrap-object frame points are not path points
        for i, qi, fixed, lo, hi, coupling in self.conditional:
            value = fixed if qi is None else (
                q_values[qi] if coupling is None else coupling.value(q_values[qi]))
            mask[i] = lo - CONDITIONAL_TOLERANCE <= value <= hi + CONDITIONAL_TOLERANCE
        return mask

    def segments(self, mask: np.ndarray) -> tuple:
        """(first, second, incidence, arm_incidence) of the path segments for an
        active-point mask.

        ``incidence`` (muscles x segments) sums segment values per muscle;
        ``arm_incidence`` leaves out the segments between two points on one body, as
        OpenSim's moment arms do (``GeometryPath::produceForces`` applies no force along
        them: a moving point's motion on its body along such a segment is not in OpenSim's
        moment arm, while it is in its lengthening speed). A pure function of the mask,
        memoized: only a few masks ever occur.
        """
        key = mask.tobytes()
        found = self._segments.get(key)
        if found is None:
            active = np.flatnonzero(mask)
            muscle = self.muscle_of[active]
            same = muscle[1:] == muscle[:-1]
            first, second = active[:-1][same], active[1:][same]
            seg_muscle = muscle[1:][same]
            incidence = np.zeros((self.n_muscles, seg_muscle.size))
            incidence[seg_muscle, np.arange(seg_muscle.size)] = 1.0
            one_body = self.body_index[first] == self.body_index[second]
            arm_incidence = incidence.copy()
            arm_incidence[:, one_body] = 0.0
            found = (first, second, incidence, arm_incidence)
            self._segments[key] = found
        return found


class Coupling:
    """A coupler's dependent coordinate as a function of the independent one,
    ``theta(q) = scale_factor * f(q)`` (``model.json``'s ``coupled`` record)."""

    def __init__(self, record: dict):
        from srs_drake.osim.functions import function_from_dict

        self.independent = record["independent_coordinate"]
        self.function = function_from_dict(record["function"])
        self.scale = float(record.get("scale_factor", 1.0))

    def value(self, q: float) -> float:
        return self.scale * float(self.function.scalar(q)[0])

    def jet(self, q: float) -> tuple[float, float, float]:
        """``theta``, ``theta'`` and ``theta''`` at ``q``."""
        value, slope = self.function.scalar(q)
        return (self.scale * value, self.scale * slope,
                self.scale * self.function.curvature(q))


class CoupledFunction:
    """A moving point's location function of a coupled coordinate, composed with the
    coupling: ``x(q) = fn(clamp(theta(q)))`` with the clamp on the dependent coordinate's
    range (OpenSim clamps each coordinate of a moving point to its range), so
    ``x' = fn'(theta) theta'`` and ``x'' = fn''(theta) theta'^2 + fn'(theta) theta''``
    inside the range, 0 outside."""

    def __init__(self, fn, coupling: Coupling, dependent_range):
        self.fn, self.coupling = fn, coupling
        self.lo, self.hi = dependent_range

    def scalar(self, q: float) -> tuple[float, float]:
        theta, dtheta, _ = self.coupling.jet(q)
        inside = self.lo <= theta <= self.hi
        value, slope = self.fn.scalar(min(max(theta, self.lo), self.hi))
        return value, (slope * dtheta if inside else 0.0)

    def curvature(self, q: float) -> float:
        theta, dtheta, d2theta = self.coupling.jet(q)
        if not self.lo <= theta <= self.hi:
            return 0.0
        _, slope = self.fn.scalar(theta)
        return self.fn.curvature(theta) * dtheta * dtheta + slope * d2theta


def _moving_location(fn, q, lo, hi, is_float):
    """Location component and its slope, at the coordinate clamped to [lo, hi]; for
    AutoDiffXd both carry their derivatives (the slope's through the curvature)."""
    qv = float(q) if is_float else q.value()
    inside = lo <= qv <= hi
    clamped = min(max(qv, lo), hi)
    value, slope = fn.scalar(clamped)
    if not inside:
        slope = 0.0
    if is_float:
        return value, slope
    curvature = fn.curvature(clamped) if inside else 0.0
    return (AutoDiffXd(value, slope * q.derivatives()),
            AutoDiffXd(slope, curvature * q.derivatives()))


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("MusclePaths_", scope=sys.modules[__name__])
def MusclePaths_(T):
    is_float = T is float

    class Impl(LeafSystem_[T]):
        """Muscle path geometry of a musculoskeletal plant (module doc)."""

        def _construct(self, plant, description: ModelDescription, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._plant_float = plant
            self._description = description
            self._plant = plant if is_float else plant.ToScalarType[T]()
            self._layout = layout = _PathLayout(plant, description)
            self._frames = [self._plant.world_frame() if body is None
                            else self._plant.get_body(body.index()).body_frame()
                            for body, _, _ in layout.bodies]
            self._world = self._plant.world_frame()
            n = layout.n_muscles
            self._state = self.DeclareVectorInputPort("plant_state", layout.nq + layout.nv)
            # The plant is evaluated on a scratch Context kept in a cache entry (one per
            # Context of this system), so the system itself holds no mutable state.
            self._scratch = declare_scratch_context(self, self._plant)
            self._cache = self.DeclareCacheEntry(
                "muscle path geometry",
                ValueProducer(allocate=lambda: AbstractValue.Make(object()),
                              calc=self._calc_geometry),
                {self._state.ticket()},
            )
            ticket = {self._cache.ticket()}
            self.DeclareVectorOutputPort("mtu_length", n, self._calc_length,
                                         prerequisites_of_calc=ticket)
            self.DeclareVectorOutputPort("mtu_velocity", n, self._calc_velocity,
                                         prerequisites_of_calc=ticket)
            self.DeclareVectorOutputPort("moment_arms", n * layout.nv, self._calc_moment_arms,
                                         prerequisites_of_calc=ticket)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._plant_float, other._description, converter=converter)

        def muscle_names(self) -> tuple[str, ...]:
            return self._description.muscle_names

        def num_muscles(self) -> int:
            return self._layout.n_muscles

        def _calc_geometry(self, context, abstract_value):
            layout = self._layout
            x = self._state.Eval(context)
            q, v = x[:layout.nq], x[layout.nq:]
            q_values = q if is_float else float_values(q)
            if not np.all(np.isfinite(q_values)):
                bad = int(np.flatnonzero(~np.isfinite(q_values))[0])
                raise SrsDrakeError(f"MusclePaths: plant_state position {bad} is not finite")
            plant = self._plant
            ctx = scratch_context(self._scratch, context)
            plant.SetPositions(ctx, q)
            dtype = float if is_float else object
            locations = layout.locations.astype(dtype)
            slopes = {}
            for i, axis, fn, qi, vi, fixed, lo, hi in layout.moving:
                coord = fixed if qi is None else q[qi]
                value, slope = _moving_location(fn, coord, lo, hi, is_float or qi is None)
                locations[i, axis] = value
                if vi is not None and float_values(np.array([slope]))[0] != 0.0:
                    slopes.setdefault(i, []).append((axis, vi, slope))
            P = np.empty((layout.n_points, 3), dtype=dtype)
            J = np.empty((layout.n_points, 3, layout.nv), dtype=dtype)
            for (body, idx, moving), frame in zip(layout.bodies, self._frames):
                p_B = locations[idx].T
                P[idx] = plant.CalcPointsPositions(ctx, frame, p_B, self._world).T
                J[idx] = plant.CalcJacobianTranslationalVelocity(
                    ctx, JacobianWrtVariable.kV, frame, p_B, self._world, self._world
                ).reshape(len(idx), 3, layout.nv)
                if moving and slopes:
                    R_WB = plant.EvalBodyPoseInWorld(ctx, plant.get_body(
                        body.index())).rotation().matrix()
                    for i in moving:
                        for axis, vi, slope in slopes.get(i, ()):
                            J[i, :, vi] = J[i, :, vi] + R_WB[:, axis] * slope
            for corr, parent, qi, vi, idx in layout.corrections:
                self._apply_correction(ctx, corr, parent, q[qi], vi, idx, P, J)
            mask = layout.active_mask(q_values)
            first, second, incidence, arm_incidence = layout.segments(mask)
            d = P[second] - P[first]
            seg_len = np.sqrt((d * d).sum(axis=1))
            u = d / seg_len[:, None]
            dseg = (u[:, :, None] * (J[second] - J[first])).sum(axis=1)  # (segments, nv)
            length = incidence @ seg_len
            speed_gradient = incidence @ dseg
            dL_dv = arm_incidence @ dseg
            wrapped = wrapped_geometry(layout.wraps, P, J, mask)
            for m, wrapped_length, arm_gradient, wrapped_speed, _ in wrapped:
                length[m] = wrapped_length
                dL_dv[m] = arm_gradient
                speed_gradient[m] = wrapped_speed
            velocity = speed_gradient @ v
            abstract_value.set_value((length, velocity, -dL_dv))

        def _apply_correction(self, ctx, corr, parent, q, vi, idx, P, J):
            """Move points beyond an approximated joint to OpenSim's geometry
            (``corrections.apply_correction``)."""
            apply_correction(self._plant, ctx, corr, parent, q, vi, idx, P, J, is_float)

        def _calc_length(self, context, output):
            output.SetFromVector(self._cache.Eval(context)[0])

        def _calc_velocity(self, context, output):
            output.SetFromVector(self._cache.Eval(context)[1])

        def _calc_moment_arms(self, context, output):
            output.SetFromVector(self._cache.Eval(context)[2].reshape(-1))

        def moment_arm_matrix(self, context) -> np.ndarray:
            """Moment arms as an (N, nv) array."""
            return self._cache.Eval(context)[2]

    return Impl


MusclePaths = instantiate(MusclePaths_)
