"""``srs-drake study``: every analysis of the package, into one report.

The stretch test (SPEC section 6) at activation 0.1 and at a low activation,
the forward perturbation grid of the standing model (SPEC 4), and the
torque-fit comparison of the activation problem (SPEC 5). Each
analysis writes its own files into the output folder; the report
``report.md`` embeds their figures and key numbers. Progress goes to stderr.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from srs_drake import provenance
from srs_drake.stretch import StretchProtocol, run_stretch_protocol, summarize
from srs_drake.stretch_output import write_stretch_outputs


@dataclass(frozen=True)
class StudyOptions:
    out: Path
    activation: float = 0.1
    low_activation: float = 0.03
    muscle: str = "soleus_r"


def _progress(message: str) -> None:
    print(f"[srs-drake study] {message}", file=sys.stderr, flush=True)


def _stretch_section(opts: StudyOptions) -> tuple[list[str], dict]:
    lines = ["## Stretch test", ""]
    lines += [
        f"One muscle-tendon unit ({opts.muscle}) starts in static equilibrium with its fiber at "
        "the optimal length, then the MTU is stretched at constant speed for 50 ms and held "
        "for 100 ms (SPEC section 6). Solid lines: with SRS; dashed: without (gamma = 0, "
        "same Diagram). Speeds are in optimal fiber lengths per second.",
        "",
    ]
    numbers = {}
    for activation in (opts.activation, opts.low_activation):
        stem = f"stretch_a{activation:g}"
        _progress(f"stretch test, activation {activation:g}")
        start = time.perf_counter()
        result = run_stretch_protocol(StretchProtocol(muscle=opts.muscle, activation=activation))
        wall = time.perf_counter() - start
        write_stretch_outputs(result, opts.out, stem=stem, wall_seconds=wall)
        rows = summarize(result)
        numbers[stem] = rows
        lines += [f"### Activation {activation:g}", "", f"![stretch test, activation "
                  f"{activation:g}]({stem}.png)", ""]
        lines += [
            "| SRS | speed [lM0/s] | pre-stretch force [N] | force ratio, end of ramp | "
            "fiber stretch, end of ramp | crosses δ at [ms] | tendon share of stretch | "
            "SRS force, end of ramp [N] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            crossing = (f"{r['crossing_time_s'] * 1e3:.1f}" if r["crossing_time_s"] is not None
                        else "not reached")
            lines.append(
                f"| {'yes' if r['srs'] else 'no'} | {r['speed_lM0_per_s']:g} | "
                f"{r['pre_stretch_tendon_force_N']:.1f} | {r['force_ratio_end_of_ramp']:.3f} | "
                f"{r['fiber_stretch_end_of_ramp']:.4f} | {crossing} | "
                f"{r['tendon_share_of_stretch']:.2f} | {r['srs_force_end_of_ramp_N']:.1f} |"
            )
        srs_rows = [r for r in rows if r["srs"]]
        crossed = [r["speed_lM0_per_s"] for r in srs_rows if r["crossing_time_s"] is not None]
        delta = srs_rows[0]["critical_stretch"] if srs_rows else float("nan")
        if srs_rows:
            verdict = (
                "no ramp reaches" if not crossed else
                "all ramps reach" if len(crossed) == len(srs_rows) else
                f"only the {', '.join(f'{c:g}' for c in crossed)} lM0/s ramp reaches"
            )
            shares = [r["tendon_share_of_stretch"] for r in srs_rows]
            low, high = f"{min(shares):.0%}", f"{max(shares):.0%}"
            share = low if low == high else f"{low}–{high}"
            lines += ["", f"With SRS, {verdict} the critical stretch δ = {delta:.2e} within the "
                      f"ramp; the tendon takes {share} of the imposed stretch.", ""]
        lines += [f"Files: `{stem}.csv`, `{stem}.json` (protocol, parameters, versions), "
                  f"`{stem}.png`. Wall time {wall:.2f} s.", ""]
    return lines, numbers


def _perturbation_section(opts: StudyOptions) -> tuple[list[str], list[dict]]:
    from srs_drake.musculoskeletal.plant import load_model
    from srs_drake.perturbation.grid import table_markdown, write_grid

    rows, paths = write_grid(opts.out, progress=_progress)
    posture = load_model("standing2d").description.meta["standing_posture"]
    angles = ", ".join(f"{k} {v:+.2f} deg" for k, v in posture["coordinates_deg"].items())
    lines = [
        "## Perturbed standing",
        "",
        "The one-leg standing model (standing2d: foot welded to a platform; ankle, knee and hip "
        "hinges; nine muscles, forces and leg masses doubled) stands in its quiet-standing "
        f"posture ({angles}; center of mass {posture['com_anterior_of_ankle_m'] * 100:.1f} cm "
        "anterior of the ankle) at the least-effort baseline activations that balance gravity, "
        "held constant. At t = 0 the platform starts a 12 cm ramp-and-hold translation (peak "
        "0.30 m/s, 0.45 g, 500 ms); the first 100 ms are simulated (Radau3).",
        "",
        f"![perturbation grid]({paths['png'].name})",
        "",
        table_markdown(rows),
        "",
        "SRS shares are of the muscles' total force along the tendons at 100 ms and of the "
        "total amount of its change since onset. Ankle stiffness is the static torque change "
        "for a 0.1 deg dorsiflexion with activations held, over m g h of the body above the "
        "ankle.",
        "",
        f"Files: `{paths['md'].name}`, `{paths['json'].name}`, `{paths['png'].name}`.",
        "",
    ]
    return lines, rows


def _torque_fit_section(opts: StudyOptions) -> tuple[list[str], list[dict]]:
    from srs_drake.fit.run import FitRequest, run_fit, tradeoff_figure
    from srs_drake.fit.table import table_markdown, write_comparison

    rows, paths = write_comparison(opts.out, progress=_progress)
    _progress("torque fit: example trade-off curve")
    example = run_fit(FitRequest(trial="synthetic-backward"))
    provenance.save_figure(tradeoff_figure(example.tradeoff, example.trial.label),
                           opts.out / "tradeoff_example.png", dpi=120)
    c = example.consistency
    lines = [
        "## Activation problem (torque fit)",
        "",
        "Constant activations that best reproduce the inverse-dynamics torques of the "
        "*synthetic* trials (forward simulations of standing2d above, SRS on, at its baseline "
        "activations; labelled synthetic throughout), by direct collocation at 1 ms knots "
        "with MTU lengths free within 0.5 mm (SPEC 5). Each model variant is fitted at the "
        "trade-off pick (highest curvature of tracking error against effort over 20 weights) "
        "and with no effort term (w = 0).",
        "",
        "![trade-off, synthetic backward trial, 50 ms](tradeoff_example.png)",
        "",
        table_markdown(rows),
        "",
        "The model that made the trials (SRS, tendon stiffness x1) reproduces them; without SRS "
        "the fit cannot follow the rapid torque rise. Consistency of the example fit: a forward "
        "simulation of the muscles at its activations along its MTU lengths differs from the "
        f"collocation by {c['torque_relative_rms']:.1e} (relative RMS) in torque.",
        "",
        f"Files: `{paths['md'].name}`, `{paths['json'].name}`.",
        "",
    ]
    return lines, rows


def run_study(opts: StudyOptions) -> Path:
    """Run every analysis and write ``report.md``; returns its path."""
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    stretch_lines, stretch_numbers = _stretch_section(opts)
    perturb_lines, perturb_rows = _perturbation_section(opts)
    fit_lines, fit_rows = _torque_fit_section(opts)
    v = provenance.versions()
    lines = [
        "# srs-drake study report",
        "",
        f"srs-drake {v['srs-drake']}, drake {v['drake']}, numpy {v['numpy']}, "
        f"Python {v['python']} ({v['platform']}).",
        f"Command: `{provenance.command_line()}`.",
        "",
        *stretch_lines,
        *perturb_lines,
        *fit_lines,
        f"Total wall time: {time.perf_counter() - start:.1f} s.",
        "",
    ]
    report = provenance.write_text(out / "report.md", "\n".join(lines))
    provenance.write_json(out / "study.json", {"stretch": stretch_numbers,
                                               "perturbation": perturb_rows,
                                               "torque_fit": fit_rows, "versions": v,
                                               "command": provenance.command_line()})
    _progress(f"wrote {report}")
    return report
