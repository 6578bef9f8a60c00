"""Wrapped muscle paths of whole OpenSim models against OpenSim 4.6.

Reference values: ``fixtures/opensim_wrapped_paths/<model>.json``, written by
``reference/make_opensim_wrapped_path_reference.py`` with OpenSim 4.6 from the model files
beside them (``GeometryPath::getLength``, ``computeMomentArm`` for every free coordinate,
``getLengtheningSpeed`` along a motion; the fixture's ``conventions`` say how). Each model is
imported with ``srs-drake import-osim`` as a user would, every muscle kept, and evaluated
with ``MusclePaths`` at the fixture's poses (14 or more, spanning every free coordinate's
range) and motion frames. Bounds (issue 19): 0.1 mm for lengths, 0.5 mm for moment arms,
1 % or 0.1 mm/s for lengthening speeds. The largest errors are printed per model and per
kind of wrap surface the muscle's path was wrapping over at that pose (in OpenSim's path).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from srs_drake.cli import main
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import load_model

FIXTURES = Path(__file__).parent / "fixtures" / "opensim_wrapped_paths"
LENGTH_BOUND = 1e-4  # m
ARM_BOUND = 5e-4  # m
SPEED_REL, SPEED_ABS = 0.01, 1e-4  # 1 %, 0.1 mm/s

RIGHT_LEG = ("pelvis", "femur_r", "patella_r", "tibia_r", "talus_r", "calcn_r", "toes_r")
LEG6_BODIES = ("pelvis", "femur_r", "tibia_r", "patella_r", "talus_r", "calcn_r")
# model key: (fixture, .osim file, import-osim options, muscles the import keeps: None for
# every muscle of the model). The Moco subject's CoordinateActuators are not muscles
# (--skip-unsupported leaves them out).
MODELS = {
    "arm26": ("arm26.json", "arm26.osim", ["--root", "ground"], None),
    # leg6dof9musc's toes (no muscle on them, welded) have a non-physical inertia
    "leg6dof9musc": ("leg6dof9musc.json", "leg6dof9musc.osim",
                     ["--root", "ground", "--keep-bodies", *LEG6_BODIES], None),
    # muscles from ground; carpal bones moved by couplers, conditional points on them
    "wrist": ("wrist.json", "wrist.osim", ["--root", "ground"], None),
    "moco_subject": ("subject_walk_scaled.json", "subject_walk_scaled.osim",
                     ["--root", "ground", "--skip-unsupported"], None),
    "moco_right_leg": ("subject_walk_scaled.json", "subject_walk_scaled.osim",
                       ["--root", "weld:pelvis", "--keep-bodies", *RIGHT_LEG,
                        "--skip-unsupported"], "_r"),
    # OpenSim's shoulder with its scapula welded where its ScapulothoracicJoint holds it at
    # the defaults (a file derived with OpenSim by the reference script; same paths)
    "shoulder_glenohumeral": (
        "ThoracoscapularShoulderModel_glenohumeral.json",
        "ThoracoscapularShoulderModel_glenohumeral.osim", ["--root", "ground"], None),
}


def _expected_muscles(key, ref, names) -> list[str]:
    """The muscles the import must keep (MODELS' last item)."""
    kept = MODELS[key][3]
    everyone = [m["name"] for m in ref["muscles"]]
    if kept is None:
        return everyone
    return [m for m in everyone if m.endswith(kept)]


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    cache = {}

    def get(key):
        if key not in cache:
            fixture, osim, options, _ = MODELS[key]
            out = tmp_path_factory.mktemp(key) / "model"
            assert main(["import-osim", str(FIXTURES / osim), "--out", str(out),
                         *options]) == 0
            ref = json.loads((FIXTURES / fixture).read_text())
            cache[key] = (load_model(out), ref)
        return cache[key]

    return get


def _kinds(ref) -> dict[str, str]:
    return {name: w["type"] for name, w in ref["summary"]["per_wrap_object"].items()}


def _record(worst: dict, kind: str, error: float, where) -> None:
    if error > worst.get(kind, (0.0, None))[0]:
        worst[kind] = (error, where)


def _params(slow=("moco_right_leg",)):
    """The right leg (the built-in rajagopal_leg's import, also checked against the Moco
    trial's Muscle Analysis in the default run by test_moco_trial) runs in the slow set."""
    return [pytest.param(k, marks=pytest.mark.slow) if k in slow else k for k in MODELS]


@pytest.mark.parametrize("key", _params())
def test_lengths_and_moment_arms_match_opensim(imported, key):
    model, ref = imported(key)
    names = list(model.description.muscle_names)
    assert sorted(names) == sorted(_expected_muscles(key, ref, names))
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    free = model.free_coordinates()
    assert set(free) <= set(ref["free_coordinates"])
    if MODELS[key][3] is None:
        assert set(free) == set(ref["free_coordinates"])
    kinds = _kinds(ref)
    worst_length, worst_arm = {}, {}
    for pose in ref["poses"]:
        q = model.positions({c: pose["q"][c] for c in free})
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        length = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        for i, muscle in enumerate(names):
            wrapped = pose["wrapped"][muscle]
            kind = "+".join(sorted({kinds[w] for w in wrapped})) or "no wrap"
            _record(worst_length, kind, abs(length[i] - pose["length"][muscle]),
                    (pose["name"], muscle))
            for j, c in enumerate(ref["free_coordinates"]):
                if c not in free:
                    continue  # a coordinate of a body left out (pelvis, left leg)
                _record(worst_arm, kind, abs(arms[i, model.velocity_index(c)]
                                             - pose["moment_arm"][muscle][j]),
                        (pose["name"], muscle, c))
    print(f"\n{key}: {len(ref['poses'])} poses, {len(names)} muscles, {len(free)} free "
          "coordinates; largest errors by the wraps in OpenSim's path:")
    for kind in sorted(set(worst_length) | set(worst_arm)):
        print(f"  {kind:<28} length {worst_length[kind][0]:.1e} m {worst_length[kind][1]}, "
              f"moment arm {worst_arm[kind][0]:.1e} m {worst_arm[kind][1]}")
    assert max(v[0] for v in worst_length.values()) < LENGTH_BOUND
    assert max(v[0] for v in worst_arm.values()) < ARM_BOUND
    # The wraps are exercised: the kinds of surface the model has appear in the groups.
    surfaces = {w["type"] for m in ref["muscles"] if m["name"] in names
                for w in m["path_wraps"]}
    assert surfaces <= {kind for group in worst_length for kind in group.split("+")}


# the shoulder's speeds (3 s) in the slow set too: the recorded motion is the Moco subject's
@pytest.mark.parametrize("key", _params(slow=("moco_right_leg", "shoulder_glenohumeral")))
def test_lengthening_speeds_match_opensim(imported, key):
    model, ref = imported(key)
    names = list(model.description.muscle_names)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    nv = model.plant.num_velocities()
    free = model.free_coordinates()
    motion = ref["motion"]
    worst = 0.0
    wrapped_frames = frame_dependent = 0
    welded_root = MODELS[key][3] is not None
    for q_frame, u_frame, speeds, wrapped in zip(motion["q"], motion["u"], motion["speed"],
                                                  motion["wrapped"]):
        q = model.positions({c: q_frame[c] for c in free})
        v = np.zeros(nv)
        for c in free:
            v[model.velocity_index(c)] = u_frame[c]
        paths.get_input_port().FixValue(context, np.r_[q, v])
        speed = paths.GetOutputPort("mtu_velocity").Eval(context)
        for i, muscle in enumerate(names):
            if welded_root and len(wrapped[muscle]) > 1:
                # OpenSim's speed of a path with several wraps takes its directions from
                # the stale wrap-point locations (path_wrapping doc): it then changes with a
                # rigid motion of the whole leg, which the fixture's moving pelvis has and
                # the pelvis-welded model cannot; the whole model is checked above.
                frame_dependent += 1
                continue
            error = abs(speed[i] - speeds[muscle])
            worst = max(worst, error / max(SPEED_ABS / SPEED_REL, abs(speeds[muscle])))
            assert error <= max(SPEED_REL * abs(speeds[muscle]), SPEED_ABS), (muscle, error)
        wrapped_frames += any(wrapped[m] for m in names)
    print(f"\n{key}: {len(motion['q'])} frames ({wrapped_frames} with a wrapped path), "
          f"largest speed error {100 * worst:.1e} % of max(|speed|, 10 mm/s)"
          + (f"; {frame_dependent} (frame, muscle) pairs with several wraps left out"
             if frame_dependent else ""))
    has_wraps = any(m["path_wraps"] for m in ref["muscles"] if m["name"] in names)
    assert wrapped_frames > 0 or not has_wraps

