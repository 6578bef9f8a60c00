"""The perturbed-standing Diagram (SPEC 3-4)::

    PlatformMotion --x, v, a--> Demux --a--> PrescribedPlatformForce --+
                                                        ^   ^               |
    plant state --+--------------------------------------+   |               v
                  +--> MusclePaths --lMT, vMT--> MuscleTendonUnits          Adder --> plant
    activations ----------------------------------^      |                  ^   (applied
                       moment arms --> MuscleActuation <--+ tendon force    |    generalized
                                              +-----------------------------+    force)
    balance generalized force (zero unless a scaled baseline needs it) ----+

The platform's motion is prescribed exactly: ``PrescribedPlatformForce``
computes, from the mass matrix, bias and gravity terms and the muscle forces,
the force on the platform joint for which the platform acceleration equals
the prescribed one, whatever the body does (SPEC 7, option b):
``f = (a_p - [M^-1 (tau - C v + tau_g)]_p) / [M^-1]_pp``.

With ``excitation_dynamics=True`` the constant ``activations`` source drives
``ActivationDynamics`` (excitation to activation) in front of the muscles; with
``feedback`` (a delay line's sampling period and longest delay) the excitation is
the delayed COM feedback law instead (Welch and Ting 2008)::

    plant state, generalized acceleration --> ComKinematics --[x, v, a]--> SampledDelay
        --> ComFeedback --excitation--> ActivationDynamics --activation--> MuscleTendonUnits

Every leaf system supports scalar conversion (``TemplateSystem``), so the
Diagram converts with ``ToAutoDiffXd()``: for gradients of the response with
respect to the state (linearization, sensitivities).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import DiagramBuilder, LeafSystem_
from pydrake.systems.primitives import Adder, ConstantVectorSource, Demultiplexer
from pydrake.systems.scalar_conversion import TemplateSystem

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle.activation import ActivationDynamics
from srs_drake.muscle.parameters import MuscleParameters
from srs_drake.muscle.system import MuscleTendonUnits
from srs_drake.musculoskeletal.actuation import MuscleActuation
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import MusculoskeletalModel, add_model
from srs_drake.perturbation.com_kinematics import ComKinematics
from srs_drake.perturbation.delay import SampledDelay
from srs_drake.perturbation.feedback import ComFeedback
from srs_drake.perturbation.platform_source import PlatformMotion
from srs_drake.scratch import declare_scratch_context, scratch_context
from srs_drake.templates import instantiate

PLATFORM_JOINT = "platform_tx"


# scope= spares pydrake an inspect.stack() walk to find this module (SPEC 7, start-up)
@TemplateSystem.define("PrescribedPlatformForce_", T_list=(float, AutoDiffXd),
                       scope=sys.modules[__name__])
def PrescribedPlatformForce_(T):
    class Impl(LeafSystem_[T]):
        """Generalized force on the platform joint that imposes its acceleration (module
        doc), and on any ``held`` coordinates the force that keeps their acceleration
        zero (so a coordinate at rest stays where it is: a lock, exact in a continuous
        plant). For the prescribed set ``P`` (the platform first), with ``U = M^-1 S_P``
        and ``w = M^-1 (tau - C v + tau_g)``: ``f_P = (S_P^T U)^-1 (a_P - S_P^T w)``.
        Evaluates its own copy of the plant (of scalar type T) on a scratch Context
        held in a cache entry."""

        def _construct(self, plant, platform_velocity_index: int, held=(), converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._plant_float = plant
            self._plant = plant if T is float else plant.ToScalarType[T]()
            self._p = int(platform_velocity_index)
            self._held = tuple(int(i) for i in held)
            self._P = (self._p,) + self._held
            nq, nv = plant.num_positions(), plant.num_velocities()
            self._nv = nv
            self._state = self.DeclareVectorInputPort("plant_state", nq + nv)
            self._applied = self.DeclareVectorInputPort("applied_generalized_force", nv)
            self._accel = self.DeclareVectorInputPort("platform_acceleration", 1)
            self._scratch = declare_scratch_context(self, self._plant)
            self.DeclareVectorOutputPort("platform_generalized_force", nv, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._plant_float, other._p, other._held,
                            converter=converter)

        def _calc(self, context, output):
            plant = self._plant
            ctx = scratch_context(self._scratch, context)
            plant.SetPositionsAndVelocities(ctx, self._state.Eval(context))
            M = plant.CalcMassMatrix(ctx)
            rhs = (self._applied.Eval(context) + plant.CalcGravityGeneralizedForces(ctx)
                   - plant.CalcBiasTerm(ctx))
            k, P = len(self._P), list(self._P)
            if T is float:
                rhs_and_units = np.zeros((self._nv, 1 + k))
                rhs_and_units[:, 0] = rhs
                rhs_and_units[P, 1 + np.arange(k)] = 1.0
                solved = np.linalg.solve(M, rhs_and_units)
                free, units = solved[:, 0], solved[:, 1:]
            else:
                selector = np.zeros((self._nv, k))
                selector[P, np.arange(k)] = 1.0
                M_inv = _inverse(M)  # numpy's solvers take floats only
                free, units = M_inv @ rhs, M_inv @ selector
            target = np.zeros(k, dtype=object if T is not float else float)
            target[:] = 0.0 * free[self._p]
            target[0] = self._accel.Eval(context)[0]
            if k == 1:  # the platform alone: a division, as it always was
                f = np.array([(target[0] - free[self._p]) / units[self._p, 0]])
            elif T is float:
                f = np.linalg.solve(units[P, :], target - free[P])
            else:
                f = _inverse(units[P, :]) @ (target - free[P])
            out = np.zeros(self._nv, dtype=object if T is not float else float)
            out[:] = 0.0 * f[0]
            out[P] = f
            output.SetFromVector(out)

        def acceleration_per_applied_force(self, context) -> np.ndarray:
            """``d vdot / d tau`` (nv x nv) at the Context's plant state, for a change of the
            applied generalized force ``tau`` with the prescribed accelerations kept:
            ``M^-1 - U (S_P^T U)^-1 U^T`` with ``U = M^-1 S_P`` (``vdot`` is linear in
            ``tau``; class doc). Float only: for a Jacobian of the Diagram's dynamics."""
            plant = self._plant
            ctx = scratch_context(self._scratch, context)
            plant.SetPositionsAndVelocities(ctx, self._state.Eval(context))
            M_inv = np.linalg.inv(plant.CalcMassMatrix(ctx))
            U = M_inv[:, list(self._P)]
            return M_inv - U @ np.linalg.solve(U[list(self._P), :], U.T)

    return Impl


