"""Turn an ``OsimModel`` into a Drake model: links, joints and muscle paths.

Each OpenSim joint becomes a chain of Drake primitives (revolute, prismatic,
weld) between its parent and child bodies, with massless intermediate links
between degrees of freedom. The chain of a ``CustomJoint`` is
``X_FM(q) = Trans(t(q)) R1 R2 R3`` (``kinematics`` module): prismatic joints
along the translation axes (in F) first, then revolute joints in the order of
the rotations (body-fixed), with constant rotations and translations folded
into the frames. Drake joint names are OpenSim coordinate names, with
OpenSim's axes and signs, so a coordinate's value is the Drake joint's.
An axis whose function is ``q + b`` or ``-q + b`` (the mirrored left side of
Rajagopal's models) is exactly a fixed ``Rot(a, b)`` (translation ``b a``) and a
Drake joint about (along) ``+-a``; a rotation that is any other function of a free
coordinate makes the joint a best-fit hinge (below).
OpenSim's ``SliderJoint``, ``PlanarJoint``, ``UniversalJoint`` and ``FreeJoint``
arrive as the CustomJoints they equal (``reader.FIXED_AXIS_JOINTS``), so they
become the same chains: a SliderJoint one Drake prismatic joint along F's x, a
PlanarJoint prismatic x, y then revolute z, a UniversalJoint revolute x then y',
a FreeJoint prismatic x, y, z then revolute x, y', z'' (the plant's positions
are OpenSim's coordinates, in OpenSim's order and sign).

Translations that are functions of a rotation coordinate (the knee of the
gait models: the tibia slides as it rotates) cannot be expressed by Drake's
joints. They become a **fixed-axis hinge** through the center of rotation
that best fits the exact motion over a fitting range: for ``X_FM(q)`` with
``p_FM(q) = t(q)`` and rotation ``Rot(a, q)``, the center ``c`` and the
zero-angle position ``p0`` minimize ``sum_k |t(q_k) - c - Rot(a, q_k)(p0 - c)|^2``
over ``q_k`` in the range (a linear least-squares problem). The fit's error
(the child origin's distance from its exact position) is stored with the
model. Muscle geometry does not inherit the error: ``MusclePaths`` moves the
path points beyond such a joint by the exact-minus-hinge translation
(``HingeFit.geometry_correction``), so MTU lengths and moment arms are
OpenSim's; only the skeleton's mass distribution sits up to the fit error
away from OpenSim's.

A CustomJoint whose rotations are non-linear functions (splines, polynomials) of its one
free coordinate (Rajagopal's ``walker_knee``) likewise becomes a fixed-axis hinge whose
angle is the coordinate: axis, zero-angle rotation, center and zero-angle position fitted
to the child's exact motion over the fit range (``_rigid_fit_chain``: the axis from the
rotation vectors' least-squares slope, the rotation by SVD projection, the center as
above); the fit range is ``hinge_fit_range`` within the coordinate's range, or its mirror
image ``(-hi, -lo)`` for a knee whose flexion is positive. ``RigidFit`` records the child
frame origin's distance and the rotation angle between the hinge and the exact joint over
the fit range and over the coordinate's whole range (model.json
``hinge_approximations``), and ``MusclePaths`` maps the points beyond it by the exact rigid
motion (``srs_drake.musculoskeletal.corrections``). A joint whose axes use several free
coordinates, one of them a non-linear rotation, is refused by name.

Only the kept part of the model (``keep_bodies``) must be modelable: a body with
a non-physical inertia or a joint type srs-drake does not support
(``OsimModel``'s ``problem``) is refused only when kept, naming the element and
the ``--keep-bodies`` way out.

Constraints (the ConstraintSet): a ``CoordinateCouplerConstraint`` whose dependent
coordinate is kept and free is honoured when it has one independent coordinate, kept and
not itself coupled, and the dependent coordinate alone moves its joint (Rajagopal's and
leg6dof9musc's patella). The dependent coordinate is then no plant coordinate: its joint
is a weld at the coupled value at the default pose (``CoupledWeld``; a documented
approximation of the welded body's inertial effect: model.json ``coupled_joints`` records
its mass and the largest displacement of its mass center over the independent
coordinate's range), and ``MusclePaths`` places the points beyond it exactly, as the
coupler function of the independent plant coordinate; its coordinates entry is marked
``"coupled"`` (constraint, independent coordinate, function, scale factor). With the
independent coordinate locked the weld is exact. Couplers of several independent
coordinates, of a coordinate on a removed joint, chained couplers, and conditional or
moving path points of a followed dependent coordinate are refused by name. A coupler whose
dependent coordinate is locked (in the file or by ``lock``) leaves it at its locked value,
with a warning; any other constraint joining a kept body is refused; those on removed
bodies and those not enforced have no effect and are recorded in
``DrakeModelSpec.constraints``. Muscles with a rigid
tendon (``RigidTendonMuscle``, ``ignore_tendon_compliance``) get a compliant
one, with a warning.

Locked coordinates become welds at their locked value (exact, including any
coupled translation). The tree can be re-rooted: a joint walked from child to
parent becomes the inverse chain (constant transforms inverted, joint axes
negated), which keeps each coordinate's OpenSim sign.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle.curves import DEFAULT_TENDON_STIFFNESS
from srs_drake.osim.functions import Constant, LinearFunction, function_from_dict
from srs_drake.osim.kinematics import (
    body_poses_in_ground,
    coordinate_values,
    inverse,
    rotation_about,
    transform,
)
from srs_drake.osim.model import Constraint, Joint, Muscle, OsimModel, PathPoint

DEFAULT_HINGE_FIT_RANGE = (math.radians(-60.0), math.radians(0.0))
# A spline-rotation hinge further than this from OpenSim's motion over its fit range is
# warned about (Rajagopal's walker_knee: 1.9 deg and 0.97 mm over 0-60 deg).
POOR_FIT_ROTATION = math.radians(5.0)
POOR_FIT_DISTANCE = 0.005
GROUND = "ground"
PLATFORM = "platform"
PLATFORM_JOINT = "platform_tx"


class ModelBuildError(SrsDrakeError):
    """The OpenSim model cannot be expressed with the options given."""


@dataclasses.dataclass(frozen=True)
class BuildOptions:
    """How to build a Drake model from an OpenSim model.

    root: ``"ground"`` keeps OpenSim's tree (its ground joint included);
    ``"weld:<body>"`` welds that body to the world at its default pose;
    ``"platform:<body>"`` welds it to a platform body that slides along
    OpenSim's ground x axis (joint ``platform_tx``), at its default pose.
    keep_bodies: bodies to keep (None: all); muscles with a path point on a
    removed body are dropped. lock: coordinates welded at the given value
    (added to those locked in the file). mass_scale: body -> factor on mass
    and inertia. force_scale: muscle -> factor on max isometric force
    (``"*"`` for all). hinge_fit_range: range of the rotation coordinate over
    which translation-coupled hinges are fitted (rad). allow_lock_out_of_range:
    accept a lock value outside the coordinate's range in the .osim file.
    """

    name: str
    root: str = "ground"
    keep_bodies: tuple[str, ...] | None = None
    muscles: tuple[str, ...] | None = None
    lock: Mapping[str, float] = dataclasses.field(default_factory=dict)
    mass_scale: Mapping[str, float] = dataclasses.field(default_factory=dict)
    force_scale: Mapping[str, float] = dataclasses.field(default_factory=dict)
    hinge_fit_range: tuple[float, float] = DEFAULT_HINGE_FIT_RANGE
    platform_mass: float = 10.0
    allow_lock_out_of_range: bool = False

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["lock"] = dict(self.lock)
        d["mass_scale"] = dict(self.mass_scale)
        d["force_scale"] = dict(self.force_scale)
        return d


@dataclasses.dataclass
class Element:
    """One step of a joint chain: a fixed transform or a degree of freedom."""

    kind: str  # "fixed", "revolute" or "prismatic"
    X: np.ndarray | None = None  # fixed
    axis: np.ndarray | None = None  # dof, in the frame before it
    coordinate: str | None = None

    def inverted(self) -> Element:
        if self.kind == "fixed":
            return Element("fixed", X=inverse(self.X))
        return Element(self.kind, axis=-self.axis, coordinate=self.coordinate)


@dataclasses.dataclass
class LinkSpec:
    name: str
    mass: float
    mass_center: np.ndarray  # in the link frame
    inertia: np.ndarray  # (6,) about the mass center, link frame
    X_model_link: np.ndarray  # pose at the zero configuration, in the model frame
    opensim_body: str | None


@dataclasses.dataclass
class JointSpec:
    name: str
    kind: str  # "revolute", "prismatic", "fixed"
    parent: str
    child: str
    X_child_joint: np.ndarray  # the joint frame J in the child link
    axis: np.ndarray | None  # in J
    coordinate: str | None
    opensim_joint: str | None


@dataclasses.dataclass
class HingeFit:
    """A fixed-axis hinge standing in for a translation-coupled joint.

    The exact motion in the joint's parent offset frame F is
    ``X_FM(q) = [R(q) | t(q)]`` with ``R(q) = Rot(axis, q) R_fixed``; the
    hinge is ``[R(q) | h(q)]`` with ``h(q) = c + Rot(axis, q)(p0 - c)``.
    The two differ by a translation only, which ``MusclePaths`` adds back to
    the path points beyond the joint (``geometry_correction``) so that muscle
    geometry is OpenSim's exactly.
    """

    joint: str
    coordinate: str
    center: np.ndarray  # c, in the OpenSim parent offset frame F
    p0: np.ndarray
    axis: np.ndarray  # in F
    R_fixed: np.ndarray
    translation_constant: np.ndarray  # part of t(q) independent of q, in F
    translation_axes: list  # [(axis in F, function)] of t(q)
    R_parent_offset: np.ndarray  # R_PF: F in the OpenSim parent body
    R_child_offset: np.ndarray  # R_CM: M in the OpenSim child body
    fit_range: tuple[float, float]
    max_error_in_fit_range: float  # m, child origin
    max_error_over_coordinate_range: float
    forward: bool = True  # plant parent is the OpenSim parent
    plant_parent: str = ""
    outboard_bodies: tuple[str, ...] = ()

    def geometry_correction(self) -> dict:
        """JSON-ready description for ``MusclePaths`` (see ``paths.HingeCorrection``)."""
        return {
            "joint": self.joint,
            "coordinate": self.coordinate,
            "direction": "forward" if self.forward else "reverse",
            "plant_parent": self.plant_parent,
            "outboard_bodies": list(self.outboard_bodies),
            "axis": self.axis.tolist(),
            "R_fixed": self.R_fixed.tolist(),
            "center": self.center.tolist(),
            "p0": self.p0.tolist(),
            "translation_constant": self.translation_constant.tolist(),
            "translation_axes": [{"axis": a.tolist(), "function": f.to_dict()}
                                 for a, f in self.translation_axes],
            "R_parent_offset": self.R_parent_offset.tolist(),
            "R_child_offset": self.R_child_offset.tolist(),
        }

    def record(self) -> dict:
        """The model.json ``hinge_approximations`` entry."""
        return {"joint": self.joint, "coordinate": self.coordinate, "center_in_parent_frame":
                self.center.tolist(), "fit_range_rad": list(self.fit_range),
                "max_child_origin_error_in_fit_range_m": self.max_error_in_fit_range,
                "max_child_origin_error_over_coordinate_range_m":
                self.max_error_over_coordinate_range}


@dataclasses.dataclass
class RigidFit:
    """A fixed-axis hinge standing in for a CustomJoint whose rotations are non-linear
    functions of its one coordinate (Rajagopal's ``walker_knee``; module doc).

    Exact: ``X_FM(q)`` from the joint's transform axes; plant: the hinge
    ``[Rot(axis, q) R0 | c + Rot(axis, q)(p0 - c)]``. They differ by a rigid motion,
    which ``MusclePaths`` applies to the path points beyond the joint
    (``corrections.RigidCorrection``), so muscle geometry is OpenSim's exactly.
    """

    joint: str
    coordinate: str
    center: np.ndarray  # c, in F
    p0: np.ndarray
    axis: np.ndarray  # in F
    R0: np.ndarray
    joint_axes: list  # [{"rotation", "axis", "function"}] of the exact X_FM(q)
    X_parent_offset: np.ndarray  # X_PF
    X_child_offset: np.ndarray  # X_CM
    fit_range: tuple[float, float]
    max_error_in_fit_range: float  # m, child joint frame origin
    max_error_over_coordinate_range: float
    max_rotation_error_in_fit_range: float  # rad, angle of R_exact^T R_hinge
    max_rotation_error_over_coordinate_range: float
    forward: bool = True
    plant_parent: str = ""
    outboard_bodies: tuple[str, ...] = ()

    def geometry_correction(self) -> dict:
        """JSON-ready description for ``MusclePaths`` (``corrections.RigidCorrection``)."""
        return {
            **_rigid_correction_header(self),
            "X_parent_offset": self.X_parent_offset.tolist(),
            "X_child_offset": self.X_child_offset.tolist(),
            "plant": {"kind": "hinge", "axis": self.axis.tolist(), "R0": self.R0.tolist(),
                      "center": self.center.tolist(), "p0": self.p0.tolist()},
        }

    def record(self) -> dict:
        """The model.json ``hinge_approximations`` entry."""
        return {
            "joint": self.joint, "coordinate": self.coordinate, "kind": "spline rotation",
            "axis_in_parent_frame": self.axis.tolist(),
            "center_in_parent_frame": self.center.tolist(),
            "fit_range_rad": list(self.fit_range),
            "max_child_origin_error_in_fit_range_m": self.max_error_in_fit_range,
            "max_child_origin_error_over_coordinate_range_m":
                self.max_error_over_coordinate_range,
            "max_rotation_error_in_fit_range_rad": self.max_rotation_error_in_fit_range,
            "max_rotation_error_over_coordinate_range_rad":
                self.max_rotation_error_over_coordinate_range,
        }


@dataclasses.dataclass
class CoupledWeld:
    """The joint of a coupler's free dependent coordinate (Rajagopal's patella; module doc):
    welded in the plant at ``X_FM(theta0)``, exact in the muscle geometry, where
    ``theta = scale_factor * f(q)`` of the independent plant coordinate q."""

    joint: str
    constraint: str
    dependent: str
    coordinate: str  # the independent (plant) coordinate
    function: object  # OsimFunction
    scale_factor: float
    weld_value: float  # theta0, the dependent coordinate in the plant
    joint_axes: list
    X_parent_offset: np.ndarray
    X_child_offset: np.ndarray
    X_FM: np.ndarray  # the weld, X_FM(theta0)
    body: str  # the OpenSim child body
    forward: bool = True
    plant_parent: str = ""
    outboard_bodies: tuple[str, ...] = ()
    body_mass: float = 0.0
    max_mass_center_displacement: float = 0.0  # m, over the independent coordinate's range

    def geometry_correction(self) -> dict:
        """JSON-ready description for ``MusclePaths`` (``corrections.RigidCorrection``)."""
        return {
            **_rigid_correction_header(self),
            "coupler": {"constraint": self.constraint, "dependent": self.dependent,
                        "function": self.function.to_dict(),
                        "scale_factor": self.scale_factor},
            "X_parent_offset": self.X_parent_offset.tolist(),
            "X_child_offset": self.X_child_offset.tolist(),
            "plant": {"kind": "weld", "X_FM": self.X_FM.tolist()},
        }

    def record(self) -> dict:
        """The model.json ``coupled_joints`` entry."""
        return {
            "joint": self.joint, "constraint": self.constraint,
            "dependent_coordinate": self.dependent, "independent_coordinate": self.coordinate,
            "welded_body": self.body, "welded_at_dependent_value": self.weld_value,
            "body_mass_kg": self.body_mass,
            "max_mass_center_displacement_m": self.max_mass_center_displacement,
            "note": "welded in the plant at the coupled value at the default pose (its "
                    "inertial effect approximated); exact in the muscle geometry",
        }


def _rigid_correction_header(fit) -> dict:
    """The fields every rigid correction's spec starts with (``RigidFit``, ``CoupledWeld``)."""
    return {
        "kind": "rigid",
        "joint": fit.joint,
        "coordinate": fit.coordinate,
        "direction": "forward" if fit.forward else "reverse",
        "plant_parent": fit.plant_parent,
        "outboard_bodies": list(fit.outboard_bodies),
        "joint_axes": fit.joint_axes,
    }


