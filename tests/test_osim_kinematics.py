"""Exact OpenSim joint kinematics against OpenSim 4.6 body transforms."""

import json

import numpy as np
import pytest
from helpers import FIXTURES, osim_models_dir

from srs_drake.osim.kinematics import body_poses_in_ground, coordinate_values, inverse
from srs_drake.osim.reader import read_osim

SHARED = osim_models_dir()


@pytest.mark.skipif(SHARED is None, reason="OpenSim source models not found")
@pytest.mark.parametrize("file, fixture", [
    ("gait10dof18musc.osim", "opensim_paths_gait10dof18musc.json"),
    ("gait2392_millard2012muscle.osim", "opensim_paths_gait2392.json"),
])
def test_body_transforms_match_opensim(file, fixture):
    """CustomJoint: body-fixed rotations, translations in the parent frame (kinematics doc)."""
    model = read_osim(SHARED / file)
    ref = json.loads((FIXTURES / fixture).read_text())
    worst = 0.0
    for pose in ref["poses"]:
        poses = body_poses_in_ground(model, coordinate_values(model, pose["coordinates"]))
        for body, X in pose["body_transforms"].items():
            ours = inverse(poses["pelvis"]) @ poses[body]
            worst = max(worst, np.abs(ours - np.array(X)).max())
    assert worst < 1e-12
