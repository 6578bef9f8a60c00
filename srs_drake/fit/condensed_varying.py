"""Time-varying activations in reduced space: the knots' activations and the MTU offsets.

The reduced-space method of ``condensed`` with one activation per muscle and knot: for
given activations ``a_jn`` and offsets the collocation equations fix every tendon force
(``condensed.march``, whose sensitivities ``dF~T_j / d(a_0..a_M-1, offset)`` are lower
triangular in the knots), so the time-varying objective

    |e|^2,  e = [ sqrt(c_j / S) (T_jk - T_ID,jk) ;  sqrt(w c_j / S) a_jn ]

(``c_j`` trapezoid weights, ``S`` the cost scale: ``int sum (T - T_ID)^2 dt + w int sum a^2
dt``) is a least-squares problem in ``N (M + 1)`` variables with an exact Jacobian.

The Gauss-Newton matrix is a low-rank update of a diagonal: ``H = U U' + D`` with ``U`` the
transposed torque-tracking Jacobian (``M K`` columns: torques are few, muscles and knots
many) and ``D`` the effort's diagonal plus Levenberg-Marquardt damping, so each step solves
through its dual in the ``M K`` torque-tracking residuals (``bounded_step``), in
``O(N M (M K)^2)`` per Newton iteration instead of ``O((N M)^3)``, with the bounds
(activations in ``[a_min, a_max]``, offsets within the tolerance) exact.

Onsets: isometric and steady (the march's start); a free onset is left to SNOPT and IPOPT.
"""

from __future__ import annotations

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.fit.condensed import (
    ABSOLUTE_DECREASE,
    MarchError,
    ReducedResult,
    march,
)

DUAL_ITERATIONS = 60
DUAL_TOLERANCE = 1e-10


def residuals(problem, a: np.ndarray, offset_mm: np.ndarray, weight: float, previous=None):
    """``e`` and its Jacobian blocks for activations ``a`` (M, N) and offsets (module doc).

    The variables are ordered per muscle, ``x[n P + i] = a_in`` for ``i < M`` and
    ``x[n P + M] = offset_n`` (``P = M + 1``), as ``March.S``'s columns. Returns
    ``(e_track, e_effort, J_track (M K, N P), effort_diagonal (N P), march)``.
    """
    m = march(problem, a, offset_mm, previous)
    c = problem.trapezoid_weights()
    F0 = problem.p.max_isometric_force
    M, N, K = problem.M, problem.N, problem.K
    P = M + 1
    torques = np.einsum("jnk,n,jn->jk", problem.arms, F0, m.F)
    root = np.sqrt(c / problem.cost_scale)
    e_track = (root[:, None] * (torques - problem.id_torques)).ravel()
    root_w = np.sqrt(weight * c / problem.cost_scale)  # (M,)
    e_effort = (root_w[:, None] * a).T.ravel()  # muscle-major, as x without the offsets
    # d T_jk / d theta_ni = arms_jnk F0_n S_jni
    J = np.einsum("j,jnk,n,jni->jkni", root, problem.arms, F0, m.S).reshape(M * K, N * P)
    diag = np.zeros((N, P))
    diag[:, :M] = root_w[None, :]
    return e_track, e_effort, J, diag.ravel(), m


def bounded_step(U: np.ndarray, d: np.ndarray, g: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, lam: np.ndarray | None = None,
                 iterations: int = DUAL_ITERATIONS) -> tuple[np.ndarray, np.ndarray, bool]:
    """Minimize ``0.5 s'(U U' + diag(d)) s + g's`` over ``lo <= s <= hi`` (``d > 0``) through
    its dual in ``y = U's`` (module doc): with a multiplier ``lam`` of that equation,

        s(lam) = clip(-(g + U lam) / d, lo, hi)
        q(lam) = -|lam|^2 / 2 + s' diag(d) s / 2 + (g + U lam)' s        (concave)
        grad q = U' s(lam) - lam,   -hess q = I + U_F' diag(1/d_F) U_F   (F: unclipped)

    maximized by Newton's method with a backtracking line search (semismooth: the Hessian
    changes only where a component of ``s`` meets its bound). The dual has as many
    variables as ``U`` has columns (torques times knots), and strong duality makes
    ``s(lam*)`` the step. ``lam``: a first guess (the multiplier of a neighbouring step);
    returns ``(s, lam, solved)``, ``solved`` False when the iterations ran out first."""
    lam = np.zeros(U.shape[1]) if lam is None else lam.copy()
    W = U / d[:, None]

    def primal(lam):
        return np.clip(-(g + U @ lam) / d, lo, hi)

    def dual(lam, s):
        return -0.5 * lam @ lam + 0.5 * s @ (d * s) + (g + U @ lam) @ s

    s = primal(lam)
    q = dual(lam, s)
    free = (s > lo) & (s < hi)
    H = np.eye(U.shape[1]) + W[free].T @ U[free]
    solved = False
    for _ in range(iterations):
        grad = U.T @ s - lam
        if np.max(np.abs(grad)) <= DUAL_TOLERANCE * (1.0 + np.max(np.abs(U.T @ s))):
            solved = True
            break
        direction = np.linalg.solve(H, grad)
        t, slope = 1.0, grad @ direction
        while True:
            s_t = primal(lam + t * direction)
            q_t = dual(lam + t * direction, s_t)
            if q_t >= q + 1e-4 * t * slope or t < 1e-10:
                break
            t *= 0.5
        lam, s, q = lam + t * direction, s_t, q_t
        # The Hessian changes only where a component met or left its bound: rank updates.
        now = (s > lo) & (s < hi)
        added, removed = now & ~free, free & ~now
        if added.any():
            H += W[added].T @ U[added]
        if removed.any():
            H -= W[removed].T @ U[removed]
        free = now
    return s, lam, solved


