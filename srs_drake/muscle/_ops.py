"""Elementwise operations that work on float, AutoDiffXd and Expression arrays.

numpy's ufuncs already dispatch ``exp``, ``log``, ``sqrt``, ``sinh``, ``cosh``
and ``tanh`` to the methods of pydrake's scalar types on object arrays. The
few operations below do not dispatch that way (``arcsinh`` has no pydrake
method; ``maximum``/``minimum`` compare with ``bool()``, which a symbolic
``Formula`` refuses), so the curve and SRS functions call these instead.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.symbolic import Expression, Variable
from pydrake.symbolic import max as _sym_max
from pydrake.symbolic import min as _sym_min

_SYMBOLIC_TYPES = (Expression, Variable)


def is_symbolic(*values: object) -> bool:
    """True if any value is (or holds) a symbolic Expression or Variable."""
    for value in values:
        if isinstance(value, _SYMBOLIC_TYPES):
            return True
        if isinstance(value, np.ndarray) and value.dtype == object and value.size:
            if isinstance(value.flat[0], _SYMBOLIC_TYPES):
                return True
    return False


def is_float(*values: object) -> bool:
    """True if every value is a plain float (or float array)."""
    for value in values:
        if isinstance(value, np.ndarray):
            if value.dtype == object:
                return False
        elif not isinstance(value, (float, int, np.floating, np.integer)):
            return False
    return True


def asinh(x):
    """Inverse hyperbolic sine, ``log(x + sqrt(x^2 + 1))`` for non-float scalars.

    numpy's ``arcsinh`` is used for floats because it keeps full precision for
    large negative ``x``, where the log form cancels.
    """
    if _plain(x) or is_float(x):
        return np.arcsinh(x)
    return np.log(x + np.sqrt(x * x + 1.0))


_vec_sym_max = np.vectorize(_sym_max, otypes=[object])
_vec_sym_min = np.vectorize(_sym_min, otypes=[object])


def _plain(x) -> bool:
    """Cheap test for the common case: a float array or a Python/numpy number."""
    return (type(x) is np.ndarray and x.dtype.kind == "f") or isinstance(x, (float, int))


def maximum(x, y):
    """Elementwise ``max(x, y)``."""
    if _plain(x) and _plain(y):
        return np.maximum(x, y)
    if is_symbolic(x, y):
        return _vec_sym_max(x, y)
    return np.maximum(x, y)


def minimum(x, y):
    """Elementwise ``min(x, y)``."""
    if _plain(x) and _plain(y):
        return np.minimum(x, y)
    if is_symbolic(x, y):
        return _vec_sym_min(x, y)
    return np.minimum(x, y)


def clip(x, lower, upper):
    """Elementwise ``min(max(x, lower), upper)``."""
    return minimum(maximum(x, lower), upper)


def float_values(x):
    """Float values of a float/AutoDiffXd/Expression array; None if symbolic."""
    arr = np.asarray(x)
    if arr.dtype != object:
        return arr.astype(float)
    first = arr.flat[0] if arr.size else None
    if isinstance(first, AutoDiffXd):
        return ExtractValue(arr.reshape(-1)).reshape(arr.shape)
    if isinstance(first, Expression):
        try:
            return np.array([e.Evaluate() for e in arr.flat]).reshape(arr.shape)
        except RuntimeError:
            return None
    return arr.astype(float)
