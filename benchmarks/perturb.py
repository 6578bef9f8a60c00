"""Benchmark of the perturbed-standing simulation.

Integration time for 100 ms of the grid's SRS cell (standing2d, SRS on,
tendon stiffness x1, backward translation) with the default integrator (Radau
IIA order 5 at accuracy 1e-3), best of three, and as ratios to baselines run
in the same process: the same cell without SRS, the same cell at accuracy 1e-6
(the convergence reference), and Drake's radau3 at the default accuracy. A
profile of one run shows which systems dominate. The field's reference (OpenSim 4.6, a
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
    from srs_drake.perturbation import runner as sim_module  # where integrate is called

    prof = cProfile.Profile()
    original = sim_module.integrate

    def integrate(*args, **kwargs):
        prof.enable()
        try:
            return original(*args, **kwargs)
        finally:
            prof.disable()

    sim_module.integrate = integrate
    try:
        result = simulate_perturbation(options)
    finally:
        sim_module.integrate = original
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
    r_tight = best_of(PerturbationOptions(direction="backward", srs=True,
                                          integrator_accuracy=1e-6), repeat=2)
    r_drake = best_of(PerturbationOptions(direction="backward", srs=True, integrator="radau3"),
                      repeat=2)
    print("Perturbed standing, 100 ms simulated (integration time, best of 3)")
    print(f"  SRS cell (backward, kT x1): {r_srs.integration_seconds:.3f} s, {r_srs.steps} "
          f"{r_srs.integrator['scheme']} steps at rtol {r_srs.integrator['rtol']:g} "
          f"({r_srs.integrator['derivative_evaluations']} derivative evaluations); whole "
          f"simulate_perturbation call {r_srs.total_seconds:.3f} s")
    print(f"  same at accuracy 1e-6:      {r_tight.integration_seconds:.3f} s, "
          f"{r_tight.steps} steps (ratio to 1e-3 "
          f"{r_tight.integration_seconds / r_srs.integration_seconds:.2f}; target <= 10)")
    print(f"  Drake radau3 at 1e-3:       {r_drake.integration_seconds:.3f} s, "
          f"{r_drake.steps} steps (ratio to radau5 "
          f"{r_drake.integration_seconds / r_srs.integration_seconds:.2f})")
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
