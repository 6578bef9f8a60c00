"""The OpenSim functions used by joints and moving path points, vectorized.

Each function maps a coordinate value (or an array of them) to a value, with
its first derivative. Supported: ``Constant``, ``LinearFunction``,
``SimmSpline`` and ``NaturalCubicSpline``.

``SimmSpline`` is the cubic spline of Forsythe, Malcolm and Moler (1977,
*Computer Methods for Mathematical Computations*, routine SPLINE): interior
C2 continuity, and end conditions that match the third derivative at each end
to that of the cubic through the four points nearest it (two points: a line;
three points: third derivatives zero). Outside the knots it extrapolates along
the tangent at the end knot. This is what OpenSim's ``SimmSpline`` computes;
its ``NaturalCubicSpline`` computes the same (see that class). Agreement with
OpenSim is tested on random splines and through OpenSim's path lengths.
"""

from __future__ import annotations

import bisect
import dataclasses
from typing import Any

import numpy as np

from srs_drake.errors import SrsDrakeError, shown


class OsimFunction:
    """A scalar function of one coordinate."""

    kind: str = ""

    def value(self, x):
        raise NotImplementedError

    def derivative(self, x):
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def scalar(self, x: float) -> tuple[float, float]:
        """Value and derivative at one float, without numpy overhead."""
        return float(self.value(x)), float(self.derivative(x))

    def curvature(self, x: float) -> float:
        """Second derivative at one float (for gradients of moment arms)."""
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Constant(OsimFunction):
    constant: float
    kind = "Constant"

    def value(self, x):
        return np.full(np.shape(x), self.constant) if np.ndim(x) else self.constant

    def derivative(self, x):
        return np.zeros(np.shape(x)) if np.ndim(x) else 0.0

    def to_dict(self):
        return {"type": self.kind, "value": self.constant}

    def scalar(self, x: float) -> tuple[float, float]:
        return self.constant, 0.0

    def curvature(self, x: float) -> float:
        return 0.0


@dataclasses.dataclass(frozen=True)
class LinearFunction(OsimFunction):
    slope: float
    intercept: float
    kind = "LinearFunction"

    def value(self, x):
        return self.slope * np.asarray(x, dtype=float) + self.intercept

    def derivative(self, x):
        return np.full(np.shape(x), self.slope) if np.ndim(x) else self.slope

    def to_dict(self):
        return {"type": self.kind, "coefficients": [self.slope, self.intercept]}

    def scalar(self, x: float) -> tuple[float, float]:
        return self.slope * x + self.intercept, self.slope

    def curvature(self, x: float) -> float:
        return 0.0

    def is_identity(self) -> bool:
        return self.slope == 1.0 and self.intercept == 0.0


class _KnotFunction(OsimFunction):
    """A function given by knots ``x`` and values ``y`` (validated, compared by them)."""

    strictly_increasing = True

    def _set_knots(self, x, y) -> None:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2:
            raise SrsDrakeError(f"{self.kind}: needs matching x and y with at least 2 points, "
                                f"got {x.size} x and {y.size} y values")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise SrsDrakeError(f"{self.kind}: x and y must be finite")
        steps = np.diff(x)
        if np.any(steps <= 0) if self.strictly_increasing else np.any(steps < 0):
            raise SrsDrakeError(f"{self.kind}: x values must "
                                + ("increase strictly" if self.strictly_increasing
                                else "not decrease"))
        self.x, self.y = x, y

    def to_dict(self):
        return {"type": self.kind, "x": self.x.tolist(), "y": self.y.tolist()}

    def __eq__(self, other):
        return (type(self) is type(other) and np.array_equal(self.x, other.x)
                and np.array_equal(self.y, other.y))

    def __hash__(self):
        return hash((self.kind, self.x.tobytes(), self.y.tobytes()))

    def __repr__(self):
        return f"{self.kind}({self.x.size} knots on [{self.x[0]:g}, {self.x[-1]:g}])"