@dataclasses.dataclass
class DrakeModelSpec:
    name: str
    links: list[LinkSpec]
    joints: list[JointSpec]
    coordinates: list[dict]
    muscles: list[dict]
    dropped_muscles: list[str]
    hinge_fits: list[HingeFit]
    gravity: np.ndarray  # in the OpenSim ground frame
    options: BuildOptions
    source: str
    constraints: list[dict] = dataclasses.field(default_factory=list)  # _constraint_records
    wrap_objects: list[dict] = dataclasses.field(default_factory=list)  # used by kept muscles
    coupled_welds: list[CoupledWeld] = dataclasses.field(default_factory=list)


# -- joint chains ----------------------------------------------------------


def _rotation_elements(joint: Joint, q_fixed: Mapping[str, float]):
    """Rotations of a CustomJoint as elements; locked coordinates become fixed."""
    out = []
    for axis in (a for a in joint.axes if a.is_rotation):
        fn = axis.function
        if not axis.coordinates or isinstance(fn, Constant):
            value = float(fn.value(0.0)) if not axis.coordinates else float(
                fn.value(q_fixed.get(axis.coordinates[0], 0.0)))
            if value != 0.0:
                out.append(Element("fixed", X=transform(rotation_about(axis.axis, value))))
            continue
        (coord,) = axis.coordinates if len(axis.coordinates) == 1 else (None,)
        if coord is None:
            raise ModelBuildError(f"joint {joint.name}: {axis.name} couples coordinates "
                                  f"{axis.coordinates}")
        if coord in q_fixed:
            out.append(Element("fixed", X=transform(rotation_about(
                axis.axis, float(fn.value(q_fixed[coord]))))))
            continue
        if not _unit_slope(fn):
            raise ModelBuildError(f"joint {joint.name}: {axis.name} is a {fn.kind} of "
                                  f"{coord}; only a slope of 1 or -1 (q + b, -q + b) can be a "
                                  f"Drake revolute joint: lock {coord} (--lock) or leave "
                                  f"{joint.child.body} out with --keep-bodies")
        if fn.intercept != 0.0:
            out.append(Element("fixed", X=transform(rotation_about(axis.axis, fn.intercept))))
        out.append(Element("revolute", axis=fn.slope * axis.axis, coordinate=coord))
    return out