def _inverse(M):
    """Inverse of a small AutoDiffXd matrix by Gauss-Jordan elimination without pivoting
    (``M`` is a mass matrix, symmetric positive definite)."""
    n = M.shape[0]
    A = np.concatenate([np.array(M, dtype=object), np.eye(n, dtype=object)], axis=1)
    for i in range(n):
        A[i] = A[i] / A[i, i]
        for j in range(n):
            if j != i:
                A[j] = A[j] - A[j, i] * A[i]
    return A[:, n:]


PrescribedPlatformForce = instantiate(PrescribedPlatformForce_)


@dataclasses.dataclass
class PerturbationDiagram:
    diagram: object
    model: MusculoskeletalModel
    plant: object
    paths: MusclePaths
    muscles: MuscleTendonUnits
    actuation: MuscleActuation
    platform_force: PrescribedPlatformForce
    platform_source: PlatformMotion
    activation_source: ConstantVectorSource
    balance_source: ConstantVectorSource | None = None  # constant generalized force, N m
    activation_dynamics: ActivationDynamics | None = None
    com_kinematics: ComKinematics | None = None
    delay: SampledDelay | None = None
    feedback: ComFeedback | None = None

    @property
    def platform_index(self) -> int:
        return self.model.velocity_index(PLATFORM_JOINT)


