"""Shared fixtures."""

from __future__ import annotations

import pytest
from helpers import fixed_context, nominal_mtu_length

from srs_drake.muscle import MuscleTendonUnits, builtin_muscles
from srs_drake.muscle.parameters import MuscleParameters


@pytest.fixture
def nine() -> MuscleParameters:
    """The nine built-in right-leg muscles."""
    return builtin_muscles()


@pytest.fixture
def system_and_context(nine):
    system = MuscleTendonUnits(nine)
    context = fixed_context(system, 0.2, nominal_mtu_length(nine), 0.0)
    return system, context
