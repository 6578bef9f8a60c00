"""What srs-drake reads from an OpenSim model: a plain description, SI units.

Bodies, joints with their offset frames and coordinates, muscles with their
parameters and path points, markers, and the constraints of the ConstraintSet
(what they join; ``drake_model`` refuses those it cannot honour). ``reader.read_osim`` builds it;
``drake_model`` turns it into a Drake model.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.osim.functions import OsimFunction


@dataclasses.dataclass(frozen=True)
class Body:
    name: str
    mass: float  # kg
    mass_center: np.ndarray  # (3,) m, in the body frame
    inertia: np.ndarray  # (6,) Ixx Iyy Izz Ixy Ixz Iyz about the mass center, kg m^2
    problem: str | None = None  # why the body cannot be kept (a non-physical inertia)


@dataclasses.dataclass(frozen=True)
class Frame:
    """A frame fixed in a body (OpenSim PhysicalOffsetFrame), or a body frame itself."""

    name: str
    body: str  # body name, or "ground"
    translation: np.ndarray  # (3,) m, in the body frame
    orientation: np.ndarray  # (3,) rad, body-fixed X-Y-Z Euler angles (OpenSim convention)

    def rotation(self) -> np.ndarray:
        """``R_BF = Rx(a) Ry(b) Rz(c)`` for OpenSim's body-fixed X-Y-Z angles."""
        return body_fixed_xyz(self.orientation)

    def transform(self) -> np.ndarray:
        """4x4 ``X_BF``."""
        X = np.eye(4)
        X[:3, :3] = self.rotation()
        X[:3, 3] = self.translation
        return X


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def body_fixed_xyz(angles) -> np.ndarray:
    a, b, c = angles
    return _rx(a) @ _ry(b) @ _rz(c)


@dataclasses.dataclass(frozen=True)
class Coordinate:
    name: str
    joint: str
    default_value: float
    range: tuple[float, float]
    locked: bool
    clamped: bool
    motion_type: str  # "rotational" or "translational" (known once the joint is read)


@dataclasses.dataclass(frozen=True)
class TransformAxis:
    """One of a CustomJoint's six axes: rotation1..3 then translation1..3."""

    name: str
    axis: np.ndarray  # (3,) unit vector
    coordinates: tuple[str, ...]
    function: OsimFunction

    @property
    def is_rotation(self) -> bool:
        return self.name.startswith("rotation")


@dataclasses.dataclass(frozen=True)
class Joint:
    name: str
    kind: str  # the OpenSim class: "CustomJoint", "PinJoint", "WeldJoint", "SliderJoint", ...
    # (reader.FIXED_AXIS_JOINTS: as a CustomJoint, with axes), or one with a problem
    parent: Frame
    child: Frame
    coordinates: tuple[str, ...]
    axes: tuple[TransformAxis, ...] = ()  # CustomJoint only
    problem: str | None = None  # why the joint cannot be kept (an unsupported type)


@dataclasses.dataclass(frozen=True)
class PathPoint:
    """A muscle path point fixed in a body, conditional or moving.

    ``kind``: "fixed"; "conditional" (active while ``coordinate`` is within
    ``range``); "moving" (each component of the location is a function of a
    coordinate: ``functions[i]`` of ``moving_coordinates[i]``).
    """

    name: str
    kind: str
    body: str
    location: np.ndarray  # (3,) m in the body frame (moving points: value at defaults)
    coordinate: str | None = None
    range: tuple[float, float] | None = None
    moving_coordinates: tuple[str, str, str] | None = None
    functions: tuple[OsimFunction, OsimFunction, OsimFunction] | None = None


@dataclasses.dataclass(frozen=True)
class Muscle:
    name: str
    opensim_class: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float
    max_contraction_velocity: float
    path: tuple[PathPoint, ...]
    applies_force: bool = True
    rigid_tendon: bool = False  # a RigidTendonMuscle, or ignore_tendon_compliance true
    wraps: tuple[PathWrap, ...] = ()  # the GeometryPath's PathWrapSet, in order


