"""Baseline activations: least effort that holds the standing posture (SPEC 4).

At the posture the muscles are in static equilibrium (zero fiber velocity,
SRS reference at the current fiber length), so each muscle's tendon force is
a function ``F_T,m(a_m)`` of its activation alone
(``mechanics.static_equilibrium``). The baseline activations solve::

    minimize   sum_m a_m^2
    subject to sum_m r_mk F_T,m(a_m) + tau_g,k = 0   for every joint k (not the platform)
               0 <= a_m <= a_max (0.3)

with SNOPT (SPEC 7), the exact equilibrium slopes ``dF_T/da``
(``mechanics.static_equilibrium_slope``), and a final minimum-norm Newton correction of the free
activations (kept within ``[a_min, a_max]``) so that the balance holds to
round-off. A solve that SNOPT does not report as successful is an error,
and so is a balance that the correction cannot close. Tendon forces are
static equilibria, so ``F_T >= 0`` holds by construction (SPEC 2.1's
non-negative curves); it is checked.

Below its minimum activation ``a_min`` (0.01, OpenSim's ``minimum_activation``
of these muscles) a muscle's contractile element does not change
(``mechanics``), so ``F_T,m`` is flat there and the problem has a kink at
``a_min``. Activations are therefore bounded below by ``a_min``, as in OpenSim:
every muscle keeps at least that activation (and the SRS that goes with it),
and the same bound holds in the activation problem (``srs_drake.fit``), so
that its solutions and these baselines describe the same muscles.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

from srs_drake import snopt
from srs_drake.errors import SrsDrakeError
from srs_drake.muscle import mechanics
from srs_drake.muscle.parameters import MuscleParameters
from srs_drake.muscle.validation import check_no_push

ACTIVATION_BOUND = 0.3
BALANCE_TOLERANCE = 1e-9  # N m


@dataclasses.dataclass(frozen=True)
class BaselineActivations:
    activations: np.ndarray
    normalized_tendon_force: np.ndarray
    tendon_force: np.ndarray  # N
    coordinates: tuple[str, ...]  # the balanced coordinates
    muscle_torques: np.ndarray  # N m, per coordinate
    gravity_torques: np.ndarray  # N m, per coordinate
    solver: str
    status: str
    snopt: snopt.SnoptReport | None = None

    @property
    def max_residual(self) -> float:
        return float(np.max(np.abs(self.muscle_torques + self.gravity_torques)))

    @property
    def effort(self) -> float:
        return float(np.sum(self.activations ** 2))


def solve_baseline_activations(parameters: MuscleParameters, mtu_length: np.ndarray,
                               moment_arms: np.ndarray, gravity_torques: np.ndarray,
                               coordinates: tuple[str, ...],
                               upper: float = ACTIVATION_BOUND) -> BaselineActivations:
    """Least-effort activations that balance gravity (module doc).

    ``moment_arms`` is (N, K) about the K ``coordinates`` to balance and
    ``gravity_torques`` (K,) the generalized gravity forces there. Raises
    ``ValueError`` naming the coordinates when the posture cannot be held with
    activations in ``[a_min, upper]``.
    """
    n = parameters.size
    F0 = parameters.max_isometric_force
    R = np.asarray(moment_arms, dtype=float)
    tau_g = np.asarray(gravity_torques, dtype=float)

    def forces(a):
        return mechanics.static_equilibrium(mtu_length, a, parameters, names=parameters.names)

    def slopes(a):
        return mechanics.static_equilibrium_slope(forces(a), mtu_length, a, parameters)

    def balance(a):
        return R.T @ (F0 * forces(a)) + tau_g

    def jacobian(a):
        return R.T * (F0 * slopes(a))[None, :]

    # SNOPT sees the balance relative to the largest gravity torque (order one); the
    # Newton correction below then closes it in N m.
    scale = 1.0 / max(float(np.max(np.abs(tau_g))), 1.0)

    def constraint(a):
        if a.dtype == object and isinstance(a.flat[0], AutoDiffXd):
            values = ExtractValue(a).ravel()
            grad = ExtractGradient(a)
            return InitializeAutoDiff(scale * balance(values),
                                      scale * jacobian(values) @ grad).ravel()
        return scale * balance(np.asarray(a, dtype=float))

    prog = MathematicalProgram()
    a = prog.NewContinuousVariables(n, "a")
    lower = np.asarray(parameters.min_activation, dtype=float)
    prog.AddBoundingBoxConstraint(lower, np.full(n, upper), a)
    prog.AddQuadraticCost(2.0 * np.eye(n), np.zeros(n), a)
    prog.AddConstraint(constraint, np.zeros(len(tau_g)), np.zeros(len(tau_g)), a,
                       description="muscle torques balance gravity")
    # Start from the activations that balance each muscle's share of the torque,
    # the least-squares guess of the linearized problem.
    guess = np.clip(np.linalg.lstsq(jacobian(np.full(n, 0.05)), -(balance(np.zeros(n))),
                                    rcond=None)[0], lower, upper)
    result, report = snopt.solve(prog, guess, (
        ("Major feasibility tolerance", 1e-10), ("Major optimality tolerance", 1e-8),
        ("Major iterations limit", 500)))
    bounds = f"[{float(np.min(lower)):g}, {upper:g}]"
    if not report.success:
        raise SrsDrakeError(
            f"the posture cannot be held by the muscles with activations in {bounds} "
            f"(their minimum activation to {upper:g}): SNOPT did not converge "
            f"({report.status}, exit code {report.exit_code}: {report.exit_message})")
    act = np.clip(result.GetSolution(a), lower, upper)
    # Minimum-norm Newton correction of the free activations: exact balance.
    for _ in range(8):
        g = balance(act)
        if np.max(np.abs(g)) < BALANCE_TOLERANCE:
            break
        free = (act > lower) & (act < upper - 1e-12)
        J = jacobian(act)[:, free]
        if not free.any() or np.linalg.matrix_rank(J) < len(g):
            break
        act[free] = np.clip(act[free] - J.T @ np.linalg.solve(J @ J.T, g), lower[free], upper)
    g = balance(act)
    if np.max(np.abs(g)) > BALANCE_TOLERANCE:
        worst = ", ".join(f"{c} {v:+.3g} N m" for c, v in zip(coordinates, g)
                          if abs(v) > BALANCE_TOLERANCE)
        raise SrsDrakeError(
            f"the posture cannot be held by the muscles with activations in {bounds} "
            f"(their minimum activation to {upper:g}) "
            f"(solver: {report.status}; unbalanced: {worst})")
    F = forces(act)
    check_no_push(F0 * F, parameters.names, "least-effort baseline")
    return BaselineActivations(
        activations=act, normalized_tendon_force=F, tendon_force=F0 * F,
        coordinates=tuple(coordinates), muscle_torques=R.T @ (F0 * F), gravity_torques=tau_g,
        solver="SNOPT", status=report.status, snopt=report)
