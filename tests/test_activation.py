"""Activation dynamics (De Groote et al. 2016, eq. 1-2) against its closed-form step
response."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink
from scipy.optimize import brentq

from srs_drake.muscle.activation import (
    ACTIVATION_TIME_CONSTANT,
    DEACTIVATION_TIME_CONSTANT,
    ActivationDynamics,
    activation_rate,
)

TAU_A, TAU_D = ACTIVATION_TIME_CONSTANT, DEACTIVATION_TIME_CONSTANT


def closed_form_time(a, a0, e):
    """Time to go from a0 to a at constant excitation e, for a sharp switch (the
    activation branch when e > a, the deactivation branch when e < a): the separable
    ODE da/dt = (e - a)/(tau_a (1/2 + 3/2 a)), or (1/2 + 3/2 a)(e - a)/tau_d, integrated."""
    if e > a0:
        return TAU_A * ((0.5 + 1.5 * e) * math.log((e - a0) / (e - a)) - 1.5 * (a - a0))
    k = 0.5 + 1.5 * e
    return TAU_D / k * (math.log((0.5 + 1.5 * a) / (0.5 + 1.5 * a0))
                        - math.log((a - e) / (a0 - e)))


def simulate_step(a0, e, duration, b):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.array([e])))
    dynamics = builder.AddSystem(ActivationDynamics(1))
    log = builder.AddSystem(VectorLogSink(1))
    builder.Connect(source.get_output_port(), dynamics.get_input_port())
    builder.Connect(dynamics.get_output_port(), log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    local = dynamics.GetMyMutableContextFromRoot(context)
    dynamics.set_activation(local, [a0])
    dynamics.set_time_constants(local, TAU_A, TAU_D, b)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    simulator.AdvanceTo(duration)
    logged = log.FindLog(context)
    return logged.sample_times(), logged.data()[0]


@pytest.mark.parametrize("a0, e, duration", [(0.05, 0.6, 0.08), (0.6, 0.05, 0.3)])
def test_step_response_matches_the_closed_form(a0, e, duration):
    """With a sharp switch (b = 1e4) the step response is the closed form's within 1 % of
    the step (activation rise 0.05 -> 0.6 and fall 0.6 -> 0.05)."""
    t, a = simulate_step(a0, e, duration, b=1e4)
    inside = (t > 1e-4) & (np.abs(a - e) > 1e-3 * abs(e - a0))
    assert inside.sum() > 20
    lo, hi = sorted((a0, e))
    exact = np.array([brentq(lambda x, tk=tk: closed_form_time(x, a0, e) - tk,
                             lo + 1e-12 * (hi - lo) if e < a0 else a0,
                             hi - 1e-12 * (hi - lo) if e > a0 else a0)
                      for tk in t[inside]])
    assert np.max(np.abs(a[inside] - exact)) < 0.01 * abs(e - a0)
    # The activation is the faster of the two: 90 % of the rise in under 3 tau_a at this level.
    if e > a0:
        assert closed_form_time(a0 + 0.9 * (e - a0), a0, e) < 3 * TAU_A


def test_held_excitation_holds_the_activation_exactly():
    a = np.array([0.01, 0.05, 0.3, 1.0])
    assert np.all(activation_rate(a, a) == 0.0)
    t, logged = simulate_step(0.137, 0.137, 0.1, b=10.0)
    assert np.all(logged == 0.137)
