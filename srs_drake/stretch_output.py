"""Files of the stretch test: ``stretch.csv``, ``stretch.json`` and ``stretch.png``."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from srs_drake import provenance
from srs_drake.stretch import CSV_COLUMNS, StretchResult, summarize

CSV_UNITS = {
    "srs": "0/1",
    "speed": "lM0/s",
    "time": "s",
    "mtu_length": "m",
    "tendon_length": "m",
    "fiber_length": "m",
    "fiber_stretch": "(lM - lM_ref)/lM0",
    "tendon_force": "N",
    "force_ratio": "tendon force / pre-stretch tendon force",
    "srs_force": "N",
}


def csv_text(result: StretchResult) -> str:
    table = result.table()
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    cols = [table[c] for c in CSV_COLUMNS]
    for row in zip(*cols):
        buf.write(",".join(_fmt(c, v) for c, v in zip(CSV_COLUMNS, row)) + "\n")
    return buf.getvalue()


def _fmt(column: str, value) -> str:
    if column == "srs":
        return str(int(value))
    return f"{float(value):.10g}"


def stretch_figure(result: StretchResult) -> Figure:
    """Imposed MTU stretch, tendon stretch, fiber stretch and force ratio against time."""
    fig = Figure(figsize=(8.5, 7.0), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    delta = float(result.parameters.srs_delta[0])
    colors = {}
    palette = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for run in result.runs:
        color = colors.setdefault(run.speed, palette[len(colors) % len(palette)])
        style = "-" if run.srs else "--"
        label = f"{run.speed:g} lM0/s, {'SRS' if run.srs else 'no SRS'}"
        t_ms = run.time * 1e3
        s = run.series
        axes[0, 0].plot(t_ms, (run.mtu_length - run.mtu_length[0]) * 1e3, style, color=color,
                        label=label)
        axes[0, 1].plot(t_ms, (s["tendon_length"] - s["tendon_length"][0]) * 1e3, style,
                        color=color, label=label)
        axes[1, 0].plot(t_ms, s["srs_fiber_stretch"], style, color=color, label=label)
        axes[1, 1].plot(t_ms, run.force_ratio, style, color=color, label=label)
    axes[1, 0].axhline(delta, color="0.4", lw=0.8, ls=":")
    axes[1, 0].annotate("critical stretch δ", (0, delta), textcoords="offset points",
                        xytext=(2, 3), fontsize=8, color="0.3")
    axes[0, 0].set_ylabel("imposed MTU stretch [mm]")
    axes[0, 1].set_ylabel("tendon stretch [mm]")
    axes[1, 0].set_ylabel("fiber stretch (lM − lM_ref)/lM0 [–]")
    axes[1, 1].set_ylabel("tendon force / pre-stretch force [–]")
    for ax in axes[1]:
        ax.set_xlabel("time since ramp onset [ms]")
    for ax in axes.flat:
        ax.grid(True, lw=0.3)
    axes[0, 0].legend(fontsize=8)
    pr = result.protocol
    fig.suptitle(
        f"Stretch test: {pr.muscle}, activation {pr.activation:g}, "
        f"ramp {pr.ramp_duration * 1e3:g} ms then hold {pr.hold * 1e3:g} ms; curves "
        f"{result.parameters.curve_set}"
    )
    return fig


def write_stretch_outputs(result: StretchResult, out_dir: Path, *, stem: str = "stretch",
                          wall_seconds: float | None = None) -> dict[str, Path]:
    """Write CSV, metadata JSON (protocol, parameters, versions, key numbers) and figure.

    Each file is written whole through a temporary file, after the simulation
    has completed.
    """
    out_dir = Path(out_dir)
    paths = {
        "csv": out_dir / f"{stem}.csv",
        "json": out_dir / f"{stem}.json",
        "png": out_dir / f"{stem}.png",
    }
    fig = stretch_figure(result)
    meta = {
        "protocol": dataclasses.asdict(result.protocol),
        "muscle_parameters": result.parameters.as_dict(),
        "curve_set": result.parameters.curve_set,
        "columns": CSV_UNITS,
        "summary": summarize(result),
        "integrator": {"scheme": "runge_kutta3", "target_accuracy":
                       result.protocol.integrator_accuracy,
                       "max_step_s": result.protocol.max_step},
        "wall_seconds": wall_seconds,
        "versions": provenance.versions(),
        "command": provenance.command_line(),
    }
    provenance.write_text(paths["csv"], csv_text(result))
    provenance.save_figure(fig, paths["png"], dpi=130)
    provenance.write_json(paths["json"], meta)
    return paths


def read_stretch_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a ``stretch.csv`` back into columns (for tests and analysis)."""
    path = Path(path)
    header = path.read_text().splitlines()[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}