def _unit_slope(fn) -> bool:
    """``f(q) = q + b`` or ``-q + b`` (the mirrored side's axes of OpenSim's models): exactly
    ``Rot(a, b) Rot(+-a, q)`` (or ``b a + q (+-a)``), a Drake joint whose position is q."""
    return isinstance(fn, LinearFunction) and fn.slope in (1.0, -1.0)


def _fit_hinge(t_of_q, axis: np.ndarray, q: np.ndarray):
    """Least-squares center c and zero-angle position p0 (module doc)."""
    rows, rhs = [], []
    for qk in q:
        R = rotation_about(axis, qk)
        rows.append(np.hstack([np.eye(3) - R, R]))
        rhs.append(t_of_q(qk))
    A = np.vstack(rows)
    b = np.concatenate(rhs)
    # The center is free along the axis; pin that component to zero.
    A = np.vstack([A, np.hstack([axis, np.zeros(3)])])
    b = np.append(b, 0.0)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c, p0 = sol[:3], sol[3:]

    def error(qs):
        return max(np.linalg.norm(t_of_q(qk) - (c + rotation_about(axis, qk) @ (p0 - c)))
                   for qk in qs)

    return c, p0, error


def _axis_function(joint_name: str, axis, q_fixed: Mapping[str, float]):
    """A transform axis' function of the joint's free coordinate (None if none): a locked
    coordinate's or a constant axis' value becomes a ``Constant``."""
    fn = axis.function
    if not axis.coordinates or isinstance(fn, Constant):
        value = float(fn.value(0.0)) if not axis.coordinates else float(
            fn.value(q_fixed.get(axis.coordinates[0], 0.0)))
        return None, Constant(value)
    if len(axis.coordinates) != 1:
        raise ModelBuildError(f"joint {joint_name}: {axis.name} couples coordinates "
                              f"{axis.coordinates}")
    (coord,) = axis.coordinates
    if coord in q_fixed:
        return None, Constant(float(fn.value(q_fixed[coord])))
    return coord, fn


def exact_joint_axes(joint: Joint, q_fixed: Mapping[str, float]) -> tuple[list[dict], set[str]]:
    """The joint's ``X_FM`` as ``[{"rotation", "axis", "function"}]`` in OpenSim's order
    (``corrections.RigidCorrection``), and the free coordinates its functions use."""
    if joint.kind == "PinJoint":
        (coord,) = joint.coordinates
        fn = Constant(float(q_fixed[coord])) if coord in q_fixed else LinearFunction(1.0, 0.0)
        return [{"rotation": True, "axis": [0.0, 0.0, 1.0], "function": fn.to_dict()}], (
            set() if coord in q_fixed else {coord})
    if joint.kind == "WeldJoint":
        return [], set()
    out, free = [], set()
    for axis in joint.axes:
        coord, fn = _axis_function(joint.name, axis, q_fixed)
        if coord is not None:
            free.add(coord)
        out.append({"rotation": bool(axis.is_rotation), "axis": axis.axis.tolist(),
                    "function": fn.to_dict()})
    return out, free


