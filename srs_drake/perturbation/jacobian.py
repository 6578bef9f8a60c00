"""The Jacobian of the perturbation Diagram's dynamics, from its structure.

The stiff integrator needs ``J = d xdot / d x`` for its Newton iterations. A plain
forward-difference Jacobian costs one evaluation of the Diagram per state (17 for standing2d,
26 with activation dynamics). The Diagram's structure (``diagram`` module doc) gives most of
it for less:

* a muscle's tendon-force rate depends on its own normalized tendon force ``F~T_i`` only
  (with the plant's state and its activation given: ``mechanics.explicit_dynamics``), so one
  evaluation with every ``F~T_i`` stepped at once gives the whole diagonal block;
* the accelerations depend on the tendon forces only through the applied generalized force
  ``tau = R^T F0 F~T`` (``MuscleActuation``), and linearly, with the platform's (and held
  coordinates') accelerations prescribed: ``d vdot / d F~T = G R^T diag(F0)`` with
  ``G = d vdot / d tau`` (``PrescribedPlatformForce.acceleration_per_applied_force``), in
  closed form;
* with activation dynamics, a muscle's activation rate depends on its own activation only
  (the excitation is held by the delay line or constant) and its tendon-force rate on its own
  activation only; the accelerations do not depend on activations (the tendon force is a
  state): one more evaluation with every activation stepped at once;
* every other state (the plant's positions and velocities) by forward differences, one
  evaluation each.

For standing2d that is 10 evaluations (11 with activation dynamics) against 17 (26). The
steps are ``1e-8 max(|x_j|, 1e-3)`` (about the square root of the machine epsilon, relative).
``tests/test_perturbation_jacobian.py`` checks it against central differences of the Diagram.
"""

from __future__ import annotations

import numpy as np


def state_slice(diagram, system) -> slice:
    """Where ``system``'s continuous state sits in ``diagram``'s state vector (found by
    writing a marker into the subsystem's Context)."""
    context = diagram.CreateDefaultContext()
    context.SetContinuousState(np.zeros(context.num_continuous_states()))
    sub = system.GetMyMutableContextFromRoot(context)
    n = sub.num_continuous_states()
    sub.SetContinuousState(np.arange(1.0, n + 1.0))
    where = np.flatnonzero(context.get_continuous_state_vector().CopyToVector())
    if where.size != n or (n and np.any(np.diff(where) != 1)):
        raise RuntimeError(f"the continuous state of {system.get_name()} is not one block of "
                           f"the Diagram's state")
    return slice(int(where[0]), int(where[0]) + n) if n else slice(0, 0)


def relative_steps(y: np.ndarray) -> np.ndarray:
    """Forward-difference steps: ``1e-8 max(|y|, 1e-3)``."""
    return 1e-8 * np.maximum(np.abs(y), 1e-3)


class StructuredJacobian:
    """``J(t, x)`` of the perturbation Diagram (module doc), its derivatives evaluated by
    ``rhs`` (an ``integrate.TimeDerivatives``, which counts them). ``setup``: the
    ``diagram.PerturbationDiagram``."""

    def __init__(self, setup, rhs):
        self.setup, self.rhs = setup, rhs
        diagram = setup.diagram
        plant = state_slice(diagram, setup.plant)
        self.nv = setup.plant.num_velocities()
        self.v_rows = slice(plant.stop - self.nv, plant.stop)
        self.tendon = state_slice(diagram, setup.muscles)
        self.activation = (state_slice(diagram, setup.activation_dynamics)
                           if setup.activation_dynamics is not None else None)
        grouped = np.zeros(rhs.eval_context.num_continuous_states(), dtype=bool)
        grouped[self.tendon] = True
        if self.activation is not None:
            grouped[self.activation] = True
        self.single = np.flatnonzero(~grouped)  # the columns by plain forward differences
        context = rhs.eval_context
        self._muscle_context = setup.muscles.GetMyContextFromRoot(context)
        self._paths_context = setup.paths.GetMyContextFromRoot(context)
        self._force_context = setup.platform_force.GetMyContextFromRoot(context)
        self.max_isometric_force = setup.muscles.get_parameters(
            self._muscle_context).max_isometric_force

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        rhs = self.rhs
        f0 = rhs(t, y)
        # The closed-form block, at (t, y), before any column is stepped.
        R = self.setup.paths.moment_arm_matrix(self._paths_context)
        G = self.setup.platform_force.acceleration_per_applied_force(self._force_context)
        n = y.size
        J = np.zeros((n, n))
        h = relative_steps(y)
        for j in self.single:
            yj = y.copy()
            yj[j] += h[j]
            J[:, j] = (rhs(t, yj) - f0) / h[j]
        groups = [self.tendon] + ([self.activation] if self.activation is not None else [])
        for cols in groups:
            yg = y.copy()
            yg[cols] += h[cols]
            df = rhs(t, yg) - f0
            idx = np.arange(cols.start, cols.stop)
            for block in groups:  # each muscle's rates depend on its own state in the group
                J[np.arange(block.start, block.stop), idx] = df[block] / h[cols]
        J[self.v_rows, self.tendon] = G @ (R.T * self.max_isometric_force)
        return J
