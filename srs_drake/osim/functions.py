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


class _CubicSpline(OsimFunction):
    """Piecewise cubic ``y_k + b_k dx + c_k dx^2 + d_k dx^3`` on ``[x_k, x_k+1]``."""

    def __init__(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2:
            raise ValueError(f"{self.kind}: needs matching x and y with at least 2 points, "
                             f"got {x.size} x and {y.size} y values")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError(f"{self.kind}: x and y must be finite")
        if np.any(np.diff(x) <= 0):
            raise ValueError(f"{self.kind}: x values must increase strictly")
        self.x, self.y = x, y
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

    def to_dict(self):
        return {"type": self.kind, "x": self.x.tolist(), "y": self.y.tolist()}

    def __eq__(self, other):
        return (type(self) is type(other) and np.array_equal(self.x, other.x)
                and np.array_equal(self.y, other.y))

    def __hash__(self):
        return hash((self.kind, self.x.tobytes(), self.y.tobytes()))

    def __repr__(self):
        return f"{self.kind}({self.x.size} knots on [{self.x[0]:g}, {self.x[-1]:g}])"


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
            raise ValueError(f"MultiplierFunction: scale must be finite, got {scale!r}")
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
    raise ValueError(f"unknown function type {kind!r}")
