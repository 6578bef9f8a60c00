"""Benchmark of MuscleTendonUnits and the stretch test.

Prints, for N = 9 (gait10dof18musc) and N = 43 (gait2392) right-leg muscles,
the time of one ``CalcTimeDerivatives`` in float and in AutoDiffXd (with
derivatives w.r.t. the state and all inputs, 4N of them), and the wall time of
the soleus stretch test (150 ms, with SRS), each also as a ratio to a
baseline measured in the same process:

- derivatives: a Python LeafSystem with the same ports and state that sets
  ``xdot = 0`` (the cost of Drake's Python system plumbing alone);
- stretch test: the same Diagram and protocol without SRS.

Run: ``python benchmarks/muscle.py [--repeat 2000]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.systems.framework import LeafSystem

from srs_drake.muscle import MuscleTendonUnits, builtin_muscles, equilibrate
from srs_drake.muscle.equilibrium import mtu_length_for_fiber_length
from srs_drake.stretch import StretchProtocol, StretchTest

TARGET_FLOAT_43_US = 100.0
TARGET_STRETCH_S = 0.5


class NullMuscles(LeafSystem):
    """Same ports and state size as MuscleTendonUnits; derivatives are zero."""

    def __init__(self, n: int):
        super().__init__()
        self._inputs = [self.DeclareVectorInputPort(name, n)
                        for name in ("activation", "mtu_length", "mtu_velocity")]
        self.DeclareContinuousState(n)
        self._zero = np.zeros(n)

    def DoCalcTimeDerivatives(self, context, derivatives):
        for port in self._inputs:
            port.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(self._zero)


def _time_per_call(system, context, repeat: int) -> float:
    out = system.AllocateTimeDerivatives()
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for i in range(repeat):
            context.SetTime(1e-9 * i)  # invalidate caches: a fresh evaluation every call
            system.CalcTimeDerivatives(context, out)
        best = min(best, (time.perf_counter() - start) / repeat)
    return best


def _fix_inputs(system, context, values):
    for name, value in values.items():
        system.GetInputPort(name).FixValue(context, value)


def derivative_times(model: str, repeat: int) -> dict:
    p = builtin_muscles(model=model)
    n = p.size
    lMT = mtu_length_for_fiber_length(p.optimal_fiber_length * 1.02, 0.1, p)
    values = {"activation": np.full(n, 0.1), "mtu_length": lMT, "mtu_velocity": np.zeros(n)}
    system = MuscleTendonUnits(p)
    context = system.CreateDefaultContext()
    _fix_inputs(system, context, values)
    equilibrate(system, context)
    # Stretching, with the fiber past the reference: SRS engaged.
    values["mtu_velocity"] = np.full(n, 0.02)
    _fix_inputs(system, context, values)
    x = context.get_continuous_state_vector().CopyToVector() * 1.01
    system.set_normalized_tendon_force(context, x)
    t_float = _time_per_call(system, context, repeat)

    null = NullMuscles(n)
    null_context = null.CreateDefaultContext()
    _fix_inputs(null, null_context, values)
    t_null = _time_per_call(null, null_context, repeat)

    ad = system.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    eye = np.eye(4 * n)
    ad_context.SetContinuousState(InitializeAutoDiff(x, eye[:n]).ravel())
    for k, name in enumerate(("activation", "mtu_length", "mtu_velocity"), start=1):
        ad.GetInputPort(name).FixValue(
            ad_context, InitializeAutoDiff(values[name], eye[k * n:(k + 1) * n]).ravel())
    t_ad = _time_per_call(ad, ad_context, max(repeat // 10, 20))
    return {"n": n, "float_s": t_float, "autodiff_s": t_ad, "null_s": t_null}


def stretch_times(repeat: int = 3) -> dict:
    protocol = StretchProtocol(speeds=(0.8,))
    test = StretchTest(builtin_muscles(["soleus_r"]), protocol)
    best = {True: float("inf"), False: float("inf")}
    for _ in range(repeat):
        for srs in (True, False):
            start = time.perf_counter()
            run = test.run(srs, 0.8)
            best[srs] = min(best[srs], time.perf_counter() - start)
            steps = run.steps
    return {"srs_s": best[True], "no_srs_s": best[False], "steps": steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000)
    args = parser.parse_args()
    print("MuscleTendonUnits.CalcTimeDerivatives (best of 3 loops)")
    print(f"{'N':>3} {'float [us]':>11} {'x null':>7} {'AutoDiffXd [us]':>16} {'x float':>8} "
          f"{'null system [us]':>17}")
    results = {}
    for model in ("gait10dof18musc", "gait2392"):
        r = derivative_times(model, args.repeat)
        results[r["n"]] = r
        print(f"{r['n']:>3} {r['float_s'] * 1e6:>11.1f} {r['float_s'] / r['null_s']:>7.1f} "
              f"{r['autodiff_s'] * 1e6:>16.1f} {r['autodiff_s'] / r['float_s']:>8.1f} "
              f"{r['null_s'] * 1e6:>17.1f}")
    s = stretch_times()
    print()
    print("Stretch test, soleus_r, 0.8 lM0/s, 150 ms simulated (wall, best of 3)")
    print(f"  with SRS    {s['srs_s']:.3f} s  ({s['steps']} steps)")
    ratio = s["srs_s"] / s["no_srs_s"]
    print(f"  without SRS {s['no_srs_s']:.3f} s  (ratio SRS/no SRS {ratio:.2f})")
    print()
    f43 = results[43]["float_s"] * 1e6
    print(f"target: 43-muscle float derivative <= {TARGET_FLOAT_43_US:.0f} us: {f43:.1f} us "
          f"({'met' if f43 <= TARGET_FLOAT_43_US else 'NOT met'})")
    print(f"target: soleus stretch test with SRS <= {TARGET_STRETCH_S} s: {s['srs_s']:.3f} s "
          f"({'met' if s['srs_s'] <= TARGET_STRETCH_S else 'NOT met'})")


if __name__ == "__main__":
    main()
