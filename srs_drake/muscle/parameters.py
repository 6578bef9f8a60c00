"""Per-muscle parameters of ``MuscleTendonUnits``, with their validation.

``MuscleParameters`` holds one array per parameter, one entry per muscle, in
SI units (SPEC section 2). ``PARAMETER_FIELDS`` lists them in the order in
which ``MuscleTendonUnits`` declares its numeric parameters.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from srs_drake.errors import SrsDrakeError, shown
from srs_drake.muscle.curves import DEFAULT_CURVE_SET, DEFAULT_TENDON_STIFFNESS, get_curve_set
from srs_drake.muscle.srs import SRS_DELTA, SRS_GAMMA

DEFAULT_MIN_ACTIVATION = 0.01
"""Floor of the activation used by the contractile element (see mechanics)."""


class ParameterField(NamedTuple):
    name: str
    symbol: str
    unit: str
    description: str


PARAMETER_FIELDS: tuple[ParameterField, ...] = (
    ParameterField("max_isometric_force", "F0", "N", "maximum isometric force"),
    ParameterField("optimal_fiber_length", "lM0", "m", "optimal fiber length"),
    ParameterField("tendon_slack_length", "lTs", "m", "tendon slack length"),
    ParameterField("pennation_angle_at_optimal", "alpha0", "rad",
                   "pennation angle at the optimal fiber length"),
    ParameterField("max_contraction_velocity", "vmax", "lM0/s", "maximum contraction velocity"),
    ParameterField("tendon_stiffness", "kT", "1", "tendon force-length shape factor"),
    ParameterField("srs_gamma", "gamma", "1", "SRS constant (0 switches SRS off)"),
    ParameterField("srs_delta", "delta", "1", "SRS critical normalized stretch"),
    ParameterField("srs_reference_fiber_length", "lM_ref", "m",
                   "fiber length at perturbation onset (SRS reference)"),
    ParameterField("onset_activation", "a_b", "1", "activation at perturbation onset"),
    ParameterField("min_activation", "a_min", "1",
                   "floor of the contractile element's activation"),
)
FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in PARAMETER_FIELDS)


@dataclasses.dataclass(frozen=True)
class MuscleParameters:
    """Parameters of N muscle-tendon units (arrays of shape (N,)).

    ``srs_smoothing_width`` is shared by all muscles: 0 selects the exact
    piecewise SRS law, a positive value the smooth law of that width
    (``srs.srs_stretch_smooth``). ``curve_set`` names the tendon and passive
    curves (``curves.CURVE_SETS``; default ``degroote2016``, SPEC 2.1).

    This is the package's one parameter type. Constructed normally, its
    fields are validated float arrays; ``with_values`` makes an unvalidated
    copy whose fields may be any arrays that broadcast against the inputs
    (AutoDiffXd values in a Drake Context, one muscle's values against many
    knots, the SRS reference of one march), for the numerical kernels.
    """

    names: tuple[str, ...]
    max_isometric_force: np.ndarray
    optimal_fiber_length: np.ndarray
    tendon_slack_length: np.ndarray
    pennation_angle_at_optimal: np.ndarray
    max_contraction_velocity: np.ndarray
    tendon_stiffness: np.ndarray
    srs_gamma: np.ndarray
    srs_delta: np.ndarray
    srs_reference_fiber_length: np.ndarray
    onset_activation: np.ndarray
    min_activation: np.ndarray
    srs_smoothing_width: float = 0.0
    curve_set: str = DEFAULT_CURVE_SET

    def __post_init__(self) -> None:
        names = tuple(self.names)
        object.__setattr__(self, "names", names)
        n = len(names)
        if n == 0:
            raise SrsDrakeError("MuscleParameters: at least one muscle is needed")
        if len(set(names)) != n:
            dupes = sorted({x for x in names if names.count(x) > 1})
            raise SrsDrakeError(f"MuscleParameters: duplicate muscle names {dupes}")
        for name in FIELD_NAMES:
            value = np.array(getattr(self, name), dtype=float)
            if value.ndim == 0:
                value = np.full(n, float(value))
            if value.shape != (n,):
                raise SrsDrakeError(
                    f"MuscleParameters: {name} has shape {value.shape}, expected ({n},) "
                    f"for muscles {list(names)}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "srs_smoothing_width", float(self.srs_smoothing_width))
        object.__setattr__(self, "curve_set", get_curve_set(self.curve_set).name)
        validate_parameters(self)

    def with_values(self, **arrays) -> MuscleParameters:
        """An unvalidated copy with some fields replaced by arbitrary arrays (class doc).

        Not for user input: nothing is checked or converted.
        """
        unknown = set(arrays) - set(FIELD_NAMES) - {"srs_smoothing_width", "curve_set"}
        if unknown:
            raise SrsDrakeError(f"MuscleParameters: unknown parameter(s) {sorted(unknown)}")
        new = object.__new__(MuscleParameters)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(arrays)
        return new

    def variant(self, *, srs: bool = True, tendon_stiffness_scale: float = 1.0,
                srs_smoothing_width: float | None = None,
                curve_set: str | None = None) -> MuscleParameters:
        """The model variant of an analysis: SRS off (``gamma = 0``) unless ``srs``,
        tendon stiffness scaled, and the SRS smoothing width and curve set if given."""
        changes: dict = {"tendon_stiffness": self.tendon_stiffness * tendon_stiffness_scale}
        if not srs:
            changes["srs_gamma"] = 0.0
        if srs_smoothing_width is not None:
            changes["srs_smoothing_width"] = srs_smoothing_width
        if curve_set is not None:
            changes["curve_set"] = curve_set
        return self.replace(**changes)

    @property
    def size(self) -> int:
        return len(self.names)

    @classmethod
    def create(
        cls,
        names: Sequence[str],
        max_isometric_force,
        optimal_fiber_length,
        tendon_slack_length,
        pennation_angle_at_optimal=0.0,
        max_contraction_velocity=10.0,
        tendon_stiffness=DEFAULT_TENDON_STIFFNESS,
        srs_gamma=SRS_GAMMA,
        srs_delta=SRS_DELTA,
        srs_reference_fiber_length=None,
        onset_activation=0.0,
        min_activation=DEFAULT_MIN_ACTIVATION,
        srs_smoothing_width: float = 0.0,
        curve_set: str = DEFAULT_CURVE_SET,
    ) -> MuscleParameters:
        """Parameters with the package defaults for everything not given.

        The SRS reference defaults to the optimal fiber length and the onset
        activation to 0 until ``equilibrate`` captures both.
        """
        if srs_reference_fiber_length is None:
            srs_reference_fiber_length = optimal_fiber_length
        return cls(
            names=tuple(names),
            max_isometric_force=max_isometric_force,
            optimal_fiber_length=optimal_fiber_length,
            tendon_slack_length=tendon_slack_length,
            pennation_angle_at_optimal=pennation_angle_at_optimal,
            max_contraction_velocity=max_contraction_velocity,
            tendon_stiffness=tendon_stiffness,
            srs_gamma=srs_gamma,
            srs_delta=srs_delta,
            srs_reference_fiber_length=srs_reference_fiber_length,
            onset_activation=onset_activation,
            min_activation=min_activation,
            srs_smoothing_width=srs_smoothing_width,
            curve_set=curve_set,
        )

    def replace(self, **changes) -> MuscleParameters:
        """A copy with some fields changed (scalars broadcast to all muscles)."""
        if "names" in changes:
            raise SrsDrakeError("MuscleParameters.replace: names label the values and cannot "
                                "be replaced (that would relabel one muscle's values as "
                                "another's); use select(names) or MuscleParameters.create")
        unknown = set(changes) - set(FIELD_NAMES) - {"srs_smoothing_width", "curve_set"}
        if unknown:
            raise SrsDrakeError(f"MuscleParameters: unknown parameter(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def as_key(self) -> bytes:
        """Bytes that differ exactly when two parameter sets differ (a cache key)."""
        values = np.concatenate([np.asarray(getattr(self, f), dtype=float)
                                 for f in FIELD_NAMES])
        return repr((self.names, self.srs_smoothing_width, self.curve_set)).encode() + \
            values.tobytes()

    def index(self, muscle: str) -> int:
        """Position of a muscle by name."""
        try:
            return self.names.index(muscle)
        except ValueError:
            raise SrsDrakeError(
                f"unknown muscle {muscle!r}; known muscles: {', '.join(self.names)}"
            ) from None

    def select(self, muscles: Sequence[str]) -> MuscleParameters:
        """The parameters of a subset of muscles, in the order given."""
        idx = [self.index(m) for m in muscles]
        return MuscleParameters(
            names=tuple(muscles),
            **{name: getattr(self, name)[idx] for name in FIELD_NAMES},
            srs_smoothing_width=self.srs_smoothing_width,
            curve_set=self.curve_set,
        )

    def as_dict(self) -> dict:
        """JSON-friendly view: ``{"names": [...], field: [...], ...}``."""
        out: dict = {"names": list(self.names)}
        for name in FIELD_NAMES:
            out[name] = getattr(self, name).tolist()
        out["srs_smoothing_width"] = self.srs_smoothing_width
        out["curve_set"] = self.curve_set
        return out


def _bad(names: Sequence[str], mask: np.ndarray, field: str, rule: str, values) -> SrsDrakeError:
    i = int(np.flatnonzero(mask)[0])
    others = int(mask.sum()) - 1
    more = f" (and {others} more muscle(s))" if others else ""
    return SrsDrakeError(f"muscle {names[i]!r}: {field} {rule}, got {shown(values[i])}{more}")


def validate_parameters(p: MuscleParameters) -> None:
    """Raise ``SrsDrakeError`` naming the muscle and parameter of the first bad value."""
    rules = (
        ("max_isometric_force", lambda x: x > 0, "must be positive"),
        ("optimal_fiber_length", lambda x: x > 0, "must be positive"),
        ("tendon_slack_length", lambda x: x > 0, "must be positive"),
        ("pennation_angle_at_optimal", lambda x: (x >= 0) & (x < math.pi / 2),
         "must be in [0, pi/2) rad"),
        ("max_contraction_velocity", lambda x: x > 0, "must be positive"),
        ("tendon_stiffness", lambda x: x > 0, "must be positive"),
        ("srs_gamma", lambda x: x >= 0, "must be non-negative (0 switches SRS off)"),
        ("srs_delta", lambda x: x > 0, "must be positive"),
        ("srs_reference_fiber_length", lambda x: x > 0, "must be positive"),
        ("onset_activation", lambda x: (x >= 0) & (x <= 1), "must be in [0, 1]"),
        ("min_activation", lambda x: (x > 0) & (x < 1), "must be in (0, 1)"),
    )
    for field, ok, rule in rules:
        values = getattr(p, field)
        finite = np.isfinite(values)
        if not finite.all():
            raise _bad(p.names, ~finite, field, "must be finite", values)
        good = ok(values)
        if not good.all():
            raise _bad(p.names, ~good, field, rule, values)
    w = p.srs_smoothing_width
    if not (math.isfinite(w) and w >= 0):
        raise SrsDrakeError(f"srs_smoothing_width must be finite and >= 0, got {shown(w)}")
