"""Vectorized muscle mechanics: identities, analytic partials, equilibrium, a -> 0."""

import numpy as np
import pytest
from helpers import nominal_mtu_length

from srs_drake.muscle import curves, mechanics
from srs_drake.muscle.equilibrium import equilibrium_state, mtu_length_for_fiber_length


def perturbed_state(p, rng, stretch_inside=True):
    """A non-equilibrium state with the SRS stretch away from the law's kinks."""
    n = p.size
    lMT = nominal_mtu_length(p, 0.0) + rng.uniform(-0.004, 0.008, n)
    a = rng.uniform(0.05, 0.6, n)
    eq = equilibrium_state(lMT, a, p)
    F = eq.normalized_tendon_force * rng.uniform(0.9, 1.1, n)
    lM = mechanics.geometry(F, lMT, p).fiber_length
    offset = 0.4 if stretch_inside else 2.0  # in units of delta
    lref = lM - offset * p.srs_delta * p.optimal_fiber_length
    p = p.replace(srs_reference_fiber_length=lref, onset_activation=a)
    vMT = rng.uniform(-0.05, 0.05, n)
    return p, F, lMT, vMT, a


def test_force_balance_and_velocity_identities(nine):
    rng = np.random.default_rng(1)
    p, F, lMT, vMT, a = perturbed_state(nine, rng)
    s = mechanics.explicit_dynamics(F, lMT, vMT, a, p)
    along = (s.contractile_activation * s.active_force_length * s.force_velocity
             + s.passive_force + s.srs_force) * s.cos_pennation
    np.testing.assert_allclose(along, F, rtol=1e-12)
    np.testing.assert_allclose(vMT - s.tendon_velocity, s.fiber_velocity / s.cos_pennation,
                               rtol=1e-12, atol=1e-15)
    # Constant thickness and the MTU length split.
    np.testing.assert_allclose(s.fiber_length * s.sin_pennation,
                               p.optimal_fiber_length * np.sin(p.pennation_angle_at_optimal),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(s.fiber_length * s.cos_pennation + s.tendon_length, lMT,
                               rtol=1e-12)
    # dF~T/dt = fT'(lT~) vT / lTs (SPEC 2.4).
    slope = curves.tendon_force_length_derivative(s.tendon_length / p.tendon_slack_length,
                                                  p.tendon_stiffness)
    np.testing.assert_allclose(s.normalized_tendon_force_derivative,
                               slope * s.tendon_velocity / p.tendon_slack_length, rtol=1e-12)


@pytest.mark.parametrize("width", [0.0, 1e-4])
@pytest.mark.parametrize("inside", [True, False])
def test_analytic_partials_match_central_differences(nine, width, inside):
    rng = np.random.default_rng(2)
    p, F, lMT, vMT, a = perturbed_state(nine.replace(srs_smoothing_width=width), rng, inside)
    sol, d = mechanics.explicit_dynamics(F, lMT, vMT, a, p, partials=True)
    plain = mechanics.explicit_dynamics(F, lMT, vMT, a, p)
    np.testing.assert_allclose(sol.normalized_tendon_force_derivative,
                               plain.normalized_tendon_force_derivative, rtol=1e-14)
    args = [F, lMT, vMT, a]
    steps = [1e-7, 1e-9, 1e-6, 1e-7]
    for k, (diag, h) in enumerate(zip(d, steps)):
        up = [x.copy() for x in args]
        dn = [x.copy() for x in args]
        up[k] = up[k] + h
        dn[k] = dn[k] - h
        fd = (mechanics.explicit_dynamics(*up, p).normalized_tendon_force_derivative
              - mechanics.explicit_dynamics(*dn, p).normalized_tendon_force_derivative) / (2 * h)
        scale = np.maximum(np.abs(fd), 1e-6 * np.abs(d.d_tendon_force))
        assert np.max(np.abs(diag - fd) / scale) < 1e-5, f"argument {k}"


def test_static_equilibrium_has_zero_derivative(nine):
    for width in (0.0, 1e-4):
        p = nine.replace(srs_smoothing_width=width)
        for extra in (-0.003, 0.0, 0.01):
            lMT = nominal_mtu_length(p, extra)
            for a in (0.0, 0.02, 0.1, 0.3, 1.0):
                eq = equilibrium_state(lMT, np.full(p.size, a), p)
                pe = p.replace(srs_reference_fiber_length=eq.fiber_length,
                               onset_activation=eq.activation)
                s = mechanics.explicit_dynamics(eq.normalized_tendon_force, lMT, np.zeros(p.size),
                                    eq.activation, pe)
                assert np.max(np.abs(s.normalized_tendon_force_derivative)) < 1e-9
                np.testing.assert_allclose(s.fiber_velocity, 0.0, atol=1e-12)


def test_mtu_length_for_fiber_length_round_trip(nine):
    lMT = mtu_length_for_fiber_length(nine.optimal_fiber_length, 0.1, nine)
    eq = equilibrium_state(lMT, 0.1, nine)
    np.testing.assert_allclose(eq.fiber_length, nine.optimal_fiber_length, rtol=1e-10)
    np.testing.assert_allclose(eq.pennation_angle, nine.pennation_angle_at_optimal, atol=1e-9)


def test_well_defined_as_activation_goes_to_zero(nine):
    """Below a_min the contractile element uses a_min (mechanics module doc)."""
    rng = np.random.default_rng(3)
    p, F, lMT, vMT, _ = perturbed_state(nine, rng)
    p = p.replace(onset_activation=0.0)
    rates = {}
    for a in (0.0, 1e-12, 0.5 * p.min_activation[0], p.min_activation[0]):
        s = mechanics.explicit_dynamics(F, lMT, vMT, np.full(p.size, a), p)
        assert np.all(np.isfinite(s.normalized_tendon_force_derivative))
        rates[a] = s.normalized_tendon_force_derivative
        np.testing.assert_array_equal(s.contractile_activation, p.min_activation)
        np.testing.assert_array_equal(s.srs_force, 0.0)
    first = next(iter(rates.values()))
    for r in rates.values():
        np.testing.assert_array_equal(r, first)
    # And continuous just above a_min.
    above = mechanics.explicit_dynamics(F, lMT, vMT,
                                        np.full(p.size, p.min_activation[0] * (1 + 1e-9)), p)
    np.testing.assert_allclose(above.normalized_tendon_force_derivative, first, rtol=1e-6)


def test_guards_keep_derivatives_finite(nine):
    n = nine.size
    lMT = nominal_mtu_length(nine)
    for F in (-0.26, -0.25, 4.0):  # below the log's domain; a very stretched tendon
        s = mechanics.explicit_dynamics(np.full(n, F), lMT, np.zeros(n), np.full(n, 0.1), nine)
        assert np.all(np.isfinite(s.normalized_tendon_force_derivative))