def _axes_transform(axes: list[dict], theta: float) -> np.ndarray:
    """``X_FM(theta) = [R1 R2 R3 | sum_i f_i a_i]`` of ``exact_joint_axes`` (kinematics)."""
    R, t = np.eye(3), np.zeros(3)
    for a in axes:
        value = float(function_from_dict(a["function"]).value(theta))
        if a["rotation"]:
            R = R @ rotation_about(a["axis"], value)
        else:
            t = t + value * np.asarray(a["axis"], dtype=float)
    return transform(R, t)


def _rotation_angle(R: np.ndarray) -> float:
    """Angle of a rotation matrix."""
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(math.atan2(0.5 * np.linalg.norm(v), 0.5 * (np.trace(R) - 1.0)))


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    n = np.linalg.norm(v)
    return np.zeros(3) if n == 0.0 else v / n * _rotation_angle(R)


def _within_range(fit_range: tuple[float, float], coordinate_range) -> tuple[float, float]:
    """The hinge fit range inside the coordinate's range: ``fit_range`` clipped to it; if
    that leaves less than a tenth of it, the mirrored range ``(-hi, -lo)`` clipped (a knee
    whose flexion is positive, as Rajagopal's, for the gait models' default); else the
    whole coordinate range."""
    lo, hi = (float(v) for v in coordinate_range)
    width = fit_range[1] - fit_range[0]
    for a, b in (fit_range, (-fit_range[1], -fit_range[0])):
        a, b = max(a, lo), min(b, hi)
        if b - a >= 0.1 * width:
            return (float(a) + 0.0, float(b) + 0.0)  # + 0.0: no -0.0 in model.json
    return (lo, hi)


def _has_spline_rotation(joint: Joint, q_fixed: Mapping[str, float]) -> bool:
    """A rotation of a free coordinate that no Drake revolute joint is (``_unit_slope``)."""
    for axis in joint.axes:
        if not axis.is_rotation or len(axis.coordinates) != 1:
            continue
        fn = axis.function
        if (axis.coordinates[0] not in q_fixed and not isinstance(fn, Constant)
                and not _unit_slope(fn)):
            return True
    return False


def _rigid_fit_chain(model: OsimModel, joint: Joint, q_fixed: Mapping[str, float],
                     fit_range: tuple[float, float], start: Element, end: Element):
    """The fixed-axis hinge of a spline-rotation CustomJoint (``RigidFit``).

    Over 61 angles ``q_k`` of the fit range, with ``X_FM(q_k) = [R_k | t_k]`` exact: the
    axis ``a`` is the direction of the least-squares slope of the rotation vectors
    ``w_k = log(R_k R_m^T)`` against ``q_k - q_m`` (m the middle sample), so that the
    hinge angle is the coordinate itself; ``R0`` is the rotation nearest (SVD
    projection) to ``sum_k Rot(a, q_k)^T R_k``; center ``c`` and ``p0`` fit the child
    frame origin ``t_k`` by ``_fit_hinge``. Errors: the child frame origin's distance
    ``|t - c - Rot(a, q)(p0 - c)|`` and the angle of ``R^T Rot(a, q) R0``, over the fit
    range and over the coordinate's whole range.
    """
    axes, free = exact_joint_axes(joint, q_fixed)
    if len(free) != 1:
        raise ModelBuildError(
            f"joint {joint.name}: a rotation that is a non-linear function of its coordinate "
            "becomes a fixed-axis hinge (exact in the muscle geometry) only when every axis "
            f"of the joint is a function of that one coordinate; here: {sorted(free)}: lock "
            f"all but one (--lock) or leave {joint.child.body} out with --keep-bodies")
    (coord,) = free
    coordinate = model.coordinates[coord]
    fr = _within_range(fit_range, coordinate.range)
    qs = np.linspace(fr[0], fr[1], 61)
    X = [_axes_transform(axes, qk) for qk in qs]
    m = len(qs) // 2
    dq = qs - qs[m]
    w = np.array([_rotation_vector(Xk[:3, :3] @ X[m][:3, :3].T) for Xk in X])
    a_raw = (w * dq[:, None]).sum(axis=0) / float(dq @ dq)
    if np.linalg.norm(a_raw) < 1e-9:
        raise ModelBuildError(f"joint {joint.name}: its rotation does not change with {coord} "
                              f"over {fr}; no hinge fits it")
    axis = a_raw / np.linalg.norm(a_raw)
    M = sum(rotation_about(axis, qk).T @ Xk[:3, :3] for qk, Xk in zip(qs, X))
    U, _, Vt = np.linalg.svd(M)
    R0 = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    c, p0, origin_error = _fit_hinge(lambda qv: _axes_transform(axes, qv)[:3, 3], axis, qs)

    def rotation_error(values):
        return max(_rotation_angle(_axes_transform(axes, qk)[:3, :3].T
                                   @ rotation_about(axis, qk) @ R0) for qk in values)

    whole = np.linspace(*coordinate.range, 121)
    fit = RigidFit(
        joint=joint.name, coordinate=coord, center=c, p0=p0, axis=axis, R0=R0,
        joint_axes=axes, X_parent_offset=joint.parent.transform(),
        X_child_offset=joint.child.transform(), fit_range=fr,
        max_error_in_fit_range=float(origin_error(qs)),
        max_error_over_coordinate_range=float(origin_error(whole)),
        max_rotation_error_in_fit_range=float(rotation_error(qs)),
        max_rotation_error_over_coordinate_range=float(rotation_error(whole)),
    )
    if (fit.max_rotation_error_in_fit_range > POOR_FIT_ROTATION
            or fit.max_error_in_fit_range > POOR_FIT_DISTANCE):
        warnings.warn(
            f"{Path(model.source).name}: joint {joint.name}: the plant's best-fit fixed-axis "
            f"hinge is up to {math.degrees(fit.max_rotation_error_in_fit_range):.3g} deg and "
            f"{fit.max_error_in_fit_range * 1e3:.3g} mm from OpenSim's motion over the fit "
            f"range [{math.degrees(fr[0]):.4g}, {math.degrees(fr[1]):.4g}] deg of {coord} "
            "(muscle geometry exact; the skeleton's inertia is approximated)", stacklevel=4)
    chain = [
        start,
        Element("fixed", X=transform(p=c)),
        Element("revolute", axis=axis, coordinate=coord),
        Element("fixed", X=transform(R0, p0 - c)),
        end,
    ]
    return chain, fit