class _CubicSpline(_KnotFunction):
    """Piecewise cubic ``y_k + b_k dx + c_k dx^2 + d_k dx^3`` on ``[x_k, x_k+1]``."""

    def __init__(self, x, y):
        self._set_knots(x, y)
        x, y = self.x, self.y
        self.b, self.c, self.d = self._coefficients(x, y)
        self._lists = tuple(a.tolist() for a in (self.x, self.y, self.b, self.c, self.d))

    def scalar(self, x: float) -> tuple[float, float]:
        xs, ys, bs, cs, ds = self._lists
        if x < xs[0]:
            return ys[0] + (x - xs[0]) * bs[0], bs[0]
        if x > xs[-1]:
            return ys[-1] + (x - xs[-1]) * bs[-1], bs[-1]
        k = min(max(bisect.bisect_right(xs, x) - 1, 0), len(xs) - 2)
        dx = x - xs[k]
        return (ys[k] + dx * (bs[k] + dx * (cs[k] + dx * ds[k])),
                bs[k] + dx * (2.0 * cs[k] + 3.0 * dx * ds[k]))

    def curvature(self, x: float) -> float:
        """``2 c_k + 6 d_k dx`` inside the knots; 0 on the linear extrapolations."""
        xs, _, _, cs, ds = self._lists
        if x < xs[0] or x > xs[-1]:
            return 0.0
        k = min(max(bisect.bisect_right(xs, x) - 1, 0), len(xs) - 2)
        return 2.0 * cs[k] + 6.0 * (x - xs[k]) * ds[k]

    def _coefficients(self, x, y):
        raise NotImplementedError

    def _locate(self, x):
        x = np.asarray(x, dtype=float)
        k = np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, self.x.size - 2)
        return x, k, x - self.x[k]

    def value(self, x):
        x, k, dx = self._locate(x)
        inside = self.y[k] + dx * (self.b[k] + dx * (self.c[k] + dx * self.d[k]))
        below = self.y[0] + (x - self.x[0]) * self.b[0]
        above = self.y[-1] + (x - self.x[-1]) * self.b[-1]
        return np.where(x < self.x[0], below, np.where(x > self.x[-1], above, inside))

    def derivative(self, x):
        x, k, dx = self._locate(x)
        inside = self.b[k] + dx * (2.0 * self.c[k] + 3.0 * dx * self.d[k])
        return np.where(x < self.x[0], self.b[0], np.where(x > self.x[-1], self.b[-1], inside))


def _solve_tridiagonal(lower, diag, upper, rhs):
    """Thomas algorithm for a tridiagonal system (lower[0] and upper[-1] unused)."""
    n = diag.size
    diag = diag.copy()
    rhs = rhs.copy()
    for i in range(1, n):
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        rhs[i] -= w * rhs[i - 1]
    out = np.empty(n)
    out[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):
        out[i] = (rhs[i] - upper[i] * out[i + 1]) / diag[i]
    return out


def _cubic_from_second_derivatives(x, y, m):
    """b, c, d of each interval from the knots' second derivatives ``m``."""
    h = np.diff(x)
    slope = np.diff(y) / h
    b = slope - h * (2.0 * m[:-1] + m[1:]) / 6.0
    c = m[:-1] / 2.0
    d = (m[1:] - m[:-1]) / (6.0 * h)
    # The last knot's slope and curvature serve extrapolation and evaluation at x[-1].
    b_end = slope[-1] + h[-1] * (m[-2] + 2.0 * m[-1]) / 6.0
    return np.append(b, b_end), np.append(c, m[-1] / 2.0), np.append(d, d[-1])


class SimmSpline(_CubicSpline):
    kind = "SimmSpline"

    def _coefficients(self, x, y):
        n = x.size
        if n == 2:
            slope = (y[1] - y[0]) / (x[1] - x[0])
            return np.full(2, slope), np.zeros(2), np.zeros(2)
        h = np.diff(x)
        slope = np.diff(y) / h
        # Unknowns: sigma_k = m_k / 6 (m = second derivative). Interior rows
        # are the C2 conditions h_{k-1} s_{k-1} + 2 (h_{k-1} + h_k) s_k + h_k s_{k+1}
        # = slope_k - slope_{k-1}; end rows match third derivatives (module doc).
        lower = np.zeros(n)
        diag = np.zeros(n)
        upper = np.zeros(n)
        rhs = np.zeros(n)
        lower[1:-1] = h[:-1]
        diag[1:-1] = 2.0 * (h[:-1] + h[1:])
        upper[1:-1] = h[1:]
        rhs[1:-1] = slope[1:] - slope[:-1]
        diag[0], upper[0] = -h[0], h[0]
        lower[-1], diag[-1] = h[-1], -h[-1]
        if n > 3:
            dd = rhs[1:-1]  # second divided differences times (x_{k+1} - x_{k-1})
            third_start = dd[1] / (x[3] - x[1]) - dd[0] / (x[2] - x[0])
            third_end = dd[-1] / (x[-1] - x[-3]) - dd[-2] / (x[-2] - x[-4])
            rhs[0] = third_start * h[0] ** 2 / (x[3] - x[0])
            rhs[-1] = -third_end * h[-1] ** 2 / (x[-1] - x[-4])
        sigma = _solve_tridiagonal(lower, diag, upper, rhs)
        return _cubic_from_second_derivatives(x, y, 6.0 * sigma)


