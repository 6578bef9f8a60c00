"""Read an OpenSim 4 ``.osim`` model with the standard-library XML parser.

What is read: bodies (mass, center of mass, inertia), joints (``CustomJoint``
with its spatial transform, ``PinJoint``, ``WeldJoint``, and ``SliderJoint``,
``PlanarJoint``, ``UniversalJoint``, ``FreeJoint`` as the CustomJoints they equal:
``FIXED_AXIS_JOINTS``) with their offset
frames and coordinates (default value, range, locked), muscles of the classes
in ``MUSCLE_CLASS_MAPPING`` (Millard2012Equilibrium, Millard2012Acceleration,
Thelen2003, DeGrooteFregly2016, RigidTendon, and the deprecated Schutte1993,
Delp1990 and Thelen2003 ``_Deprecated`` classes, with a warning: max isometric
force, optimal fiber length, tendon slack length, pennation angle, max
contraction velocity; any other class is an error naming it) with their paths (``PathPoint``,
``ConditionalPathPoint``, ``MovingPathPoint`` and the functions ``Constant``,
``LinearFunction``, ``PiecewiseLinearFunction``, ``PiecewiseConstantFunction``,
``PolynomialFunction``, ``SimmSpline``, ``NaturalCubicSpline``, ``GCVSpline`` (interpolating)
and ``MultiplierFunction`` around any of them), markers, and
gravity. Visual elements (meshes, frame geometry, appearance) are ignored.

The file is read once, bounded (``text_files.read_input``: a regular file of at most
``SIZE_LIMITS[".osim file"]`` bytes), in the encoding its byte-order mark or XML
declaration names (UTF-8 without either; UTF-16, ISO-8859-1 or any encoding Python knows
when declared), as the XML standard says.

Element names with ``::`` (``HuntCrossleyForce::ContactParametersSet``) are read
(``parse_osim_xml``). Files older than OpenSim 4's layout (document ``Version``
below 30500, or joints inside bodies) are refused, saying to open and save them
in OpenSim 4 or convert them with ``opensim-cmd update-file``. A joint srs-drake
cannot model (another type, a function type it does not know, a wrong number of
coordinates) and a body with a negative mass or an inertia that is not physical
are recorded (``problem``), not refused here: ``drake_model.build_spec``
refuses them only in the kept part of the model.

The constraints of the ``ConstraintSet`` are read for what they tie together
(``OsimModel.constraints``: a ``CoordinateCouplerConstraint``'s dependent and
independent coordinates, the bodies another constraint type joins through its
sockets); srs-drake honours none of them, so ``drake_model.build_spec`` refuses
any that acts on the kept part of the model, with or without
``skip_unsupported`` (leaving one out would change the kept joints).

Anything else with an effect on the mechanics (wrap objects, other joint,
point, function or force types, controllers, contact geometry, prescribed
coordinates) stops the import with ``OsimImportError`` naming the element and
its path in the file, unless ``skip_unsupported=True``; then it is left out and
listed in a warning and in ``OsimModel.skipped``.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.osim.functions import (
    Constant,
    GCVSpline,
    LinearFunction,
    NaturalCubicSpline,
    OsimFunction,
    PiecewiseConstantFunction,
    PiecewiseLinearFunction,
    PolynomialFunction,
    SimmSpline,
    multiplied,
)
from srs_drake.osim.model import (
    Body,
    Constraint,
    Coordinate,
    Frame,
    Joint,
    Marker,
    Muscle,
    OsimModel,
    PathPoint,
    PathWrap,
    TransformAxis,
    WrapObject,
)
from srs_drake.text_files import read_input, xml_text

GROUND = "ground"
_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
FIXED_AXIS_JOINTS: dict[str, tuple[tuple[str, tuple[float, float, float]], ...]] = {
    "SliderJoint": (("translation1", _X),),
    "PlanarJoint": (("rotation1", _Z), ("translation1", _X), ("translation2", _Y)),
    "UniversalJoint": (("rotation1", _X), ("rotation2", _Y)),
    "FreeJoint": (("rotation1", _X), ("rotation2", _Y), ("rotation3", _Z),
                  ("translation1", _X), ("translation2", _Y), ("translation3", _Z)),
}
"""OpenSim joints with fixed axes, as the CustomJoint they equal (its ``i``-th coordinate
drives the ``i``-th axis with the identity): ``X_FM(q) = [R | t]`` with ``R`` the body-fixed
rotations in order (PlanarJoint: ``Rz(rz)``; UniversalJoint: ``Rx(rx) Ry(ry)``; FreeJoint:
``Rx(rx) Ry(ry) Rz(rz)``) and ``t`` in the parent offset frame F (SliderJoint: ``tx`` along
F's x; PlanarJoint: ``(tx, ty, 0)``; FreeJoint: ``(tx, ty, tz)``). Checked against OpenSim
4.6 body transforms by ``tests/test_osim_kinematics.py``."""
SUPPORTED_JOINTS = ("CustomJoint", "PinJoint", "WeldJoint", *FIXED_AXIS_JOINTS)
IGNORED_MODEL_CHILDREN = {
    "credits", "publications", "length_units", "force_units", "defaults", "gravity",
    "Ground", "ModelVisualPreferences", "assembly_accuracy", "BodySet", "JointSet",
    "ForceSet", "MarkerSet", "ConstraintSet",
}
MUST_BE_EMPTY_SETS = ("ControllerSet", "ContactGeometrySet", "ProbeSet", "ComponentSet")
CONSTRAINT_BODY_TAGS = ("body_1", "body_2", "body", "frame1", "frame2")
"""Constraint children naming a body or frame besides OpenSim 4's ``socket_*`` (older files)."""
IGNORED_BODY_CHILDREN = {"mass", "mass_center", "inertia", "attached_geometry",
                         "FrameGeometry", "WrapObjectSet", "components"}
WRAP_KINDS = {"WrapCylinder": "cylinder", "WrapSphere": "sphere",
              "WrapEllipsoid": "ellipsoid", "WrapTorus": "torus"}
# OpenSim's accepted quadrant spellings (WrapObject::setupProperties), normalized.
QUADRANT_NAMES = {"all": "all", "ALL": "all", "All": "all", "Unassigned": "all"}
for _axis in "xyz":
    for _spelling in (_axis, "+" + _axis, _axis.upper(), "+" + _axis.upper()):
        QUADRANT_NAMES[_spelling] = "+" + _axis
    for _spelling in ("-" + _axis, "-" + _axis.upper()):
        QUADRANT_NAMES[_spelling] = "-" + _axis
MUSCLE_REQUIRED = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length")

_COMMON_MAPPING = ("F0 = max_isometric_force [N], lM0 = optimal_fiber_length [m], lTs = "
                   "tendon_slack_length [m], alpha0 = pennation_angle_at_optimal [rad], vmax = "
                   "max_contraction_velocity [lM0/s] (default 10); the class's own curves, "
                   "fiber damping and activation dynamics are replaced by srs-drake's De Groote "
                   "2016 muscle with a compliant tendon (kT 35) and SRS")
MUSCLE_CLASS_MAPPING: dict[str, str] = {
    "Millard2012EquilibriumMuscle": _COMMON_MAPPING + " (ignore_tendon_compliance is not "
                                    "honoured: the tendon is always compliant)",
    "Thelen2003Muscle": _COMMON_MAPPING + " (Thelen's FmaxTendonStrain and KshapeActive are "
                        "not used)",
    "DeGrooteFregly2016Muscle": _COMMON_MAPPING + " (OpenSim's DGF curves differ slightly; "
                                "curve set opensim4.6 reproduces its tendon and passive curves)",
    "RigidTendonMuscle": _COMMON_MAPPING + " (its rigid tendon becomes a compliant one)",
    "Millard2012AccelerationMuscle": _COMMON_MAPPING + " (its fiber mass is not modelled)",
    "Schutte1993Muscle_Deprecated": _COMMON_MAPPING + " (a deprecated OpenSim class: its "
                                    "spline curves, damping, activation1/2 and time_scale are "
                                    "not used; its own force-velocity relation, in lM0 per "
                                    "time_scale, has no max_contraction_velocity, so vmax is "
                                    "that property or 10 though the class ignores it)",
    "Delp1990Muscle_Deprecated": _COMMON_MAPPING + " (a deprecated OpenSim class: its spline "
                                 "curves (force-velocity included), activation1/2, time_scale "
                                 "and fiber mass are not used)",
    "Thelen2003Muscle_Deprecated": _COMMON_MAPPING.replace(
        "max_contraction_velocity [lM0/s] (default 10)",
        "Vmax [lM0/s] (the class's maximum contraction velocity at full activation, default "
        "10; its max_contraction_velocity is not used)") + " (a deprecated OpenSim class: Vmax0, "
        "FmaxTendonStrain, FmaxMuscleStrain, KshapeActive, KshapePassive, Af, Flen and damping "
        "are not used)",
}
"""The OpenSim muscle classes the importer maps, and how; any other class is an error naming
it. These are the muscle classes OpenSim 4.6 registers, except ``MeyerFregly2016Muscle``
(not read: refused by name); ``McKibbenActuator`` and ``PathActuator`` have a path but are
not muscles (no ``max_isometric_force``): force elements, refused (or skipped) as such."""
DEPRECATED_MUSCLE_CLASSES = ("Schutte1993Muscle_Deprecated", "Delp1990Muscle_Deprecated",
                             "Thelen2003Muscle_Deprecated")
"""Mapped classes OpenSim itself keeps only for old models: a warning names each one used."""
VMAX_PROPERTY = {"Thelen2003Muscle_Deprecated": "Vmax"}
"""Classes whose maximum contraction velocity is their own property, not
``max_contraction_velocity`` (OpenSim's Thelen2003Muscle_Deprecated::computeActuation:
``Vmax(a) = Vmax0 + a (Vmax - Vmax0)`` in optimal fiber lengths per second; srs-drake
takes ``Vmax``, the value at full activation)."""


OPENSIM4_VERSION = 30500
"""The first document version with OpenSim 4's layout (joints in a JointSet, sockets):
OpenSim 4.0 reads older files by converting them (``XMLDocument``'s version numbers:
20302 for 2.x, 30000 for 3.x)."""
_COLONS = "::"
_COLONS_STAND_IN = "\u00b7\u00b7"  # two middle dots: an XML name character, never in .osim names
_COLON_TAG = re.compile(r"(</?[A-Za-z_][A-Za-z0-9_.\-\u00b7]*)::")


def _release(version: int) -> str:
    """The OpenSim release of a document version number below 30500 (``XMLDocument``)."""
    return f"{version // 10000}.x" if version >= 10000 else "pre-2"


def parse_osim_xml(text: str, file_name: str) -> ET.Element:
    """The element tree of an .osim file's text.

    OpenSim writes some element names with ``::`` (``HuntCrossleyForce::ContactParametersSet``),
    which a namespace-aware parser (expat in ElementTree) refuses as an unbound prefix. Each
    ``::`` in a tag name is replaced by two middle dots (``\u00b7``, a name character) before
    parsing and restored after it, so line and column numbers in error messages are the
    file's (only tag names change; text, attributes and comments are not touched except a
    comment quoting such a tag).
    """
    prepared = text
    while _COLON_TAG.search(prepared):
        prepared = _COLON_TAG.sub(lambda m: m.group(1) + _COLONS_STAND_IN, prepared)
    try:
        root = ET.fromstring(prepared)
    except ET.ParseError as err:
        raise OsimImportError(f"{file_name}: malformed XML: {err}") from None
    if prepared is not text:
        for element in root.iter():
            if isinstance(element.tag, str) and _COLONS_STAND_IN in element.tag:
                element.tag = element.tag.replace(_COLONS_STAND_IN, _COLONS)
    return root


class OsimImportError(SrsDrakeError):
    """An .osim file that cannot be read, or holds something unsupported."""


class _WholeMuscleError(Exception):
    """Something in a muscle's path that srs-drake cannot represent."""

    def __init__(self, where: str, what: str):
        super().__init__(where, what)
        self.where, self.what = where, what


class _Reader:
    def __init__(self, path: Path, skip_unsupported: bool):
        self.path = path
        self.skip = skip_unsupported
        self.skipped: list[str] = []
        self.wrap_objects: dict[str, WrapObject] = {}

    # -- errors ---------------------------------------------------------
    def fail(self, where: str, message: str) -> OsimImportError:
        return OsimImportError(f"{self.path.name}: {where}: {message}")

    def unsupported(self, where: str, what: str) -> None:
        if self.skip:
            self.skipped.append(f"{where} ({what})")
            return
        raise self.fail(where, f"{what} is not supported by srs-drake (pass "
                               "skip_unsupported=True / --skip-unsupported to leave it out)")

    # -- primitives -----------------------------------------------------
    def text(self, element, tag: str, where: str, default=None) -> str:
        child = element.find(tag)
        if child is None or child.text is None or not child.text.strip():
            if default is not None:
                return default
            raise self.fail(where, f"missing <{tag}>")
        return child.text.strip()

    def number(self, element, tag: str, where: str, default=None) -> float:
        raw = self.text(element, tag, where, None if default is None else str(default))
        try:
            value = float(raw)
        except ValueError:
            raise self.fail(where, f"<{tag}> is not a number: {raw!r}") from None
        if not math.isfinite(value):
            raise self.fail(where, f"<{tag}> is not finite: {raw!r}")
        return value

    def vector(self, element, tag: str, where: str, size: int, default=None) -> np.ndarray:
        raw = self.text(element, tag, where, None if default is None else " ".join(
            str(v) for v in default))
        try:
            values = np.array([float(v) for v in raw.split()])
        except ValueError:
            raise self.fail(where, f"<{tag}> is not a list of numbers: {raw!r}") from None
        if values.shape != (size,) or not np.all(np.isfinite(values)):
            raise self.fail(where, f"<{tag}> must hold {size} finite numbers, got {raw!r}")
        return values

    def numbers(self, element, tag: str, where: str) -> list[float]:
        """A list of numbers of any length."""
        raw = self.text(element, tag, where)
        try:
            return [float(v) for v in raw.split()]
        except ValueError:
            raise self.fail(where, f"<{tag}> is not a list of numbers: {raw!r}") from None

    def boolean(self, element, tag: str, where: str, default: bool) -> bool:
        raw = self.text(element, tag, where, "true" if default else "false").lower()
        if raw not in ("true", "false"):
            raise self.fail(where, f"<{tag}> must be true or false, got {raw!r}")
        return raw == "true"

    def check_inertia(self, values: np.ndarray, where: str) -> str | None:
        """Why OpenSim's ``Ixx Iyy Izz Ixy Ixz Iyz`` about the mass center is not a physical
        inertia (principal moments >= 0, each at most the sum of the other two), or None.
        Only a kept body's problem stops the import (``drake_model.build_spec``)."""
        xx, yy, zz, xy, xz, yz = values
        moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
        scale = max(float(np.abs(moments).max()), 1e-300)
        tol = 1e-9 * scale
        if moments.min() < -tol or 2 * moments.max() > moments.sum() + tol:
            return str(self.fail(where, f"<inertia> {' '.join(f'{v:g}' for v in values)} is not "
                                   "a physical inertia (principal moments must be >= 0, each "
                                   "at most the sum of the other two)"))
        return None

    def check_name(self, name: str, seen, kind: str, where: str) -> None:
        """Components are found by name: a missing or repeated one is refused."""
        if not name.strip():
            raise self.fail(where, f"a {kind} without a name")
        if name in seen:
            raise self.fail(where, f"{kind} name {name!r} is used twice")

    @staticmethod
    def objects(element):
        objs = element.find("objects") if element is not None else None
        return list(objs) if objs is not None else []

    # -- functions ------------------------------------------------------
    def function(self, element, where: str) -> OsimFunction:
        tag = element.tag
        here = f"{where}/{tag}"
        if tag == "Constant":
            return Constant(self.number(element, "value", here))
        if tag == "LinearFunction":
            coeffs = self.vector(element, "coefficients", here, 2)
            return LinearFunction(float(coeffs[0]), float(coeffs[1]))
        if tag in ("SimmSpline", "NaturalCubicSpline"):
            x = self.text(element, "x", here).split()
            y = self.text(element, "y", here).split()
            try:
                cls = SimmSpline if tag == "SimmSpline" else NaturalCubicSpline
                return cls([float(v) for v in x], [float(v) for v in y])
            except ValueError as err:
                raise self.fail(here, str(err)) from None
        if tag in ("PiecewiseLinearFunction", "PiecewiseConstantFunction"):
            cls = PiecewiseLinearFunction if tag == "PiecewiseLinearFunction" \
                else PiecewiseConstantFunction
            try:
                return cls(self.numbers(element, "x", here), self.numbers(element, "y", here))
            except ValueError as err:
                raise self.fail(here, str(err)) from None
        if tag == "PolynomialFunction":
            try:
                return PolynomialFunction(self.numbers(element, "coefficients", here))
            except ValueError as err:
                raise self.fail(here, str(err)) from None
        if tag == "GCVSpline":
            try:
                return GCVSpline(self.number(element, "half_order", here),
                                 self.numbers(element, "x", here),
                                 self.numbers(element, "y", here),
                                 self.number(element, "error_variance", here, 0.0))
            except ValueError as err:
                raise self.fail(here, str(err)) from None
        if tag == "MultiplierFunction":
            inner = element.find("function")
            if inner is None:
                raise self.fail(here, "<MultiplierFunction> has no <function>")
            return multiplied(self.function_child(inner, here),
                              self.number(element, "scale", here))
        raise self.fail(here, f"function type {tag} is not supported by srs-drake; it shapes "
                              "a joint or a muscle path, so leaving it out (--skip-unsupported) "
                              "would change the model's geometry")

    def function_child(self, element, where: str) -> OsimFunction:
        """The single function element inside ``element`` (any tag)."""
        children = [c for c in element if c.tag is not ET.Comment]
        if len(children) != 1:
            raise self.fail(where, "expected exactly one function element")
        return self.function(children[0], where)

    # -- model ------------------------------------------------------------
    def read(self) -> OsimModel:
        # The bytes decoded in the encoding their byte-order mark or XML declaration names
        # (UTF-16, ISO-8859-1, ...), then parsed as text.
        file = read_input(self.path, ".osim file", OsimImportError)
        self.sha256 = file.sha256
        text = xml_text(file, ".osim file", OsimImportError)
        root = parse_osim_xml(text, self.path.name)
        model = root.find("Model") if root.tag == "OpenSimDocument" else None
        if model is None:
            raise OsimImportError(f"{self.path.name}: not an OpenSim model (no "
                                  "<OpenSimDocument><Model>)")
        raw_version = root.get("Version", "0") or "0"
        if not raw_version.strip().isdigit():
            raise OsimImportError(f"{self.path.name}: <OpenSimDocument Version="
                                  f"{raw_version!r}> is not a version number")
        version = int(raw_version)
        name = model.get("name", self.path.stem)
        where = f"Model[{name}]"
        old_version = 0 < version < OPENSIM4_VERSION
        if old_version or model.find("BodySet/objects/Body/Joint") is not None:
            what = (f"an OpenSim {_release(version)} file (<OpenSimDocument Version="
                    f"\"{raw_version.strip()}\">)" if old_version else
                    "an OpenSim 3 layout (joints inside bodies)")
            raise OsimImportError(
                f"{self.path.name}: {what}; srs-drake reads OpenSim 4 files: open the model in "
                "OpenSim 4 and save it, or convert it with `opensim-cmd update-file "
                f"{self.path.name} new.osim`")
        for units_tag, expected in (("length_units", "meters"), ("force_units", "N")):
            units = model.findtext(units_tag)
            if units is not None and units.strip() not in (expected, "m", "newtons", "N"):
                raise self.fail(f"{where}/{units_tag}", f"units {units.strip()!r}; "
                                f"only {expected} are supported")
        for child in model:
            if child.tag in IGNORED_MODEL_CHILDREN:
                continue
            if child.tag in MUST_BE_EMPTY_SETS:
                for obj in self.objects(child):
                    self.unsupported(f"{where}/{child.tag}/{obj.tag}[{obj.get('name', '')}]",
                                     f"{obj.tag} in {child.tag}")
                continue
            if isinstance(child.tag, str):
                self.unsupported(f"{where}/{child.tag}", f"model element <{child.tag}>")
        gravity = (self.vector(model, "gravity", where, 3) if model.find("gravity") is not None
                   else np.array([0.0, -9.80665, 0.0]))
        bodies = self.read_bodies(model, where)
        ground = model.find("Ground")
        if ground is not None:
            self.read_wrap_objects(ground, GROUND, f"{where}/Ground")
        joints, coordinates = self.read_joints(model, where, bodies)
        muscles = self.read_muscles(model, where, bodies, coordinates)
        markers = self.read_markers(model, where, bodies)
        constraints = self.read_constraints(model, where, bodies, joints, coordinates)
        if self.skipped:
            warnings.warn(f"{self.path.name}: skipped unsupported elements: "
                          + "; ".join(self.skipped), stacklevel=3)
        return OsimModel(name=name, source=str(self.path), credits=model.findtext("credits", ""),
                         gravity=gravity, bodies=bodies, joints=joints, coordinates=coordinates,
                         muscles=muscles, markers=markers, skipped=list(self.skipped),
                         constraints=constraints, source_sha256=self.sha256,
                         wrap_objects=dict(self.wrap_objects))

    def read_bodies(self, model, where: str) -> dict[str, Body]:
        bodies: dict[str, Body] = {}
        body_set = model.find("BodySet")
        if body_set is None:
            raise self.fail(where, "missing <BodySet>")
        for element in self.objects(body_set):
            name = element.get("name", "")
            here = f"{where}/BodySet/objects/{element.tag}[{name}]"
            self.check_name(name, bodies, "body", here)
            if name == GROUND:
                raise self.fail(here, f"a body named {GROUND!r} (the name of OpenSim's ground)")
            if element.tag != "Body":
                self.unsupported(here, f"body type {element.tag}")
                continue
            for child in element:
                if isinstance(child.tag, str) and child.tag not in IGNORED_BODY_CHILDREN:
                    self.unsupported(f"{here}/{child.tag}", f"body element <{child.tag}>")
            self.read_wrap_objects(element, name, here)
            mass = self.number(element, "mass", here)
            inertia = self.vector(element, "inertia", here, 6, default=[0] * 6)
            bodies[name] = Body(
                problem=(str(self.fail(here, f"negative mass {mass}")) if mass < 0
                         else self.check_inertia(inertia, here)),
                name=name,
                mass=mass,
                mass_center=self.vector(element, "mass_center", here, 3, default=[0, 0, 0]),
                inertia=inertia,
            )
        return bodies

    def read_wrap_objects(self, element, body: str, where: str) -> None:
        """The wrap surfaces of a body's ``WrapObjectSet`` into ``self.wrap_objects``."""
        for wrap in self.objects(element.find("WrapObjectSet")):
            if not isinstance(wrap.tag, str):
                continue
            name = wrap.get("name", "")
            here = f"{where}/WrapObjectSet/objects/{wrap.tag}[{name}]"
            kind = WRAP_KINDS.get(wrap.tag)
            if kind is None:
                self.unsupported(here, f"wrap object type {wrap.tag} (known: "
                                 f"{', '.join(WRAP_KINDS)})")
                continue
            if not name:
                raise self.fail(here, "a wrap object without a name")
            if name in self.wrap_objects:
                raise self.fail(here, f"a second wrap object named {name!r} (the first is on "
                                f"body {self.wrap_objects[name].body!r}); paths name wrap "
                                "objects, so names must be unique")
            quadrant = self.text(wrap, "quadrant", here, default="all").strip()
            if quadrant not in QUADRANT_NAMES:
                raise self.fail(f"{here}/quadrant", f"quadrant {quadrant!r}; OpenSim's are "
                                "all, +x, -x, +y, -y, +z, -z (x, X and +X for +x, ...)")
            if kind == "cylinder":
                size = {"radius": self.number(wrap, "radius", here),
                        "length": self.number(wrap, "length", here)}
            elif kind == "sphere":
                size = {"radius": self.number(wrap, "radius", here)}
            elif kind == "ellipsoid":
                size = {"dimensions": [float(x) for x in
                                       self.vector(wrap, "dimensions", here, 3)]}
            else:
                size = {"inner_radius": self.number(wrap, "inner_radius", here),
                        "outer_radius": self.number(wrap, "outer_radius", here)}
            for key, value in size.items():
                values = value if isinstance(value, list) else [value]
                if not all(math.isfinite(v) and v > 0.0 for v in values):
                    raise self.fail(f"{here}/{key}", f"{key} {value!r}: must be positive")
            if kind == "torus" and not size["inner_radius"] < size["outer_radius"]:
                raise self.fail(here, f"inner_radius {size['inner_radius']!r} is not below "
                                f"outer_radius {size['outer_radius']!r}")
            self.wrap_objects[name] = WrapObject(
                name=name, kind=kind, body=body,
                translation=self.vector(wrap, "translation", here, 3, default=[0, 0, 0]),
                rotation=self.vector(wrap, "xyz_body_rotation", here, 3, default=[0, 0, 0]),
                quadrant=QUADRANT_NAMES[quadrant],
                active=self.boolean(wrap, "active", here, True),
                size=size)

    def read_path_wraps(self, path, muscle: str, n_points: int, where: str) -> tuple:
        """A GeometryPath's ``PathWrapSet`` (``PathWrap``: wrap object, method, range)."""
        wraps = []
        for element in self.objects(path.find("PathWrapSet")):
            if not isinstance(element.tag, str):
                continue
            here = (f"{where}/GeometryPath/PathWrapSet/objects/{element.tag}"
                    f"[{element.get('name', '')}]")
            if element.tag != "PathWrap":
                raise _WholeMuscleError(here, f"path wrap element {element.tag} (a "
                                        "PathWrapSet holds PathWrap elements, each naming a "
                                        "wrap object)")
            obj = self.text(element, "wrap_object", here).strip()
            if obj not in self.wrap_objects:
                raise self.fail(here, f"muscle {muscle!r} wraps over {obj!r}, which no body's "
                                "WrapObjectSet defines (or its type is not supported)")
            method = self.text(element, "method", here, default="hybrid").strip().lower()
            if method == "unassigned":
                method = "hybrid"
            if method not in ("hybrid", "midpoint", "axial"):
                raise self.fail(f"{here}/method", f"method {method!r}; OpenSim's are hybrid, "
                                "midpoint and axial")
            rng = (self.vector(element, "range", here, 2, default=[-1, -1])
                   if element.find("range") is not None else np.array([-1.0, -1.0]))
            if not all(float(r).is_integer() for r in rng):
                raise self.fail(f"{here}/range", f"range {rng.tolist()}: point numbers must be "
                                "integers")
            first, last = int(rng[0]), int(rng[1])
            for r in (first, last):
                if r > n_points:
                    raise self.fail(f"{here}/range", f"range [{first} {last}] names point {r}; "
                                    f"muscle {muscle!r} has {n_points} path points")
            if first >= 1 and last >= 1 and first > last:
                raise self.fail(f"{here}/range", f"range [{first} {last}] is reversed")
            wraps.append(PathWrap(element.get("name", ""), obj, method, (first, last)))
        return tuple(wraps)

    def frame_reference(self, text: str, frames: dict[str, Frame], bodies, where: str) -> Frame:
        """A joint's socket: an offset frame of the joint, a body, or ground."""
        ref = text.strip()
        if ref in frames:
            return frames[ref]
        body = ref.rsplit("/", 1)[-1]
        if body == GROUND or ref in ("/ground", "ground"):
            return Frame(GROUND, GROUND, np.zeros(3), np.zeros(3))
        if body in bodies:
            return Frame(body, body, np.zeros(3), np.zeros(3))
        raise self.fail(where, f"frame {ref!r} is neither an offset frame of the joint, "
                               "a body, nor ground")

    def body_of(self, ref: str, bodies, where: str) -> str:
        body = ref.strip().rsplit("/", 1)[-1]
        if body == GROUND:
            return GROUND
        if body not in bodies:
            raise self.fail(where, f"unknown body {body!r} (known: {', '.join(bodies)})")
        return body

    def read_joints(self, model, where, bodies):
        joints: list[Joint] = []
        coordinates: dict[str, Coordinate] = {}
        joint_set = model.find("JointSet")
        for element in self.objects(joint_set):
            name = element.get("name", "")
            here = f"{where}/JointSet/objects/{element.tag}[{name}]"
            self.check_name(name, {j.name for j in joints}, "joint", here)
            problem = None
            if element.tag not in SUPPORTED_JOINTS:
                # Only a kept joint's problem stops the import (drake_model.build_spec).
                problem = str(self.fail(here, f"joint type {element.tag} is not supported by "
                                              f"srs-drake (supported: "
                                              f"{', '.join(SUPPORTED_JOINTS)}); leaving the "
                                              "joint out would change the model"))
            frames = {}
            for f in element.findall("frames/*"):
                fhere = f"{here}/frames/{f.tag}[{f.get('name')}]"
                if f.tag != "PhysicalOffsetFrame":
                    raise self.fail(fhere, f"frame type {f.tag} is not supported by srs-drake; "
                                           "leaving it out would change the joint")
                frames[f.get("name")] = Frame(
                    name=f.get("name"),
                    body=self.body_of(self.text(f, "socket_parent", fhere), bodies, fhere),
                    translation=self.vector(f, "translation", fhere, 3, default=[0, 0, 0]),
                    orientation=self.vector(f, "orientation", fhere, 3, default=[0, 0, 0]),
                )
            parent = self.frame_reference(self.text(element, "socket_parent_frame", here), frames,
                                          bodies, here)
            child = self.frame_reference(self.text(element, "socket_child_frame", here), frames,
                                         bodies, here)
            coords = []
            for c in element.findall("coordinates/Coordinate"):
                cname = c.get("name", "")
                chere = f"{here}/coordinates/Coordinate[{cname}]"
                self.check_name(cname, coordinates, "coordinate", chere)
                if self.boolean(c, "prescribed", chere, False):
                    self.unsupported(chere, "a prescribed coordinate")
                rng = self.vector(c, "range", chere, 2, default=[-math.pi, math.pi])
                coords.append(cname)
                coordinates[cname] = Coordinate(
                    name=cname, joint=name,
                    default_value=self.number(c, "default_value", chere, default=0.0),
                    range=(float(rng[0]), float(rng[1])),
                    locked=self.boolean(c, "locked", chere, False),
                    clamped=self.boolean(c, "clamped", chere, False),
                    motion_type="rotational",
                )
            try:
                axes = self.joint_axes(element, here, coords, coordinates)
            except OsimImportError as err:
                # A joint srs-drake cannot model stops the import only if kept.
                problem, axes = problem or str(err), []
            joints.append(Joint(name=name, kind=element.tag, parent=parent, child=child,
                                coordinates=tuple(coords), axes=tuple(axes), problem=problem))
        if not joints:
            raise self.fail(where, "no joints")
        return joints, coordinates

    def joint_axes(self, element, here: str, coords: list[str], coordinates) -> list:
        """A joint's axes (CustomJoint: its SpatialTransform; FIXED_AXIS_JOINTS); marks
        coordinates driving a translation translational."""
        axes: list[TransformAxis] = []
        if element.tag == "CustomJoint":
            st = element.find("SpatialTransform")
            if st is None:
                raise self.fail(here, "CustomJoint without <SpatialTransform>")
            for ta in st.findall("TransformAxis"):
                ahere = f"{here}/SpatialTransform/TransformAxis[{ta.get('name')}]"
                axis = self.vector(ta, "axis", ahere, 3)
                norm = np.linalg.norm(axis)
                if norm == 0:
                    raise self.fail(ahere, "zero axis")
                names = tuple((ta.findtext("coordinates") or "").split())
                for n in names:
                    if n not in coords:
                        raise self.fail(ahere, f"unknown coordinate {n!r}")
                fn_elements = [c for c in ta if c.tag not in ("coordinates", "axis")
                               and isinstance(c.tag, str)]
                if len(fn_elements) == 1:
                    fn = self.function(fn_elements[0], ahere)
                elif not fn_elements:
                    fn = LinearFunction(1.0, 0.0) if names else Constant(0.0)
                else:
                    raise self.fail(ahere, "more than one function")
                if fn is None:
                    continue
                axes.append(TransformAxis(ta.get("name"), axis / norm, names, fn))
                if not ta.get("name", "").startswith("rotation"):
                    for n in names:
                        # A coordinate that drives a translation linearly is
                        # translational; one driving a rotation stays rotational.
                        if isinstance(fn, LinearFunction) and not any(
                                n in a.coordinates for a in axes if a.is_rotation):
                            coordinates[n] = _with_motion(coordinates[n], "translational")
        elif element.tag == "PinJoint" and len(coords) != 1:
            raise self.fail(here, f"PinJoint needs one coordinate, has {len(coords)}")
        elif element.tag in FIXED_AXIS_JOINTS:
            spec = FIXED_AXIS_JOINTS[element.tag]
            if len(coords) != len(spec):
                raise self.fail(here, f"{element.tag} needs {len(spec)} coordinates, has "
                                      f"{len(coords)}")
            for cname, (axis_name, axis) in zip(coords, spec):
                axes.append(TransformAxis(axis_name, np.array(axis), (cname,),
                                          LinearFunction(1.0, 0.0)))
                if axis_name.startswith("translation"):
                    coordinates[cname] = _with_motion(coordinates[cname], "translational")
        return axes

    def read_path_point(self, element, where, bodies, coordinates) -> PathPoint | None:
        name = element.get("name", "")
        here = f"{where}/{element.tag}[{name}]"
        frame = element.findtext("socket_parent_frame") or element.findtext("body")
        if frame is None:
            raise self.fail(here, "path point without <socket_parent_frame>")
        body = self.body_of(frame, bodies, here)
        if element.tag == "PathPoint":
            return PathPoint(name, "fixed", body, self.vector(element, "location", here, 3))
        if element.tag == "ConditionalPathPoint":
            coord = self._coordinate(self.text(element, "socket_coordinate", here), coordinates,
                                     here)
            rng = self.vector(element, "range", here, 2)
            return PathPoint(name, "conditional", body, self.vector(element, "location", here, 3),
                             coordinate=coord, range=(float(rng[0]), float(rng[1])))
        if element.tag == "MovingPathPoint":
            coords, fns = [], []
            for axis in "xyz":
                coord = self._coordinate(self.text(element, f"socket_{axis}_coordinate", here),
                                         coordinates, here)
                loc = element.find(f"{axis}_location")
                if loc is None:
                    raise self.fail(here, f"missing <{axis}_location>")
                fn = self.function_child(loc, f"{here}/{axis}_location")
                if fn is None:
                    return None
                coords.append(coord)
                fns.append(fn)
            defaults = [coordinates[c].default_value for c in coords]
            location = np.array([float(f.value(d)) for f, d in zip(fns, defaults)])
            return PathPoint(name, "moving", body, location, moving_coordinates=tuple(coords),
                             functions=tuple(fns))
        raise _WholeMuscleError(here, f"path point type {element.tag}")

    def _coordinate(self, ref: str, coordinates, where: str) -> str:
        name = ref.strip().rsplit("/", 1)[-1]
        if name not in coordinates:
            raise self.fail(where, f"unknown coordinate {name!r}")
        return name

    def read_muscles(self, model, where, bodies, coordinates) -> list[Muscle]:
        muscles = []
        for element in self.objects(model.find("ForceSet")):
            name = element.get("name", "")
            here = f"{where}/ForceSet/objects/{element.tag}[{name}]"
            path = element.find("GeometryPath")
            if path is None or any(element.find(t) is None for t in MUSCLE_REQUIRED):
                self.unsupported(here, f"force element {element.tag} (not a muscle)")
                continue
            if element.tag not in MUSCLE_CLASS_MAPPING:
                self.unsupported(here, f"muscle class {element.tag} (muscle {name!r}; known "
                                 f"classes: {', '.join(MUSCLE_CLASS_MAPPING)})")
                continue
            try:
                points = []
                elements = [p for p in self.objects(path.find("PathPointSet"))
                            if isinstance(p.tag, str)]
                for p in elements:
                    point = self.read_path_point(p, f"{here}/GeometryPath/PathPointSet/objects",
                                                 bodies, coordinates)
                    if point is not None:
                        points.append(point)
                wraps = self.read_path_wraps(path, name, len(elements), here)
                if len(points) != len(elements) and any(w.range != (-1, -1) for w in wraps):
                    raise _WholeMuscleError(f"{here}/GeometryPath", "a path point left out "
                                            "of a path whose wrap ranges number its points")
            except _WholeMuscleError as problem:
                # Never a muscle with part of its path: the whole muscle, or an error.
                self.unsupported(problem.where, f"{problem.what} of muscle {name!r} (with "
                                 "--skip-unsupported the whole muscle is left out)")
                continue
            if len(points) < 2:
                raise self.fail(here, f"path has {len(points)} point(s); at least 2 needed")
            applies = True
            if element.find("appliesForce") is not None:
                applies = self.boolean(element, "appliesForce", here, True)
            elif element.find("isDisabled") is not None:
                applies = not self.boolean(element, "isDisabled", here, False)
            muscles.append(Muscle(
                name=name,
                opensim_class=element.tag,
                max_isometric_force=self.number(element, "max_isometric_force", here),
                optimal_fiber_length=self.number(element, "optimal_fiber_length", here),
                tendon_slack_length=self.number(element, "tendon_slack_length", here),
                pennation_angle_at_optimal=self.number(element, "pennation_angle_at_optimal",
                                                       here, default=0.0),
                max_contraction_velocity=self.number(
                    element, VMAX_PROPERTY.get(element.tag, "max_contraction_velocity"), here,
                    default=10.0),
                path=tuple(points),
                wraps=wraps,
                applies_force=applies,
                rigid_tendon=element.tag == "RigidTendonMuscle" or self.boolean(
                    element, "ignore_tendon_compliance", here, False),
            ))
        deprecated: dict[str, list[str]] = {}
        for m in muscles:
            if m.opensim_class in DEPRECATED_MUSCLE_CLASSES:
                deprecated.setdefault(m.opensim_class, []).append(m.name)
        for cls, names in deprecated.items():
            warnings.warn(f"{self.path.name}: {len(names)} muscle(s) of the deprecated OpenSim "
                          f"class {cls} ({', '.join(names)}) mapped to srs-drake's muscle: "
                          f"{MUSCLE_CLASS_MAPPING[cls]}", stacklevel=4)
        return muscles

    def read_markers(self, model, where, bodies) -> list[Marker]:
        markers = []
        for element in self.objects(model.find("MarkerSet")):
            name = element.get("name", "")
            here = f"{where}/MarkerSet/objects/{element.tag}[{name}]"
            frame = element.findtext("socket_parent_frame") or element.findtext("body")
            if frame is None:
                raise self.fail(here, "marker without <socket_parent_frame>")
            markers.append(Marker(name, self.body_of(frame, bodies, here),
                                  self.vector(element, "location", here, 3)))
        return markers


    def read_constraints(self, model, where, bodies, joints, coordinates) -> list[Constraint]:
        """What each ConstraintSet element ties together (module doc); nothing is left out
        here: ``build_spec`` decides, knowing the kept bodies and the locks."""
        constraints = []
        for element in self.objects(model.find("ConstraintSet")):
            if not isinstance(element.tag, str):
                continue
            name = element.get("name", "")
            here = f"{where}/ConstraintSet/objects/{element.tag}[{name}]"
            if element.find("isEnforced") is not None:
                enforced = self.boolean(element, "isEnforced", here, True)
            else:
                enforced = not self.boolean(element, "isDisabled", here, False)
            common = {"name": name, "kind": element.tag, "where": here, "enforced": enforced}
            if element.find("dependent_coordinate_name") is not None:
                dependent = self._coordinate(self.text(element, "dependent_coordinate_name",
                                                       here), coordinates, here)
                independent = tuple(self._coordinate(n, coordinates, here) for n in self.text(
                    element, "independent_coordinate_names", here).split())
                function = None
                fn_element = element.find("coupled_coordinates_function")
                if fn_element is not None and len(independent) == 1:
                    try:
                        function = self.function_child(fn_element, here)
                    except OsimImportError:
                        function = None  # only used to suggest a lock value
                constraints.append(Constraint(
                    **common, dependent=dependent, independent=independent, function=function,
                    scale_factor=self.number(element, "scale_factor", here, default=1.0)))
                continue
            constraints.append(Constraint(**common, bodies=self._constraint_bodies(
                element, bodies, joints)))
        return constraints

    @staticmethod
    def _constraint_bodies(element, bodies, joints) -> tuple[str, ...] | None:
        """The bodies a constraint's sockets name (through its own offset frames, a body's or
        a joint's frames); None when there are none or one cannot be resolved."""
        own = {f.get("name"): (f.findtext("socket_parent") or "").strip()
               for f in element.findall("frames/*")}
        joint_frames = {(j.name, f.name): f.body for j in joints for f in (j.parent, j.child)}

        def resolve(ref: str, depth: int = 0) -> str | None:
            ref = ref.strip()
            parts = [p for p in ref.split("/") if p]
            if not parts:
                return None
            last = parts[-1]
            if last in own and depth < 5 and (len(parts) == 1 or own[last] != ref):
                return resolve(own[last], depth + 1)
            if last == GROUND:
                return GROUND
            if len(parts) >= 2 and parts[-2] == "bodyset" and last in bodies:
                return last
            if len(parts) == 1 and last in bodies:
                return last
            if len(parts) >= 3 and parts[-3] == "bodyset" and parts[-2] in bodies:
                return parts[-2]  # a frame attached to a body
            if len(parts) >= 3 and parts[-3] == "jointset":
                return joint_frames.get((parts[-2], last))
            return None

        refs = [c.text or "" for c in element if isinstance(c.tag, str)
                and (c.tag.startswith("socket_") or c.tag in CONSTRAINT_BODY_TAGS)]
        found = [resolve(r) for r in refs]
        if not found or any(b is None for b in found):
            return None
        return tuple(dict.fromkeys(found))


def _with_motion(coordinate: Coordinate, motion: str) -> Coordinate:
    import dataclasses

    return dataclasses.replace(coordinate, motion_type=motion)


def read_osim(path: str | Path, *, skip_unsupported: bool = False) -> OsimModel:
    """Read an OpenSim 4 model file (module doc for what is supported)."""
    return _Reader(Path(path), skip_unsupported).read()
