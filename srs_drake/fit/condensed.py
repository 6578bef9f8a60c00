"""The collocation equations solved knot by knot: the activation problem in reduced space.

For fixed activations ``a`` and MTU-length offsets, the problem's equality
constraints determine every other variable, one knot after the other, each
muscle on its own:

- at t0 the fibers are isometric: ``F~T_0`` is the static equilibrium at
  ``lMT_0`` (``mechanics.static_equilibrium``), ``dF~T_0 = fT'(lT~_0) vMT_0 / lTs``,
  and the SRS reference is the fiber length there;
- from knot j-1 to j the trapezoidal collocation (DirectCollocation's defect
  for these linear dynamics) gives ``dF~T_j = 2 (F~T_j - F~T_j-1)/h - dF~T_j-1``,
  and the force balance ``implicit_residual(F~T_j, dF~T_j, ...) = 0`` is solved for
  ``F~T_j`` by Newton's method (vectorized over muscles). Given a march at nearby
  activations and offsets, all knots are solved at once instead: its
  sensitivities predict every ``F~T_j`` and one Newton iteration evaluates every
  knot's residual in a single vectorized call (the Jacobian is lower triangular
  in the knots, so the step is a forward substitution); the knot-by-knot march
  takes over if that does not converge.

Forward sensitivities of every ``F~T_j`` with respect to each muscle's own
activation and offset follow by the implicit-function theorem at each knot,
so the reduced objective (torque tracking plus effort, a function of 2N
variables) is a least-squares problem with an exact Jacobian.
``solve_reduced`` minimizes it by bound-constrained Levenberg-Marquardt, and
``ActivationProblem.solve`` hands the result to the full DirectCollocation
program.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from srs_drake.muscle import mechanics

# An objective decrease below this (absolute, in the scaled objective: a mean squared
# torque error relative to the trial's largest torque) is negligible: 1e-13 is a change
# of the relative RMS torque error by about 3e-7.
ABSOLUTE_DECREASE = 1e-13
NEWTON_TOLERANCE = 1e-9  # normalized tendon force (2e-5 N for the strongest muscle)
NEWTON_ITERATIONS = 30


class MarchError(RuntimeError):
    """Newton's method failed at a knot."""


@dataclasses.dataclass
class March:
    F: np.ndarray  # (M, N) normalized tendon force at the knots
    dF: np.ndarray  # (M, N)  # noqa: N815 (the symbol of the equations)
    lref: np.ndarray  # (N,) m
    S: np.ndarray  # (M, N, P): dF~T/d(theta); constant: theta = (a, offset in mm), P = 2;
    # time-varying: theta = (a_0 .. a_M-1, offset in mm), P = M + 1
    a: np.ndarray = None
    offset_mm: np.ndarray = None