def joint_chain(model: OsimModel, joint: Joint, q_fixed: Mapping[str, float],
                fit_range: tuple[float, float]) -> tuple[list[Element], HingeFit | None]:
    """Elements from the joint's parent body frame to its child body frame."""
    start = Element("fixed", X=joint.parent.transform())
    end = Element("fixed", X=inverse(joint.child.transform()))
    if joint.kind == "WeldJoint":
        return [start, end], None
    if joint.kind == "PinJoint":
        (coord,) = joint.coordinates
        if coord in q_fixed:
            mid = Element("fixed", X=transform(rotation_about([0, 0, 1], q_fixed[coord])))
        else:
            mid = Element("revolute", axis=np.array([0.0, 0.0, 1.0]), coordinate=coord)
        return [start, mid, end], None

    if _has_spline_rotation(joint, q_fixed):
        return _rigid_fit_chain(model, joint, q_fixed, fit_range, start, end)
    translations = [a for a in joint.axes if not a.is_rotation]
    rotations = _rotation_elements(joint, q_fixed)
    rotation_coords = {e.coordinate for e in rotations if e.kind == "revolute"}
    elements: list[Element] = []
    coupled = []
    fixed_t = np.zeros(3)
    for axis in translations:
        fn = axis.function
        if not axis.coordinates or isinstance(fn, Constant):
            fixed_t += float(fn.value(0.0)) * axis.axis
            continue
        if len(axis.coordinates) != 1:
            raise ModelBuildError(f"joint {joint.name}: {axis.name} couples coordinates "
                                  f"{axis.coordinates}")
        (coord,) = axis.coordinates
        if coord in q_fixed:
            fixed_t += float(fn.value(q_fixed[coord])) * axis.axis
        elif coord in rotation_coords:
            coupled.append(axis)
        elif _unit_slope(fn):
            fixed_t += fn.intercept * axis.axis
            elements.append(Element("prismatic", axis=fn.slope * axis.axis, coordinate=coord))
        else:
            raise ModelBuildError(f"joint {joint.name}: {axis.name} is a {fn.kind} of "
                                  f"{coord}; not expressible as a Drake joint")
    if not coupled:
        chain = [start, Element("fixed", X=transform(p=fixed_t))] + elements + rotations + [end]
        return chain, None

    # Translation coupled to a rotation: the fixed-axis hinge approximation.
    dofs = [e for e in rotations if e.kind == "revolute"]
    if elements or len(dofs) != 1 or len({a.coordinates[0] for a in coupled}) != 1:
        raise ModelBuildError(f"joint {joint.name}: translations coupled to rotations are "
                              "supported only for a single-rotation joint (a hinge)")
    hinge = dofs[0]
    k = rotations.index(hinge)
    before = np.eye(4)
    for e in rotations[:k]:
        before = before @ e.X
    after = np.eye(4)
    for e in rotations[k + 1:]:
        after = after @ e.X
    axis_f = before[:3, :3] @ hinge.axis  # hinge axis in F

    def t_of_q(qv):
        return fixed_t + sum(float(a.function.value(qv)) * a.axis for a in coupled)

    along = [float(axis_f @ t_of_q(qv)) for qv in np.linspace(*fit_range, 21)]
    if max(along) - min(along) > 1e-9:
        raise ModelBuildError(f"joint {joint.name}: translation along the hinge axis varies "
                              "with the angle; no fixed-axis hinge fits it")
    qs = np.linspace(fit_range[0], fit_range[1], 61)
    c, p0, error = _fit_hinge(t_of_q, axis_f, qs)
    coordinate = model.coordinates[hinge.coordinate]
    fit = HingeFit(
        joint=joint.name,
        coordinate=hinge.coordinate,
        center=c,
        p0=p0,
        axis=axis_f,
        R_fixed=before[:3, :3] @ after[:3, :3],
        translation_constant=fixed_t.copy(),
        translation_axes=[(a.axis.copy(), a.function) for a in coupled],
        R_parent_offset=joint.parent.rotation(),
        R_child_offset=joint.child.rotation(),
        fit_range=tuple(float(v) for v in fit_range),
        max_error_in_fit_range=float(error(qs)),
        max_error_over_coordinate_range=float(error(np.linspace(*coordinate.range, 121))),
    )
    chain = [
        start,
        Element("fixed", X=transform(p=c)),
        Element("revolute", axis=axis_f, coordinate=hinge.coordinate),
        Element("fixed", X=transform(p=p0 - c) @ before @ after),
        end,
    ]
    return chain, fit


# -- tree ------------------------------------------------------------------


def _default_pose(model: OsimModel, body: str) -> np.ndarray:
    poses = body_poses_in_ground(model, coordinate_values(model))
    if body not in poses:
        blocked = [j.name for j in model.joints if j.problem is not None]
        raise ModelBuildError(f"body {body!r} is not connected to ground" + (
            f" through joints srs-drake can model (not: {', '.join(blocked)})"
            if blocked else ""))
    return poses[body]


