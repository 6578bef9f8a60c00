"""The De Groote (2016) curves: values, derivatives, inverses, scalar types."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, Variable

from srs_drake.muscle import curves

L = np.linspace(0.3, 1.7, 57)
V = np.linspace(-1.0, 1.0, 41)
LT = np.linspace(0.99, 1.06, 36)


def central(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize(
    "f, df, x",
    [
        (curves.active_force_length, curves.active_force_length_derivative, L),
        (curves.passive_force_length, curves.passive_force_length_derivative, L),
        (curves.force_velocity, curves.force_velocity_derivative, V),
        (curves.tendon_force_length, curves.tendon_force_length_derivative, LT),
        (curves.force_velocity_inverse, curves.force_velocity_inverse_derivative,
         np.linspace(0.05, 1.7, 30)),
    ],
)
def test_derivatives_match_central_differences(f, df, x):
    np.testing.assert_allclose(df(x), central(f, x), rtol=1e-6, atol=1e-8)


def test_inverses_round_trip():
    np.testing.assert_allclose(curves.force_velocity_inverse(curves.force_velocity(V)), V,
                               atol=1e-12)
    np.testing.assert_allclose(
        curves.tendon_force_length_inverse(curves.tendon_force_length(LT, 35.0), 35.0), LT,
        atol=1e-12)
    np.testing.assert_allclose(
        curves.passive_force_length_inverse(curves.passive_force_length(L)), L, atol=1e-12)


def test_force_velocity_passes_through_key_points():
    # d1 and d4 are solved from fV(0) = 1 and fV(-1) = 0 (curves module doc).
    assert curves.force_velocity(0.0) == pytest.approx(1.0, abs=1e-15)
    assert curves.force_velocity(-1.0) == pytest.approx(0.0, abs=1e-15)
    # They differ from the published, rounded constants by less than 0.004 ...
    assert abs(curves.FV_D1 - curves.PUBLISHED_FV_D1) < 0.004
    assert abs(curves.FV_D4 - curves.PUBLISHED_FV_D4) < 0.004
    # ... which with the published ones would give fV(0) = 1.0023 instead of 1.
    published = curves.PUBLISHED_FV_D1 * math.asinh(curves.FV_D3) + curves.PUBLISHED_FV_D4
    assert published == pytest.approx(1.0023, abs=1e-4)


def test_published_shape_properties():
    # Active curve peaks near 1 at the optimal length (0.9994 with the published b's).
    assert curves.active_force_length(1.0) == pytest.approx(0.9994, abs=2e-4)
    # Passive curve is zero at the optimal length; tendon curve is -0.0118 at slack.
    assert curves.passive_force_length(1.0) == pytest.approx(0.0, abs=1e-15)
    assert curves.tendon_force_length(1.0) == pytest.approx(0.2 * math.exp(35 * 0.005) - 0.25)
    # Tendon force 1 at 4.74 % strain with kT = 35 (De Groote 2016).
    strain = curves.tendon_force_length_inverse(1.0) - 1.0
    assert strain == pytest.approx(0.0474, abs=1e-4)


# numpy reports a spurious "invalid value" flag after object loops over
# pydrake Expressions; the values are checked below.
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_curves_accept_autodiff_and_expression():
    x = 1.13
    ad = np.array([AutoDiffXd(x, [1.0])])
    var = Variable("l")
    ex = np.array([Expression(var)])
    for f, df in [
        (curves.active_force_length, curves.active_force_length_derivative),
        (curves.passive_force_length, curves.passive_force_length_derivative),
        (curves.force_velocity, curves.force_velocity_derivative),
        (curves.tendon_force_length, curves.tendon_force_length_derivative),
    ]:
        arg = x if f is not curves.force_velocity else 0.3
        a = np.array([AutoDiffXd(arg, [1.0])]) if arg != x else ad
        value = f(a)
        value = value.flat[0] if isinstance(value, np.ndarray) else value
        assert value.value() == pytest.approx(float(f(arg)), rel=1e-14)
        assert value.derivatives()[0] == pytest.approx(float(df(arg)), rel=1e-12)
        sym = f(ex)
        sym = sym.flat[0] if isinstance(sym, np.ndarray) else sym
        assert sym.Evaluate({var: arg}) == pytest.approx(float(f(arg)), rel=1e-12)
    inv = curves.force_velocity_inverse(np.array([Expression(var)])).flat[0]
    assert inv.Evaluate({var: 0.7}) == pytest.approx(float(curves.force_velocity_inverse(0.7)))
