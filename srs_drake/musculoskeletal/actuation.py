"""``MuscleActuation``: tendon forces through moment arms to generalized forces.

::

    tendon_force [N]  (N)        -> | MuscleActuation | -> generalized_force (nv)
    moment_arms  [m]  (N x nv)   -> |                 |

``tau = R^T F_T``: with OpenSim's moment arms (``r = -dlMT/dq``) a muscle in
tension pulls its coordinates toward shorter muscle length.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.templates import instantiate


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("MuscleActuation_", scope=sys.modules[__name__])
def MuscleActuation_(T):
    class Impl(LeafSystem_[T]):
        def _construct(self, num_muscles: int, num_velocities: int, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._n, self._nv = int(num_muscles), int(num_velocities)
            self._force = self.DeclareVectorInputPort("tendon_force", self._n)
            self._arms = self.DeclareVectorInputPort("moment_arms", self._n * self._nv)
            self.DeclareVectorOutputPort("generalized_force", self._nv, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._n, other._nv, converter=converter)

        def _calc(self, context, output):
            R = np.asarray(self._arms.Eval(context)).reshape(self._n, self._nv)
            if T is float:
                output.SetFromVector(R.T @ self._force.Eval(context))
                return
            # Drake evaluates the symbolic instance to find direct feedthrough;
            # numpy reports a spurious "invalid value" flag after object loops.
            with np.errstate(invalid="ignore"):
                output.SetFromVector(R.T @ self._force.Eval(context))

    return Impl


MuscleActuation = instantiate(MuscleActuation_)
