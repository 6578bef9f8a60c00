"""``MuscleTendonUnits``: N Hill-type muscle-tendon units with SRS as one Drake LeafSystem.

Ports (all vectors of N, one entry per muscle, in ``muscle_names()`` order)::

    activation   [1]   ->  +-------------------+ ->  tendon_force            [N]
    mtu_length   [m]   ->  | MuscleTendonUnits | ->  normalized_tendon_force [1]
    mtu_velocity [m/s] ->  |  state: F~T (N)   | ->  tendon_length           [m]
                           +-------------------+ ->  fiber_length            [m]
                                                 ->  fiber_velocity          [m/s]
                                                 ->  pennation_angle         [rad]
                                                 ->  active_fiber_force      [N]
                                                 ->  passive_fiber_force     [N]
                                                 ->  srs_force               [N]
                                                 ->  srs_fiber_stretch       [1]

The continuous state is the normalized tendon force ``F~T`` of each muscle;
``dF~T/dt`` is the explicit dynamics of ``mechanics.explicit_dynamics``
(SPEC 2.4). Fiber forces are along the fiber; the tendon force is their sum
times ``cos(alpha)``. ``srs_fiber_stretch`` is ``(lM - lM_ref) / lM0``.
``tendon_force``, ``normalized_tendon_force`` and ``tendon_length`` depend on
the state and parameters only (no direct feedthrough from the inputs), so a
Diagram may feed the tendon force back into the MTU length without an
algebraic loop.

Every parameter of ``MuscleParameters`` lives in the Context, in one numeric
parameter vector (like Drake's own named parameter vectors): N values per
field in the order of ``parameters.FIELD_NAMES``, then the shared SRS
smoothing width and the index of the curve set in ``curves.CURVE_SET_NAMES``.
One system serves many parameter sets: ``set_parameters(context, srs_gamma=0)``
switches SRS off, ``set_parameters(context, tendon_stiffness=70)`` doubles the
tendon stiffness, ``set_parameters(context, curve_set="opensim4.6")`` swaps the
tendon and passive curves.

Scalar types: float, AutoDiffXd and Expression (``TemplateSystem``). The
AutoDiffXd time derivatives use the analytic partials of
``mechanics.explicit_dynamics`` (vectorized numpy) whenever the parameters
carry no gradients; otherwise, and for Expression, its scalar-generic path.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle import mechanics
from srs_drake.muscle._ops import float_values as _float_values
from srs_drake.muscle.curves import CURVE_SET_NAMES
from srs_drake.muscle.parameters import FIELD_NAMES, MuscleParameters
from srs_drake.muscle.validation import as_muscle_vector, check_finite, check_inputs
from srs_drake.templates import instantiate

INPUT_PORTS = ("activation", "mtu_length", "mtu_velocity")
# Outputs that depend on the state and parameters only (no direct feedthrough).
STATE_OUTPUT_PORTS = ("tendon_force", "normalized_tendon_force", "tendon_length")
OUTPUT_PORTS = (
    *STATE_OUTPUT_PORTS,
    "fiber_length",
    "fiber_velocity",
    "pennation_angle",
    "active_fiber_force",
    "passive_fiber_force",
    "srs_force",
    "srs_fiber_stretch",
)


def _pack(parameters: MuscleParameters) -> np.ndarray:
    """The Context's parameter vector (layout in the module doc)."""
    return np.concatenate(
        [getattr(parameters, name) for name in FIELD_NAMES]
        + [[parameters.srs_smoothing_width, CURVE_SET_NAMES.index(parameters.curve_set)]]
    )


def _unpack(defaults: MuscleParameters, values: np.ndarray) -> MuscleParameters:
    """An unvalidated ``MuscleParameters`` view of a packed vector (floats or AutoDiffXd);
    the shared smoothing width and curve set are read as floats (they select laws)."""
    n = defaults.size
    fields = {name: values[k * n:(k + 1) * n] for k, name in enumerate(FIELD_NAMES)}
    tail = _float_values(values[len(FIELD_NAMES) * n:])
    return defaults.with_values(**fields, srs_smoothing_width=float(tail[0]),
                                curve_set=CURVE_SET_NAMES[int(round(tail[1]))])