def march(problem, a: np.ndarray, offset_mm: np.ndarray, previous: March | None = None,
          knots: int | None = None) -> March:
    """Solve the collocation equations knot by knot (module doc).

    ``previous`` (a march at nearby activations and offsets) gives Newton's method
    its first guess through the sensitivities: ``F~T_j ~ previous + S_j d(theta)``.
    """
    p, N, h = problem.p, problem.N, problem.h
    M = problem.M if knots is None else knots
    MM = 1e-3
    lmt = problem.lmt_rec[:M] + MM * offset_mm[None, :]
    vmt = problem.vmt_rec[:M]
    kT, lTs = p.tendon_stiffness, p.tendon_slack_length
    varying = np.ndim(a) == 2  # (M, N): an activation per knot
    A = a[:M] if varying else np.broadcast_to(a, (M, N))
    P = M + 1 if varying else 2
    theta = _theta(a, offset_mm)
    a = A[0]  # the onset activation (the SRS element's)
    F = np.zeros((M, N))
    dF = np.zeros((M, N))
    S = np.zeros((M, N, P))
    D = np.zeros((M, N, P))

    # Knot 0, the reference captured there (Newton from the previous march when there is
    # one). Isometric onset: static equilibrium, the tendon stretching with the MTU.
    # Steady onset: constant tendon force, the fiber taking the MTU's velocity.
    guess = previous.F[0] if previous is not None else None
    steady = problem.options.onset == "steady"
    if steady:
        F0 = _steady_start(lmt[0], vmt[0], a, p, guess)
        dF0 = np.zeros(N)
    else:
        F0 = _static_start(lmt[0], a, p, guess)
        dF0 = mechanics.tendon_force_rate(F0, vmt[0], p)[0]
    lref, dlM_dF, dlM_dl = mechanics.fiber_length_with_partials(F0, lmt[0], p)
    pv = p.with_values(srs_reference_fiber_length=lref, onset_activation=a)
    r = mechanics.implicit_residual(F0, dF0, lmt[0], vmt[0], a, pv)
    rate_slope = 0.0 if steady else kT * vmt[0] / lTs  # d(dF~T_0)/dF~T_0
    G_F = r.d_tendon_force + r.d_tendon_force_rate * rate_slope + r.d_reference * dlM_dF
    G_a = r.d_activation + r.d_onset_activation
    G_off = MM * (r.d_mtu_length + r.d_reference * dlM_dl)
    S[0, :, 0] = -G_a / G_F
    S[0, :, -1] = -G_off / G_F
    D[0] = np.broadcast_to(rate_slope, (N,))[:, None] * S[0]
    L = dlM_dF[:, None] * S[0]
    L[:, -1] += MM * dlM_dl
    F[0], dF[0] = F0, dF0
    a_saved = (A.copy() if varying else a.copy())

    if previous is not None and M > 1:
        shift = theta - _theta(previous.a, previous.offset_mm)
        predicted = previous.F[:M] + np.einsum("jnt,nt->jn", previous.S[:M], shift)
        predicted[0] = F0
        solved = _newton_all_knots(predicted, dF0, lmt, vmt, A[1:], pv, h)
        if solved is not None:
            F, dF, r = solved
            _sensitivities(S, D, L, h, MM, lambda j: _row(r, j - 1), varying)
            return March(F, dF, lref, S, a_saved, offset_mm.copy())
    partials = [None] * M
    for j in range(1, M):
        Fj = F[j - 1] + h * dF[j - 1] if previous is None else predicted[j]
        for _ in range(NEWTON_ITERATIONS):
            dFj = 2.0 * (Fj - F[j - 1]) / h - dF[j - 1]
            r = mechanics.implicit_residual(Fj, dFj, lmt[j], vmt[j], A[j], pv)
            slope = r.d_tendon_force + r.d_tendon_force_rate * (2.0 / h)
            step = r.residual / slope
            Fj = Fj - step
            if np.max(np.abs(step)) < NEWTON_TOLERANCE:
                # Quadratic convergence leaves an error of order step**2 after this
                # last step; the partials one step back serve the sensitivities below.
                dFj = 2.0 * (Fj - F[j - 1]) / h - dF[j - 1]
                break
        else:
            Fj = _bisect_knot(F[j - 1], dF[j - 1], lmt[j], vmt[j], A[j], pv, h)
            if Fj is None:
                worst = int(np.argmax(np.abs(step)))
                raise MarchError(f"Newton's method did not converge at knot {j} for muscle "
                                 f"{problem.trial.muscles[worst]}")
            dFj = 2.0 * (Fj - F[j - 1]) / h - dF[j - 1]
            r = mechanics.implicit_residual(Fj, dFj, lmt[j], vmt[j], A[j], pv)
        partials[j] = r
        F[j], dF[j] = Fj, dFj
    _sensitivities(S, D, L, h, MM, lambda j: partials[j], varying)
    return March(F, dF, lref, S, a_saved, offset_mm.copy())


def _theta(a: np.ndarray, offset_mm: np.ndarray) -> np.ndarray:
    """The march's parameters per muscle, (N, P): (a, offset) or (a_0 .. a_M-1, offset)."""
    if np.ndim(a) == 2:
        return np.column_stack([np.asarray(a).T, offset_mm])
    return np.stack([a, offset_mm], axis=1)


BRACKET = (0.0, 5.0)  # normalized tendon force: the program's bounds


