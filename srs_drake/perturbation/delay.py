"""A sampled delay line whose delay is a Context parameter (for delayed feedback).

``SampledDelay(size, period, max_delay)`` samples its input every ``period`` seconds
(a periodic discrete update at ``t_k = k * period``) into a buffer of the last
``ceil(max_delay / period) + 1`` samples, held in the discrete state. Its output
between ``t_k`` and ``t_{k+1}`` is the sample taken ``d = round(delay / period)``
updates earlier, ``u(t_k - d * period)``: the input delayed by ``d * period`` plus the
zero-order hold, i.e. by between ``d * period`` and ``d * period + period``, exactly
as Drake's ``DiscreteTimeDelay`` but with ``delay`` a numeric parameter of the Context
(``set_delay``), up to ``max_delay``, so one Diagram serves every delay of a sweep.
The sampling is a periodic discrete update (for Drake's Simulator) and the same
update as a forced event (``CalcForcedDiscreteVariableUpdate``, for integrators that
stop at every sample time themselves).
Before the first samples come in, the buffer holds what ``fill`` put there (the
steady state before onset). Scalar types: float and AutoDiffXd.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError, shown
from srs_drake.templates import instantiate


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("SampledDelay_", T_list=(float, AutoDiffXd),
                       scope=sys.modules[__name__])
def SampledDelay_(T):
    class Impl(LeafSystem_[T]):
        """A delay line with its delay in the Context (module doc)."""

        def _construct(self, size: int, period: float, max_delay: float,
                       delay: float | None = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not (math.isfinite(period) and period > 0):
                raise SrsDrakeError(f"delay line: period must be positive, got {shown(period)}")
            if not (math.isfinite(max_delay) and max_delay >= 0):
                raise SrsDrakeError(f"delay line: max_delay must be >= 0, got "
                                    f"{shown(max_delay)}")
            self._size, self._period, self._max = int(size), float(period), float(max_delay)
            self._slots = int(math.ceil(self._max / self._period - 1e-9)) + 1
            self._default_delay = self._max if delay is None else float(delay)
            self._check(self._default_delay)
            self._delay = self.DeclareNumericParameter(
                BasicVector_[T]([T(self._default_delay)]))
            self._buffer = self.DeclareDiscreteState(self._slots * self._size)
            self._input = self.DeclareVectorInputPort("signal", self._size)
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
            # The same sampling on demand: for integrators that step between the sample
            # times themselves (``integrate``, method of steps).
            self.DeclareForcedDiscreteUpdateEvent(self._update)
            self.DeclareVectorOutputPort("delayed_signal", self._size, self._output,
                                         prerequisites_of_calc={self.xd_ticket(),
                                                                self.pn_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._size, other._period, other._max,
                            other._default_delay, converter=converter)

        @property
        def period(self) -> float:
            return self._period

        def _check(self, delay: float) -> None:
            if not (math.isfinite(delay) and 0 <= delay <= self._max + 1e-12):
                raise SrsDrakeError(f"delay {shown(delay)} s: must be in [0, {self._max:g}] s "
                                    "(this delay line's max_delay)")

        def set_delay(self, context, delay: float) -> None:
            self._check(float(delay))
            context.get_mutable_numeric_parameter(self._delay).SetFromVector([T(delay)])

        def delay_steps(self, context) -> int:
            value = context.get_numeric_parameter(self._delay).GetAtIndex(0)
            value = value if T is float else value.value()
            return min(int(round(value / self._period)), self._slots - 1)

        def fill(self, context, value) -> None:
            """Every slot of the buffer at ``value`` (the signal before onset)."""
            v = np.asarray(value, dtype=float)
            if v.shape != (self._size,):
                raise SrsDrakeError(f"delay line: expected {self._size} values, got {v.shape}")
            context.get_mutable_discrete_state(self._buffer).SetFromVector(
                np.tile(v, self._slots) if T is float
                else np.array([T(x) for x in np.tile(v, self._slots)]))

        def _update(self, context, discrete_state):
            old = context.get_discrete_state(self._buffer).CopyToVector()
            new = np.concatenate([self._input.Eval(context), old[:-self._size]])
            discrete_state.get_mutable_vector(self._buffer).SetFromVector(new)

        def _output(self, context, output):
            d = self.delay_steps(context)
            buffer = context.get_discrete_state(self._buffer).CopyToVector()
            output.SetFromVector(buffer[d * self._size:(d + 1) * self._size])

    return Impl


SampledDelay = instantiate(SampledDelay_)