def build_perturbation_diagram(model_name: str, parameters: MuscleParameters | None,
                               platform_trajectory, with_muscles: bool = True,
                               platform_segments: int | None = None,
                               excitation_dynamics: bool = False,
                               feedback: tuple[float, float] | None = None,
                               held: tuple[str, ...] = ()) -> PerturbationDiagram:
    """Assemble the Diagram; ``parameters`` default to the model's muscles.

    The platform trajectory is a parameter of the Context (``PlatformMotion``):
    ``platform_segments`` is the most segments it may have (default: the given one's),
    so that one Diagram can run other trajectories.

    ``excitation_dynamics`` and ``feedback`` (``(sample_period, max_delay)``): module
    doc; ``feedback`` implies activation dynamics. ``held``: coordinates whose
    acceleration the prescribed force keeps at zero (``PrescribedPlatformForce``).

    ``with_muscles=False`` leaves the muscles out (the plant with only the
    prescribed platform force: for energy checks); ``paths``, ``muscles`` and
    ``actuation`` are then None.
    """
    builder = DiagramBuilder()
    model = add_model(builder, model_name)
    plant = model.plant
    params = parameters if parameters is not None else model.description.muscle_parameters
    if params.names != model.description.muscle_names:
        raise SrsDrakeError(f"muscle parameters are for {list(params.names)}, the model has "
                            f"{list(model.description.muscle_names)}")
    n, nv = params.size, plant.num_velocities()
    if not with_muscles:
        return _build_without_muscles(builder, model, platform_trajectory)
    paths = builder.AddNamedSystem("muscle_paths", MusclePaths(plant, model.description))
    muscles = builder.AddNamedSystem("muscles", MuscleTendonUnits(params))
    actuation = builder.AddNamedSystem("muscle_actuation", MuscleActuation(n, nv))
    body_coordinates = [c for c in model.free_coordinates() if c != PLATFORM_JOINT]
    for name in held:
        if name not in body_coordinates:
            raise SrsDrakeError(f"cannot hold {name!r}: model {model_name}'s coordinates are "
                                f"{', '.join(body_coordinates)}")
    platform_force = builder.AddNamedSystem(
        "prescribed_platform_force",
        PrescribedPlatformForce(plant, model.velocity_index(PLATFORM_JOINT),
                                tuple(model.velocity_index(c) for c in held)))
    source = builder.AddNamedSystem("platform_trajectory",
                                    PlatformMotion(platform_trajectory, platform_segments))
    split = builder.AddNamedSystem("platform_x_v_a", Demultiplexer([1, 1, 1]))
    activation = builder.AddNamedSystem("activations", ConstantVectorSource(np.zeros(n)))
    balance = builder.AddNamedSystem("balance_generalized_force",
                                     ConstantVectorSource(np.zeros(nv)))
    total = builder.AddNamedSystem("applied_forces", Adder(3, nv))

    state = plant.get_state_output_port()
    builder.Connect(state, paths.GetInputPort("plant_state"))
    builder.Connect(paths.GetOutputPort("mtu_length"), muscles.GetInputPort("mtu_length"))
    builder.Connect(paths.GetOutputPort("mtu_velocity"), muscles.GetInputPort("mtu_velocity"))
    dynamics = com = delay = law = None
    if excitation_dynamics or feedback is not None:
        dynamics = builder.AddNamedSystem("activation_dynamics", ActivationDynamics(n))
        builder.Connect(dynamics.get_output_port(), muscles.GetInputPort("activation"))
        if feedback is None:
            builder.Connect(activation.get_output_port(), dynamics.get_input_port())
        else:
            com, delay, law = _add_feedback(builder, model, params, feedback)
            builder.Connect(law.get_output_port(), dynamics.get_input_port())
    else:
        builder.Connect(activation.get_output_port(), muscles.GetInputPort("activation"))
    builder.Connect(muscles.GetOutputPort("tendon_force"), actuation.GetInputPort("tendon_force"))
    builder.Connect(paths.GetOutputPort("moment_arms"), actuation.GetInputPort("moment_arms"))
    builder.Connect(source.get_output_port(), split.get_input_port())
    builder.Connect(split.get_output_port(2), platform_force.GetInputPort("platform_acceleration"))
    builder.Connect(state, platform_force.GetInputPort("plant_state"))
    builder.Connect(actuation.GetOutputPort("generalized_force"), total.get_input_port(0))
    builder.Connect(platform_force.GetOutputPort("platform_generalized_force"),
                    total.get_input_port(1))
    builder.Connect(balance.get_output_port(), total.get_input_port(2))
    # The balance force acts on the body like the muscles do, so the platform's prescribed
    # acceleration accounts for it too.
    muscles_and_balance = builder.AddNamedSystem("muscle_and_balance_forces", Adder(2, nv))
    builder.Connect(actuation.GetOutputPort("generalized_force"),
                    muscles_and_balance.get_input_port(0))
    builder.Connect(balance.get_output_port(), muscles_and_balance.get_input_port(1))
    builder.Connect(muscles_and_balance.get_output_port(),
                    platform_force.GetInputPort("applied_generalized_force"))
    builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    diagram.set_name("perturbed_standing")
    return PerturbationDiagram(diagram, model, plant, paths, muscles, actuation, platform_force,
                               source, activation, balance, dynamics, com, delay, law)