class NaturalCubicSpline(SimmSpline):
    """OpenSim's ``NaturalCubicSpline``: despite its name, OpenSim computes its
    coefficients exactly as for ``SimmSpline`` (same end conditions, same
    extrapolation; ``OpenSim/Common/NaturalCubicSpline.cpp``), so it is
    evaluated the same way here to reproduce OpenSim's geometry."""

    kind = "NaturalCubicSpline"


class MultiplierFunction(OsimFunction):
    """OpenSim's ``MultiplierFunction``: ``scale * f(x)`` for any inner function ``f``
    (ScaleTool wraps knee translations and moving path points in it)."""

    kind = "MultiplierFunction"

    def __init__(self, function: OsimFunction, scale: float):
        if not np.isfinite(scale):
            raise SrsDrakeError(f"MultiplierFunction: scale must be finite, got {shown(scale)}")
        self.function, self.scale = function, float(scale)

    def value(self, x):
        return self.scale * self.function.value(x)

    def derivative(self, x):
        return self.scale * self.function.derivative(x)

    def scalar(self, x: float) -> tuple[float, float]:
        value, slope = self.function.scalar(x)
        return self.scale * value, self.scale * slope

    def curvature(self, x: float) -> float:
        return self.scale * self.function.curvature(x)

    def to_dict(self):
        return {"type": self.kind, "scale": self.scale, "function": self.function.to_dict()}

    def __eq__(self, other):
        return (type(self) is type(other) and self.scale == other.scale
                and self.function == other.function)

    def __hash__(self):
        return hash((self.kind, self.scale, self.function))

    def __repr__(self):
        return f"MultiplierFunction({self.scale:g} x {self.function!r})"


def _opensim_segment(xs: list, x: float) -> int:
    """The segment ``k`` OpenSim's piecewise functions use for ``x`` inside the knots:
    its binary search (``i = 0, j = n``; ``k = (i + j) // 2``; left if ``x < x[k]``, right
    if ``x > x[k+1]``), whose stop at an interior knot depends on the search path."""
    i, j = 0, len(xs)
    while True:
        k = (i + j) // 2
        if k >= len(xs) - 1:
            return len(xs) - 2
        if x < xs[k]:
            j = k
        elif x > xs[k + 1]:
            i = k
        else:
            return k


_KNOT_TOLERANCE = 2e-13  # OpenSim's: within it of an end knot, the end value holds


class _Piecewise(_KnotFunction):
    """Knots shared by OpenSim's piecewise-linear and piecewise-constant functions."""

    strictly_increasing = False

    def __init__(self, x, y):
        self._set_knots(x, y)
        self._xs, self._ys = self.x.tolist(), self.y.tolist()

    def value(self, x):
        return np.vectorize(lambda v: self.scalar(float(v))[0], otypes=[float])(x)

    def derivative(self, x):
        return np.vectorize(lambda v: self.scalar(float(v))[1], otypes=[float])(x)

    def curvature(self, x: float) -> float:
        return 0.0


