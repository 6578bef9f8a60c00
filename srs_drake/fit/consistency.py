"""Forward simulation of the muscles alone along given MTU lengths (checks of a fit).

``MuscleTendonUnits`` driven by a ``TrajectorySource`` of the MTU lengths
(cubic spline, its derivative the MTU velocity) at constant activations (or, given per
sample, time-varying ones held first-order between samples, as the collocation's
trapezoidal rule treats them),
from static equilibrium at the first sample with the SRS reference captured
there, integrated with Drake's ``INTEGRATOR`` (radau3: the muscles at minimum activation
are stiff) at target accuracy ``ACCURACY`` with steps of at most ``MAX_STEP``, the values
``simulate_muscles`` passes to Drake unless told otherwise.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from srs_drake.muscle.equilibrium import equilibrate
from srs_drake.muscle.parameters import MuscleParameters
from srs_drake.muscle.system import MuscleTendonUnits

INTEGRATOR = "radau3"  # ResetIntegratorFromFlags' name
ACCURACY = 1e-8  # the integrator's target accuracy
MAX_STEP = 1e-3  # s


def method(accuracy: float = ACCURACY) -> str:
    """What ``simulate_muscles(..., accuracy)`` does, in words, from the values it uses."""
    return (f"MuscleTendonUnits forward simulation (Drake {INTEGRATOR}, target accuracy "
            f"{accuracy:g}, steps of at most {MAX_STEP * 1e3:g} ms)")


def simulate_muscles(parameters: MuscleParameters, activations: np.ndarray, times: np.ndarray,
                     mtu_length: np.ndarray, accuracy: float = ACCURACY,
                     initial_force: np.ndarray | None = None,
                     reference: np.ndarray | None = None) -> np.ndarray:
    """Tendon forces [N], (len(times), N), along ``mtu_length`` (len(times), N), at
    ``activations`` (N,) or (len(times), N).

    The start is static equilibrium at the first sample, or, given, the normalized tendon
    force ``initial_force`` with the SRS reference fiber length ``reference`` (a steady
    onset). The SRS element scales with the first sample's activation."""
    n = parameters.size
    activations = np.asarray(activations, dtype=float)
    onset = activations if activations.ndim == 1 else activations[0]
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, np.asarray(mtu_length, dtype=float).T, False)
    builder = DiagramBuilder()
    muscles = builder.AddSystem(MuscleTendonUnits(parameters))
    source = builder.AddSystem(TrajectorySource(spline, 1))
    split = builder.AddSystem(Demultiplexer([n, n]))
    if activations.ndim == 1:
        act = builder.AddSystem(ConstantVectorSource(activations))
    else:
        act = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.FirstOrderHold(times, activations.T), 0))
    builder.Connect(source.get_output_port(), split.get_input_port())
    builder.Connect(split.get_output_port(0), muscles.GetInputPort("mtu_length"))
    builder.Connect(split.get_output_port(1), muscles.GetInputPort("mtu_velocity"))
    builder.Connect(act.get_output_port(), muscles.GetInputPort("activation"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(times[0])
    mctx = muscles.GetMyMutableContextFromRoot(context)
    if initial_force is None:
        equilibrate(muscles, mctx, activation=onset, mtu_length=mtu_length[0])
    else:
        muscles.set_parameters(mctx, srs_reference_fiber_length=reference,
                               onset_activation=onset)
        muscles.set_normalized_tendon_force(mctx, initial_force)
    simulator = Simulator(diagram, context)
    integrator = ResetIntegratorFromFlags(simulator, INTEGRATOR, MAX_STEP)
    integrator.set_target_accuracy(accuracy)
    simulator.Initialize()
    out = np.zeros((times.size, n))
    out[0] = muscles.GetOutputPort("tendon_force").Eval(mctx)
    for k, t in enumerate(times[1:], start=1):
        simulator.AdvanceTo(t)
        out[k] = muscles.GetOutputPort("tendon_force").Eval(mctx)
    return out
