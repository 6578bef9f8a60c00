"""SRS law: derived constants, piecewise and smooth forms."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, Variable

from srs_drake.muscle import srs


def test_gamma_and_delta_from_single_fiber_numbers():
    # Getz et al. (1998): 0.208 per nm per half-sarcomere, 7.7 nm critical
    # stretch, 2.7 um optimal sarcomere length -> 1350 nm half-sarcomere.
    gamma, delta = srs.srs_constants()
    assert gamma == pytest.approx(280.8, abs=1e-9)
    assert delta == pytest.approx(5.70e-3, abs=5e-6)
    assert delta == pytest.approx(7.7 / 1350, rel=1e-12)
    assert (srs.SRS_GAMMA, srs.SRS_DELTA) == (gamma, delta)
    # Another sarcomere length scales both (gamma up, delta down).
    g2, d2 = srs.srs_constants(optimal_sarcomere_length_um=2.0)
    assert g2 == pytest.approx(0.208 * 1000) and d2 == pytest.approx(7.7 / 1000)
    with pytest.raises(ValueError, match="critical_stretch_nm"):
        srs.srs_constants(critical_stretch_nm=-1.0)


def test_piecewise_law():
    d = srs.SRS_DELTA
    x = np.array([-0.01, -1e-9, 0.0, 0.3 * d, d, 2 * d])
    np.testing.assert_array_equal(srs.srs_stretch_piecewise(x, d), [0, 0, 0, 0.3 * d, d, d])


def test_no_srs_force_while_shortening_below_reference():
    shortening = -np.linspace(1e-6, 0.05, 50)
    assert np.all(srs.srs_stretch_piecewise(shortening) == 0.0)
    # The smooth law is positive but bounded by its documented error there.
    w = 1e-4
    smooth = srs.srs_stretch_smooth(shortening, width=w)
    assert np.all(smooth >= 0) and np.all(smooth <= w * np.log(2) + 1e-18)


@pytest.mark.parametrize("width", [2e-4, 1e-4, 5e-5])
def test_smooth_law_within_one_percent_away_from_kinks(width):
    d = srs.SRS_DELTA
    x = np.linspace(-0.5 * d, 2.0 * d, 4001)
    away = np.minimum(np.abs(x), np.abs(x - d)) > 5 * width
    exact = srs.srs_stretch_piecewise(x, d)
    smooth = srs.srs_stretch_smooth(x, d, width)
    # 1 % of the law's scale delta (the exact law is zero below the reference).
    assert np.max(np.abs(smooth - exact)[away]) < 0.01 * d
    inside = away & (x > 0)
    assert np.max(np.abs(smooth - exact)[inside] / exact[inside]) < 0.01


def test_smooth_law_converges_to_piecewise():
    d = srs.SRS_DELTA
    x = np.linspace(-d, 2 * d, 3001)
    exact = srs.srs_stretch_piecewise(x, d)
    errors = []
    for width in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6):
        err = np.max(np.abs(srs.srs_stretch_smooth(x, d, width) - exact))
        # Largest error is at the kinks: w ln 2 (module doc).
        assert err == pytest.approx(width * np.log(2), rel=0.02)
        errors.append(err)
    assert all(b < a for a, b in zip(errors, errors[1:]))


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_smooth_law_derivative_and_scalar_types():
    d, w = srs.SRS_DELTA, 1e-4
    x = np.linspace(-5 * w, d + 5 * w, 301)
    h = 1e-9
    fd = (srs.srs_stretch_smooth(x + h, d, w) - srs.srs_stretch_smooth(x - h, d, w)) / (2 * h)
    np.testing.assert_allclose(srs.srs_stretch_and_derivative(x, d, w)[1], fd, atol=1e-6)
    # AutoDiffXd: slope 1/2 exactly at the reference (softplus written with |x|).
    at_zero = srs.srs_stretch_smooth(np.array([AutoDiffXd(0.0, [1.0])]), d, w)[0]
    assert at_zero.derivatives()[0] == pytest.approx(0.5 - srs._logistic(-d / w), abs=1e-12)
    for xv in (-3e-4, 2e-3, 6e-3):
        ad = srs.srs_stretch_smooth(np.array([AutoDiffXd(xv, [1.0])]), d, w)[0]
        assert ad.value() == pytest.approx(float(srs.srs_stretch_smooth(xv, d, w)), rel=1e-12)
        assert ad.derivatives()[0] == pytest.approx(
            float(srs.srs_stretch_and_derivative(xv, d, w)[1]), rel=1e-9, abs=1e-15)
    v = Variable("x")
    for law in (srs.srs_stretch_piecewise, lambda z, dd: srs.srs_stretch_smooth(z, dd, w)):
        e = law(np.array([Expression(v)]), d)[0]
        for xv in (-1e-3, 2e-3, 9e-3):
            assert e.Evaluate({v: xv}) == pytest.approx(float(law(np.array([xv]), d)[0]),
                                                         rel=1e-12, abs=1e-18)