@dataclasses.dataclass(frozen=True)
class WrapObject:
    """A wrap surface fixed in a body (OpenSim ``WrapObject``), SI units.

    Its frame W is the body frame B translated by ``translation`` and rotated by the
    body-fixed X-Y-Z angles ``rotation`` (``xyz_body_rotation``): ``p_B = t + R_BW p_W``.
    ``size`` holds the kind's dimensions: cylinder ``radius``, ``length``; sphere
    ``radius``; ellipsoid ``dimensions`` (three semi-axes); torus ``inner_radius``,
    ``outer_radius``. ``quadrant`` is ``"all"`` or one of ``+x -x +y -y +z -z``
    (OpenSim's spellings ``x``, ``X``, ``+X`` normalized).
    """

    name: str
    kind: str  # "cylinder", "sphere", "ellipsoid", "torus"
    body: str
    translation: np.ndarray
    rotation: np.ndarray
    quadrant: str
    active: bool
    size: dict

    def rotation_matrix(self) -> np.ndarray:
        """``R_BW``."""
        return body_fixed_xyz(self.rotation)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "body": self.body,
                "translation": self.translation.tolist(), "rotation": self.rotation.tolist(),
                "quadrant": self.quadrant, "active": self.active,
                "size": {k: (list(v) if isinstance(v, (tuple, list, np.ndarray)) else v)
                         for k, v in self.size.items()}}


@dataclasses.dataclass(frozen=True)
class PathWrap:
    """One entry of a path's ``PathWrapSet``: the wrap object it uses, OpenSim's
    ``method`` (used by ellipsoids) and ``range``: the 1-based first and last path point
    (of all the path's points, active or not) between which it may wrap; -1 (or any value
    below 1) means the path's first / last point."""

    name: str
    wrap_object: str
    method: str  # "hybrid", "midpoint" or "axial"
    range: tuple[int, int]

    def to_dict(self) -> dict:
        return {"name": self.name, "object": self.wrap_object, "method": self.method,
                "range": list(self.range)}


@dataclasses.dataclass(frozen=True)
class Marker:
    name: str
    body: str
    location: np.ndarray


@dataclasses.dataclass(frozen=True)
class Constraint:
    """An element of the model's ConstraintSet: what it ties together.

    ``dependent`` and ``independent`` are a ``CoordinateCouplerConstraint``'s
    coordinates (``dependent = scale_factor * function(independent)``; ``function``
    is None when srs-drake cannot evaluate it); ``bodies`` are the bodies (or
    ``ground``) another constraint type joins, ``None`` when the file does not say
    which (srs-drake cannot tell what it constrains). ``enforced`` is OpenSim's
    ``isEnforced`` (a constraint that is not enforced has no effect).
    """

    name: str
    kind: str  # the OpenSim class, e.g. "CoordinateCouplerConstraint"
    where: str  # element path in the file, for messages
    enforced: bool = True
    dependent: str | None = None
    independent: tuple[str, ...] = ()
    function: OsimFunction | None = None
    scale_factor: float = 1.0
    bodies: tuple[str, ...] | None = None

    @property
    def is_coupler(self) -> bool:
        return self.dependent is not None

    def label(self) -> str:
        return f"{self.kind} {self.name!r}"


@dataclasses.dataclass
class OsimModel:
    name: str
    source: str  # file path
    credits: str
    gravity: np.ndarray  # (3,) m/s^2 in ground
    bodies: dict[str, Body]
    joints: list[Joint]
    coordinates: dict[str, Coordinate]
    muscles: list[Muscle]
    markers: list[Marker]
    skipped: list[str]  # element paths skipped at the user's request
    constraints: list[Constraint] = dataclasses.field(default_factory=list)
    source_sha256: str | None = None  # of the very bytes parsed (None: not read from a file)
    wrap_objects: dict[str, WrapObject] = dataclasses.field(default_factory=dict)

    def muscle(self, name: str) -> Muscle:
        for m in self.muscles:
            if m.name == name:
                return m
        known = ", ".join(m.name for m in self.muscles)
        raise SrsDrakeError(f"unknown muscle {name!r}; muscles in {self.name}: {known}")

    @property
    def total_mass(self) -> float:
        return float(sum(b.mass for b in self.bodies.values()))