class PiecewiseLinearFunction(_Piecewise):
    """OpenSim's ``PiecewiseLinearFunction``: straight lines between the knots, the end
    segments continued outside; slopes ``(y[k+1] - y[k]) / max(1e-7, x[k+1] - x[k])``; at
    an interior knot the slope of the segment OpenSim's search stops in."""

    kind = "PiecewiseLinearFunction"

    def _slope(self, k: int) -> float:
        xs, ys = self._xs, self._ys
        return (ys[k + 1] - ys[k]) / max(1e-7, xs[k + 1] - xs[k])

    def scalar(self, x: float) -> tuple[float, float]:
        xs, ys = self._xs, self._ys
        if x < xs[0]:
            b = self._slope(0)
            return ys[0] + (x - xs[0]) * b, b
        if x > xs[-1]:
            b = self._slope(len(xs) - 2)
            return ys[-1] + (x - xs[-1]) * b, b
        if abs(x - xs[0]) <= _KNOT_TOLERANCE:
            return ys[0], self._slope(0)
        if abs(x - xs[-1]) <= _KNOT_TOLERANCE:
            return ys[-1], self._slope(len(xs) - 2)
        k = _opensim_segment(xs, x)
        b = self._slope(k)
        return ys[k] + (x - xs[k]) * b, b


class PiecewiseConstantFunction(_Piecewise):
    """OpenSim's ``PiecewiseConstantFunction``: the value of the knot on the left
    (``y[0]`` below the first knot, ``y[n-1]`` from within 2e-13 of the last knot on);
    derivatives 0 everywhere, at the jumps too."""

    kind = "PiecewiseConstantFunction"

    def scalar(self, x: float) -> tuple[float, float]:
        xs, ys = self._xs, self._ys
        if x < xs[0] or abs(x - xs[0]) <= _KNOT_TOLERANCE:
            return ys[0], 0.0
        if x > xs[-1] or abs(x - xs[-1]) <= _KNOT_TOLERANCE:
            return ys[-1], 0.0
        return ys[_opensim_segment(xs, x)], 0.0


class PolynomialFunction(OsimFunction):
    """OpenSim's ``PolynomialFunction``: ``c_n x^n + ... + c_1 x + c_0`` with the
    coefficients highest order first, as OpenSim stores them."""

    kind = "PolynomialFunction"

    def __init__(self, coefficients):
        c = np.asarray(coefficients, dtype=float)
        if c.ndim != 1 or c.size < 1 or not np.all(np.isfinite(c)):
            raise SrsDrakeError("PolynomialFunction: needs one or more finite coefficients")
        self.coefficients = c
        self._d1 = np.polyder(c) if c.size > 1 else np.zeros(1)
        self._d2 = np.polyder(self._d1) if self._d1.size > 1 else np.zeros(1)

    def value(self, x):
        return np.polyval(self.coefficients, np.asarray(x, dtype=float))

    def derivative(self, x):
        return np.polyval(self._d1, np.asarray(x, dtype=float))

    def scalar(self, x: float) -> tuple[float, float]:
        return float(np.polyval(self.coefficients, x)), float(np.polyval(self._d1, x))

    def curvature(self, x: float) -> float:
        return float(np.polyval(self._d2, x))

    def to_dict(self):
        return {"type": self.kind, "coefficients": self.coefficients.tolist()}

    def __eq__(self, other):
        return type(self) is type(other) and np.array_equal(self.coefficients,
                                                            other.coefficients)

    def __hash__(self):
        return hash((self.kind, self.coefficients.tobytes()))


