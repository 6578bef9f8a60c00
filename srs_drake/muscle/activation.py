"""Activation dynamics: excitation to activation, as a Drake system before the muscles.

De Groote et al. (2016), Ann Biomed Eng 44:2922, eq. 1-2, with OpenSim's smooth switch
(``DeGrooteFregly2016Muscle``)::

    da/dt = [ (f + 1/2) / (tau_a (1/2 + 3/2 a)) + (1/2 - f) (1/2 + 3/2 a) / tau_d ] (e - a)
    f     = 1/2 tanh(b (e - a))

with activation and deactivation time constants ``tau_a = 15 ms`` and ``tau_d = 60 ms``
and the switch's sharpness ``b = 10``. With ``e`` held at ``a``, ``da/dt = 0`` exactly:
the activation stays what it was. ``excitation`` [1] in, ``activation`` [1] out (the
state, no direct feedthrough), one entry a muscle; ``tau_a``, ``tau_d`` and ``b`` are
numeric parameters of the Context. Scalar types: float and AutoDiffXd.

SRS and changing activation (SPEC 2.3): the SRS element scales with the activation
at onset, ``a_b`` (``MuscleParameters.onset_activation``), not with the present one,
as in the paper; a later rise of activation by feedback does not stiffen the SRS
element, and a fall does not soften it. The contractile element follows the present
activation.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError
from srs_drake.templates import instantiate

ACTIVATION_TIME_CONSTANT = 0.015  # s, De Groote et al. 2016
DEACTIVATION_TIME_CONSTANT = 0.060  # s
SWITCH_SHARPNESS = 10.0  # OpenSim's activation_dynamics_smoothing


def activation_rate(e, a, tau_a: float = ACTIVATION_TIME_CONSTANT,
                    tau_d: float = DEACTIVATION_TIME_CONSTANT, b: float = SWITCH_SHARPNESS):
    """``da/dt`` of the module doc (numpy arrays or scalars of any type)."""
    factor = 0.5 + 1.5 * a
    f = 0.5 * np.tanh(b * (e - a))
    return ((f + 0.5) / (tau_a * factor) + (0.5 - f) * factor / tau_d) * (e - a)


def activation_rate_with_partials(e, a, tau_a: float = ACTIVATION_TIME_CONSTANT,
                                  tau_d: float = DEACTIVATION_TIME_CONSTANT,
                                  b: float = SWITCH_SHARPNESS):
    """``da/dt`` of the module doc and its partials ``d/de``, ``d/da`` (float arrays)::

        da/dt = G (e - a),   G = (f + 1/2) / (tau_a c) + (1/2 - f) c / tau_d,   c = 1/2 + 3/2 a
        df/de = -df/da = b/2 (1 - tanh^2(b (e - a)))
        dG/de = df/de (1 / (tau_a c) - c / tau_d)
        dG/da = -dG/de - 3/2 (f + 1/2) / (tau_a c^2) + 3/2 (1/2 - f) / tau_d
    """
    e, a = np.asarray(e, dtype=float), np.asarray(a, dtype=float)
    c = 0.5 + 1.5 * a
    t = np.tanh(b * (e - a))
    f = 0.5 * t
    gap = e - a
    G = (f + 0.5) / (tau_a * c) + (0.5 - f) * c / tau_d
    df = 0.5 * b * (1.0 - t * t)
    dG_de = df * (1.0 / (tau_a * c) - c / tau_d)
    dG_da = -dG_de - 1.5 * (f + 0.5) / (tau_a * c * c) + 1.5 * (0.5 - f) / tau_d
    return G * gap, dG_de * gap + G, dG_da * gap - G


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("ActivationDynamics_", T_list=(float, AutoDiffXd),
                       scope=sys.modules[__name__])
def ActivationDynamics_(T):
    class Impl(LeafSystem_[T]):
        """N first-order activation dynamics (module doc)."""

        def _construct(self, n: int, tau_a: float = ACTIVATION_TIME_CONSTANT,
                       tau_d: float = DEACTIVATION_TIME_CONSTANT,
                       b: float = SWITCH_SHARPNESS, converter=None):
            LeafSystem_[T].__init__(self, converter)
            for name, value in (("tau_a", tau_a), ("tau_d", tau_d), ("b", b)):
                if not (np.isfinite(value) and value > 0):
                    raise SrsDrakeError(f"activation dynamics: {name} must be positive, got "
                                        f"{float(value)!r}")
            self._n, self._defaults = int(n), (float(tau_a), float(tau_d), float(b))
            self._parameters = self.DeclareNumericParameter(
                BasicVector_[T]([T(v) for v in self._defaults]))
            state = self.DeclareContinuousState(BasicVector_[T]([T(0.0)] * self._n), 0, 0,
                                                self._n)
            self._excitation = self.DeclareVectorInputPort("excitation", self._n)
            self.DeclareStateOutputPort("activation", state)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._n, *other._defaults, converter=converter)

        def set_activation(self, context, activation) -> None:
            a = np.asarray(activation, dtype=float)
            if a.shape != (self._n,) or not np.all(np.isfinite(a)):
                raise SrsDrakeError(f"activation dynamics: expected {self._n} finite "
                                    f"activations, got shape {a.shape}")
            context.get_mutable_continuous_state_vector().SetFromVector(
                a if T is float else np.array([T(v) for v in a]))

        def set_time_constants(self, context, tau_a: float, tau_d: float,
                               b: float = SWITCH_SHARPNESS) -> None:
            values = np.array([tau_a, tau_d, b], dtype=float)
            if not np.all(np.isfinite(values) & (values > 0)):
                raise SrsDrakeError(f"activation dynamics: tau_a, tau_d and b must be "
                                    f"positive, got {values.tolist()}")
            context.get_mutable_numeric_parameter(self._parameters).SetFromVector(
                values if T is float else np.array([T(v) for v in values]))

        def DoCalcTimeDerivatives(self, context, derivatives):
            p = context.get_numeric_parameter(self._parameters).CopyToVector()
            a = context.get_continuous_state_vector().CopyToVector()
            e = self._excitation.Eval(context)
            derivatives.get_mutable_vector().SetFromVector(
                activation_rate(e, a, p[0], p[1], p[2]))

    return Impl


ActivationDynamics = instantiate(ActivationDynamics_)
