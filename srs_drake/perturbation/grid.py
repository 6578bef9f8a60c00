"""The perturbation grid: {no SRS, SRS} x {tendon stiffness x1, x2} x {forward, backward}."""

from __future__ import annotations

import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from srs_drake import provenance
from srs_drake.perturbation.options import JOINTS, REPORT_TIMES, PerturbationOptions
from srs_drake.perturbation.result import summarize
from srs_drake.perturbation.runner import simulate_perturbation

CELLS = [dict(srs=srs, tendon_stiffness_scale=k, direction=d)
         for d, srs, k in itertools.product(("forward", "backward"), (False, True), (1.0, 2.0))]


def run_grid(duration: float = 0.1, progress=None, cells=None, **common) -> list:
    """The simulations of ``cells`` (default ``CELLS``), in order."""
    results = []
    for cell in CELLS if cells is None else cells:
        options = PerturbationOptions(duration=duration, **cell, **common)
        if progress:
            progress(f"perturbation: {options.label()}")
        results.append(simulate_perturbation(options))
    return results


def grid_rows(results) -> list[dict]:
    rows = []
    for r in results:
        s = summarize(r)
        rows.append({
            "direction": r.options.direction,
            "srs": r.options.srs,
            "tendon_stiffness_scale": r.options.tendon_stiffness_scale,
            **{f"{j}_change_deg_{t}": s["angle_change_deg"][j][t]
               for j in JOINTS for t in s["angle_change_deg"][j]},
            **{f"{j}_torque_change_Nm_{t}": s["torque_change_Nm"][j][t]
               for j in JOINTS for t in s["torque_change_Nm"][j]},
            "cop_min_m": s["cop_anterior_m"]["min"],
            "cop_max_m": s["cop_anterior_m"]["max"],
            **{f"srs_share_of_force_{t}": v for t, v in s["srs_share_of_force"].items()},
            **{f"srs_share_of_force_change_{t}": v
               for t, v in s["srs_share_of_force_change"].items()},
            **{f"contractile_share_of_force_{t}": v
               for t, v in s["contractile_share_of_force"].items()},
            **{f"contractile_share_of_force_change_{t}": v
               for t, v in s["contractile_share_of_force_change"].items()},
            "ankle_stiffness_mgh": s["ankle_stiffness_mgh"],
            "ankle_stiffness_Nm_per_rad": s["ankle_stiffness_Nm_per_rad"],
            "baseline_activations": s["baseline_activations"],
            "min_tendon_force_N": min(s["min_tendon_force_N"].values()),
            "curve_set": s["curve_set"],
            "integration_seconds": s["integration_seconds"],
            "integrator_steps": s["integrator_steps"],
        })
    return rows


def grid_figure(results) -> Figure:
    directions = [d for d in ("forward", "backward")
                  if any(r.options.direction == d for r in results)]
    fig = Figure(figsize=(11, 3.25 * len(directions)), layout="constrained")
    axes = fig.subplots(len(directions), 3, sharex=True, squeeze=False)
    styles = {(False, 1.0): ("tab:gray", "--"), (False, 2.0): ("tab:gray", ":"),
              (True, 1.0): ("tab:red", "-"), (True, 2.0): ("tab:orange", "-.")}
    for r in results:
        row = directions.index(r.options.direction)
        color, ls = styles[(r.options.srs, r.options.tendon_stiffness_scale)]
        label = f"{'SRS' if r.options.srs else 'no SRS'}, kT x{r.options.tendon_stiffness_scale:g}"
        for col, short in enumerate(JOINTS):
            axes[row, col].plot(r.time * 1e3, np.degrees(r.angles[short] - r.angles[short][0]),
                                color=color, ls=ls, label=label)
    for row, direction in enumerate(directions):
        for col, short in enumerate(JOINTS):
            ax = axes[row, col]
            ax.set_title(f"{short}, {direction} platform translation", fontsize=9)
            ax.grid(True, lw=0.3)
            ax.axvline(50, color="0.6", lw=0.6, ls=":")
        axes[row, 0].set_ylabel("joint angle change [deg]")
    for ax in axes[-1]:
        ax.set_xlabel("time since onset [ms]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Joint-angle changes after platform onset (standing2d, curves "
                 f"{results[0].curve_set}, baseline activations "
                 "held)")
    return fig


def table_markdown(rows) -> str:
    times = [f"{t:g}" for t in REPORT_TIMES]  # the rows' keys (simulate.summarize)
    ms = "/".join(f"{t * 1e3:g}" for t in REPORT_TIMES)
    last = times[-1]
    head = (f"| direction | SRS | kT | ankle {ms} ms [deg] | knee {ms} ms [deg] | "
            f"hip {ms} ms [deg] | COP [cm] | SRS share of force ({REPORT_TIMES[-1] * 1e3:g} "
            f"ms) | SRS share of force change ({REPORT_TIMES[-1] * 1e3:g} ms) | ankle "
            "stiffness [mgh] |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        lines.append(
            f"| {r['direction']} | {'yes' if r['srs'] else 'no'} | x{r['tendon_stiffness_scale']:g}"
            + "".join(" | " + " / ".join(f"{r[f'{j}_change_deg_{t}']:+.3f}" for t in times)
                      for j in JOINTS)
            + f" | {r['cop_min_m'] * 100:.2f}..{r['cop_max_m'] * 100:.2f}"
            f" | {r[f'srs_share_of_force_{last}']:.1%}"
            f" | {r[f'srs_share_of_force_change_{last}']:.1%}"
            f" | {r['ankle_stiffness_mgh']:.3f} |")
    return "\n".join(lines)


def write_grid(out_dir: Path, duration: float = 0.1, progress=None,
               cells=None) -> tuple[list[dict], dict]:
    out_dir = Path(out_dir)
    results = run_grid(duration, progress=progress, cells=cells)
    rows = grid_rows(results)
    paths = {"png": out_dir / "perturbation_grid.png", "md": out_dir / "perturbation_grid.md",
             "json": out_dir / "perturbation_grid.json"}
    provenance.save_figure(grid_figure(results), paths["png"], dpi=120)
    provenance.write_text(paths["md"], table_markdown(rows) + "\n")
    provenance.write_json(paths["json"], {
        "rows": rows, "options": [dataclasses.asdict(r.options) for r in results],
        "versions": provenance.versions(), "command": provenance.command_line()})
    return rows, paths


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/perturbation_grid"))
    parser.add_argument("--duration", type=float, default=0.1)
    args = parser.parse_args(argv)
    rows, paths = write_grid(args.out, args.duration,
                             progress=lambda m: print(m, file=sys.stderr, flush=True))
    print(table_markdown(rows))
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0
