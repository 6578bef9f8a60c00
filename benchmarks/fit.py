"""Benchmark of the activation problem (SPEC 5).

Solve time and iterations for standing2d (9 muscles, 3 coordinates) and leg3d
(43 muscles, 5 coordinates) on their synthetic backward trials: 50 ms window,
1 ms knots, SRS on, effort weight 0.01 N^2 m^2 s; and the 20-weight trade-off
sweep, as a ratio to one solve measured in the same process (a solve =
building the program and solving it; best of three). The field's reference
(OpenSim Moco's MocoInverse, 9 muscles, 50 ms) takes about 0.9 s here.
Targets: standing2d <= 0.5 s, leg3d <= 2 s, sweep <= 5x one solve.

Time-varying activations on a whole trial (issue 20, ``--walking``): the walking
stance of subject01 (0.7-1.2 s, 43 muscles, 7 coordinates, 10 ms mesh, w = 1 N^2 m^2),
with and without SRS, the solve (reduced-space method plus SNOPT's certification) against
OpenSim Moco's MocoInverse on the same window and mesh, whose solve time the committed
reference records (``srs_drake/data/mocoinverse_walking/summary.json``, written by
``tests/reference/make_mocoinverse_walking_reference.py`` on a machine of the same kind:
the summary names it; both timings are wall time of the solve call alone). Target: at
most 0.5x MocoInverse's. ``--cli``: ``srs-drake fit --trial opensim-backward`` as a
process, wall time (median of 3) and its solve (sweep plus certification). Targets:
1.5 s and 0.25 s.

Run: ``python benchmarks/fit.py [--walking] [--cli]``
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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


def walking() -> None:
    from srs_drake.fit.run import run_fit
    from srs_drake.study_whole_trials import (
        WALK_TV_MESH,
        WALK_TV_START,
        WALK_TV_WEIGHT,
        WALK_TV_WINDOW,
        mocoinverse_reference,
    )

    reference = mocoinverse_reference()
    print(f"\nTime-varying walking fit: subject01-walk {WALK_TV_START:g}-"
          f"{WALK_TV_START + WALK_TV_WINDOW:g} s, mesh {WALK_TV_MESH:g} s, w = "
          f"{WALK_TV_WEIGHT:g} N^2 m^2")
    moco_s = None
    if reference is not None:
        run = reference["summary"].get("runs", {}).get("tol1e-4", {})
        moco_s = run.get("solve_seconds")
        print(f"  MocoInverse (tolerance 1e-4, committed reference): {moco_s} s on "
              f"{reference['summary'].get('machine')}")
    for srs in (True, False):
        outcome = run_fit(FitRequest(trial="subject01-walk", model="subject01_leg3d",
                                     start=WALK_TV_START, window=WALK_TV_WINDOW,
                                     activations="time-varying", mesh_interval=WALK_TV_MESH,
                                     weight=WALK_TV_WEIGHT, srs=srs, check_consistency=False))
        s = outcome.solution
        ratio = f"{s.solve_seconds / moco_s:.2f}x MocoInverse" if moco_s else "no reference"
        print(f"  {'SRS' if srs else 'no SRS'}: solve {s.solve_seconds:.2f} s (reduced "
              f"{s.reduced_seconds:.2f} s, {s.reduced_iterations} iterations, "
              f"{s.reduced_status}; SNOPT {s.snopt.major_iterations} majors, exit "
              f"{s.snopt.exit_code}); {ratio} (target <= 0.5x); mean RMSE "
              f"{float(np.mean(s.rmse)):.3f} N m (target <= 0.2)")


def cli() -> None:
    walls, solves = [], []
    with tempfile.TemporaryDirectory() as folder:
        for k in range(3):
            out = Path(folder) / f"fit{k}"
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "srs_drake.cli", "fit", "--trial",
                            "opensim-backward", "--out", str(out)], check=True,
                           capture_output=True)
            walls.append(time.perf_counter() - start)
            summary = json.loads((out / "summary.json").read_text())
            solves.append(summary["tradeoff"]["sweep_seconds"]
                          + summary["tradeoff"]["pick_certification_seconds"])
    print(f"\nsrs-drake fit --trial opensim-backward (50 ms, trade-off sweep, consistency "
          f"check, figures) as a process: {statistics.median(walls):.2f} s wall (median of 3; "
          f"target <= 1.5 s); solve (20-weight sweep + certification) "
          f"{statistics.median(solves):.3f} s (target <= 0.25 s)")


if __name__ == "__main__":
    main()
    if "--walking" in sys.argv:
        walking()
    if "--cli" in sys.argv:
        cli()