def _bisect_knot(F_prev, dF_prev, lmt, vmt, a, pv, h, iterations: int = 60):
    """Knot j's force balance by bisection on ``F~T_j`` in ``BRACKET``, every muscle at
    once, then Newton to polish: the fallback when Newton alone does not converge (a poor
    first guess where the fiber velocity changes fast). The residual falls as ``F~T_j``
    rises (a larger tendon force leaves less to the fiber and, through the collocated rate,
    shortens it faster), so a sign change brackets the root. None if there is none."""
    def r_of(F):
        return mechanics.implicit_residual(F, 2.0 * (F - F_prev) / h - dF_prev, lmt, vmt, a,
                                           pv, slope_only=True)

    lo = np.full_like(F_prev, BRACKET[0])
    hi = np.full_like(F_prev, BRACKET[1])
    r_lo, r_hi = r_of(lo).residual, r_of(hi).residual
    if not (np.all(r_lo >= 0.0) and np.all(r_hi <= 0.0)):
        return None
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        positive = r_of(mid).residual > 0.0
        lo, hi = np.where(positive, mid, lo), np.where(positive, hi, mid)
    F = 0.5 * (lo + hi)
    for _ in range(NEWTON_ITERATIONS):
        r = r_of(F)
        step = r.residual / (r.d_tendon_force + r.d_tendon_force_rate * (2.0 / h))
        F = F - step
        if np.max(np.abs(step)) < NEWTON_TOLERANCE:
            return F
    return None


def _row(r: mechanics.ImplicitResidual, j: int) -> mechanics.ImplicitResidual:
    """Row ``j`` of residual partials evaluated at many knots at once."""
    return mechanics.ImplicitResidual(*(None if f is None else f[j] for f in r))


def _sensitivities(S, D, L, h, MM, partials_at, varying: bool = False) -> None:
    """Fill ``S[j]`` (and ``D[j]``, d dF~T_j) for j >= 1 by the implicit-function
    theorem on knot j's force balance, given ``S[0]``, ``D[0]`` and ``L`` (the
    reference fiber length's sensitivity). ``varying``: the parameters are the knots'
    activations and the offset (``March.S``); knot j's balance depends directly on its
    own activation, on the onset activation a_0 (the SRS element) and on the offset."""
    for j in range(1, S.shape[0]):
        r = partials_at(j)
        slope = r.d_tendon_force + r.d_tendon_force_rate * (2.0 / h)
        history = r.d_tendon_force_rate[:, None] * (-2.0 * S[j - 1] / h - D[j - 1])
        if varying:
            direct = np.zeros_like(S[j])
            direct[:, j] = r.d_activation
            direct[:, 0] += r.d_onset_activation
            direct[:, -1] = MM * r.d_mtu_length
        else:
            direct = np.stack([r.d_activation + r.d_onset_activation, MM * r.d_mtu_length],
                              axis=1)
        S[j] = -(history + direct + r.d_reference[:, None] * L) / slope[:, None]
        D[j] = 2.0 * (S[j] - S[j - 1]) / h - D[j - 1]


def _rates(F: np.ndarray, dF0: np.ndarray, h: float) -> np.ndarray:
    """Tendon-force rates from the trapezoidal defects, all knots at once:
    ``dF_j = 2 (F_j - F_j-1)/h - dF_j-1``, summed in closed form as
    ``dF_j = (-1)^j (dF_0 + (2/h) sum_k<=j (-1)^k (F_k - F_k-1))``."""
    sign = np.where(np.arange(F.shape[0]) % 2 == 0, 1.0, -1.0)[:, None]
    increments = np.zeros_like(F)
    increments[1:] = sign[1:] * (F[1:] - F[:-1])
    return sign * (dF0[None, :] + (2.0 / h) * np.cumsum(increments, axis=0))


def _newton_all_knots(F, dF0, lmt, vmt, a, pv, h, iterations: int = 8):
    """Newton's method on the force balances of knots 1..M-1 together, from a good
    guess ``F`` (row 0 fixed). The residuals are evaluated for all knots in one
    vectorized call; the Jacobian is lower triangular in the knots (each force rate
    depends on the forces before it), so the step follows by forward substitution.
    Returns ``(F, dF, partials at knots 1..)`` or None when it does not converge
    (the knot-by-knot march then takes over)."""
    F = F.copy()
    for _ in range(iterations):
        dF = _rates(F, dF0, h)
        r = mechanics.implicit_residual(F[1:], dF[1:], lmt[1:], vmt[1:], a, pv)
        if not np.all(np.isfinite(r.residual)):
            return None
        # Linearized: d_F dF_j + d_rate d(dF_j) = -r_j with
        # d(dF_j) = 2 (dF_j - dF_j-1)/h - d(dF_j-1).
        step = np.zeros_like(F)
        rate_step = np.zeros(F.shape[1])
        diagonal = r.d_tendon_force + r.d_tendon_force_rate * (2.0 / h)
        for j in range(1, F.shape[0]):
            carry = 2.0 * step[j - 1] / h + rate_step
            step[j] = (-r.residual[j - 1] + r.d_tendon_force_rate[j - 1] * carry) / \
                diagonal[j - 1]
            rate_step = 2.0 * step[j] / h - carry
        F += step
        if np.max(np.abs(step)) < NEWTON_TOLERANCE:
            return F, _rates(F, dF0, h), r
    return None


