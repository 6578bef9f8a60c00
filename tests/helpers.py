"""Helpers shared by the tests."""

from __future__ import annotations

import numpy as np

from srs_drake.muscle import builtin_muscles, equilibrate
from srs_drake.muscle.parameters import FIELD_NAMES, MuscleParameters


def nominal_mtu_length(p: MuscleParameters, extra: float = 0.002) -> np.ndarray:
    """An MTU length a little longer than slack tendon plus optimal fiber."""
    return p.tendon_slack_length + p.optimal_fiber_length * np.cos(
        p.pennation_angle_at_optimal) + extra


def tiled_muscles(n: int) -> MuscleParameters:
    """n muscles made by repeating the nine built-in ones (for size tests)."""
    base = builtin_muscles()
    idx = np.arange(n) % base.size
    return MuscleParameters(
        names=[f"{base.names[i]}_{k}" for k, i in enumerate(idx)],
        **{f: getattr(base, f)[idx] for f in FIELD_NAMES},
    )


def fixed_context(system, activation, mtu_length, mtu_velocity, equilibrium=True):
    """A context with fixed inputs, optionally in static equilibrium first."""
    context = system.CreateDefaultContext()
    n = system.num_muscles()
    system.GetInputPort("activation").FixValue(context, np.broadcast_to(activation, n).copy())
    system.GetInputPort("mtu_length").FixValue(context, np.broadcast_to(mtu_length, n).copy())
    system.GetInputPort("mtu_velocity").FixValue(context, np.zeros(n))
    if equilibrium:
        equilibrate(system, context)
    system.GetInputPort("mtu_velocity").FixValue(context,
                                                np.broadcast_to(mtu_velocity, n).copy())
    return context


