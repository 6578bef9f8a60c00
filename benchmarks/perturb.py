"""Benchmark of the perturbed-standing simulation (issue 21).

In one process, for 100 ms of the SRS cell (standing2d, SRS on, kT x1, backward):

1. integration time (the integrator's calls only), best of three, of the default (radau5,
   scipy's Radau IIA, at accuracy 1e-3, with the Diagram's structured Jacobian) and, as
   ratios to it: the same with scipy's own finite-difference Jacobian, the same
   cell without SRS, radau5 at 1e-6 (the convergence reference), and Drake's radau3 in its
   Simulator at targets 1e-3 and 1e-4 (at 1e-6 its steps collapse: README): the
   README's table of accuracy settings against error (the largest relative difference of
   the three joints' angle changes at 100 ms from radau5 at 1e-6) and time;
2. when ``opensim`` is importable (OpenSim 4.6; e.g. a venv with opensim and this
   package), OpenSim's time on the same experiment without SRS, from
   ``tests/reference/make_opensim_standing_reference.py``'s ``timed_integration`` (its
   default RungeKuttaMerson at 1e-4, the loosest accuracy at which it completes, and its
   stiff CPodes at 1e-3), with the ratio of the package's no-SRS time to each;
3. a profile of one run: where the integration's time goes.

Run: ``python benchmarks/perturb.py``
"""

from __future__ import annotations

import cProfile
import importlib.util
import json
import pstats
import subprocess
import sys
from pathlib import Path

from srs_drake.perturbation.simulate import PerturbationOptions, simulate_perturbation

REPO = Path(__file__).resolve().parents[1]
JOINT_NAMES = ("ankle", "knee", "hip")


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


def plain_jacobian(options: PerturbationOptions):
    """The run of ``options`` with scipy's own forward differences over every state (no
    structured Jacobian), best of three."""
    from srs_drake.perturbation import runner as runner_module

    original = runner_module.integrate

    def integrate(*args, **kwargs):
        kwargs["jacobian"] = None
        return original(*args, **kwargs)

    runner_module.integrate = integrate
    try:
        return best_of(options)
    finally:
        runner_module.integrate = original


def error_against(result, reference) -> float:
    """The largest relative difference of the joints' angle changes at 100 ms."""
    return max(abs(result.angle_change_deg(j, 0.1) - reference.angle_change_deg(j, 0.1))
               / abs(reference.angle_change_deg(j, 0.1)) for j in JOINT_NAMES)


def opensim_times() -> list[dict] | None:
    """OpenSim's integration times of the same experiment (module doc), or None without
    the ``opensim`` package: the reference script's ``--time`` mode, each in its own
    process (OpenSim and pydrake are not imported into one)."""
    if importlib.util.find_spec("opensim") is None:
        return None
    script = REPO / "tests" / "reference" / "make_opensim_standing_reference.py"
    out = []
    for integrator, accuracy in (("RungeKuttaMerson", 1e-4), ("CPodes", 1e-3)):
        done = subprocess.run([sys.executable, str(script), "--time", "--integrator",
                               integrator, "--accuracy", f"{accuracy:g}"],
                              capture_output=True, text=True, timeout=600, check=True)
        out.append(json.loads(done.stdout))
    return out


def main() -> None:
    srs = PerturbationOptions(direction="backward", srs=True)
    r_srs = best_of(srs)
    r_plain_jac = plain_jacobian(srs)
    r_nosrs = best_of(PerturbationOptions(direction="backward", srs=False))
    r_tight = best_of(PerturbationOptions(direction="backward", srs=True,
                                          integrator_accuracy=1e-6), repeat=2)
    drake = {acc: best_of(PerturbationOptions(direction="backward", srs=True,
                                              integrator="radau3", integrator_accuracy=acc),
                          repeat=2) for acc in (1e-3, 1e-4)}
    base = r_srs.integration_seconds
    print("Perturbed standing, 100 ms simulated, SRS, backward (integration time, best of 3)")
    print(f"  radau5 at 1e-3 (default):        {base:.3f} s, {r_srs.steps} steps, "
          f"{r_srs.integrator['derivative_evaluations']} derivative evaluations "
          f"({r_srs.integrator['jacobian_derivative_evaluations']} for "
          f"{r_srs.integrator['jacobian_evaluations']} Jacobians); whole "
          f"simulate_perturbation call {r_srs.total_seconds:.3f} s")
    print(f"  same, scipy's own Jacobian:      {r_plain_jac.integration_seconds:.3f} s "
          f"({r_plain_jac.integrator['derivative_evaluations']} evaluations, "
          f"{r_plain_jac.integrator['jacobian_derivative_evaluations']} for "
          f"{r_plain_jac.integrator['jacobian_evaluations']} Jacobians; "
          f"ratio {r_plain_jac.integration_seconds / base:.2f})")
    print(f"  same without SRS:                {r_nosrs.integration_seconds:.3f} s "
          f"({r_nosrs.steps} steps; ratio {r_nosrs.integration_seconds / base:.2f})")
    print()
    print("Accuracy settings (error: largest relative difference of the three angle changes "
          "at 100 ms from radau5 at 1e-6)")
    print("  | integrator | accuracy | error | integration [s] | ratio to default | steps |")
    print("  |---|---|---|---|---|---|")
    rows = [("radau5", 1e-3, r_srs), ("radau5", 1e-6, r_tight)] + [
        ("radau3", acc, r) for acc, r in drake.items()]
    for name, acc, r in rows:
        err = error_against(r, r_tight) if r is not r_tight else 0.0
        print(f"  | {name} | {acc:g} | {err:.1e} | {r.integration_seconds:.3f} | "
              f"{r.integration_seconds / base:.2f} | {r.steps} |")
    print()
    opensim = opensim_times()
    if opensim is None:
        print("OpenSim: not installed here (pip install opensim, then run this again for the "
              "ratio to OpenSim 4.6 on the same experiment without SRS)")
    else:
        for o in opensim:
            if o["seconds"] is None:
                print(f"  OpenSim {o['integrator']} at {o['accuracy']:g}: failed at "
                      f"{o.get('failed_at_s')} s ({o.get('error', '')[:80]})")
                continue
            print(f"  OpenSim {o['opensim_version']} {o['integrator']} at {o['accuracy']:g}: "
                  f"{o['seconds']:.4f} s ({o['steps']} steps; ankle change at 0.1 s "
                  f"{o['ankle_angle_change_deg_at_0.1']:.4f} deg); the package without SRS: "
                  f"{r_nosrs.integration_seconds:.4f} s = "
                  f"{r_nosrs.integration_seconds / o['seconds']:.2f}x OpenSim")
    print()
    rows, wall = profile(srs)
    print(f"Profile of one SRS simulation ({wall:.3f} s under the profiler), exclusive time:")
    total = sum(v for _, v in rows)
    for label, seconds in sorted(rows, key=lambda r: -r[1]):
        print(f"  {label:<52} {seconds:.3f} s  {seconds / total:5.1%}")


if __name__ == "__main__":
    main()