def _add_feedback(builder, model, params, feedback):
    period, max_delay = feedback
    plant = model.plant
    com = builder.AddNamedSystem("com_kinematics", ComKinematics(
        plant, "platform", model.position_index(PLATFORM_JOINT),
        model.velocity_index(PLATFORM_JOINT)))
    delay = builder.AddNamedSystem("sensory_delay", SampledDelay(3, period, max_delay))
    n = params.size
    law = builder.AddNamedSystem("com_feedback", ComFeedback(
        np.full(n, 0.05), np.zeros((n, 3)), np.zeros(n), params.min_activation))
    builder.Connect(plant.get_state_output_port(), com.GetInputPort("plant_state"))
    builder.Connect(plant.get_generalized_acceleration_output_port(),
                    com.GetInputPort("generalized_acceleration"))
    builder.Connect(com.get_output_port(), delay.get_input_port())
    builder.Connect(delay.get_output_port(), law.get_input_port())
    return com, delay, law


def _build_without_muscles(builder, model, platform_trajectory) -> PerturbationDiagram:
    plant = model.plant
    nv = plant.num_velocities()
    platform_force = builder.AddNamedSystem(
        "prescribed_platform_force",
        PrescribedPlatformForce(plant, model.velocity_index(PLATFORM_JOINT)))
    source = builder.AddNamedSystem("platform_trajectory", PlatformMotion(platform_trajectory))
    split = builder.AddNamedSystem("platform_x_v_a", Demultiplexer([1, 1, 1]))
    no_force = builder.AddNamedSystem("no_muscle_force", ConstantVectorSource(np.zeros(nv)))
    builder.Connect(source.get_output_port(), split.get_input_port())
    builder.Connect(split.get_output_port(2), platform_force.GetInputPort("platform_acceleration"))
    builder.Connect(plant.get_state_output_port(), platform_force.GetInputPort("plant_state"))
    builder.Connect(no_force.get_output_port(),
                    platform_force.GetInputPort("applied_generalized_force"))
    builder.Connect(platform_force.GetOutputPort("platform_generalized_force"),
                    plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    diagram.set_name("standing_without_muscles")
    return PerturbationDiagram(diagram, model, plant, None, None, None, platform_force, source,
                               no_force)
