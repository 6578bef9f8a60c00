"""Figures of a sweep: a heat map over two parameters, or a family of lines.

``sweep_figure(rows, x, metric, y=None, relative_to=None)``: with ``y`` and a grid of
values in both, a heat map of the metric over ``x`` (columns) and ``y`` (rows); with
``y`` taking more than 8 values off a grid (a Latin-hypercube design), the cells as
points over ``x`` and ``y`` coloured by the metric; otherwise the metric against ``x``,
one line per value of ``y``. Cells that differ
in any other parameter are kept apart (one panel per combination). ``relative_to``
(``"srs_gamma=0"``) divides each cell's metric by that of the cell with the same
other parameters and that value (the SRS effect relative to no SRS). Only cells
with status ``ok`` are drawn.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from srs_drake.errors import SrsDrakeError
from srs_drake.sweep.design import PARAMETERS

MEASURE_UNITS = {"angle_change_deg": "deg", "torque_change_Nm": "N m", "cop_anterior_m": "m",
                 "cop_range_m": "m", "min_tendon_force_N": "N",
                 "max_abs_angle_change_deg": "deg", "ankle_stiffness_Nm_per_rad": "N m/rad",
                 "ankle_stiffness_mgh": "1 (mgh)", "srs_share": "1", "contractile_share": "1",
                 "seconds": "s", "integration_seconds": "s"}


MAX_PANEL_VALUES = 6


def label(name: str) -> str:
    """``name [unit]`` for a parameter or measure."""
    if name in PARAMETERS:
        unit = PARAMETERS[name].unit
    else:
        unit = next((u for k, u in MEASURE_UNITS.items() if name.startswith(k)), "")
    return f"{name} [{unit}]" if unit else name


def _value(v):
    return v if isinstance(v, str) else float(v)


def _sorted(values) -> list:
    values = set(values)
    return sorted(values, key=str) if any(isinstance(v, str) for v in values) else \
        sorted(values)


def relative(rows: list[dict], metric: str, relative_to: str, parameters: list[str]
             ) -> list[dict]:
    """Rows with ``metric`` divided by the reference cell's (module doc); the reference
    cells themselves are dropped."""
    name, _, text = relative_to.partition("=")
    if name not in parameters:
        raise SrsDrakeError(f"--relative-to {relative_to}: {name!r} is not a parameter of "
                            f"this sweep ({', '.join(parameters)})")
    ref_value = text if PARAMETERS[name].kind == "choice" else float(text)
    others = [p for p in parameters if p != name]
    reference = {tuple(_value(r[p]) for p in others): r[metric] for r in rows
                 if _value(r[name]) == ref_value}
    if not reference:
        raise SrsDrakeError(f"--relative-to {relative_to}: no finished cell has {name} = "
                            f"{text}")
    out = []
    for r in rows:
        if _value(r[name]) == ref_value:
            continue
        key = tuple(_value(r[p]) for p in others)
        base = reference.get(key)
        if base is None or base == 0 or not math.isfinite(base):
            continue
        out.append({**r, metric: r[metric] / base})
    return out


def sweep_figure(rows: list[dict], parameters: list[str], x: str, metric: str,
                 y: str | None = None, relative_to: str | None = None) -> Figure:
    """The figure (module doc)."""
    for name in (x, y):
        if name is not None and name not in parameters:
            raise SrsDrakeError(f"{name!r} is not a parameter of this sweep "
                                f"({', '.join(parameters)})")
    ok = [r for r in rows if r.get("status") == "ok"]
    if not ok:
        raise SrsDrakeError("no finished cell to plot")
    if metric not in ok[0]:
        known = sorted(k for k in ok[0] if k not in parameters
                       and k not in ("cell", "status", "error"))
        raise SrsDrakeError(f"unknown metric {metric!r}; measures: {', '.join(known)}")
    if relative_to:
        ok = relative(ok, metric, relative_to, parameters)
        if not ok:
            raise SrsDrakeError(f"--relative-to {relative_to}: no cell to compare")
    reference = (relative_to or "").partition("=")[0]
    # One panel per combination of the other parameters, when they take few values (a
    # grid); the continuous ones of a random design are not split into panels.
    fixed = [p for p in parameters if p not in (x, y, reference)
             and len({_value(r[p]) for r in ok}) <= MAX_PANEL_VALUES]
    panels: dict[tuple, list[dict]] = {}
    for r in ok:
        panels.setdefault(tuple(_value(r[p]) for p in fixed), []).append(r)
    fig = Figure(figsize=(5.5 * min(len(panels), 3), 4.2 * math.ceil(len(panels) / 3)))
    title = f"{metric} / at {relative_to} [1]" if relative_to else label(metric)
    for k, (key, group) in enumerate(sorted(panels.items(), key=lambda item: str(item[0]))):
        ax = fig.add_subplot(math.ceil(len(panels) / 3), min(len(panels), 3), k + 1)
        xs = _sorted(_value(r[x]) for r in group)
        ys = _sorted(_value(r[y]) for r in group) if y else [None]
        table = {(_value(r[x]), _value(r[y]) if y else None): r[metric] for r in group}
        heat = y is not None and len(table) == len(xs) * len(ys) and len(ys) > 1 and \
            not isinstance(xs[0], str) and len(group) == len(table)
        if heat:
            values = np.array([[table[(xv, yv)] for xv in xs] for yv in ys])
            image = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis")
            for (i, j), v in np.ndenumerate(values):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                        color="white" if v < np.nanmean(values) else "black")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
            ax.set_yticks(range(len(ys)), [f"{v:g}" if not isinstance(v, str) else v
                                           for v in ys])
            ax.set_ylabel(label(y))
            fig.colorbar(image, ax=ax, label=title)
        elif y is not None and len(ys) > 8 and not isinstance(ys[0], str) and \
                not isinstance(xs[0], str):
            # A space-filling design: no grid to draw lines along; each cell a point.
            points = ax.scatter([r[x] for r in group], [r[y] for r in group],
                                c=[r[metric] for r in group], cmap="viridis", s=24)
            ax.set_ylabel(label(y))
            fig.colorbar(points, ax=ax, label=title)
        else:
            for yv in ys:
                pts = sorted(((r[x], r[metric]) for r in group
                              if y is None or _value(r[y]) == yv), key=lambda p: p[0])
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-",
                        label=f"{y} = {yv}" if y else None)
            ax.set_ylabel(title)
            if y:
                ax.legend(fontsize=8)
        ax.set_xlabel(label(x))
        ax.set_title(", ".join(f"{p} = {v}" for p, v in zip(fixed, key)) or "all cells",
                     fontsize=9)
    fig.suptitle(f"{title} over {x}" + (f" and {y}" if y else ""), fontsize=10)
    fig.tight_layout()
    return fig