def _static_start(lmt0, a, p, guess):
    """Static equilibrium at t0 (reference captured): Newton on the isometric force
    balance from ``guess`` when there is one, else ``mechanics.static_equilibrium``."""
    if guess is not None:
        F = guess.copy()
        for _ in range(20):
            r = mechanics.isometric_residual(F, lmt0, a, p)
            step = r.residual / r.d_tendon_force
            F = F - step
            if np.max(np.abs(step)) < 1e-13 and np.all(F >= 0.0):
                return F
    return mechanics.static_equilibrium(lmt0, a, p)


def _steady_start(lmt0, vmt0, a, p, guess):
    """Steady onset at t0 (reference captured): the force balance with ``dF~T/dt = 0``, so
    the fiber moves at ``vMT cos(alpha)``; Newton on it from ``guess`` or from the static
    equilibrium, kept at ``F~T >= 0``."""
    F = guess.copy() if guess is not None else mechanics.static_equilibrium(lmt0, a, p)
    zero = np.zeros_like(F)
    for _ in range(50):
        r = mechanics.implicit_residual(F, zero, lmt0, vmt0, a, p, reference="captured")
        step = r.residual / r.d_tendon_force
        F = np.maximum(F - step, 0.0)
        if np.max(np.abs(step)) < 1e-13:
            return F
    raise MarchError("Newton's method did not find the steady onset state")


def residuals(problem, a: np.ndarray, offset_mm: np.ndarray, weight: float,
              previous: March | None = None, static: bool = False):
    """Least-squares residuals of the scaled objective and their Jacobian in (a, offset_mm).

    ``objective = |e|^2`` with ``e = [sqrt(c_j / S) (T_jk - T_ID,jk) ; sqrt(w / S) a]``
    (``c_j`` trapezoid weights, ``S`` the cost scale). ``static``: only the first
    knot, weighted by the whole window (the posture held throughout).
    """
    m = march(problem, a, offset_mm, previous, knots=1 if static else None)
    c = np.array([problem.options.window]) if static else problem.trapezoid_weights()
    F0 = problem.p.max_isometric_force
    N, K = problem.N, problem.K
    M = c.size
    arms = problem.arms[:M]
    torques = np.einsum("jnk,n,jn->jk", arms, F0, m.F)
    root = np.sqrt(c / problem.cost_scale)[:, None]
    e_track = (root * (torques - problem.id_torques[:M])).ravel()
    root_w = np.sqrt(weight / problem.cost_scale)
    e = np.concatenate([e_track, root_w * a])
    # d T_jk / d theta_n = arms_jnk F0_n S_jn
    base = arms * F0[None, :, None]  # (M, N, K)
    J = np.zeros((M * K + N, 2 * N))
    for t in range(2):
        block = root[:, :, None] * np.transpose(base * m.S[:, :, t][:, :, None], (0, 2, 1))
        J[:M * K, t * N:(t + 1) * N] = block.reshape(M * K, N)
    J[M * K:, :N] = root_w * np.eye(N)
    return e, J, m


