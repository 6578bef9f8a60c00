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


PRINTED = curves.CURVE_SETS["degroote2016_printed"]
OPENSIM = curves.CURVE_SETS["opensim4.6"]


def test_published_shape_properties():
    # Active curve peaks near 1 at the optimal length (0.9994 with the published b's).
    assert curves.active_force_length(1.0) == pytest.approx(0.9994, abs=2e-4)
    # Printed passive curve: zero at the optimal length, -1/(e^4 - 1) at l = 0.2.
    assert curves.passive_force_length(1.0, PRINTED) == pytest.approx(0.0, abs=1e-15)
    assert curves.passive_force_length(0.2, PRINTED) < -0.018
    # Tendon curve at slack: 0.2 exp(35 * 0.005) - 0.25 = -0.01175 (SPEC 2.1 rounds it to
    # -0.0121).
    assert curves.tendon_force_length(1.0) == pytest.approx(0.2 * math.exp(35 * 0.005) - 0.25)
    # Tendon force 1 at 4.74 % strain with kT = 35 (De Groote 2016).
    strain = curves.tendon_force_length_inverse(1.0) - 1.0
    assert strain == pytest.approx(0.0474, abs=1e-4)


def test_default_passive_curve_never_pushes():
    """SPEC 2.1: zero at lM~ = 0.2, non-negative and increasing above."""
    x = np.linspace(0.2, 2.0, 400)
    f = curves.passive_force_length(x)
    assert f[0] == pytest.approx(0.0, abs=1e-15)
    assert np.all(f >= 0.0) and np.all(np.diff(f) > 0)
    # Closed form at the optimal length: (1 - exp(-16/3)) / (exp(4) - 1).
    assert curves.passive_force_length(1.0) == pytest.approx(
        (1.0 - math.exp(-16.0 / 3.0)) / (math.exp(4.0) - 1.0), rel=1e-14)


def test_tendon_shift_keeps_slack_force_for_other_stiffness():
    """SPEC 2.1 (De Groote's getShift): fT(1) with kT = 70 equals the kT = 35 value."""
    at_35 = 0.2 * math.exp(35.0 * 0.005) - 0.25
    for kT in (17.5, 35.0, 52.0, 70.0):
        assert curves.tendon_force_length(1.0, kT) == pytest.approx(at_35, abs=1e-15)
    # Without the shift (the printed set) kT = 70 moves the curve up by 0.2 (e^0.35 - e^0.175).
    unshifted = curves.tendon_force_length(1.0, 70.0, PRINTED)
    assert unshifted - at_35 == pytest.approx(0.2 * (math.exp(0.35) - math.exp(0.175)))
    assert curves.tendon_force_length(1.00138, 70.0, PRINTED) > 0.034  # 3.4 % of F0 at slack


def test_opensim_set_matches_opensim_formulas():
    """OpenSim 4.6: fT = 0.2 (exp(kT (lT~ - 1)) - 1), zero at slack; passive zero at 0.2."""
    kT = math.log(6.0) / 0.049
    x = np.linspace(0.99, 1.06, 15)
    np.testing.assert_allclose(curves.tendon_force_length(x, kT, OPENSIM),
                               0.2 * (np.exp(kT * (x - 1.0)) - 1.0), atol=1e-15)
    assert curves.tendon_force_length_inverse(1.0, kT, OPENSIM) == pytest.approx(1.049)
    assert curves.passive_force_length(0.2, OPENSIM) == pytest.approx(0.0, abs=1e-15)
    assert curves.passive_force_length(1.6, OPENSIM) == pytest.approx(1.0)


@pytest.mark.parametrize("cs", list(curves.CURVE_SETS.values()), ids=list(curves.CURVE_SETS))
def test_every_curve_set_inverts_and_differentiates(cs):
    for kT in (35.0, 70.0):
        np.testing.assert_allclose(curves.tendon_force_length_inverse(
            curves.tendon_force_length(LT, kT, cs), kT, cs), LT, atol=1e-12)
        np.testing.assert_allclose(curves.tendon_force_length_derivative(LT, kT, cs),
                                   central(lambda x, k=kT: curves.tendon_force_length(x, k, cs),
                                           LT), rtol=1e-6)
    np.testing.assert_allclose(curves.passive_force_length_inverse(
        curves.passive_force_length(L, cs), cs), L, atol=1e-12)
    np.testing.assert_allclose(curves.passive_force_length_derivative(L, cs),
                               central(lambda x: curves.passive_force_length(x, cs), L),
                               rtol=1e-6, atol=1e-8)


def test_unknown_curve_set_is_named():
    with pytest.raises(ValueError, match="unknown curve set 'degroote2017'.*degroote2016"):
        curves.get_curve_set("degroote2017")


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
