"""Scratch plant Contexts kept in a system's cache, not on the system.

A LeafSystem that evaluates a MultibodyPlant as a calculator (mass matrix,
kinematics) needs a plant Context to do it in. Kept in a cache entry, there is
one per Context of the system, so the system holds no mutable state, copies
and scalar conversions stay independent, and two Contexts never share one.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


class _Holder:
    def __init__(self, context):
        self.context = context


def declare_scratch_context(system, plant):
    """Declare, on ``system``, a cache entry holding a Context of ``plant``."""
    return system.DeclareCacheEntry(
        "scratch plant context",
        ValueProducer(allocate=lambda: AbstractValue.Make(_Holder(plant.CreateDefaultContext())),
                      calc=lambda context, value: None),
        {system.nothing_ticket()})


def scratch_context(entry, context):
    """The scratch plant Context of ``entry`` (from ``declare_scratch_context``) in
    ``context``."""
    return entry.get_mutable_cache_entry_value(context).GetMutableValueOrThrow().context
