"""The platform's motion as a Drake system whose trajectory lives in the Context.

``PlatformMotion`` outputs ``[x, v, a]`` of a piecewise polynomial position
``x(t) = sum_k c_jk (t - t_j)^k`` on segment ``j`` (``t_j <= t < t_{j+1}``), held
constant before the first and after the last break. Breaks and coefficients are
one numeric parameter of the Context (layout: ``S + 1`` breaks, then ``S`` rows of
``D + 1`` coefficients, zero-padded), so one Diagram serves every ramp of a
parameter sweep: ``set_trajectory(context, trajectory)`` writes a new one (a Drake
``PiecewisePolynomial`` with at most ``S`` segments of degree at most ``D``) without
rebuilding anything. Supports ``AutoDiffXd`` (``TemplateSystem``): the output is
differentiable in time and in the Context's coefficients.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError
from srs_drake.templates import instantiate


def pack_trajectory(trajectory, segments: int, degree: int) -> np.ndarray:
    """The parameter vector of a scalar ``PiecewisePolynomial`` (module doc)."""
    count = trajectory.get_number_of_segments()
    if count > segments:
        raise SrsDrakeError(f"platform trajectory has {count} segments; this Diagram holds at "
                            f"most {segments}")
    breaks = np.asarray(trajectory.get_segment_times(), dtype=float)
    coefficients = np.zeros((segments, degree + 1))
    for j in range(count):
        c = np.asarray(trajectory.getPolynomial(j, 0, 0).GetCoefficients(), dtype=float)
        if c.size > degree + 1 and np.any(c[degree + 1:] != 0.0):
            raise SrsDrakeError(f"platform trajectory segment {j} has degree {c.size - 1}; "
                                f"this Diagram holds at most {degree}")
        coefficients[j, :min(c.size, degree + 1)] = c[:degree + 1]
    last = coefficients[count - 1] if count else np.zeros(degree + 1)
    padded_breaks = np.concatenate([breaks, np.full(segments - count, breaks[-1])])
    for j in range(count, segments):  # padding: constant at the last segment's end value
        span = breaks[-1] - breaks[-2] if count else 0.0
        coefficients[j, 0] = float(np.polyval(last[::-1], span))
    return np.concatenate([padded_breaks, coefficients.ravel()])


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("PlatformMotion_", T_list=(float, AutoDiffXd),
                       scope=sys.modules[__name__])
def PlatformMotion_(T):
    class Impl(LeafSystem_[T]):
        """``[x, v, a]`` of the platform from a piecewise polynomial held in the Context
        (module doc)."""

        def _construct(self, trajectory, segments: int | None = None, degree: int = 5,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._segments = int(segments or trajectory.get_number_of_segments())
            self._degree = int(degree)
            self._default = pack_trajectory(trajectory, self._segments, self._degree)
            self._trajectory = trajectory
            self._index = self.DeclareNumericParameter(
                BasicVector_[T]([T(float(v)) for v in self._default]))
            self.DeclareVectorOutputPort("platform_motion", 3, self._calc,
                                         prerequisites_of_calc={self.time_ticket(),
                                                                self.pn_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._trajectory, other._segments, other._degree,
                            converter=converter)

        def set_trajectory(self, context, trajectory) -> None:
            """Write ``trajectory`` (module doc) into ``context``'s parameter."""
            values = pack_trajectory(trajectory, self._segments, self._degree)
            context.get_mutable_numeric_parameter(self._index).SetFromVector(
                values if T is float else np.array([T(v) for v in values]))

        def _calc(self, context, output):
            vector = context.get_numeric_parameter(self._index)
            p = vector.get_value() if T is float else vector.CopyToVector()
            S, D = self._segments, self._degree
            breaks, c = p[:S + 1], p[S + 1:].reshape(S, D + 1)
            t = context.get_time()
            t_value = t if T is float else t.value()
            b_values = breaks if T is float else np.array([b.value() for b in breaks])
            if t_value <= b_values[0]:
                j, tau = 0, 0.0 * t
            else:
                j = min(int(np.searchsorted(b_values, t_value, side="right")) - 1, S - 1)
                tau = (t if t_value < b_values[-1] else breaks[-1]) - breaks[j]
            k = np.arange(D + 1)
            powers = np.array([tau ** int(i) for i in k], dtype=object if T is not float
                              else float)
            x = c[j] @ powers
            v = (k[1:] * c[j, 1:]) @ powers[:-1]
            a = (k[2:] * (k[2:] - 1) * c[j, 2:]) @ powers[:-2]
            if t_value >= b_values[-1]:  # held: at rest after the last break
                v, a = 0.0 * v, 0.0 * a
            output.SetFromVector(np.array([x, v, a], dtype=object if T is not float else float))

    return Impl


PlatformMotion = instantiate(PlatformMotion_)
