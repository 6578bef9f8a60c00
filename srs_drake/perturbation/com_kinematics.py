"""Center-of-mass kinematics relative to the moving platform, for balance feedback.

The body's center of mass (every body but the platform: the foot, welded to the
platform, included, as in ``posture.whole_body_com``) along the platform's line of
motion (world x), relative to the platform::

    x = c_x - p          v = dc_x/dt - dp/dt          a = d2c_x/dt2 - d2p/dt2

with ``c`` the COM of the body, ``p`` the platform's position (its prismatic joint).
Since the foot is welded to the platform, ``x`` is also the COM's distance in front
of the ankle plus a constant. From the plant's COM of all bodies ``C`` (mass ``M``)
and the platform's (mass ``m_p``, at its joint's position):
``c = (M C - m_p p) / (M - m_p)``; ``dC/dt = J_C v`` and ``d2C/dt2 = J_C dv/dt + b_C``
(Drake's COM Jacobian and bias acceleration).

Input ``plant_state`` [q, v] and ``generalized_acceleration`` (the plant's output
port); output ``com_kinematics`` ``[x - x_ref, v, a]`` (m, m/s, m/s^2), the
displacement measured from ``x_ref``, a numeric parameter set at onset
(``set_reference``). Scalar types: float and AutoDiffXd.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.scratch import declare_scratch_context, scratch_context
from srs_drake.templates import instantiate


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("ComKinematics_", T_list=(float, AutoDiffXd),
                       scope=sys.modules[__name__])
def ComKinematics_(T):
    class Impl(LeafSystem_[T]):
        """COM displacement, velocity and acceleration relative to the platform (module
        doc)."""

        def _construct(self, plant, platform_body: str, platform_position_index: int,
                       platform_velocity_index: int, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._plant_float = plant
            self._plant = plant if T is float else plant.ToScalarType[T]()
            self._args = (platform_body, int(platform_position_index),
                          int(platform_velocity_index))
            nq, nv = plant.num_positions(), plant.num_velocities()
            context = plant.CreateDefaultContext()
            self._platform_mass = plant.GetBodyByName(platform_body).get_mass(context)
            self._mass = plant.CalcTotalMass(context)
            self._nq = nq
            self._reference = self.DeclareNumericParameter(BasicVector_[T]([T(0.0)]))
            self._state = self.DeclareVectorInputPort("plant_state", nq + nv)
            self._vdot = self.DeclareVectorInputPort("generalized_acceleration", nv)
            self._scratch = declare_scratch_context(self, self._plant)
            self.DeclareVectorOutputPort("com_kinematics", 3, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._plant_float, *other._args, converter=converter)

        def set_reference(self, context, x_ref: float) -> None:
            """The displacement's zero: the COM's ``x`` at onset (m)."""
            context.get_mutable_numeric_parameter(self._reference).SetFromVector([T(x_ref)])

        def relative_position(self, context):
            """``x`` of the module doc at the state of ``context``'s input."""
            plant = self._plant
            ctx = scratch_context(self._scratch, context)
            state = self._state.Eval(context)
            plant.SetPositionsAndVelocities(ctx, state)
            C = plant.CalcCenterOfMassPositionInWorld(ctx)[0]
            p = state[self._args[1]]
            return (self._mass * C - self._platform_mass * p) / (
                self._mass - self._platform_mass) - p, ctx, state

        def _calc(self, context, output):
            plant = self._plant
            x, ctx, state = self.relative_position(context)
            world = plant.world_frame()
            J = plant.CalcJacobianCenterOfMassTranslationalVelocity(
                ctx, JacobianWrtVariable.kV, world, world)[0]
            bias = plant.CalcBiasCenterOfMassTranslationalAcceleration(
                ctx, JacobianWrtVariable.kV, world, world)[0]
            v = state[self._nq:]
            vdot = self._vdot.Eval(context)
            k = self._args[2]
            rest = self._mass - self._platform_mass
            com_v = (self._mass * (J @ v) - self._platform_mass * v[k]) / rest - v[k]
            com_a = (self._mass * (J @ vdot + bias) - self._platform_mass * vdot[k]) / rest \
                - vdot[k]
            x_ref = context.get_numeric_parameter(self._reference).GetAtIndex(0)
            output.SetFromVector(np.array([x - x_ref, com_v, com_a],
                                          dtype=float if T is float else object))

    return Impl


ComKinematics = instantiate(ComKinematics_)
