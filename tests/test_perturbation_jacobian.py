"""The structured Jacobian of the perturbation Diagram (``perturbation.jacobian``) against
finite differences of the Diagram's own time derivatives.

Two references, both independent of the structure it assumes: forward differences over
every state (what the integrator used before, 17 or 26 evaluations; the same steps, so the
columns it differences one by one agree to rounding and the grouped ones to the
differences' own truncation), and central differences for its closed-form block
``d vdot / d F~T`` (smooth: linear in the tendon forces)."""

from __future__ import annotations

import numpy as np
import pytest

from srs_drake.perturbation.integrate import TimeDerivatives
from srs_drake.perturbation.jacobian import StructuredJacobian, relative_steps
from srs_drake.perturbation.runner import PerturbationRunner
from srs_drake.perturbation.simulate import PerturbationOptions


def _forward_differences(rhs, t, x):
    f0 = rhs(t, x)
    h = relative_steps(x)
    J = np.empty((x.size, x.size))
    for j in range(x.size):
        y = x.copy()
        y[j] += h[j]
        J[:, j] = (rhs(t, y) - f0) / h[j]
    return J


@pytest.fixture(scope="module", params=[None, "default"], ids=["held", "feedback"])
def state(request):
    """A Diagram, its Context and a state 60 ms into a run (the muscles' forces changed),
    without and with the feedback chain (activation states, held coordinates)."""
    runner = PerturbationRunner("standing2d")
    options = PerturbationOptions(feedback=request.param, duration=0.06)
    result = runner.run(options)
    setup, context, _ = runner.setup_for(
        None if request.param is None else result.feedback["gains"].sample_period,
        runner.hold_for(options))
    scratch = setup.diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(context)
    return setup, scratch, context.get_time(), context.get_continuous_state_vector().CopyToVector()


def test_structured_jacobian_against_finite_differences(state):
    setup, scratch, t, x = state
    rhs = TimeDerivatives(setup.diagram, scratch)
    jacobian = StructuredJacobian(setup, rhs)
    before = rhs.calls
    J = jacobian(t, x)
    used = rhs.calls - before
    n_groups = 1 + (setup.activation_dynamics is not None)
    plant_states = setup.plant.num_positions() + setup.plant.num_velocities()
    assert used == 1 + plant_states + n_groups  # 10 (11 with activations) against 17 (26)
    reference = _forward_differences(rhs, t, x)
    single = jacobian.single
    np.testing.assert_allclose(J[:, single], reference[:, single], rtol=0, atol=1e-12)
    tendon = jacobian.tendon
    for rows in [tendon] + ([jacobian.activation] if jacobian.activation else []):
        block, ref = J[rows, tendon], reference[rows, tendon]
        assert np.abs(block - ref).max() <= 1e-5 * np.abs(ref).max() + 1e-9
    if jacobian.activation is not None:
        block, ref = J[tendon, jacobian.activation], reference[tendon, jacobian.activation]
        assert np.abs(ref).max() > 0
        assert np.abs(block - ref).max() <= 1e-5 * np.abs(ref).max()
    # The closed-form block against central differences of the Diagram.
    central = np.empty((jacobian.nv, tendon.stop - tendon.start))
    for k, j in enumerate(range(tendon.start, tendon.stop)):
        h = 1e-6 * max(abs(x[j]), 1e-2)
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        central[:, k] = (rhs(t, up) - rhs(t, down))[jacobian.v_rows] / (2 * h)
    closed = J[jacobian.v_rows, tendon]
    assert np.abs(central).max() > 1.0
    np.testing.assert_allclose(closed, central, rtol=0, atol=1e-6 * np.abs(central).max())