def solve_reduced_varying(problem, weight: float, a0: np.ndarray, offset0: np.ndarray,
                          max_iterations: int = 100, tolerance: float = 1e-7,
                          previous=None) -> ReducedResult:
    """Bound-constrained Levenberg-Marquardt on the time-varying reduced problem (module
    doc); ``a0`` (M, N) and ``offset0`` (N,) start it. Statuses as
    ``condensed.solve_reduced``. BLAS runs on one thread: its matrices are a few hundred
    wide, where threads cost more than they bring (24x slower with other processes
    running on these 2 cores, measured)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _solve(problem, weight, a0, offset0, max_iterations, tolerance, previous)


def _solve(problem, weight, a0, offset0, max_iterations, tolerance, previous):
    if problem.options.onset == "free":
        raise SrsDrakeError("the reduced-space method needs an isometric or steady onset; "
                            "a free onset is solved by --solver snopt or ipopt")
    M, N = problem.M, problem.N
    P = M + 1
    tol_mm = problem.options.mtu_length_tolerance / 1e-3
    lo = np.zeros((N, P))
    hi = np.zeros((N, P))
    lo[:, :M] = np.asarray(problem.p.min_activation, dtype=float)[:, None]
    hi[:, :M] = problem.options.max_activation
    lo[:, M], hi[:, M] = -tol_mm, tol_mm
    lo, hi = lo.ravel(), hi.ravel()

    def unpack(x):
        theta = x.reshape(N, P)
        return theta[:, :M].T.copy(), theta[:, M].copy()

    x = np.clip(np.column_stack([np.asarray(a0, dtype=float).T, offset0]).ravel(), lo, hi)
    try:
        state = residuals(problem, *unpack(x), weight, previous)
    except MarchError:
        state = residuals(problem, *unpack(x), weight, None)

    def value_of(s):
        return float(s[0] @ s[0] + s[1] @ s[1])

    value = value_of(state)
    mu = 1e-4
    status, iteration = "iteration_limit", 0
    lam = None  # the dual multiplier, carried from step to step as the next one's guess

    def model(U, diag, g, step):
        return -(g @ step + 0.5 * (np.sum((U.T @ step) ** 2) + np.sum(diag ** 2 * step ** 2)))

    for iteration in range(1, max_iterations + 1):
        e_t, e_e, J, diag, m = state
        U = J.T  # (N P, M K)
        effort_rows = np.zeros(N * P)
        effort_rows[diag > 0] = e_e
        g = U @ e_t + diag * effort_rows
        h_diag = np.einsum("ij,ij->i", U, U) + diag ** 2
        scale = np.maximum(h_diag, 1e-12 * max(float(h_diag.max()), 1e-300))
        negligible = tolerance * value + ABSOLUTE_DECREASE
        done = False
        while True:
            step, lam, solved = bounded_step(U, diag ** 2 + mu * scale, g, lo - x, hi - x,
                                             lam)
            predicted = model(U, diag, g, step)
            if solved and predicted <= negligible:
                # Even the damped model sees no decrease: converged if the Gauss-Newton
                # model itself predicts a negligible one (as condensed.solve_reduced), its
                # bounded minimum found (an unsolved dual says nothing).
                newton, _, exact = bounded_step(U, diag ** 2 + 1e-9 * scale, g, lo - x,
                                                hi - x, lam)
                if exact and model(U, diag, g, newton) <= negligible:
                    done = True
                    break
            trial = np.clip(x + step, lo, hi)
            try:
                trial_state = residuals(problem, *unpack(trial), weight, m)
                value_t = value_of(trial_state)
            except MarchError:
                value_t = np.inf
            if value_t < value:
                break
            mu *= 10.0
            if mu > 1e10:
                a, off = unpack(x)
                return ReducedResult(a, off, m, iteration, "stalled", value)
        if done:
            status = "converged"
            break
        gain = (value - value_t) / max(predicted, 1e-300)
        mu = max(mu * (0.3 if gain > 0.75 else 1.0 if gain > 0.25 else 3.0), 1e-12)
        span = np.where(hi > lo, hi - lo, 1.0)
        converged = value - value_t <= negligible or np.max(np.abs(trial - x) / span) < 1e-10
        x, state, value = trial, trial_state, value_t
        if converged:
            status = "converged"
            break
    a, off = unpack(x)
    return ReducedResult(a, off, state[4], iteration, status, value)
