"""Put a ``MuscleTendonUnits`` Context into static equilibrium and capture the SRS reference."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle import mechanics
from srs_drake.muscle._ops import float_values
from srs_drake.muscle.validation import as_muscle_vector, check_activation, check_mtu_length


class EquilibriumState(NamedTuple):
    """The equilibrium found, per muscle (arrays of N)."""

    normalized_tendon_force: np.ndarray
    tendon_force: np.ndarray  # N
    fiber_length: np.ndarray  # m, also the SRS reference now
    tendon_length: np.ndarray  # m
    pennation_angle: np.ndarray  # rad
    activation: np.ndarray
    mtu_length: np.ndarray  # m


def equilibrium_state(mtu_length, activation, parameters) -> EquilibriumState:
    """Static equilibrium (zero fiber velocity, ``vMT = 0``) of muscles with ``parameters``.

    See ``mechanics.static_equilibrium``; inputs are validated first, and
    errors name the muscle.
    """
    names = parameters.names
    lMT = as_muscle_vector(mtu_length, names, "mtu_length")
    a = as_muscle_vector(activation, names, "activation")
    check_activation(a, names)
    check_mtu_length(lMT, names, parameters)
    F = mechanics.static_equilibrium(lMT, a, parameters, names=names)
    g = mechanics.geometry(F, lMT, parameters)
    return EquilibriumState(F, F * parameters.max_isometric_force, g.fiber_length,
                            g.tendon_length, np.arcsin(g.sin_pennation), a, lMT)


def equilibrate(system, context, activation=None, mtu_length=None) -> EquilibriumState:
    """Set ``context`` (of a ``MuscleTendonUnits``) to static equilibrium.

    Finds, for each muscle, the tendon force at which the fiber is isometric
    for the given activations and MTU lengths (by default the values on the
    ``activation`` and ``mtu_length`` input ports), sets it as the state, and
    captures the SRS reference there: ``srs_reference_fiber_length`` becomes
    the equilibrium fiber length and ``onset_activation`` the activation. With
    ``mtu_velocity = 0`` the time derivatives are then zero.
    """
    if activation is None:
        activation = system.GetInputPort("activation").Eval(context)
    if mtu_length is None:
        mtu_length = system.GetInputPort("mtu_length").Eval(context)
    params = system.get_parameters(context)
    eq = equilibrium_state(float_values(mtu_length), float_values(activation), params)
    system.set_parameters(context, params, srs_reference_fiber_length=eq.fiber_length,
                          onset_activation=eq.activation)
    system.set_normalized_tendon_force(context, eq.normalized_tendon_force)
    return eq


def mtu_length_for_fiber_length(fiber_length, activation, parameters) -> np.ndarray:
    """MTU length at which static equilibrium has the given fiber length [m].

    Closed form: at ``lM`` the pennation is ``sin(alpha) = lM0 sin(alpha0) / lM``,
    the isometric fiber force along the tendon ``F~T = (a_CE fL + fPE + F~SRS)
    cos(alpha)`` (SRS reference at ``lM``), and ``lMT = lTs fT^-1(F~T) + lM cos(alpha)``.
    """
    names = parameters.names
    lM = as_muscle_vector(fiber_length, names, "fiber_length")
    a = as_muscle_vector(activation, names, "activation")
    check_activation(a, names)
    h = mechanics.fiber_thickness(parameters)
    if np.any(lM <= h):
        i = int(np.flatnonzero(lM <= h)[0])
        raise SrsDrakeError(f"muscle {names[i]!r}: fiber_length {lM[i]:.6g} m is not longer than "
                            f"the fiber thickness {h[i]:.6g} m")
    cos_a = np.sqrt(1.0 - (h / lM) ** 2)
    el = mechanics.fiber_elements(lM, parameters, reference="captured", onset=a)
    F = (mechanics.contractile_activation(a, parameters) * el.active_force_length
         + el.passive_force + el.srs_force) * cos_a
    return mechanics.tendon_length(F, parameters)[0] + lM * cos_a
