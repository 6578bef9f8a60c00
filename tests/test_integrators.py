"""The integrator choice: Drake's Simulator path against the default radau5 (scipy), with
and without the delay line of a feedback run.

Each is an independent integration of the same Diagram (a different method and error
control), so agreement is a check of both against each other, at their stated accuracy
settings: radau3 at target 1e-4 (the README's recommended setting for it) and radau5 at the
default 1e-3."""

from __future__ import annotations

import numpy as np
import pytest

from srs_drake.perturbation.runner import PerturbationRunner
from srs_drake.perturbation.simulate import JOINTS, PerturbationOptions

RADAU3_TARGET = 1e-4


@pytest.fixture(scope="module")
def runner():
    return PerturbationRunner("standing2d")


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_radau3_and_radau5_agree_within_a_tenth_of_a_percent(runner, direction):
    """The angle change of every reported joint at 50 and 100 ms: within 0.1 % (issue 21),
    and the tendon forces at the end within 0.1 % of the largest."""
    five = runner.run(PerturbationOptions(direction=direction))
    three = runner.run(PerturbationOptions(direction=direction, integrator="radau3",
                                           integrator_accuracy=RADAU3_TARGET))
    assert three.integrator["scheme"] == "radau3" and five.integrator["scheme"] == "radau5"
    for joint in JOINTS:
        for t in (0.05, 0.1):
            a, b = five.angle_change_deg(joint, t), three.angle_change_deg(joint, t)
            assert abs(a - b) <= 1e-3 * abs(a), (joint, t, a, b)
    scale = np.abs(five.tendon_force[-1]).max()
    np.testing.assert_allclose(three.tendon_force[-1], five.tendon_force[-1],
                               atol=1e-3 * scale)


def test_feedback_runs_under_drakes_simulator(runner):
    """A feedback run under radau3: Drake's Simulator performs the delay line's periodic
    updates itself. Its COM trace, excitations and ankle angle follow radau5's method of
    steps (within 0.1 % of the peak, 150 ms: the delay line has answered by then), and the
    discrete state it reports at each sample is the one the excitation was computed from."""
    common = dict(feedback="default", duration=0.15)
    five = runner.run(PerturbationOptions(**common))
    three = runner.run(PerturbationOptions(**common, integrator="radau3",
                                           integrator_accuracy=RADAU3_TARGET))
    assert "sample_period_s" in three.integrator
    com5, com3 = five.feedback["com"][:, 0], three.feedback["com"][:, 0]
    np.testing.assert_allclose(com3, com5, atol=1e-3 * np.abs(com5).max())
    e5, e3 = five.feedback["excitation"], three.feedback["excitation"]
    assert np.abs(e5 - e5[0]).max() > 1e-3  # the feedback has acted
    np.testing.assert_allclose(e3, e5, atol=1e-3 * np.abs(e5).max())
    np.testing.assert_allclose(three.angles["ankle"] - three.angles["ankle"][0],
                               five.angles["ankle"] - five.angles["ankle"][0],
                               atol=1e-3 * np.abs(five.angles["ankle"]
                                                  - five.angles["ankle"][0]).max())


@pytest.mark.slow
def test_whole_feedback_response_under_both_integrators(runner):
    """The 600 ms response: peak COM excursion within 0.1 % (issue 21; measured
    0.0713700 against 0.0713773 m)."""
    common = dict(feedback="default", duration=0.6)
    five = runner.run(PerturbationOptions(**common))
    three = runner.run(PerturbationOptions(**common, integrator="radau3",
                                           integrator_accuracy=RADAU3_TARGET))
    p5 = five.feedback["measures"]["com_excursion_m"]["peak"]
    p3 = three.feedback["measures"]["com_excursion_m"]["peak"]
    assert abs(p3 - p5) <= 1e-3 * abs(p5)


def test_unknown_integrator_is_refused_with_the_choices():
    from srs_drake.errors import SrsDrakeError

    with pytest.raises(SrsDrakeError, match="unknown integrator 'rk45'; use radau5, .*radau3"):
        PerturbationOptions(integrator="rk45")
