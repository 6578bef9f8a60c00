"""Benchmark of the activation problem (SPEC 5).

Solve time and iterations for standing2d (9 muscles, 3 coordinates) and leg3d
(43 muscles, 5 coordinates) on their synthetic backward trials: 50 ms window,
1 ms knots, SRS on, effort weight 0.01 N^2 m^2 s; and the 20-weight trade-off
sweep, as a ratio to one solve measured in the same process (a solve =
building the program and solving it; best of three). The field's reference
(OpenSim Moco's MocoInverse, 9 muscles, 50 ms) takes about 0.9 s here.
Targets: standing2d <= 0.5 s, leg3d <= 2 s, sweep <= 5x one solve.

Run: ``python benchmarks/fit.py``
"""

from __future__ import annotations

import time

import numpy as np

from srs_drake.fit.problem import SNOPT_SETTINGS, ActivationProblem, FitOptions
from srs_drake.fit.run import FitRequest, load_trial
from srs_drake.fit.tradeoff import sweep
from srs_drake.musculoskeletal.model_files import load_model_description

WEIGHT = 0.01
TARGETS = {"standing2d": 0.5, "leg3d": 2.0}
MOCO_REFERENCE_S = 0.9


def one_solve(trial, params):
    start = time.perf_counter()
    problem = ActivationProblem(trial, params, FitOptions())
    solution = problem.solve(WEIGHT)
    return time.perf_counter() - start, solution


def main() -> None:
    print("Activation problem, synthetic-backward trials, 50 ms, 1 ms knots, SRS on")
    print(f"solver: reduced-space Levenberg-Marquardt, then SNOPT on the DirectCollocation "
          f"program "
          f"({', '.join(f'{k} {v}' for k, v in SNOPT_SETTINGS)})")
    for model in ("standing2d", "leg3d"):
        description = load_model_description(model)
        trial = load_trial(FitRequest(trial="synthetic-backward", model=model), description)
        params = description.muscle_parameters
        runs = [one_solve(trial, params) for _ in range(3)]
        seconds, solution = min(runs, key=lambda r: r[0])
        start = time.perf_counter()
        tradeoff = sweep(ActivationProblem(trial, params, FitOptions()))
        sweep_seconds = time.perf_counter() - start
        iterations = [s.reduced_iterations for s in tradeoff.solutions]
        target = TARGETS[model]
        print(f"\n{model}: {len(description.muscle_names)} muscles, {len(trial.coordinates)} "
              f"coordinates, {ActivationProblem(trial, params, FitOptions()).prog.num_vars()} "
              "decision variables")
        sn = solution.snopt
        print(f"  one solve (w = {WEIGHT}): {seconds:.3f} s; reduced-space iterations "
              f"{solution.reduced_iterations} ({solution.reduced_status}), SNOPT exit code "
              f"{sn.exit_code} ({sn.exit_message}), {sn.major_iterations} major / "
              f"{sn.minor_iterations} minor iterations; mean RMSE "
              f"{np.mean(solution.rmse):.4f} N m")
        print(f"    target <= {target} s: {'met' if seconds <= target else 'NOT met'}; "
              f"{seconds / MOCO_REFERENCE_S:.2f}x MocoInverse's 0.9 s")
        print(f"  20-weight sweep: {sweep_seconds:.3f} s = {sweep_seconds / seconds:.2f}x one "
              f"solve (target <= 5x: {'met' if sweep_seconds <= 5 * seconds else 'NOT met'}); "
              f"reduced-space iterations per weight {iterations}; {len(tradeoff.failed)} not "
              f"converged; pick w = {tradeoff.chosen.weight:.3g}, {tradeoff.chosen.status} "
              f"(sweep {tradeoff.sweep_seconds:.3f} s, pick's certification "
              f"{tradeoff.pick_seconds:.3f} s)")


if __name__ == "__main__":
    main()
