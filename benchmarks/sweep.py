"""Benchmark of parameter sweeps: the cost of a cell in a warm worker, and throughput.

1. Per-cell overhead. One ``PerturbationRunner`` (one Diagram) runs cells of the
   sweep of issue 11 (SRS gamma 0 to 560, both directions, 100 ms, backward and
   forward) one after another in this process: the wall time of each warm cell
   (``run``: parameters set in the Context, baseline, equilibrium, integration,
   post-processing, stiffness) against its integration seconds (solve_ivp only),
   at the sweep's sampling (5 ms) and at ``perturb``'s (1 ms). Baseline in the same
   process: ``simulate_perturbation`` per cell (a new Diagram each time).
   Target: warm wall <= 1.3 x integration.
2. Throughput. ``run_sweep`` of the same cells on a local Dask cluster of 1 and of 2
   workers: cells per second once the cluster is up, and end to end (with the
   cluster's start). Target: 2 workers >= 1.6 x one worker on a 2-core machine.

Run: ``python benchmarks/sweep.py`` (about two minutes).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from srs_drake.perturbation.runner import PerturbationRunner
from srs_drake.perturbation.simulate import PerturbationOptions, simulate_perturbation
from srs_drake.sweep.cells import SAMPLE_PERIOD
from srs_drake.sweep.design import grid
from srs_drake.sweep.run import run_sweep

GAMMAS = (0.0, 140.0, 280.8, 560.0)
CELLS = grid({"srs_gamma": list(GAMMAS), "direction": ["backward", "forward"]})
OVERHEAD_TARGET = 1.3
SCALING_TARGET = 1.6


def warm_ratios(sample_period: float) -> tuple[float, float, float]:
    """Median warm wall / integration, and the medians of both (s)."""
    runner = PerturbationRunner()
    runner.run(PerturbationOptions(sample_period=sample_period))  # warm: Diagram, baselines
    walls, integrations = [], []
    for cell in CELLS:
        start = time.perf_counter()
        result = runner.run(PerturbationOptions(sample_period=sample_period, **cell))
        walls.append(time.perf_counter() - start)
        integrations.append(result.integration_seconds)
    ratios = [w / i for w, i in zip(walls, integrations)]
    return statistics.median(ratios), statistics.median(walls), statistics.median(integrations)


def fresh_ratio() -> tuple[float, float]:
    walls, integrations = [], []
    for cell in CELLS[:4]:
        start = time.perf_counter()
        result = simulate_perturbation(PerturbationOptions(**cell))
        walls.append(time.perf_counter() - start)
        integrations.append(result.integration_seconds)
    return (statistics.median([w / i for w, i in zip(walls, integrations)]),
            statistics.median(walls))


def throughput(workers: int, repeat_cells: int = 2) -> dict:
    cells = [{**c, "tendon_stiffness_scale": k} for c in CELLS
             for k in (1.0, 1.5, 2.0)[:repeat_cells + 1]]
    with tempfile.TemporaryDirectory() as folder:
        run_sweep(cells, ["srs_gamma", "direction", "tendon_stiffness_scale"],
                  Path(folder) / "sweep", base={"sample_period": SAMPLE_PERIOD},
                  workers=workers,
                  progress=False)
        import json

        summary = json.loads((Path(folder) / "sweep" / "summary.json").read_text())
    return summary


def main() -> None:
    ratio2, wall2, integ2 = warm_ratios(SAMPLE_PERIOD)
    ratio1, wall1, integ1 = warm_ratios(1e-3)
    fresh, fresh_wall = fresh_ratio()
    print("per-cell cost (standing2d, 100 ms, median of 8 cells: gamma 0-560, both "
          "directions)")
    print(f"  warm runner, {SAMPLE_PERIOD * 1e3:g} ms sampling (sweep default): wall "
          f"{wall2:.3f} s, integration {integ2:.3f} s, wall/integration {ratio2:.2f} "
          f"(target <= {OVERHEAD_TARGET})"
          f" {'OK' if ratio2 <= OVERHEAD_TARGET else 'MISSED'}")
    print(f"  warm runner, 1 ms sampling (perturb's): wall {wall1:.3f} s, integration "
          f"{integ1:.3f} s, wall/integration {ratio1:.2f}")
    print(f"  baseline, simulate_perturbation per cell (new Diagram): wall {fresh_wall:.3f} s,"
          f" wall/integration {fresh:.2f}")
    one = throughput(1)
    two = throughput(2)
    for s in (one, two):
        print(f"  {s['workers']} worker(s): {s['ran_this_time']} cells, "
              f"{s['cells_per_second_once_started']:.2f} cells/s once started, "
              f"{s['cells_per_second']:.2f} cells/s end to end (cluster start "
              f"{s['cluster_start_seconds']:.1f} s)")
    scaling = two["cells_per_second_once_started"] / one["cells_per_second_once_started"]
    print(f"  2 workers / 1 worker throughput: {scaling:.2f} (target >= {SCALING_TARGET}) "
          f"{'OK' if scaling >= SCALING_TARGET else 'MISSED'}")


if __name__ == "__main__":
    main()
