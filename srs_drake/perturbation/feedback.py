"""Delayed center-of-mass feedback to muscle excitation (Welch and Ting 2008).

The sensorimotor response model of Welch and Ting (2008, J Neurophysiol 99:1032) and
Lockhart and Ting (2007, Nat Neurosci 10:1329): a muscle's excitation follows a
weighted sum of the center of mass's displacement, velocity and acceleration, delayed,
each muscle answering sway in its own direction. ``ComFeedback`` is the gain law::

    drive_i = s_i (k_p,i x + k_v,i v + k_a,i a)        x, v, a: delayed COM kinematics
    e_i     = clip(e0_i + max(drive_i, 0), a_min_i, 1)

with ``s_i = +1`` for muscles that answer forward sway (COM anterior: the plantarflexors),
``-1`` for backward sway (the dorsiflexors), 0 for none. Input ``com_kinematics``
``[x (m), v (m/s), a (m/s^2)]``, the COM relative to the platform along its motion,
already delayed (``delay.SampledDelay``); output ``excitation`` [1]. The baseline
excitation ``e0``, the gains (N x 3: excitation per m, per m/s and per m/s^2), the
signs and ``a_min`` are numeric parameters of the Context. Scalar types:
float and AutoDiffXd (the clip and the one-sided drive are kinks, as in the model).
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError
from srs_drake.templates import instantiate


def feedback_excitation(baseline, gains, signs, min_activation, com):
    """``e`` of the module doc for float arrays: baseline (N), gains (N, 3), signs (N),
    min_activation (N), com ``[x, v, a]``."""
    drive = np.asarray(signs) * (np.asarray(gains) @ np.asarray(com))
    return np.clip(np.asarray(baseline) + np.maximum(drive, 0.0), min_activation, 1.0)


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("ComFeedback_", T_list=(float, AutoDiffXd),
                       scope=sys.modules[__name__])
def ComFeedback_(T):
    class Impl(LeafSystem_[T]):
        """N muscles' excitation from delayed COM kinematics (module doc)."""

        def _construct(self, baseline, gains, signs, min_activation, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._defaults = tuple(np.array(v, dtype=float) for v in (baseline, gains, signs,
                                                                      min_activation))
            b, g, s, m = self._defaults
            n = b.size
            if g.shape != (n, 3) or s.shape != (n,) or m.shape != (n,):
                raise SrsDrakeError(f"COM feedback: expected {n} baselines, ({n}, 3) gains, "
                                    f"{n} signs and {n} minimum activations; got {g.shape}, "
                                    f"{s.shape}, {m.shape}")
            if not (np.all(np.isfinite(g)) and np.all(np.isin(s, (-1.0, 0.0, 1.0)))):
                raise SrsDrakeError("COM feedback: gains must be finite and signs -1, 0 or 1")
            self._n = n
            packed = np.concatenate([b, g.ravel(), s, m])
            self._parameters = self.DeclareNumericParameter(
                BasicVector_[T]([T(v) for v in packed]))
            self._com = self.DeclareVectorInputPort("com_kinematics", 3)
            self.DeclareVectorOutputPort("excitation", n, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._defaults, converter=converter)

        def set_gains(self, context, gains) -> None:
            self.set_law(context, gains=gains)

        def set_law(self, context, baseline=None, gains=None, signs=None,
                    min_activation=None) -> None:
            """Set any of the law's parameters in ``context`` (the others are kept)."""
            n = self._n
            vector = context.get_mutable_numeric_parameter(self._parameters)
            values = vector.CopyToVector()
            for name, value, shape, where in (
                    ("baseline", baseline, (n,), slice(0, n)),
                    ("gains", gains, (n, 3), slice(n, 4 * n)),
                    ("signs", signs, (n,), slice(4 * n, 5 * n)),
                    ("min_activation", min_activation, (n,), slice(5 * n, 6 * n))):
                if value is None:
                    continue
                v = np.asarray(value, dtype=float)
                if v.shape != shape or not np.all(np.isfinite(v)):
                    raise SrsDrakeError(f"COM feedback: {name} must be finite values of shape "
                                        f"{shape}, got shape {v.shape}")
                flat = v.ravel()
                values[where] = flat if T is float else [T(x) for x in flat]
            vector.SetFromVector(values)

        def _calc(self, context, output):
            n = self._n
            p = context.get_numeric_parameter(self._parameters).CopyToVector()
            b, g = p[:n], p[n:4 * n].reshape(n, 3)
            s, m = p[4 * n:5 * n], p[5 * n:6 * n]
            com = self._com.Eval(context)
            drive = s * (g @ com)
            if T is float:
                output.SetFromVector(feedback_excitation(b, g, s, m, com))
                return
            e = [min(max(b[i] + (drive[i] if drive[i].value() > 0 else 0.0 * drive[i]), m[i]),
                     T(1.0)) for i in range(n)]
            output.SetFromVector(np.array(e, dtype=object))

    return Impl


ComFeedback = instantiate(ComFeedback_)
