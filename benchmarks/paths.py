"""Benchmark of MusclePaths: MTU lengths, velocities and moment arms.

For standing2d (9 muscles) and leg3d (43 muscles), the time to evaluate all
three outputs after a state change, in float and in AutoDiffXd (derivatives
with respect to the whole state), and as a ratio to a baseline measured in
the same process: the plant's own kinematics calls that MusclePaths needs
(``SetPositions``, then ``CalcPointsPositions`` and
``CalcJacobianTranslationalVelocity`` for every body's path points).

Wrapped paths: for ``rajagopal_leg`` (the Moco subject's right leg, 40 muscles, wrap
cylinders), the same float evaluation with its wrap objects and without them (the same
model description with the path wraps removed, built in the same process): the ratio is
the cost of wrapping. Poses cycle through a recorded gait (hip, knee, ankle angles) so that
different wraps engage.

Run: ``python benchmarks/paths.py [--repeat 2000]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.multibody.tree import JacobianWrtVariable

from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import load_model

TARGET_FLOAT_9_US = 200.0
POSE = {"hip_flexion_r": 0.2, "knee_angle_r": -0.3, "ankle_angle_r": 0.1}


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for i in range(repeat):
            fn(i)
        best = min(best, (time.perf_counter() - start) / repeat)
    return best


def measure(name: str, repeat: int) -> dict:
    model = load_model(name)
    plant = model.plant
    paths = MusclePaths(plant, model.description)
    nq, nv = plant.num_positions(), plant.num_velocities()
    x = np.r_[model.positions(POSE), np.full(nv, 0.1)]
    context = paths.CreateDefaultContext()
    port = paths.get_input_port()
    outputs = [paths.GetOutputPort(n) for n in ("mtu_length", "mtu_velocity", "moment_arms")]
    knee = model.position_index("knee_angle_r")

    def evaluate(i):
        x[knee] = -0.3 + 1e-7 * (i % 100)  # a new state: no cached result
        port.FixValue(context, x)
        for out in outputs:
            out.Eval(context)

    t_float = _best(evaluate, repeat)

    plant_context = plant.CreateDefaultContext()
    groups = {}
    for p in model.description.points:
        groups.setdefault(p.body, []).append(p.location)
    frames = [(plant.GetBodyByName(b).body_frame(), np.array(locs).T) for b, locs in
              groups.items()]
    world = plant.world_frame()
    q = x[:nq].copy()

    def baseline(i):
        q[knee] = -0.3 + 1e-7 * (i % 100)
        plant.SetPositions(plant_context, q)
        for frame, p_B in frames:
            plant.CalcPointsPositions(plant_context, frame, p_B, world)
            plant.CalcJacobianTranslationalVelocity(plant_context, JacobianWrtVariable.kV, frame,
                                                    p_B, world, world)

    t_base = _best(baseline, repeat)

    ad = paths.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad_port = ad.get_input_port()
    ad_outputs = [ad.GetOutputPort(n) for n in ("mtu_length", "mtu_velocity", "moment_arms")]
    eye = np.eye(nq + nv)

    def evaluate_ad(i):
        x[knee] = -0.3 + 1e-7 * (i % 100)
        ad_port.FixValue(ad_context, InitializeAutoDiff(x, eye).ravel())
        for out in ad_outputs:
            out.Eval(ad_context)

    t_ad = _best(evaluate_ad, max(repeat // 10, 20))
    return {"name": name, "muscles": len(model.description.muscle_names),
            "points": len(model.description.points), "float_s": t_float, "autodiff_s": t_ad,
            "baseline_s": t_base}


WRAP_POSES = [  # (hip_flexion_r, knee_angle_r, ankle_angle_r) rad: stance to swing
    (0.35, -0.1, 0.05), (0.1, -0.2, 0.15), (-0.15, -0.1, 0.1), (-0.2, -0.6, -0.2),
    (0.3, -1.1, -0.1), (0.5, -0.5, 0.0)]


def measure_wrapping(name: str, repeat: int) -> dict:
    """Float evaluation of a wrapped model with and without its path wraps (module doc)."""
    import dataclasses

    model = load_model(name)
    plant = model.plant
    description = model.description
    bare = dataclasses.replace(description, wrap_objects=(),
                               muscle_wraps=tuple(() for _ in description.muscle_names))
    nv = plant.num_velocities()
    states = [np.r_[model.positions({"hip_flexion_r": h, "knee_angle_r": k,
                                     "ankle_angle_r": a}), np.full(nv, 0.1)]
              for h, k, a in WRAP_POSES]
    times = {}
    for label, desc in (("wrapped", description), ("unwrapped", bare)):
        paths = MusclePaths(plant, desc)
        context = paths.CreateDefaultContext()
        port = paths.get_input_port()
        outputs = [paths.GetOutputPort(n) for n in ("mtu_length", "mtu_velocity",
                                                    "moment_arms")]

        def evaluate(i, port=port, outputs=outputs, context=context):
            x = states[i % len(states)].copy()
            x[0] += 1e-9 * i  # a new state: no cached result
            port.FixValue(context, x)
            for out in outputs:
                out.Eval(context)

        times[label] = _best(evaluate, repeat)
    wraps = sum(1 for w in description.muscle_wraps if w)
    return {"name": name, "muscles": len(description.muscle_names), "wrapped_muscles": wraps,
            "wrap_objects": len(description.wrap_objects), **times}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000)
    parser.add_argument("--wrapped-model", default="rajagopal_leg",
                        help="a model with wrap objects (built-in name or folder)")
    args = parser.parse_args()
    print("MusclePaths: all outputs after a state change (best of 3 loops)")
    print(f"{'model':<11} {'muscles':>7} {'points':>6} {'float [us]':>11} {'x kinematics':>12} "
          f"{'AutoDiffXd [us]':>16} {'kinematics [us]':>16}")
    rows = [measure(name, args.repeat) for name in ("standing2d", "leg3d")]
    for r in rows:
        print(f"{r['name']:<11} {r['muscles']:>7} {r['points']:>6} {r['float_s'] * 1e6:>11.1f} "
              f"{r['float_s'] / r['baseline_s']:>12.1f} {r['autodiff_s'] * 1e6:>16.1f} "
              f"{r['baseline_s'] * 1e6:>16.1f}")
    f9 = rows[0]["float_s"] * 1e6
    print(f"\ntarget: 9 muscles <= {TARGET_FLOAT_9_US:.0f} us float: {f9:.1f} us "
          f"({'met' if f9 <= TARGET_FLOAT_9_US else 'NOT met'})")
    w = measure_wrapping(args.wrapped_model, max(args.repeat // 10, 50))
    print(f"\nwrapped paths: {w['name']} ({w['muscles']} muscles, {w['wrapped_muscles']} with "
          f"path wraps over {w['wrap_objects']} wrap objects), float, all outputs, "
          f"{len(WRAP_POSES)} gait poses in turn (best of 3 loops)")
    print(f"  with wraps {w['wrapped'] * 1e6:.0f} us, wraps removed {w['unwrapped'] * 1e6:.0f} "
          f"us: wrapped / unwrapped = {w['wrapped'] / w['unwrapped']:.2f}")


if __name__ == "__main__":
    main()
