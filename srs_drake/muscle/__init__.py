"""Muscle-tendon model: curves, SRS law, mechanics and the Drake system."""

from srs_drake.muscle.equilibrium import EquilibriumState, equilibrate
from srs_drake.muscle.parameters import FIELD_NAMES, PARAMETER_FIELDS, MuscleParameters
from srs_drake.muscle.system import MuscleTendonUnits, MuscleTendonUnits_
from srs_drake.muscle.table import builtin_muscle_names, builtin_muscles

__all__ = [
    "FIELD_NAMES",
    "PARAMETER_FIELDS",
    "EquilibriumState",
    "MuscleParameters",
    "MuscleTendonUnits",
    "MuscleTendonUnits_",
    "builtin_muscle_names",
    "builtin_muscles",
    "equilibrate",
]
