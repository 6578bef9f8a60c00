"""The COM feedback law: its signs (forward sway excites the plantarflexors, backward sway
the dorsiflexor), its clipping, and gains set in the Context."""

from __future__ import annotations

import numpy as np
import pytest

from srs_drake.errors import SrsDrakeError
from srs_drake.perturbation.feedback import ComFeedback

MUSCLES = ("hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r", "vasti_r",
           "gastroc_r", "soleus_r", "tib_ant_r")
SIGNS = np.array([0, 0, 0, 0, 0, 0, 1, 1, -1], dtype=float)  # plantarflexors +, tib_ant -
BASELINE = np.full(9, 0.05)
GAINS = np.tile([2.0, 0.5, 0.01], (9, 1))  # per m, per m/s, per m/s^2


def excitation(com, gains=GAINS):
    system = ComFeedback(BASELINE, gains, SIGNS, np.full(9, 0.01))
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, np.asarray(com, dtype=float))
    return dict(zip(MUSCLES, system.get_output_port().Eval(context)))


def test_forward_sway_raises_plantarflexor_excitation_and_backward_the_dorsiflexor():
    forward = excitation([0.02, 0.0, 0.0])  # COM 2 cm anterior of its place on the platform
    assert forward["soleus_r"] == pytest.approx(0.05 + 2.0 * 0.02)
    assert forward["gastroc_r"] == pytest.approx(0.09)
    assert forward["tib_ant_r"] == 0.05 and forward["vasti_r"] == 0.05
    backward = excitation([-0.02, -0.1, 0.0])
    assert backward["tib_ant_r"] == pytest.approx(0.05 + 2.0 * 0.02 + 0.5 * 0.1)
    assert backward["soleus_r"] == 0.05  # one-sided: backward sway does not relax them


def test_excitation_is_clipped_to_the_activation_range():
    assert excitation([10.0, 0.0, 0.0])["soleus_r"] == 1.0
    low = excitation([0.0, 0.0, 0.0], gains=np.tile([2.0, 0.5, 0.01], (9, 1)))
    assert min(low.values()) >= 0.01


def test_gains_live_in_the_context_and_are_checked():
    system = ComFeedback(BASELINE, GAINS, SIGNS, np.full(9, 0.01))
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, np.array([0.02, 0.0, 0.0]))
    system.set_gains(context, 2 * GAINS)
    assert system.get_output_port().Eval(context)[7] == pytest.approx(0.05 + 4.0 * 0.02)
    with pytest.raises(SrsDrakeError, match="gains must be"):
        system.set_gains(context, np.ones((3, 3)))
    with pytest.raises(SrsDrakeError, match="signs -1, 0 or 1"):
        ComFeedback(BASELINE, GAINS, np.full(9, 2.0), np.full(9, 0.01))
    ad = system.ToAutoDiffXd()
    assert ad.num_output_ports() == 1
