"""Files of a perturbation run: ``kinematics.csv``, ``summary.json`` and, when asked for,
``perturb.png`` (matplotlib is imported only then: it costs about a second of a process's
start-up, more than the simulation itself)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from srs_drake import provenance
from srs_drake.perturbation.balance_response import srs_share_over_time
from srs_drake.perturbation.options import JOINTS
from srs_drake.perturbation.result import PerturbationResult, summarize


def kinematics_columns(result: PerturbationResult) -> dict[str, np.ndarray]:
    cols = {
        "time": result.time,
        "platform_position_m": result.platform["position"],
        "platform_velocity_m_per_s": result.platform["velocity"],
        "platform_acceleration_m_per_s2": result.platform["acceleration"],
    }
    for short, coord in JOINTS.items():
        cols[f"{coord}_deg"] = np.degrees(result.angles[short])
    for short, coord in JOINTS.items():
        cols[f"{coord}_torque_Nm"] = result.torques[short]
    cols["cop_anterior_of_ankle_m"] = result.cop_anterior_of_ankle
    if result.feedback:
        fb = result.feedback
        for j, name in enumerate(("displacement_m", "velocity_m_per_s",
                                  "acceleration_m_per_s2")):
            cols[f"com_{name}"] = fb["com"][:, j]
        for j, name in enumerate(("displacement_m", "velocity_m_per_s",
                                  "acceleration_m_per_s2")):
            cols[f"delayed_com_{name}"] = fb["delayed_com"][:, j]
        for i, m in enumerate(result.muscle_names):
            cols[f"{m}_excitation"] = fb["excitation"][:, i]
        for i, m in enumerate(result.muscle_names):
            cols[f"{m}_activation"] = fb["activation"][:, i]
        cols["srs_share_of_force"] = srs_share_over_time(result)
    return cols


def csv_text(columns: dict[str, np.ndarray]) -> str:
    buf = io.StringIO()
    names = list(columns)
    buf.write(",".join(names) + "\n")
    for row in zip(*(columns[n] for n in names)):
        buf.write(",".join(f"{float(v):.10g}" for v in row) + "\n")
    return buf.getvalue()


def perturbation_figure(result: PerturbationResult):
    """The run's figure (a matplotlib ``Figure``): platform, joint angles, torques, COP and,
    with feedback, the excitations and the SRS share of muscle force."""
    from matplotlib.figure import Figure

    rows = 3 if result.feedback else 2
    fig = Figure(figsize=(9.0, 3.75 * rows), layout="constrained")
    ax = fig.subplots(rows, 2, sharex=True)
    t = result.time * 1e3
    ax[0, 0].plot(t, result.platform["position"] * 100, label="position [cm]")
    ax[0, 0].plot(t, result.platform["acceleration"], label="acceleration [m/s²]")
    ax[0, 0].set_ylabel("platform")
    ax[0, 0].legend(fontsize=8)
    for short in JOINTS:
        ax[0, 1].plot(t, np.degrees(result.angles[short] - result.angles[short][0]), label=short)
        ax[1, 0].plot(t, result.torques[short] - result.torques[short][0], label=short)
    ax[0, 1].set_ylabel("joint angle change [deg]")
    ax[0, 1].legend(fontsize=8)
    ax[1, 0].set_ylabel("muscle joint torque change [N m]")
    ax[1, 1].plot(t, result.cop_anterior_of_ankle * 100, label="center of pressure")
    if result.feedback:
        m = result.feedback["measures"]
        ax[1, 1].plot(t, (m["com_anterior_of_ankle_m"]["at_onset"]
                          + result.feedback["com"][:, 0]) * 100, label="center of mass")
        for edge in ("heel", "toe"):
            ax[1, 1].axhline(m["base_of_support_m"][edge] * 100, color="0.3", lw=0.8, ls="--")
        ax[1, 1].legend(fontsize=8)
        ax[1, 1].set_ylabel("anterior of the ankle [cm] (dashed: base of support)")
    else:
        ax[1, 1].set_ylabel("center of pressure, anterior of ankle [cm]")
    if result.feedback:
        fb = result.feedback
        for i, m in enumerate(result.muscle_names):
            if fb["gains"].signs[i] != 0:
                line, = ax[2, 0].plot(t, fb["excitation"][:, i], lw=0.8, label=f"{m} e")
                ax[2, 0].plot(t, fb["activation"][:, i], color=line.get_color(), ls="--",
                              label=f"{m} a")
        ax[2, 0].set_ylabel("excitation (solid), activation (dashed)")
        ax[2, 0].legend(fontsize=7)
        ax[2, 1].plot(t, srs_share_over_time(result) * 100)
        ax[2, 1].set_ylabel("SRS share of muscle force [%]")
    for a in ax[-1]:
        a.set_xlabel("time since onset [ms]")
    for a in ax.flat:
        a.grid(True, lw=0.3)
        a.axvline(50, color="0.6", lw=0.6, ls=":")
    fig.suptitle(f"Perturbed standing: {result.options.label()}; curves {result.curve_set}")
    return fig


def write_perturbation_outputs(result: PerturbationResult, out_dir: Path,
                               figure: bool = True) -> dict[str, Path]:
    """Write the files whole, after the simulation has completed: ``kinematics.csv``,
    ``summary.json`` and, if ``figure``, ``perturb.png``."""
    out_dir = Path(out_dir)
    summary = summarize(result)
    summary["versions"] = provenance.versions()
    summary["command"] = provenance.command_line()
    paths = {"csv": out_dir / "kinematics.csv", "json": out_dir / "summary.json"}
    provenance.write_text(paths["csv"], csv_text(kinematics_columns(result)))
    if figure:
        paths["png"] = out_dir / "perturb.png"
        provenance.save_figure(perturbation_figure(result), paths["png"], dpi=120)
    provenance.write_json(paths["json"], summary)
    return paths


def format_summary(summary: dict) -> str:
    lines = []
    for joint, values in summary["angle_change_deg"].items():
        changes = ", ".join(f"{v:+.3f} deg at {k} s" for k, v in values.items())
        lines.append(f"{joint:<6} angle change: {changes}")
    cop = summary["cop_anterior_m"]
    lines.append(f"COP {cop['min'] * 100:.2f}..{cop['max'] * 100:.2f} cm anterior of the ankle")
    share = ", ".join(f"{v:.1%} at {k} s" for k, v in summary["srs_share_of_force"].items())
    change = ", ".join(f"{v:.1%} at {k} s" for k, v in
                       summary["srs_share_of_force_change"].items())
    lines.append(f"SRS share of muscle force: {share}; of its change: {change}")
    if "feedback" in summary:
        fb = summary["feedback"]
        ex, rec = fb["com_excursion_m"], fb["recovery"]
        lines.append(f"COM excursion (relative to the platform): peak {ex['peak'] * 100:+.2f} cm "
                     f"at {ex['time_of_peak']:.3f} s; within the base of support: "
                     f"{'yes' if fb['com_within_base_of_support'] else 'NO'}; back within "
                     f"{rec['band_m'] * 100:g} cm: "
                     + (f"from {rec['time_s']:.3f} s" if rec["recovered"] else "not by the end"))
    lines.append(f"ankle intrinsic stiffness: {summary['ankle_stiffness_Nm_per_rad']:.1f} N m/rad"
                 f" = {summary['ankle_stiffness_mgh']:.3f} mgh")
    lines.append(f"integrated in {summary['integration_seconds']:.3f} s "
                 f"({summary['integrator_steps']} "
                 f"{summary['integrator']['scheme']} steps)")
    return "\n".join(lines)


def degrees(x: float) -> float:
    return math.degrees(x)