def build_spec(model: OsimModel, options: BuildOptions) -> DrakeModelSpec:
    """The Drake model of ``model`` under ``options`` (module doc)."""
    keep = set(options.keep_bodies) if options.keep_bodies is not None else set(model.bodies)
    unknown = keep - set(model.bodies)
    if unknown:
        raise ModelBuildError(f"unknown body/bodies {sorted(unknown)}; bodies in {model.name}: "
                              f"{', '.join(model.bodies)}")
    for name, value in options.lock.items():
        if name not in model.coordinates:
            raise ModelBuildError(f"--lock {name}: unknown coordinate; coordinates in "
                                  f"{model.name}: {', '.join(model.coordinates)}")
        lo, hi = model.coordinates[name].range
        if not math.isfinite(value):
            raise ModelBuildError(f"--lock {name}={value!r}: the value must be finite")
        if not (lo <= value <= hi or options.allow_lock_out_of_range):
            raise ModelBuildError(
                f"--lock {name}={value!r}: outside the coordinate's range [{lo:.6g}, {hi:.6g}] "
                f"(radians for angles, which --lock takes in degrees: "
                f"[{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg); pass "
                "--allow-out-of-range to lock it there anyway")
    for name, value in options.mass_scale.items():
        if name not in model.bodies:
            raise ModelBuildError(f"--mass-scale {name}: unknown body; bodies in {model.name}: "
                                  f"{', '.join(model.bodies)}")
        if not (math.isfinite(value) and value > 0):
            raise ModelBuildError(f"--mass-scale {name}={value!r}: must be a positive number")
    muscle_names = {m.name for m in model.muscles}
    for name, value in options.force_scale.items():
        if name != "*" and name not in muscle_names:
            raise ModelBuildError(f"--force-scale {name}: unknown muscle; muscles in "
                                  f"{model.name}: {', '.join(sorted(muscle_names))}")
        if not (math.isfinite(value) and value > 0):
            raise ModelBuildError(f"--force-scale {name}={value!r}: must be a positive number")
    q_fixed = {c.name: c.default_value for c in model.coordinates.values() if c.locked}
    q_fixed.update({k: float(v) for k, v in options.lock.items()})

    kind, _, root_body = options.root.partition(":")
    if kind not in ("ground", "weld", "platform") or (kind != "ground" and root_body not in keep):
        raise ModelBuildError(f"root {options.root!r}: use 'ground', 'weld:<body>' or "
                              "'platform:<body>' with a kept body")

    # Edges between kept bodies (and ground, for a ground root).
    nodes = set(keep) | ({GROUND} if kind == "ground" else set())
    edges = [j for j in model.joints if j.parent.body in nodes and j.child.body in nodes]
    base = GROUND if kind == "ground" else root_body
    # Only the kept part must be modelable: a body or joint left out never blocks an import.
    # The body welded to the world has no effect on the motion: a non-physical inertia of
    # its own (which OpenSim loads) is replaced, with a warning, when its link is made.
    problems = [(model.bodies[b].problem, b) for b in model.bodies
                if b in keep and model.bodies[b].problem is not None
                and not (kind == "weld" and b == root_body)]
    problems += [(j.problem, j.child.body) for j in edges if j.problem is not None]
    if problems:
        source = f"{Path(model.source).name}: "
        out = sorted({b for _, b in problems})
        raise ModelBuildError(source + "; ".join(p.removeprefix(source) for p, _ in problems)
                              + f"; to import the rest, leave {', '.join(out)} out with "
                              "--keep-bodies")
    if kind == "platform" and PLATFORM in model.bodies:
        raise ModelBuildError(f"root {options.root!r}: the model has a body named {PLATFORM!r}, "
                              "the name of the platform link srs-drake adds; rename the body "
                              "in the .osim file or use --root ground or weld:<body>")
    constraint_records, coupled = _constraint_records(
        model, edges, keep, q_fixed,
        fixed_bodies=frozenset({root_body}) if kind == "weld" else frozenset())
    # A coupler's dependent coordinate is no plant coordinate: its joint is welded at its
    # coupled value at the default pose (exact if the independent coordinate is locked).
    q_chain = dict(q_fixed) | {dep: value for dep, (_, value, _) in coupled.items()}
    coupled_joints = {model.coordinates[dep].joint: dep for dep, (_, _, exact) in coupled.items()
                      if not exact}
    welds: list[CoupledWeld] = []
    q_exact = dict(q_fixed) | {dep: value for dep, (_, value, exact) in coupled.items() if exact}

    links: dict[str, LinkSpec] = {}
    joints: list[JointSpec] = []
    fits: list[HingeFit] = []
    X_model = {}  # zero-configuration link poses in the model (= OpenSim ground) frame

    def add_body_link(name: str):
        b = model.bodies[name]
        s = float(options.mass_scale.get(name, 1.0))
        inertia = b.inertia * s
        if b.problem is not None:  # the world-welded root only (checked above)
            moments = np.abs(np.linalg.eigvalsh(_inertia_matrix(inertia)))
            inertia = np.r_[np.full(3, moments.mean()), np.zeros(3)]
            warnings.warn(f"{Path(model.source).name}: body {name!r} has a non-physical "
                          f"inertia ({' '.join(f'{v:g}' for v in b.inertia)}); it is welded "
                          "to the world, where its mass properties have no effect, and is "
                          f"written with the isotropic inertia {inertia[0]:.3g} kg m^2",
                          stacklevel=3)
        links[name] = LinkSpec(name, b.mass * s, b.mass_center.copy(), inertia, None, name)

    if kind == "ground":
        X_model[GROUND] = np.eye(4)
    elif kind == "weld":
        add_body_link(root_body)
        X_model[root_body] = _default_pose(model, root_body)
        joints.append(JointSpec(f"{root_body}_weld", "fixed", "world", root_body, np.eye(4),
                                None, None, None))
    else:
        links[PLATFORM] = LinkSpec(PLATFORM, options.platform_mass, np.zeros(3),
                                   np.array([0.1, 0.1, 0.1, 0, 0, 0]) * options.platform_mass,
                                   np.eye(4), None)
        X_model[PLATFORM] = np.eye(4)
        joints.append(JointSpec(PLATFORM_JOINT, "prismatic", "world", PLATFORM, np.eye(4),
                                np.array([1.0, 0.0, 0.0]), PLATFORM_JOINT, None))
        add_body_link(root_body)
        X_model[root_body] = _default_pose(model, root_body)
        joints.append(JointSpec(f"{root_body}_on_platform", "fixed", PLATFORM, root_body,
                                inverse(X_model[root_body]), None, None, None))

    # Walk the tree from the base; reverse joints walked child-to-parent.
    visited = {base}
    frontier = [base]
    while frontier:
        current = frontier.pop(0)
        for joint in edges:
            if joint.parent.body == current and joint.child.body not in visited:
                other, forward = joint.child.body, True
            elif joint.child.body == current and joint.parent.body not in visited:
                other, forward = joint.parent.body, False
            else:
                continue
            chain, fit = joint_chain(model, joint, q_chain, options.hinge_fit_range)
            if joint.name in coupled_joints:
                dep = coupled_joints[joint.name]
                fit = _coupled_weld(model, joint, dep, coupled[dep], q_fixed)
                welds.append(fit)
            if fit is not None:
                fit.forward = forward
                fit.plant_parent = current
                fit.outboard_bodies = (other,)  # extended to the subtree below
                if not isinstance(fit, CoupledWeld):
                    fits.append(fit)
            if not forward:
                chain = [e.inverted() for e in reversed(chain)]
            add_body_link(other)
            _emit_chain(joint, chain, current, other, links, joints, X_model)
            visited.add(other)
            frontier.append(other)
    missing = keep - visited
    if missing:
        raise ModelBuildError(f"bodies {sorted(missing)} are not connected to the root "
                              f"{base!r} through kept joints")
    for name, link in links.items():
        link.X_model_link = X_model[name]
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j.child)
    for fit in fits + welds:
        subtree, stack = [], [fit.outboard_bodies[0]]
        while stack:
            b = stack.pop()
            subtree.append(b)
            stack.extend(children.get(b, []))
        fit.outboard_bodies = tuple(sorted(subtree))

    coordinates = []
    dof_coords = {j.coordinate for j in joints if j.coordinate}
    for c in model.coordinates.values():
        if c.joint not in {j.name for j in edges}:
            continue
        coordinates.append({
            "name": c.name,
            "opensim_joint": c.joint,
            "motion_type": c.motion_type,
            "default_value": c.default_value,
            "range": list(c.range),
            "locked": c.name not in dof_coords,
            "value_if_locked": q_chain.get(c.name, c.default_value),
        })
        if c.name in coupled:
            cc = coupled[c.name][0]
            coordinates[-1]["coupled"] = {
                "constraint": cc.name, "independent_coordinate": cc.independent[0],
                "function": cc.function.to_dict(), "scale_factor": cc.scale_factor,
                "note": f"not a plant coordinate: {c.name} = scale_factor * "
                        f"function({cc.independent[0]}) exactly in the muscle geometry"}
    if kind == "platform":
        coordinates.insert(0, {"name": PLATFORM_JOINT, "opensim_joint": None,
                               "motion_type": "translational", "default_value": 0.0,
                               "range": [-1.0, 1.0], "locked": False, "value_if_locked": 0.0})

    muscles, dropped = [], []
    wanted = set(options.muscles) if options.muscles is not None else None
    if wanted is not None:
        unknown = wanted - {m.name for m in model.muscles}
        if unknown:
            raise ModelBuildError(f"unknown muscle(s) {sorted(unknown)} in {model.name}")
    for m in model.muscles:
        if wanted is not None and m.name not in wanted:
            continue
        # OpenSim's ground is fixed in the world for a ground or weld root (the frame
        # opensim_ground of the SDF); it moves with nothing kept on a platform root.
        frames = set(links) | ({GROUND} if kind in ("ground", "weld") else set())
        if not m.applies_force or any(p.body not in frames for p in m.path) or any(
                model.wrap_objects[w.wrap_object].body not in frames for w in _active_wraps(
                    m, model)):
            dropped.append(m.name)
            continue
        muscles.append(_muscle_dict(m, options, model, q_exact))
    kept_muscles = {m["name"] for m in muscles}
    for weld in welds:
        _weld_mass_displacement(model, weld)
    used_wraps = {w["object"] for m in muscles for w in m["wraps"]}
    wrap_objects = [w.to_dict() for name, w in model.wrap_objects.items() if name in used_wraps]
    rigid = [f"{m.name} ({_rigid_reason(m)})" for m in model.muscles
             if m.rigid_tendon and m.name in kept_muscles]
    if rigid:
        warnings.warn(f"{Path(model.source).name}: rigid tendon in OpenSim for {len(rigid)} "
                      f"muscle(s): {', '.join(rigid)}; srs-drake has no rigid tendon and models "
                      f"{'it' if len(rigid) == 1 else 'them'} with a compliant one (De Groote "
                      f"2016 tendon curve, stiffness kT {DEFAULT_TENDON_STIFFNESS:g})",
                      stacklevel=2)
    return DrakeModelSpec(
        name=options.name, links=list(links.values()), joints=joints, coordinates=coordinates,
        muscles=muscles, dropped_muscles=dropped, hinge_fits=fits, gravity=model.gravity.copy(),
        options=options, source=model.source, constraints=constraint_records,
        wrap_objects=wrap_objects, coupled_welds=welds)


