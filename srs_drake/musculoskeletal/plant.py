"""Load a model directory into a Drake ``MultibodyPlant``."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from srs_drake.errors import SrsDrakeError
from srs_drake.musculoskeletal.model_files import (
    ModelDescription,
    ModelFileError,
    load_model_description,
)

# OpenSim's ground (y up) expressed in Drake's world (z up): +90 deg about x.
R_WORLD_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclasses.dataclass
class MusculoskeletalModel:
    """A model description with its (finalized) plant."""

    description: ModelDescription
    plant: MultibodyPlant

    @property
    def name(self) -> str:
        return self.description.name

    def joint(self, coordinate: str):
        self.description.coordinate(coordinate)  # names the model on failure
        if not self.plant.HasJointNamed(coordinate):
            raise SrsDrakeError(f"coordinate {coordinate!r} of model {self.name} is locked "
                                "(welded); it has no joint in the plant")
        return self.plant.GetJointByName(coordinate)

    def position_index(self, coordinate: str) -> int:
        return self.joint(coordinate).position_start()

    def velocity_index(self, coordinate: str) -> int:
        return self.joint(coordinate).velocity_start()

    def positions(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """Generalized positions: defaults, with named coordinates set (SI units)."""
        q = self.plant.GetPositions(self.plant.CreateDefaultContext())
        for name, value in (values or {}).items():
            q[self.position_index(name)] = float(value)
        return q

    def free_coordinates(self) -> list[str]:
        return [c.name for c in self.description.coordinates if not c.locked]


def add_model(builder: DiagramBuilder | None, model: str | Path | ModelDescription,
              time_step: float = 0.0) -> MusculoskeletalModel:
    """Parse a model's SDF into a new plant (added to ``builder`` if given) and finalize it.

    Sets gravity (OpenSim's, in Drake's z-up world) and each joint's default
    position to its coordinate's default value.
    """
    description = (model if isinstance(model, ModelDescription)
                   else load_model_description(model))
    plant = MultibodyPlant(time_step)
    if builder is not None:
        plant = builder.AddNamedSystem(f"{description.name}_plant", plant)
    try:
        Parser(plant).AddModels(str(description.sdf_path))
    except RuntimeError as err:  # Drake's parser reports a bad file as a RuntimeError
        detail = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ModelFileError(f"{description.sdf_path}: Drake cannot parse it ({detail}); "
                             "write the model again with srs-drake import-osim") from None
    plant.mutable_gravity_field().set_gravity_vector(
        R_WORLD_OPENSIM @ description.gravity_in_opensim_ground)
    plant.Finalize()
    for c in description.coordinates:
        if c.locked or not plant.HasJointNamed(c.name):
            continue
        joint = plant.GetJointByName(c.name)
        if isinstance(joint, RevoluteJoint):
            joint.set_default_angle(c.default_value)
        elif isinstance(joint, PrismaticJoint):
            joint.set_default_translation(c.default_value)
    return MusculoskeletalModel(description, plant)


def load_model(model: str | Path, time_step: float = 0.0) -> MusculoskeletalModel:
    """A standalone plant for a built-in model name or a model directory."""
    return add_model(None, model, time_step)