class GCVSpline(OsimFunction):
    """OpenSim's ``GCVSpline`` with ``error_variance = 0``: the natural interpolating spline
    of degree ``2m - 1`` (``m`` the half order) through the points, as OpenSim refits it
    from ``x`` and ``y`` (its stored weights and coefficients are not used).

    Written as ``s(x) = sum_{j<m} a_j x^j + sum_i c_i |x - x_i|^(2m-1)`` with
    ``sum_i c_i x_i^k = 0`` for ``k < m``: that is the natural spline (derivatives
    ``m .. 2m-2`` vanish at the end knots, and outside the knots ``s`` is the polynomial of
    degree ``m - 1`` that continues it). A smoothing GCVSpline (``error_variance > 0``)
    is refused.
    """

    kind = "GCVSpline"

    def __init__(self, half_order: int, x, y, error_variance: float = 0.0):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        m = int(half_order)
        if m < 1 or m != half_order:
            raise SrsDrakeError(f"GCVSpline: half_order must be a positive integer, got "
                                f"{half_order!r}")
        if error_variance != 0.0:
            raise SrsDrakeError(f"GCVSpline: only error_variance 0 (interpolation) is supported, "
                                f"got {shown(error_variance)}")
        if x.ndim != 1 or x.shape != y.shape or x.size < 2 * m:
            raise SrsDrakeError(f"GCVSpline: needs matching x and y with at least {2 * m} points")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise SrsDrakeError("GCVSpline: x and y must be finite")
        if np.any(np.diff(x) <= 0):
            raise SrsDrakeError("GCVSpline: x values must increase strictly")
        self.half_order, self.x, self.y = m, x, y
        n, p = x.size, 2 * m - 1
        # Centre and scale for conditioning; the spline is the same function.
        self._shift, self._scale = float(x.mean()), float(np.ptp(x)) / 2.0
        t = (x - self._shift) / self._scale
        A = np.zeros((n + m, n + m))
        A[:n, :n] = np.abs(t[:, None] - t[None, :]) ** p
        V = np.vander(t, m, increasing=True)
        A[:n, n:] = V
        A[n:, :n] = V.T
        sol = np.linalg.solve(A, np.r_[y, np.zeros(m)])
        self._c, self._a, self._t = sol[:n], sol[n:], t

    def _eval(self, x, order: int):
        t = (np.asarray(x, dtype=float) - self._shift) / self._scale
        m, p = self.half_order, 2 * self.half_order - 1
        d = t[..., None] - self._t
        # d^order/dt^order of |d|^p = p!/(p-order)! |d|^(p-order) sign(d)^order
        factor = float(np.prod(np.arange(p - order + 1, p + 1))) if order else 1.0
        radial = factor * np.abs(d) ** (p - order) * np.sign(d) ** order
        total = radial @ self._c
        powers = np.arange(m)
        poly = np.zeros(m)
        for j in range(order, m):
            poly[j] = float(np.prod(np.arange(j - order + 1, j + 1)))
        exps = np.maximum(powers - order, 0)
        total = total + (poly * self._a * t[..., None] ** exps).sum(axis=-1)
        return total / self._scale ** order

    def value(self, x):
        return self._eval(x, 0)

    def derivative(self, x):
        return self._eval(x, 1)

    def scalar(self, x: float) -> tuple[float, float]:
        return float(self._eval(x, 0)), float(self._eval(x, 1))

    def curvature(self, x: float) -> float:
        return float(self._eval(x, 2))

    def to_dict(self):
        return {"type": self.kind, "half_order": self.half_order, "x": self.x.tolist(),
                "y": self.y.tolist()}

    def __eq__(self, other):
        return (type(self) is type(other) and self.half_order == other.half_order
                and np.array_equal(self.x, other.x) and np.array_equal(self.y, other.y))

    def __hash__(self):
        return hash((self.kind, self.half_order, self.x.tobytes(), self.y.tobytes()))


def multiplied(function: OsimFunction, scale: float) -> OsimFunction:
    """``scale * function``, folded exactly where the result is of the inner function's
    own type (a constant, a linear function, a scaled multiplier); a
    ``MultiplierFunction`` otherwise. Folding keeps the importer's joint logic
    (identity rotations, constant translations) working on ScaleTool outputs."""
    if isinstance(function, Constant):
        return Constant(scale * function.constant)
    if isinstance(function, LinearFunction):
        return LinearFunction(scale * function.slope, scale * function.intercept)
    if isinstance(function, MultiplierFunction):
        return multiplied(function.function, scale * function.scale)
    return MultiplierFunction(function, scale)


def function_from_dict(data: dict) -> OsimFunction:
    kind = data.get("type")
    if kind == "Constant":
        return Constant(float(data["value"]))
    if kind == "LinearFunction":
        slope, intercept = data["coefficients"]
        return LinearFunction(float(slope), float(intercept))
    if kind == "SimmSpline":
        return SimmSpline(data["x"], data["y"])
    if kind == "NaturalCubicSpline":
        return NaturalCubicSpline(data["x"], data["y"])
    if kind == "MultiplierFunction":
        return MultiplierFunction(function_from_dict(data["function"]), float(data["scale"]))
    if kind == "PiecewiseLinearFunction":
        return PiecewiseLinearFunction(data["x"], data["y"])
    if kind == "PiecewiseConstantFunction":
        return PiecewiseConstantFunction(data["x"], data["y"])
    if kind == "PolynomialFunction":
        return PolynomialFunction(data["coefficients"])
    if kind == "GCVSpline":
        return GCVSpline(data["half_order"], data["x"], data["y"])
    raise SrsDrakeError(f"unknown function type {kind!r}")
