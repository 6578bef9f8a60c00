"""OpenSim functions: SimmSpline against OpenSim's own evaluation."""

import json

import numpy as np
import pytest
from helpers import FIXTURES

from srs_drake.osim.functions import (
    Constant,
    LinearFunction,
    NaturalCubicSpline,
    SimmSpline,
    function_from_dict,
)


def test_simmspline_matches_opensim():
    """Reference: fixtures/opensim_simmspline.json (reference/make_opensim_spline_reference.py)."""
    ref = json.loads((FIXTURES / "opensim_simmspline.json").read_text())
    assert ref["opensim_version"].startswith("4.6")
    for case in ref["cases"]:
        spline = SimmSpline(case["x"], case["y"])
        grid = np.array(case["grid"])
        np.testing.assert_allclose(spline.value(grid), case["value"], atol=1e-12)
        np.testing.assert_allclose(spline.derivative(grid), case["derivative"], atol=1e-11)
        for g, v, d in zip(grid[::7], case["value"][::7], case["derivative"][::7]):
            value, slope = spline.scalar(float(g))
            assert value == pytest.approx(v, abs=1e-12)
            assert slope == pytest.approx(d, abs=1e-11)


def test_spline_properties():
    x = np.array([-1.0, -0.3, 0.2, 0.9, 1.5])
    y = np.sin(x)
    s = SimmSpline(x, y)
    np.testing.assert_allclose(s.value(x), y, atol=1e-15)  # interpolates
    # C1 at interior knots; linear extrapolation with the end slopes.
    for k in x[1:-1]:
        assert s.derivative(k - 1e-9) == pytest.approx(s.derivative(k + 1e-9), abs=1e-6)
    assert s.value(2.0) == pytest.approx(y[-1] + 0.5 * s.derivative(x[-1]))
    # A cubic is reproduced exactly by the end conditions (third derivatives matched).
    c = SimmSpline(x, x**3 - x)
    grid = np.linspace(-1, 1.5, 50)
    np.testing.assert_allclose(c.value(grid), grid**3 - grid, atol=1e-12)
    # OpenSim's NaturalCubicSpline computes the same coefficients (functions module doc).
    n = NaturalCubicSpline(x, y)
    np.testing.assert_array_equal(n.value(grid), s.value(grid))


def test_simple_functions_and_round_trip():
    assert Constant(0.3).scalar(5.0) == (0.3, 0.0)
    f = LinearFunction(2.0, -1.0)
    assert f.scalar(0.5) == (0.0, 2.0)
    for fn in (Constant(1.5), f, SimmSpline([0, 1, 2], [0, 1, 0]),
               NaturalCubicSpline([0, 1, 2, 3], [1, 0, 1, 0])):
        back = function_from_dict(json.loads(json.dumps(fn.to_dict())))
        assert back == fn


def test_bad_splines():
    with pytest.raises(ValueError, match="increase strictly"):
        SimmSpline([0, 0, 1], [1, 2, 3])
    with pytest.raises(ValueError, match="at least 2"):
        SimmSpline([0], [1])
    with pytest.raises(ValueError, match="finite"):
        SimmSpline([0, 1], [np.nan, 1])
    with pytest.raises(ValueError, match="unknown function type"):
        function_from_dict({"type": "Sine"})
