"""Bad input: a ValueError naming the muscle and the parameter, and nothing lost."""

import math

import numpy as np
import pytest
from helpers import fixed_context, nominal_mtu_length

from srs_drake.muscle import MuscleParameters, MuscleTendonUnits, builtin_muscles, equilibrate
from srs_drake.muscle.equilibrium import equilibrium_state


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("max_isometric_force", 0.0, "must be positive"),
        ("max_isometric_force", -10.0, "must be positive"),
        ("optimal_fiber_length", 0.0, "must be positive"),
        ("tendon_slack_length", -0.1, "must be positive"),
        ("max_contraction_velocity", 0.0, "must be positive"),
        ("pennation_angle_at_optimal", -0.01, r"\[0, pi/2\)"),
        ("pennation_angle_at_optimal", math.pi / 2, r"\[0, pi/2\)"),
        ("tendon_stiffness", 0.0, "must be positive"),
        ("srs_gamma", -1.0, "non-negative"),
        ("srs_delta", 0.0, "must be positive"),
        ("onset_activation", 1.5, r"\[0, 1\]"),
        ("max_isometric_force", float("nan"), "must be finite"),
        ("optimal_fiber_length", float("inf"), "must be finite"),
    ],
)
def test_non_physical_parameters(nine, field, value, message):
    values = getattr(nine, field).copy()
    values[7] = value  # soleus_r
    with pytest.raises(ValueError, match=f"soleus_r.*{field}.*{message}"):
        nine.replace(**{field: values})


def test_parameter_shape_and_names(nine):
    with pytest.raises(ValueError, match=r"max_isometric_force has shape \(3,\), expected \(9,\)"):
        nine.replace(max_isometric_force=np.ones(3))
    with pytest.raises(ValueError, match="duplicate muscle names"):
        MuscleParameters.create(["a", "a"], 1.0, 0.1, 0.2)
    with pytest.raises(ValueError, match="unknown parameter"):
        nine.replace(stiffness=1.0)


def test_unknown_muscle_name(nine):
    with pytest.raises(ValueError, match="unknown muscle 'soleus'.*soleus_r"):
        builtin_muscles(["soleus"])
    with pytest.raises(ValueError, match="unknown muscle 'foo'"):
        nine.index("foo")
    with pytest.raises(ValueError, match="unknown muscle 'foo'"):
        nine.select(["soleus_r", "foo"])


def test_set_parameters_validates_and_loses_nothing(system_and_context, nine):
    system, context = system_and_context
    before = system.get_parameters(context)
    bad = before.tendon_slack_length.copy()
    bad[2] = 0.0
    with pytest.raises(ValueError, match="glut_max_r.*tendon_slack_length"):
        system.set_parameters(context, tendon_slack_length=bad)
    after = system.get_parameters(context)
    for field in ("tendon_slack_length", "srs_gamma", "srs_reference_fiber_length"):
        np.testing.assert_array_equal(getattr(after, field), getattr(before, field))


@pytest.mark.parametrize(
    "port, index, value, message",
    [
        ("activation", 3, 1.2, r"iliopsoas_r.*activation must be in \[0, 1\]"),
        ("activation", 0, -0.1, r"hamstrings_r.*activation must be in \[0, 1\]"),
        ("activation", 5, float("nan"), "vasti_r.*activation must be finite"),
        ("mtu_length", 7, float("nan"), "soleus_r.*mtu_length must be finite"),
        ("mtu_velocity", 8, float("inf"), "tib_ant_r.*mtu_velocity must be finite"),
        ("mtu_length", 7, 0.2, "soleus_r.*mtu_length 0.2 m is too short for the tendon"),
    ],
)
def test_bad_inputs_at_evaluation(system_and_context, port, index, value, message):
    system, context = system_and_context
    values = system.GetInputPort(port).Eval(context).copy()
    values[index] = value
    system.GetInputPort(port).FixValue(context, values)
    with pytest.raises(ValueError, match=message):
        system.EvalTimeDerivatives(context)
    with pytest.raises(ValueError, match=message):
        system.GetOutputPort("fiber_length").Eval(context)
    # The tendon force is the state's (no direct feedthrough): the bad input does not reach it.
    system.GetOutputPort("tendon_force").Eval(context)
    # The AutoDiffXd path checks the same things.
    ad = system.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    for name in ("activation", "mtu_length", "mtu_velocity"):
        ad.GetInputPort(name).FixValue(ad_context, system.GetInputPort(name).Eval(context))
    with pytest.raises(ValueError, match=message):
        ad.EvalTimeDerivatives(ad_context)


def test_nan_state(system_and_context):
    system, context = system_and_context
    x = context.get_continuous_state_vector().CopyToVector()
    with pytest.raises(ValueError, match="bifemsh_r.*normalized_tendon_force must be finite"):
        system.set_normalized_tendon_force(context, np.where(np.arange(9) == 1, np.nan, x))
    x[1] = np.nan
    context.SetContinuousState(x)  # bypassing the setter: caught at evaluation
    with pytest.raises(ValueError, match="bifemsh_r.*normalized_tendon_force"):
        system.EvalTimeDerivatives(context)


def test_equilibrium_input_errors(nine):
    lMT = nominal_mtu_length(nine)
    with pytest.raises(ValueError, match=r"activation: expected a vector of 9 values"):
        equilibrium_state(lMT, np.full(4, 0.1), nine)
    with pytest.raises(ValueError, match=r"mtu_length: expected a vector of 9"):
        equilibrium_state(lMT[:8], 0.1, nine)
    short = lMT.copy()
    short[4] = nine.tendon_slack_length[4] * 0.99
    with pytest.raises(ValueError, match="rect_fem_r.*too short for the tendon"):
        equilibrium_state(short, 0.1, nine)
    long = lMT.copy()
    long[6] = nine.tendon_slack_length[6] * 1.04 + 3 * nine.optimal_fiber_length[6]
    with pytest.raises(ValueError, match="gastroc_r.*no static equilibrium"):
        equilibrium_state(long, 0.1, nine)
    with pytest.raises(ValueError, match=r"tib_ant_r.*activation must be in \[0, 1\]"):
        equilibrium_state(lMT, np.r_[np.full(8, 0.1), 2.0], nine)


def test_equilibrate_failure_leaves_context_unchanged(nine):
    system = MuscleTendonUnits(nine)
    context = fixed_context(system, 0.1, nominal_mtu_length(nine), 0.0)
    state = context.get_continuous_state_vector().CopyToVector()
    params = system.get_parameters(context)
    with pytest.raises(ValueError, match="soleus_r"):
        equilibrate(system, context, activation=np.r_[np.full(7, 0.1), -1.0, 0.1])
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(), state)
    np.testing.assert_array_equal(system.get_parameters(context).srs_reference_fiber_length,
                                  params.srs_reference_fiber_length)