def _inertia_matrix(values: np.ndarray) -> np.ndarray:
    """OpenSim's ``Ixx Iyy Izz Ixy Ixz Iyz`` as a symmetric matrix."""
    xx, yy, zz, xy, xz, yz = values
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _rigid_reason(m: Muscle) -> str:
    return m.opensim_class if m.opensim_class == "RigidTendonMuscle" else (
        f"{m.opensim_class} with ignore_tendon_compliance")


# -- constraints -------------------------------------------------------------


def _quantity(model: OsimModel, coordinate: str, value: float) -> str:
    """A coordinate value as --lock takes it (deg for rotations, m for translations)."""
    if model.coordinates[coordinate].motion_type == "rotational":
        return f"{math.degrees(value):.6g}"
    return f"{value:.6g}"


def _coupled_value(model: OsimModel, c: Constraint, q: Mapping[str, float]) -> float | None:
    """The dependent coordinate's value the coupling gives at ``q`` (None if unknown)."""
    if c.function is None or len(c.independent) != 1:
        return None
    try:
        value = c.scale_factor * float(c.function.value(q[c.independent[0]]))
    except (ValueError, ArithmeticError):
        return None
    return value if math.isfinite(value) else None


def _coupler_problem(model: OsimModel, c: Constraint, edges: list[Joint],
                     q_fixed: Mapping[str, float], dependents: set[str]) -> str | None:
    """Why a coupler with a free dependent coordinate cannot be honoured (None: it can)."""
    if c.function is None or len(c.independent) != 1:
        return (f"it makes {c.dependent} a function of {len(c.independent)} coordinates "
                f"({', '.join(c.independent)}); srs-drake honours couplers of one independent "
                "coordinate only")
    (ind,) = c.independent
    if ind not in model.coordinates:
        return f"its independent coordinate {ind!r} is not in the model"
    kept = {j.name: j for j in edges}
    if model.coordinates[ind].joint not in kept:
        return (f"its independent coordinate {ind} is on joint "
                f"{model.coordinates[ind].joint}, which is left out")
    if ind in dependents:
        return f"its independent coordinate {ind} is itself the dependent of another coupler"
    joint = kept[model.coordinates[c.dependent].joint]
    used = set(joint.coordinates) | {x for a in joint.axes for x in a.coordinates}
    others = sorted(x for x in used - {c.dependent} if x not in q_fixed)
    if others:
        return (f"joint {joint.name} of {c.dependent} also moves with {', '.join(others)}; "
                "only a joint of the dependent coordinate alone is honoured")
    users = sorted(j.name for j in edges if j.name != joint.name and c.dependent in {
        x for a in j.axes for x in a.coordinates})
    if users:
        return f"{c.dependent} also drives joint(s) {', '.join(users)}"
    return None


def _constraint_records(model: OsimModel, edges: list[Joint], keep: set[str],
                        q_fixed: Mapping[str, float],
                        fixed_bodies: frozenset = frozenset()) -> tuple[list[dict], dict]:
    """Refuse any constraint acting on the kept part of the model that is not honoured
    (module doc; a constraint between removed bodies and ``fixed_bodies``, the body welded
    to the world, cannot move the kept part); the others, couplers whose dependent
    coordinate is locked (warned about) and honoured couplers, as model.json records. Also
    returns the honoured couplers:
    ``{dependent: (constraint, value at the default pose, exact)}``, ``exact`` when the
    independent coordinate is locked (the dependent is then a weld at its coupled value)."""
    source = Path(model.source).name
    kept_joints = {j.name for j in edges}
    child_of = {j.name: j.child.body for j in model.joints}
    q_default = {n: c.default_value for n, c in model.coordinates.items()} | dict(q_fixed)
    records, free_couplers, locked_couplers, joined = [], [], [], []
    for c in model.constraints:
        record = {"name": c.name, "type": c.kind}
        if c.is_coupler:
            record |= {"dependent_coordinate": c.dependent,
                       "independent_coordinates": list(c.independent)}
        else:
            record["bodies"] = list(c.bodies) if c.bodies is not None else None
        if not c.enforced:
            records.append(record | {"status": "not enforced in the file: no effect"})
            continue
        if c.is_coupler:
            relevant = model.coordinates[c.dependent].joint in kept_joints
        else:
            relevant = c.bodies is None or any(b in keep and b not in fixed_bodies
                                               for b in c.bodies)
        if not relevant:
            status = ("on removed bodies and the body welded to the world: no effect"
                      if c.bodies and any(b in fixed_bodies for b in c.bodies)
                      else "on removed bodies: no effect")
            records.append(record | {"status": status})
            continue
        if not c.is_coupler:
            joined.append(c)
        elif c.dependent in q_fixed:
            locked_couplers.append(c)
            records.append(record | {
                "status": "not honoured: the dependent coordinate is locked",
                "dependent_locked_value": q_fixed[c.dependent],
                "coupled_value_at_default_pose": _coupled_value(model, c, q_default)})
        else:
            free_couplers.append((c, record))

    def coupling(c: Constraint) -> str:
        return f"{c.label()} ({c.dependent} = f({', '.join(c.independent)}))"

    coupled: dict[str, tuple[Constraint, float, bool]] = {}
    dependents = {c.dependent for c, _ in free_couplers}
    refused, reasons = [], []
    for c, record in free_couplers:
        reason = _coupler_problem(model, c, edges, q_fixed, dependents)
        value = _coupled_value(model, c, q_default) if reason is None else None
        if reason is None and value is None:
            reason = "its function cannot be evaluated at the default pose"
        if reason is not None:
            refused.append(c)
            reasons.append(reason)
            continue
        exact = c.independent[0] in q_fixed
        coupled[c.dependent] = (c, value, exact)
        body = child_of[model.coordinates[c.dependent].joint]
        records.append(record | {
            "status": (f"honoured exactly: {c.independent[0]} is locked, so {c.dependent} is "
                       "welded at its coupled value") if exact else (
                f"honoured: {c.dependent} follows {c.independent[0]} exactly in the muscle "
                f"geometry; {body} is welded in the plant at the coupled value at the "
                "default pose (model.json coupled_joints)"),
            "dependent_value_in_plant": value})
    free_couplers = refused

    problems = []
    if free_couplers:
        one = len(free_couplers) == 1
        deps = [c.dependent for c in free_couplers]
        values = [_coupled_value(model, c, q_default) for c in free_couplers]
        locks = " ".join(
            f"--lock {d}=" + (_quantity(model, d, v) if v is not None else
                              "DEG" if model.coordinates[d].motion_type == "rotational" else "M")
            for d, v in zip(deps, values))
        if all(v is not None for v in values):
            locks += f": {'its' if one else 'their'} coupled value{'' if one else 's'} at the " \
                     "default pose"
        bodies = sorted({child_of[model.coordinates[d].joint] for d in deps})
        problems.append(
            f"{'; '.join(f'{coupling(c)}: {r}' for c, r in zip(free_couplers, reasons))}; "
            f"leaving {'it' if one else 'them'} out would leave "
            f"{', '.join(deps)} free at {'its default' if one else 'their defaults'} instead "
            f"of following the coupling; lock {'it' if one else 'them'} ({locks}) or leave "
            f"{', '.join(bodies)} out with --keep-bodies")
    for c in joined:
        if c.bodies is None:
            problems.append(
                f"{c.label()}: srs-drake does not honour constraints and cannot tell which "
                "bodies this one joins (leaving it out could change how the kept bodies move); "
                "remove it from the .osim file if it does not matter")
        else:
            named = [b for b in c.bodies if b in keep]
            problems.append(
                f"{c.label()} joins {' and '.join(c.bodies)}: srs-drake does not honour "
                "constraints, and leaving it out would change how the kept bodies move; "
                f"leave {' or '.join(named)} out with --keep-bodies")
    if problems:
        raise ModelBuildError(f"{source}: " + "; ".join(problems))
    if locked_couplers:
        parts = []
        for c in locked_couplers:
            value = _coupled_value(model, c, q_default)
            unit = "deg" if model.coordinates[c.dependent].motion_type == "rotational" else "m"
            parts.append(f"{coupling(c)} is not honoured: {c.dependent} is locked at "
                         f"{_quantity(model, c.dependent, q_fixed[c.dependent])} {unit} and "
                         f"stays there as {', '.join(c.independent)} "
                         f"move{'s' if len(c.independent) == 1 else ''}"
                         + (f" (the coupling gives {_quantity(model, c.dependent, value)} "
                            f"{unit} at the default pose)" if value is not None else ""))
        warnings.warn(f"{source}: " + "; ".join(parts), stacklevel=3)
    return records, coupled


