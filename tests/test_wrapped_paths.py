"""MusclePaths with wrap objects: what holds whatever OpenSim says.

(Agreement with OpenSim's numbers: ``test_wrapped_paths_opensim.py``.) Here: a path
that wraps over no surface is the straight-line path to the last bit; the perturb-style
Diagram with wrapped paths converts to AutoDiffXd and its state Jacobian matches central
differences of the float Diagram; lengthening speeds are the time derivative of the
lengths along a motion where the wrapped set does not change (a consistency check of the
two outputs, both srs-drake's).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from srs_drake.cli import main
from srs_drake.muscle.system import MuscleTendonUnits
from srs_drake.musculoskeletal.actuation import MuscleActuation
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import add_model, load_model

FIXTURES = Path(__file__).parent / "fixtures" / "opensim_wrapped_paths"


@pytest.fixture(scope="module")
def arm26(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm26") / "model"
    assert main(["import-osim", str(FIXTURES / "arm26.osim"), "--out", str(out),
                 "--root", "ground"]) == 0
    return out, json.loads((FIXTURES / "arm26.json").read_text())


def _state(model, q_by_name, v_by_name=None):
    nv = model.plant.num_velocities()
    v = np.zeros(nv)
    for c, value in (v_by_name or {}).items():
        v[model.velocity_index(c)] = value
    return np.r_[model.positions(q_by_name), v]


def test_paths_that_wrap_nothing_are_the_straight_paths_bit_for_bit(arm26):
    """At the reference poses where OpenSim's path of a muscle holds no wrap point, its
    three outputs equal those of the same model with every path wrap removed, exactly."""
    out, ref = arm26
    model = load_model(out)
    description = model.description
    bare = dataclasses.replace(description, wrap_objects=(),
                               muscle_wraps=tuple(() for _ in description.muscle_names))
    wrapped, straight = (MusclePaths(model.plant, d) for d in (description, bare))
    contexts = [p.CreateDefaultContext() for p in (wrapped, straight)]
    names = list(description.muscle_names)
    compared = 0
    for pose in ref["poses"]:
        x = _state(model, {c: pose["q"][c] for c in model.free_coordinates()},
                   {c: 0.3 for c in model.free_coordinates()})
        values = []
        for paths, context in zip((wrapped, straight), contexts):
            paths.get_input_port().FixValue(context, x)
            values.append([paths.GetOutputPort(n).Eval(context).copy()
                           for n in ("mtu_length", "mtu_velocity")]
                          + [paths.moment_arm_matrix(context).copy()])
        for i, muscle in enumerate(names):
            if pose["wrapped"][muscle]:
                continue
            compared += 1
            for a, b in zip(values[0], values[1]):
                assert np.array_equal(a[i], b[i]), (pose["name"], muscle)
    assert compared >= 30  # of 14 poses x 6 muscles, those OpenSim says wrap nothing


def test_wrapped_diagram_autodiff_jacobian_matches_central_differences(arm26):
    """Plant, MusclePaths (wrapped), muscle-tendon units and actuation in one Diagram:
    ToAutoDiffXd works and d(xdot)/dx matches central differences at a pose where three of
    arm26's muscles wrap (TRIlong over a cylinder and an ellipsoid)."""
    out, ref = arm26
    builder = DiagramBuilder()
    model = add_model(builder, out)
    plant = model.plant
    params = model.description.muscle_parameters
    n, nv = params.size, plant.num_velocities()
    paths = builder.AddSystem(MusclePaths(plant, model.description))
    muscles = builder.AddSystem(MuscleTendonUnits(params))
    actuation = builder.AddSystem(MuscleActuation(n, nv))
    activation = builder.AddSystem(ConstantVectorSource(np.full(n, 0.3)))
    builder.Connect(plant.get_state_output_port(), paths.GetInputPort("plant_state"))
    builder.Connect(paths.GetOutputPort("mtu_length"), muscles.GetInputPort("mtu_length"))
    builder.Connect(paths.GetOutputPort("mtu_velocity"), muscles.GetInputPort("mtu_velocity"))
    builder.Connect(activation.get_output_port(), muscles.GetInputPort("activation"))
    builder.Connect(muscles.GetOutputPort("tendon_force"), actuation.GetInputPort("tendon_force"))
    builder.Connect(paths.GetOutputPort("moment_arms"), actuation.GetInputPort("moment_arms"))
    builder.Connect(actuation.GetOutputPort("generalized_force"),
                    plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    pose = next(p for p in ref["poses"] if len(p["wrapped"]["TRIlong"]) == 2)
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    x_plant = _state(model, {c: pose["q"][c] for c in model.free_coordinates()},
                     {c: 0.2 for c in model.free_coordinates()})
    plant.SetPositionsAndVelocities(plant_context, x_plant)
    muscle_context = muscles.GetMyMutableContextFromRoot(context)
    x = context.get_continuous_state_vector().CopyToVector()
    # fibre states: inside their range (the tendon is taut)
    muscle_states = muscle_context.get_continuous_state_vector().CopyToVector()
    assert muscle_states.size + x_plant.size == x.size
    ad = diagram.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    ad_context.SetContinuousState(InitializeAutoDiff(x).ravel())
    J = ExtractGradient(ad.EvalTimeDerivatives(ad_context).CopyToVector())
    scratch = diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(context)

    def f(state):
        scratch.SetContinuousState(state)
        return diagram.EvalTimeDerivatives(scratch).CopyToVector()

    for j in range(x.size):
        h = 1e-7 * max(1.0, abs(x[j]))
        e = np.zeros_like(x)
        e[j] = h
        np.testing.assert_allclose(J[:, j], (f(x + e) - f(x - e)) / (2 * h), rtol=1e-4,
                                   atol=1e-3 * max(1.0, np.abs(J[:, j]).max()))


def test_speeds_are_the_time_derivative_of_lengths(arm26):
    """Consistency check (srs-drake against itself): along the fixture's motion, for the
    muscles whose path is straight there, mtu_velocity equals the central difference of
    mtu_length along (q + v dt) to 1e-6 relative. OpenSim's wrapped paths are not the
    shortest paths (its tangent points are not where the length is stationary: the
    cylinder's are slid to a plane, the ellipsoid's come from a fan of closest points), so
    there its getLengtheningSpeed (the tension-direction speed, which srs-drake reproduces,
    as test_wrapped_paths_opensim shows) is not dL/dt: the differences are printed, by
    surface."""
    out, ref = arm26
    model = load_model(out)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    free = model.free_coordinates()
    nq = model.plant.num_positions()
    kinds = {name: w["type"] for name, w in ref["summary"]["per_wrap_object"].items()}
    checked, other = 0, {}
    for q_frame, u_frame, wrapped in zip(ref["motion"]["q"], ref["motion"]["u"],
                                         ref["motion"]["wrapped"]):
        x = _state(model, {c: q_frame[c] for c in free}, {c: u_frame[c] for c in free})
        paths.get_input_port().FixValue(context, x)
        speed = paths.GetOutputPort("mtu_velocity").Eval(context).copy()
        dt = 1e-7
        lengths = []
        for sign in (1, -1):
            y = x.copy()
            y[:nq] += sign * dt * x[nq:]  # q = v here (revolute joints only)
            paths.get_input_port().FixValue(context, y)
            lengths.append(paths.GetOutputPort("mtu_length").Eval(context).copy())
        numeric = (lengths[0] - lengths[1]) / (2 * dt)
        for i, muscle in enumerate(model.description.muscle_names):
            error = abs(speed[i] - numeric[i]) / max(abs(numeric[i]), 1e-3)
            if wrapped[muscle]:
                kind = "+".join(sorted(kinds[w] for w in wrapped[muscle]))
                other[kind] = max(other.get(kind, 0.0), error)
                continue
            assert error <= 1e-6, muscle
            checked += 1
    print("\nlargest |speed - dL/dt| / |dL/dt| of wrapped paths: "
          + ", ".join(f"{k} {v:.1e}" for k, v in sorted(other.items())))
    assert checked >= 50


def test_a_wrap_object_on_ground_is_where_opensim_puts_it(tmp_path):
    """Consistency check of the ground frame: the mini model's knee cylinder on the thigh,
    and the same cylinder on ground where the thigh holds it at hip 0 (the thigh's frame
    is ground's translated by (0, 1, 0) there), give the quad the same wrapped length at
    every knee angle (the wrap does engage)."""
    from catalogue_files import KNEE_CYLINDER, QUAD_WRAP
    from helpers import mini_osim

    cylinder = KNEE_CYLINDER.replace("<radius>0.015", "<radius>0.03")  # wraps when flexed
    on_thigh = mini_osim(tmp_path, thigh_wraps=cylinder, path_wraps=QUAD_WRAP)
    text = on_thigh.read_text()
    ground = cylinder.replace("<translation>0 -0.4 0</translation>",
                              "<translation>0 0.6 0</translation>")
    text = text.replace(cylinder, "").replace(
        '<BodySet name="bodyset">',
        f'<Ground name="ground"><WrapObjectSet><objects>{ground}</objects></WrapObjectSet>'
        '</Ground><BodySet name="bodyset">')
    on_ground = tmp_path / "ground.osim"
    on_ground.write_text(text)
    lengths = []
    for path, name in ((on_thigh, "thigh"), (on_ground, "ground")):
        out = tmp_path / name
        assert main(["import-osim", str(path), "--out", str(out), "--root", "ground"]) == 0
        meta = json.loads((out / "muscles.json").read_text())
        assert [w["body"] for w in meta["wrap_objects"]] == [name]
        model = load_model(out)
        paths = MusclePaths(model.plant, model.description)
        context = paths.CreateDefaultContext()
        row = []
        for knee in np.linspace(-1.9, 0.1, 9):
            paths.get_input_port().FixValue(context, _state(
                model, {"hip_flexion": 0.0, "knee_angle": knee}))
            row.append(paths.GetOutputPort("mtu_length").Eval(context)[0])
        lengths.append(row)
        bare = dataclasses.replace(model.description, wrap_objects=(), muscle_wraps=((),))
        straight = MusclePaths(model.plant, bare)
        sc = straight.CreateDefaultContext()
        unwrapped = []
        for knee in np.linspace(-1.9, 0.1, 9):
            straight.get_input_port().FixValue(sc, _state(model, {"hip_flexion": 0.0,
                                                                  "knee_angle": knee}))
            unwrapped.append(straight.GetOutputPort("mtu_length").Eval(sc)[0])
    assert max(np.array(lengths[1]) - np.array(unwrapped)) > 1e-4  # the cylinder engages
    np.testing.assert_allclose(lengths[1], lengths[0], rtol=0, atol=1e-14)