def _output_value(name: str, sol: mechanics.MuscleSolution, p):
    if name == "fiber_length":
        return sol.fiber_length
    if name == "fiber_velocity":
        return sol.fiber_velocity
    if name == "pennation_angle":
        return np.arcsin(sol.sin_pennation)
    if name == "active_fiber_force":
        return (p.max_isometric_force * sol.contractile_activation * sol.active_force_length
                * sol.force_velocity)
    if name == "passive_fiber_force":
        return p.max_isometric_force * sol.passive_force
    if name == "srs_force":
        return p.max_isometric_force * sol.srs_force
    if name == "srs_fiber_stretch":
        return (sol.fiber_length - p.srs_reference_fiber_length) / p.optimal_fiber_length
    raise KeyError(name)


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("MuscleTendonUnits_", scope=sys.modules[__name__])
def MuscleTendonUnits_(T):
    is_float = T is float
    is_autodiff = T is AutoDiffXd

    class Impl(LeafSystem_[T]):
        """N muscle-tendon units with short-range stiffness (module doc)."""

        def _construct(self, parameters: MuscleParameters, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(parameters, MuscleParameters):
                raise TypeError("MuscleTendonUnits needs a MuscleParameters")
            self._defaults = parameters
            n = parameters.size
            self._n = n

            def vector(values):
                return BasicVector_[T]([T(float(v)) for v in values])

            self._parameter_index = self.DeclareNumericParameter(vector(_pack(parameters)))
            self._state_index = self.DeclareContinuousState(
                vector(np.zeros(n)), num_q=0, num_v=0, num_z=n
            )
            self._inputs = [self.DeclareVectorInputPort(name, n) for name in INPUT_PORTS]
            self._solution_cache = self.DeclareCacheEntry(
                "muscle solution",
                ValueProducer(
                    allocate=lambda: AbstractValue.Make(object()),
                    calc=self._calc_solution,
                ),
                {self.all_sources_ticket()},
            )
            state_only = {self.xc_ticket(), self.pn_ticket()}
            for name in STATE_OUTPUT_PORTS:
                self.DeclareVectorOutputPort(name, n, self._make_state_output_calc(name),
                                             prerequisites_of_calc=state_only)
            ticket = {self._solution_cache.ticket()}
            for name in OUTPUT_PORTS[len(STATE_OUTPUT_PORTS):]:
                self.DeclareVectorOutputPort(
                    name, n, self._make_output_calc(name), prerequisites_of_calc=ticket
                )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._defaults, converter=converter)

        # -- introspection -------------------------------------------------
        def muscle_names(self) -> tuple[str, ...]:
            return self._defaults.names

        def num_muscles(self) -> int:
            return self._n

        def default_muscle_parameters(self) -> MuscleParameters:
            return self._defaults

        def parameter_index(self) -> int:
            """Index of the packed numeric-parameter vector in the Context (layout
            in the class doc)."""
            return self._parameter_index

        # -- parameters in the Context -------------------------------------
        def _read_parameters(self, context) -> MuscleParameters:
            vec = context.get_numeric_parameter(self._parameter_index)
            return _unpack(self._defaults, vec.get_value() if is_float else vec.CopyToVector())

        def get_parameters(self, context) -> MuscleParameters:
            """The Context's parameters as a validated (float) ``MuscleParameters``."""
            values = _float_values(
                context.get_numeric_parameter(self._parameter_index).CopyToVector()
            )
            p = _unpack(self._defaults, values)
            return MuscleParameters(
                names=self._defaults.names,
                **{name: getattr(p, name) for name in FIELD_NAMES},
                srs_smoothing_width=p.srs_smoothing_width,
                curve_set=p.curve_set,
            )

        def set_parameters(self, context, parameters: MuscleParameters | None = None,
                           **changes) -> MuscleParameters:
            """Write parameters into the Context, validated first.

            Either a whole ``MuscleParameters`` (with the same muscle names) or
            keyword changes to the Context's current values (scalars broadcast
            to all muscles), e.g. ``set_parameters(context, srs_gamma=0.0)``.
            Nothing is written unless every value passes validation.
            """
            base = parameters if parameters is not None else self.get_parameters(context)
            if tuple(base.names) != self._defaults.names:
                raise SrsDrakeError(
                    f"muscle names {list(base.names)} do not match the system's "
                    f"{list(self._defaults.names)}"
                )
            new = base.replace(**changes) if changes else base
            context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
                _to_T(T, _pack(new))
            )
            return new

        # -- state ---------------------------------------------------------
        def set_normalized_tendon_force(self, context, value) -> None:
            """Set the state (validated: one finite value per muscle)."""
            arr = as_muscle_vector(_float_values(value), self._defaults.names,
                                   "normalized_tendon_force")
            check_finite(arr, self._defaults.names, "normalized_tendon_force")
            context.get_mutable_continuous_state_vector().SetFromVector(_to_T(T, arr))

        # -- computations --------------------------------------------------
        def _read_inputs(self, context):
            return [port.Eval(context) for port in self._inputs]

        def _check(self, F, a, lMT, vMT, p):
            values = [F, a, lMT, vMT] if is_float else [_float_values(x)
                                                        for x in (F, a, lMT, vMT)]
            if any(v is None for v in values):
                return  # symbolic: nothing to check
            pf = p if is_float else p.with_values(
                **{name: _float_values(getattr(p, name)) for name in FIELD_NAMES})
            check_inputs(self._defaults.names, pf, normalized_tendon_force=values[0],
                         activation=values[1], mtu_length=values[2], mtu_velocity=values[3])

        def _state(self, context):
            x = context.get_continuous_state_vector()
            return x.get_value() if is_float else x.CopyToVector()

        def _calc_solution(self, context, abstract_value):
            p = self._read_parameters(context)
            a, lMT, vMT = self._read_inputs(context)
            F = self._state(context)
            self._check(F, a, lMT, vMT, p)
            abstract_value.set_value(
                (mechanics.explicit_dynamics(F, lMT, vMT, a, p), p))

        def _make_state_output_calc(self, name):
            def calc(context, output):
                p = self._read_parameters(context)
                F = self._state(context)
                if name == "normalized_tendon_force":
                    output.SetFromVector(F)
                elif name == "tendon_force":
                    output.SetFromVector(p.max_isometric_force * F)
                else:  # tendon_length
                    output.SetFromVector(mechanics.tendon_length(F, p)[0])

            return calc

        def _make_output_calc(self, name):
            def calc(context, output):
                sol, p = self._solution_cache.Eval(context)
                output.SetFromVector(_output_value(name, sol, p))

            return calc

        def DoCalcTimeDerivatives(self, context, derivatives):
            if is_autodiff:
                fast = self._autodiff_derivatives(context)
                if fast is not None:
                    derivatives.get_mutable_vector().SetFromVector(fast)
                    return
            sol, _ = self._solution_cache.Eval(context)
            derivatives.get_mutable_vector().SetFromVector(
                sol.normalized_tendon_force_derivative
            )

        def _autodiff_derivatives(self, context):
            """Values and gradients from the analytic partials; None if parameters
            carry gradients (then the generic path is used)."""
            vec = context.get_numeric_parameter(self._parameter_index).CopyToVector()
            grad = ExtractGradient(vec)
            if grad.size and np.any(grad):
                return None
            p = _unpack(self._defaults, ExtractValue(vec).ravel())
            ad_inputs = self._read_inputs(context)
            ad_state = self._state(context)
            a, lMT, vMT = (ExtractValue(x).ravel() for x in ad_inputs)
            F = ExtractValue(ad_state).ravel()
            self._check(F, a, lMT, vMT, p)
            sol, d = mechanics.explicit_dynamics(F, lMT, vMT, a, p, partials=True)
            grads = [ExtractGradient(x) for x in (ad_state, ad_inputs[1], ad_inputs[2],
                                                  ad_inputs[0])]
            width = max(g.shape[1] for g in grads)
            gradient = np.zeros((self._n, width))
            for g, diag in zip(grads, (d.d_tendon_force, d.d_mtu_length, d.d_mtu_velocity,
                                       d.d_activation)):
                if g.shape[1]:
                    gradient += diag[:, None] * g
            return InitializeAutoDiff(sol.normalized_tendon_force_derivative,
                                      gradient).ravel()

    return Impl


def _to_T(T, values):
    arr = np.asarray(values, dtype=float)
    if T is float:
        return arr
    return np.array([T(float(v)) for v in arr], dtype=object)


MuscleTendonUnits = instantiate(MuscleTendonUnits_)
"""The float instantiation; ``MuscleTendonUnits_[AutoDiffXd]`` etc. for others."""