def _coupled_weld(model: OsimModel, joint: Joint, dependent: str, coupling: tuple,
                  q_fixed: Mapping[str, float]) -> CoupledWeld:
    """The ``CoupledWeld`` of the joint of an honoured coupler's dependent coordinate."""
    c, value, _ = coupling
    axes, _ = exact_joint_axes(joint, q_fixed)
    return CoupledWeld(
        joint=joint.name, constraint=c.name, dependent=dependent, coordinate=c.independent[0],
        function=c.function, scale_factor=float(c.scale_factor), weld_value=float(value),
        joint_axes=axes, X_parent_offset=joint.parent.transform(),
        X_child_offset=joint.child.transform(), X_FM=_axes_transform(axes, value),
        body=joint.child.body)


def _weld_mass_displacement(model: OsimModel, weld: CoupledWeld) -> None:
    """Record the welded body's mass and the largest distance, over the independent
    coordinate's range (121 values), between its mass center as OpenSim moves it,
    ``X_PF X_FM(theta(q)) X_CM^-1 m``, and where the weld holds it, ``X_PF X_FM0 X_CM^-1 m``
    (in the OpenSim parent body)."""
    body = model.bodies[weld.body]
    m = np.append(body.mass_center, 1.0)
    arm = inverse(weld.X_child_offset) @ m
    lo, hi = model.coordinates[weld.coordinate].range
    worst = 0.0
    for qv in np.linspace(lo, hi, 121):
        theta = weld.scale_factor * float(weld.function.value(qv))
        d = weld.X_parent_offset @ (_axes_transform(weld.joint_axes, theta) - weld.X_FM) @ arm
        worst = max(worst, float(np.linalg.norm(d[:3])))
    weld.body_mass = float(body.mass)
    weld.max_mass_center_displacement = worst


def _emit_chain(joint: Joint, chain: list[Element], parent: str, child: str,
                links: dict[str, LinkSpec], joints: list[JointSpec], X_model: dict) -> None:
    """Links and joints for one chain from ``parent`` to ``child`` (bodies)."""
    dof_positions = [i for i, e in enumerate(chain) if e.kind != "fixed"]
    suffix = np.eye(4)
    last = dof_positions[-1] if dof_positions else -1
    for e in chain[last + 1:]:
        suffix = suffix @ e.X
    acc = np.eye(4)
    current = parent
    if not dof_positions:
        X_PC = np.eye(4)
        for e in chain:
            X_PC = X_PC @ e.X
        joints.append(JointSpec(joint.name, "fixed", _link_name(parent), child, np.eye(4), None,
                                None, joint.name))
        # Weld frame J is the child frame; its pose in the parent is X_PC.
        X_model[child] = X_model[parent] @ X_PC
        return
    for i, e in enumerate(chain[:last + 1]):
        if e.kind == "fixed":
            acc = acc @ e.X
            continue
        is_last = i == last
        target = child if is_last else f"{joint.name}__{e.coordinate}"
        if not is_last:
            links[target] = LinkSpec(target, 0.0, np.zeros(3), np.zeros(6), None, None)
        X_child_J = inverse(suffix) if is_last else np.eye(4)
        X_model_J = X_model[current] @ acc
        X_model[target] = X_model_J @ inverse(X_child_J)
        joints.append(JointSpec(e.coordinate, e.kind, _link_name(current), target, X_child_J,
                                e.axis / np.linalg.norm(e.axis), e.coordinate, joint.name))
        current = target
        acc = np.eye(4)


def _link_name(body: str) -> str:
    """OpenSim's ground is Drake's world."""
    return "world" if body == GROUND else body


def _muscle_dict(m: Muscle, options: BuildOptions, model: OsimModel, q_fixed) -> dict:
    scale = float(options.force_scale.get(m.name, options.force_scale.get("*", 1.0)))
    return {
        "name": m.name,
        "opensim_class": m.opensim_class,
        "max_isometric_force": m.max_isometric_force * scale,
        "optimal_fiber_length": m.optimal_fiber_length,
        "tendon_slack_length": m.tendon_slack_length,
        "pennation_angle_at_optimal": m.pennation_angle_at_optimal,
        "max_contraction_velocity": m.max_contraction_velocity,
        "force_scale": scale,
        "path": [_point_dict(p, model, q_fixed) for p in m.path],
        # All of them, inactive ones too: their number changes OpenSim's wrapping.
        "wraps": [w.to_dict() for w in m.wraps],
    }


def _active_wraps(m: Muscle, model: OsimModel) -> list:
    """The muscle's path wraps over active wrap objects (an inactive one has no effect)."""
    return [w for w in m.wraps if model.wrap_objects[w.wrap_object].active]


def _point_dict(p: PathPoint, model: OsimModel, q_fixed) -> dict:
    d = {"name": p.name, "type": p.kind, "body": p.body, "location": p.location.tolist()}
    if p.kind == "conditional":
        d["coordinate"] = p.coordinate
        d["range"] = list(p.range)
    elif p.kind == "moving":
        d["coordinates"] = list(p.moving_coordinates)
        d["functions"] = [f.to_dict() for f in p.functions]
        d["coordinate_ranges"] = [list(model.coordinates[c].range) for c in p.moving_coordinates]
    if p.kind != "fixed":
        coords = [p.coordinate] if p.kind == "conditional" else list(p.moving_coordinates)
        d["locked_values"] = {c: q_fixed[c] for c in coords if c in q_fixed}
    return d


def muscle_names(spec: DrakeModelSpec) -> Sequence[str]:
    return [m["name"] for m in spec.muscles]