def _bounded_least_squares(H, g, lo, hi):
    """Minimize 0.5 d'Hd + g'd subject to lo <= d <= hi (H positive definite): an
    active-set method on a problem of 2N variables, starting with the variables
    that sit on a bound and are pushed against it held there."""
    n = g.size
    d = np.clip(np.zeros(n), lo, hi)
    free = ~(((lo >= 0.0) & (g > 0.0)) | ((hi <= 0.0) & (g < 0.0)))
    for _ in range(4 * n + 10):
        fixed = ~free
        d_new = d.copy()
        if free.any():
            rhs = -(g[free] + H[np.ix_(free, fixed)] @ d[fixed])
            d_new[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        outside = (d_new < lo - 1e-15) | (d_new > hi + 1e-15)
        if outside.any():
            # Step to the boundary along d -> d_new and fix the first variable hit.
            delta = d_new - d
            with np.errstate(divide="ignore", invalid="ignore"):
                t_hit = np.where(delta < 0, (lo - d) / delta, np.where(delta > 0, (hi - d) / delta,
                                                                       np.inf))
            t_hit[~outside] = np.inf
            k = int(np.argmin(t_hit))
            d = d + min(max(t_hit[k], 0.0), 1.0) * delta
            d[k] = lo[k] if delta[k] < 0 else hi[k]
            free[k] = False
            continue
        d = d_new
        grad = H @ d + g
        release = (~free) & (((d <= lo + 1e-15) & (grad < 0)) | ((d >= hi - 1e-15) & (grad > 0)))
        if not release.any():
            return d
        free[int(np.flatnonzero(release)[np.argmax(np.abs(grad[release]))])] = True
    return d


@dataclasses.dataclass(frozen=True)
class ReducedResult:
    """The outcome of ``solve_reduced``."""

    activations: np.ndarray
    offset_mm: np.ndarray
    march: March
    iterations: int  # Levenberg-Marquardt iterations (Jacobian evaluations after the first)
    status: str  # "converged", "iteration_limit" or "stalled" (no decrease found)
    objective: float


def solve_reduced(problem, weight: float, a0: np.ndarray, offset0: np.ndarray,
                  max_iterations: int = 50, tolerance: float = 1e-5, static: bool = False,
                  previous: March | None = None) -> ReducedResult:
    """Bound-constrained Levenberg-Marquardt on the reduced least-squares problem.

    The Gauss-Newton model uses the exact Jacobian of the residuals (``residuals``);
    steps stay inside the bounds. ``static`` fits the first knot only with the offsets
    held at zero. ``previous``: a march at nearby activations and offsets (a
    neighbouring solution), which gives the collocation Newton its first guess.

    Status: ``converged`` when the Gauss-Newton model predicts, or a step achieves, a
    decrease below ``tolerance`` relative to the objective plus ``ABSOLUTE_DECREASE``
    (or the step is negligible);
    ``iteration_limit`` after ``max_iterations`` without that; ``stalled`` when no
    step with a decrease was found (the damping grew past 1e10).
    """
    N = problem.N
    tol_mm = 0.0 if static else problem.options.mtu_length_tolerance / 1e-3
    lo = np.r_[np.asarray(problem.p.min_activation, dtype=float), np.full(N, -tol_mm)]
    hi = np.r_[np.full(N, problem.options.max_activation), np.full(N, tol_mm)]
    x = np.clip(np.r_[a0, offset0], lo, hi)
    previous = None if static else previous
    try:
        e, J, m = residuals(problem, x[:N], x[N:], weight, previous, static)
    except MarchError:
        e, J, m = residuals(problem, x[:N], x[N:], weight, None, static)
    value = float(e @ e)
    mu = 1e-4
    status = "iteration_limit"
    iteration = 0
    for iteration in range(1, max_iterations + 1):
        g = J.T @ e
        H = J.T @ J
        scale = np.maximum(np.diag(H), 1e-12)
        # Converged when the Gauss-Newton model itself predicts a negligible decrease.
        newton = _bounded_least_squares(H + 1e-12 * np.diag(scale), g, lo - x, hi - x)
        negligible = tolerance * value + ABSOLUTE_DECREASE
        if -(g @ newton + 0.5 * newton @ H @ newton) <= negligible:
            status = "converged"
            break
        while True:
            step = _bounded_least_squares(H + mu * np.diag(scale), g, lo - x, hi - x)
            trial = np.clip(x + step, lo, hi)
            try:
                e_t, J_t, m_t = residuals(problem, trial[:N], trial[N:], weight, m, static)
                value_t = float(e_t @ e_t)
            except MarchError:
                value_t = np.inf
            predicted = -(g @ step + 0.5 * step @ H @ step)
            if value_t < value:
                break
            mu *= 10.0
            if mu > 1e10:
                return ReducedResult(x[:N], x[N:], m, iteration, "stalled", value)
        gain = (value - value_t) / max(predicted, 1e-300)
        mu = mu * (0.3 if gain > 0.75 else 1.0 if gain > 0.25 else 3.0)
        span = np.where(hi > lo, hi - lo, 1.0)
        converged = value - value_t <= negligible or \
            np.max(np.abs(trial - x) / span) < 1e-9
        x, e, J, m, value = trial, e_t, J_t, m_t, value_t
        if converged:
            status = "converged"
            break
    return ReducedResult(x[:N], x[N:], m, iteration, status, value)
