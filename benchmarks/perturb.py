"""Benchmark of the perturbed-standing simulation.

Wall time to simulate 100 ms of the grid's SRS cell (standing2d, SRS on,
tendon stiffness x1, backward translation) with the default integrator, best
of three, and as ratios to two baselines run in the same process: the same
cell without SRS, and one evaluation of the Diagram's time derivatives
(reported as derivative evaluations per simulation). A profile of one run
shows which systems dominate. The field's reference (OpenSim 4.6, a
comparable 3-DOF, 9-muscle compliant-tendon leg) takes about 0.03 s for
100 ms on these machines; the target is within 10x (<= 0.3 s).

Run: ``python benchmarks/perturb.py``
"""

from __future__ import annotations

import cProfile
import pstats

import numpy as np

from srs_drake.perturbation.simulate import PerturbationOptions, simulate_perturbation

TARGET_S = 0.3
OPENSIM_REFERENCE_S = 0.03


def best_of(options: PerturbationOptions, repeat: int = 3):
    runs = [simulate_perturbation(options) for _ in range(repeat)]
    return min(runs, key=lambda r: r.integration_seconds)


def profile(options: PerturbationOptions) -> tuple[list[tuple[str, float]], float]:
    """Exclusive time by where the code lives, during the simulation only."""
    from srs_drake.perturbation import simulate as sim_module

    prof = cProfile.Profile()
    original = sim_module.Simulator.AdvanceTo

    def advance(self, t):
        prof.enable()
        try:
            return original(self, t)
        finally:
            prof.disable()

    sim_module.Simulator.AdvanceTo = advance
    try:
        result = simulate_perturbation(options)
    finally:
        sim_module.Simulator.AdvanceTo = original
    groups = {
        "MusclePaths (srs_drake/musculoskeletal/paths.py)": ("paths.py",),
        "muscle dynamics (srs_drake/muscle/*)": ("system.py", "mechanics.py", "curves.py",
                                                 "srs.py", "_ops.py", "validation.py"),
        "PrescribedPlatformForce (perturbation/diagram.py)": ("diagram.py",),
        "MuscleActuation": ("actuation.py",),
    }
    totals = {k: 0.0 for k in groups}
    drake, numpy_time, other = 0.0, 0.0, 0.0
    for (file, _, func), (_, _, tottime, _, _) in pstats.Stats(prof).stats.items():
        label = next((k for k, files in groups.items() if file.endswith(files)), None)
        if label:
            totals[label] += tottime
        elif file == "~" and ("pydrake" in func or "Calc" in func or "Eval" in func):
            drake += tottime
        elif "numpy" in file or (file == "~" and "numpy" in func):
            numpy_time += tottime
        else:
            other += tottime
    rows = list(totals.items()) + [("Drake calls (plant, integrator, framework)", drake),
                                   ("numpy internals", numpy_time), ("other", other)]
    return rows, result.integration_seconds


def main() -> None:
    srs = PerturbationOptions(direction="backward", srs=True)
    plain = PerturbationOptions(direction="backward", srs=False)
    r_srs = best_of(srs)
    r_plain = best_of(plain)
    print("Perturbed standing, 100 ms simulated (best of 3)")
    print(f"  SRS cell (backward, kT x1): {r_srs.integration_seconds:.3f} s, {r_srs.steps} "
          f"{r_srs.integrator['scheme']} steps at accuracy "
          f"{r_srs.integrator['target_accuracy']:g}")
    print(f"  same without SRS:           {r_plain.integration_seconds:.3f} s, "
          f"{r_plain.steps} steps "
          f"(ratio SRS / no SRS {r_srs.integration_seconds / r_plain.integration_seconds:.2f})")
    print(f"  vs OpenSim reference {OPENSIM_REFERENCE_S} s: "
          f"{r_srs.integration_seconds / OPENSIM_REFERENCE_S:.1f}x")
    print()
    rows, wall = profile(srs)
    print(f"Profile of one SRS simulation ({wall:.3f} s under the profiler), exclusive time:")
    total = sum(v for _, v in rows)
    for label, seconds in sorted(rows, key=lambda r: -r[1]):
        print(f"  {label:<52} {seconds:.3f} s  {seconds / total:5.1%}")
    ok = r_srs.integration_seconds <= TARGET_S
    print(f"\ntarget: SRS cell <= {TARGET_S} s: {r_srs.integration_seconds:.3f} s "
          f"({'met' if ok else 'NOT met'})")
    np.set_printoptions(precision=3)


if __name__ == "__main__":
    main()
