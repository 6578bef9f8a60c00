"""``srs-drake study``: every analysis of the package, into one report.

The stretch test (SPEC section 6) at activation 0.1 and at a low activation,
the forward perturbation grid of the standing model (SPEC 4), the torque-fit
comparison of the activation problem (SPEC 5) on synthetic and OpenSim-made
trials, the chain of the paper's figure 5 (fitted activations -> forward
simulation -> joint-angle RMSE against the trial's kinematics), a sensitivity
sweep of the SRS effect over gamma and the baseline activation level (on a
local Dask cluster), the whole balance response under delayed feedback with what
SRS buys, a fit of real walking data, and, last, the paper's claims one by one
beside this run's numbers (``paper_claims``). Each analysis writes its own files
into the output folder; the report ``report.md`` embeds their figures and key
numbers. Every number in it comes from the run or from the code's constants, or is
a literature value marked with its source; every sentence that draws a conclusion is
computed from those numbers. ``StudyOptions.quick`` runs the reduced plan of
``study_plan`` (the same sections on fewer cells). Progress goes to stderr.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from srs_drake import provenance
from srs_drake.errors import SrsDrakeError, shown
from srs_drake.muscle.curves import CURVE_SETS, DEFAULT_CURVE_SET
from srs_drake.muscle.table import builtin_muscles
from srs_drake.stretch import StretchProtocol, run_stretch_protocol, summarize
from srs_drake.stretch_output import write_stretch_outputs
from srs_drake.study_plan import FULL, QUICK, StudyPlan
from srs_drake.study_whole_trials import identified_gamma_section, whole_trials_section


@dataclass(frozen=True)
class StudyOptions:
    out: Path
    activation: float = 0.1
    low_activation: float = 0.03
    muscle: str = "soleus_r"
    quick: bool = False  # the reduced plan (study_plan.QUICK)

    @property
    def plan(self) -> StudyPlan:
        return QUICK if self.quick else FULL

    def __post_init__(self) -> None:
        # Checked before the first section runs, so a bad option never leaves half a study.
        for name in ("activation", "low_activation"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise SrsDrakeError(f"--{name.replace('_', '-')} {shown(value)}: an activation "
                                    "must be in (0, 1]")
        builtin_muscles([self.muscle])


def study_steps(plan: StudyPlan = FULL) -> int:
    """The number of progress steps of a study: stretch tests, perturbation cells, fits,
    the example trade-off, figure-5 chain simulations, the sensitivity sweep, the balance
    runs and bisection rounds, walking fits, whole-trial fits and gain identifications."""
    return (2 + len(plan.perturbation_cells()) + plan.fits() + 1 + plan.chain_runs() + 1
            + len(plan.balance_runs()) + _bisection_rounds(plan) + len(plan.walking_srs)
            + len(plan.whole_walking_srs) * (2 if plan.whole_moco_walk else 1) + 1
            + len(plan.fit_trials))


def _bisection_rounds(plan: StudyPlan) -> int:
    from srs_drake.perturbation.feedback_gains import DEFAULT_SAMPLE_PERIOD
    from srs_drake.sweep.bisection import most_rounds

    return most_rounds(plan.gain_tolerance, plan.delay_tolerance, DEFAULT_SAMPLE_PERIOD)


def _stretch_section(opts: StudyOptions, progress) -> tuple[list[str], dict]:
    protocol = StretchProtocol(muscle=opts.muscle)
    lines = ["## Stretch test", ""]
    lines += [
        f"One muscle-tendon unit ({opts.muscle}) starts in static equilibrium with its fiber at "
        f"the optimal length, then the MTU is stretched at constant speed for "
        f"{protocol.ramp_duration * 1e3:g} ms and held for {protocol.hold * 1e3:g} ms (SPEC "
        "section 6). Solid lines: with SRS; dashed: without (gamma = 0, same Diagram). "
        "Speeds are in optimal fiber lengths per second.",
        "",
    ]
    numbers = {}
    for activation in (opts.activation, opts.low_activation):
        stem = f"stretch_a{activation:g}"
        progress(f"stretch test, activation {activation:g}")
        start = time.perf_counter()
        result = run_stretch_protocol(dataclasses.replace(protocol, activation=activation))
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


def _perturbation_section(opts: StudyOptions, progress) -> tuple[list[str], list[dict]]:
    from srs_drake.musculoskeletal.plant import load_model
    from srs_drake.perturbation.grid import table_markdown, write_grid
    from srs_drake.perturbation.platform import G, RampAndHold
    from srs_drake.perturbation.simulate import STIFFNESS_ROTATION, PerturbationOptions

    rows, paths = write_grid(opts.out, progress=progress, cells=opts.plan.perturbation_cells())
    model = load_model("standing2d")
    posture = model.description.meta["standing_posture"]
    angles = ", ".join(f"{k} {v:+.2f} deg" for k, v in posture["coordinates_deg"].items())
    ramp, options = RampAndHold(), PerturbationOptions()
    law = ("the exact piecewise SRS law" if options.srs_smoothing_width == 0 else
           f"the smooth SRS law of width {options.srs_smoothing_width:g}")
    lines = [
        "## Perturbed standing",
        "",
        "The one-leg standing model (standing2d: foot welded to a platform; ankle, knee and "
        f"hip hinges; {len(model.description.muscle_names)} muscles, forces and leg masses "
        f"doubled) stands in its quiet-standing posture ({angles}; center of mass "
        f"{posture['com_anterior_of_ankle_m'] * 100:.1f} cm anterior of the ankle) at the "
        "least-effort baseline activations that balance gravity, held constant. At t = 0 the "
        f"platform starts a {ramp.excursion * 100:g} cm ramp-and-hold translation (peak "
        f"{ramp.peak_velocity:.2f} m/s, {ramp.peak_acceleration / G:.2f} g, "
        f"{ramp.duration * 1e3:g} ms); the first {options.duration * 1e3:g} ms are simulated "
        f"(Radau IIA of order 5, accuracy {options.integrator_accuracy:g}, {law}).",
        "",
        f"![perturbation grid]({paths['png'].name})",
        "",
        table_markdown(rows),
        "",
        f"SRS shares are of the muscles' total force along the tendons at "
        f"{options.duration * 1e3:g} ms and of the total amount of its change since onset. "
        "Ankle stiffness is the static torque change for a "
        f"{math.degrees(STIFFNESS_ROTATION):g} deg dorsiflexion with activations held, over "
        "m g h of the body above the ankle.",
        "",
        f"No muscle pushes: the smallest tendon force at any sample of the {len(rows)} cells "
        f"is {min(r['min_tendon_force_N'] for r in rows):.2f} N.",
        "",
        f"Files: `{paths['md'].name}`, `{paths['json'].name}`, `{paths['png'].name}`.",
        "",
    ]
    return lines, rows


def _torque_fit_section(opts: StudyOptions, outcomes: dict,
                        progress) -> tuple[list[str], list[dict]]:
    from srs_drake.fit.problem import FitOptions
    from srs_drake.fit.run import FitRequest, run_fit, tradeoff_figure
    from srs_drake.fit.synthetic import SRS_SMOOTHING_WIDTH
    from srs_drake.fit.table import conclusions, table_markdown, write_comparison

    plan = opts.plan
    rows, paths = write_comparison(opts.out, progress=progress, outcomes=outcomes,
                                   trials=plan.fit_trials, windows=plan.fit_windows,
                                   variants=plan.fit_variants)
    progress("torque fit: example trade-off curve")
    example = run_fit(FitRequest(trial="synthetic-backward"))
    provenance.save_figure(tradeoff_figure(example.tradeoff, f"{example.trial.label}; curves "
                                           f"{example.problem.p.curve_set}"),
                           opts.out / "tradeoff_example.png", dpi=120)
    c = example.consistency
    failed = sum(1 for r in rows if r["status"] != "converged")
    fit = FitOptions()
    a_min = float(np.min(example.problem.p.min_activation))
    windows = " and ".join(f"{w * 1e3:g} ms" for w in plan.fit_windows)
    lines = [
        "## Activation problem (torque fit)",
        "",
        "Constant activations that best reproduce a trial's joint torques, by direct "
        f"collocation at {fit.knot_interval * 1e3:g} ms knots with MTU lengths free within "
        f"{fit.mtu_length_tolerance * 1e3:g} mm and activations in [{a_min:g}, "
        f"{fit.max_activation:g}] (SPEC 5), over windows of {windows}. Two kinds of trial, "
        "each for a platform translation of standing2d:",
        "",
        "- *synthetic-\\**: **synthetic (model-generated) torques**: the package's own "
        f"forward simulation (SRS on, smooth law of width {SRS_SMOOTHING_WIDTH:g}, tendon "
        "stiffness x1) at its least-effort activations; its torques are the simulated "
        "muscles' generalized forces, not inverse dynamics. Fitting them with the model that "
        "made them is a consistency check.",
        f"- *opensim-\\**: made by OpenSim {_opensim_trials_version()} (DeGrooteFregly2016 "
        "muscles, no SRS, OpenSim's own curves and knee) at least-effort activations solved "
        "by SNOPT on OpenSim's model in the generating script; torques "
        "are the OpenSim model's muscle generalized forces, written with MTU lengths and "
        "moment arms by OpenSim's tools. Data this package did not make.",
        "",
        "Each model variant is fitted at the trade-off pick (highest curvature of tracking "
        f"error against effort over {len(example.tradeoff.solutions)} weights) and with no "
        "effort term (w = 0).",
        "",
        "![trade-off, synthetic backward trial](tradeoff_example.png)",
        "",
        table_markdown(rows),
        "",
        *conclusions(rows),
        "",
        f"Solver status: {len(rows) - failed} of {len(rows)} fits converged. Consistency of the "
        f"example fit ({example.request.window * 1e3:g} ms): a forward simulation of the "
        "muscles at its activations along its MTU lengths differs from the collocation by "
        f"{c['torque_relative_rms']:.1e} (relative RMS) in torque.",
        "",
        f"Files: `{paths['md'].name}`, `{paths['json'].name}`.",
        "",
    ]
    return lines, rows


def _opensim_trials_version() -> str:
    """The OpenSim version that made the built-in opensim-* trials, as their files record."""
    import json
    from importlib import resources

    meta = json.loads((resources.files("srs_drake") / "data" / "opensim_standing_trials"
                       / "activations.json").read_text())
    return meta["opensim_version"].removeprefix("version ").split("-")[0]


def _chain_section(opts: StudyOptions, outcomes: dict, progress) -> tuple[list[str], list[dict]]:
    from srs_drake.fit.chain import chain_row, table_markdown
    from srs_drake.fit.synthetic import SRS_SMOOTHING_WIDTH
    from srs_drake.study_plan import CHAIN_WINDOW, CHAIN_WINDOWS

    rows, results = [], {}
    for trial_name in opts.plan.fit_trials:
        direction = trial_name.split("-", 1)[1]
        for srs, k in opts.plan.fit_variants:
            outcome = outcomes[(trial_name, CHAIN_WINDOW, srs, k, False)]
            picked = f"fit ({CHAIN_WINDOW * 1e3:g} ms pick)"
            for source, act in ((picked, outcome.solution.activations),
                                ("least effort", None)):
                progress(f"figure-5 chain: {trial_name}, {'SRS' if srs else 'no SRS'}, "
                          f"kT x{k:g}, {source}")
                row, result = chain_row(outcome.trial, direction, srs, k, act, source)
                rows.append(row)
                results[(trial_name, srs, k, source)] = (outcome.trial, result)
    figure = _chain_figure(results)
    provenance.save_figure(figure, opts.out / "fit_chain.png", dpi=110)
    provenance.write_text(opts.out / "fit_chain.md", table_markdown(rows) + "\n")
    provenance.write_json(opts.out / "fit_chain.json", {
        "rows": rows, "versions": provenance.versions(), "command": provenance.command_line()})
    best = {}
    for r in rows:
        key = (r["trial"], r["activations_from"])
        if key not in best or r["rmse_mean_deg_0.1"] < best[key]["rmse_mean_deg_0.1"]:
            best[key] = r
    summary = []
    for (trial, source), r in sorted(best.items()):
        summary.append(f"- {trial}, {source}: smallest mean angle RMSE over "
                       f"{CHAIN_WINDOW * 1e3:g} ms {r['rmse_mean_deg_0.1']:.3f} deg, by the "
                       f"{'SRS' if r['srs'] else 'no-SRS'} model with kT "
                       f"x{r['tendon_stiffness_scale']:g}.")
    lines = [
        "## From fitted activations to motion (figure 5 chain)",
        "",
        "For each trial and model variant, the activations fitted to the trial's torques "
        f"over {CHAIN_WINDOW * 1e3:g} ms (trade-off pick) drive a forward simulation of the "
        "standing model in the trial's platform direction; its joint angles are compared "
        "with the trial's own kinematics (RMSE over the first "
        f"{' and '.join(f'{w * 1e3:g}' for w in CHAIN_WINDOWS)} ms). Beside each, the same "
        "variant at its least-effort baseline activations. The simulations use the fit's "
        f"smooth SRS law (width {SRS_SMOOTHING_WIDTH:g}). The last column is the largest "
        "residual torque (muscles plus gravity) "
        "of the activations in the standing posture at onset: fitted activations reproduce "
        "the trial's torques, which need not balance the model exactly, so a residual starts "
        "the model moving before the platform does.",
        "",
        "![fitted activations to motion](fit_chain.png)",
        "",
        table_markdown(rows),
        "",
        *summary,
        "",
        "Files: `fit_chain.md`, `fit_chain.json`, `fit_chain.png`.",
        "",
    ]
    return lines, rows


def _chain_figure(results: dict):
    import math

    from matplotlib.figure import Figure

    from srs_drake.perturbation.simulate import JOINTS

    trials = list(dict.fromkeys(key[0] for key in results))
    fig = Figure(figsize=(12, 2.6 * len(trials)), layout="constrained")
    axes = fig.subplots(len(trials), 3, squeeze=False)
    colors = {(False, 1.0): "tab:gray", (False, 2.0): "tab:brown", (True, 1.0): "tab:red",
              (True, 2.0): "tab:orange"}
    for (name, srs, k, source), (trial, result) in results.items():
        row = trials.index(name)
        for col, (short, coordinate) in enumerate(JOINTS.items()):
            ax = axes[row, col]
            if srs is False and k == 1.0 and source.startswith("fit"):
                ax.plot((trial.time - trial.time[0]) * 1e3,
                        [math.degrees(v - trial.kinematics[coordinate][0])
                         for v in trial.kinematics[coordinate]], "k-", lw=2.2, label="trial")
            ax.plot(result.time * 1e3, [math.degrees(v - result.angles[short][0])
                                        for v in result.angles[short]],
                    color=colors[(srs, k)], ls="-" if source.startswith("fit") else ":",
                    label=f"{'SRS' if srs else 'no SRS'} x{k:g}, {source}")
            ax.set_title(f"{name}: {short}", fontsize=9)
            ax.grid(True, lw=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time since onset [ms]")
    for row in axes:
        row[0].set_ylabel("angle change [deg]")
    axes[0, 0].legend(fontsize=6, ncol=2)
    curve_set = next(iter(results.values()))[1].curve_set
    fig.suptitle("Joint angles: trial kinematics (black) and forward simulations from fitted "
                 f"(solid) and least-effort (dotted) activations; curves {curve_set}")
    return fig


def _sensitivity_section(opts: StudyOptions, progress) -> tuple[list[str], dict]:
    """The SRS effect over gamma and the baseline activation level (issue 11), as a sweep
    on a local Dask cluster."""
    from srs_drake.muscle.srs import SRS_GAMMA
    from srs_drake.sweep.design import grid
    from srs_drake.sweep.plot import relative, sweep_figure
    from srs_drake.sweep.run import run_sweep
    from srs_drake.sweep.store import read_rows

    plan = opts.plan
    gammas, scales = plan.sensitivity_gammas, plan.sensitivity_activation_scales
    progress("sensitivity sweep: SRS gamma x activation scale x direction")
    parameters = ["srs_gamma", "activation_scale", "direction"]
    cells = grid({"srs_gamma": list(gammas), "activation_scale": list(scales),
                  "direction": list(plan.sensitivity_directions)})
    folder = opts.out / "sensitivity"
    from srs_drake.sweep.cells import SAMPLE_PERIOD

    report = run_sweep(cells, parameters, folder, base={"sample_period": SAMPLE_PERIOD},
                       progress=False)
    rows = read_rows(folder)
    if report.failed or report.fell:
        bad = next(r for r in rows if r["status"] != "ok")
        raise SrsDrakeError(f"sensitivity sweep: {report.failed} cell(s) failed, "
                            f"{report.fell} fell, e.g. {bad['error']}")
    effect_metric = "max_abs_angle_change_deg.0.1"
    share_metric = "srs_share_of_force_change.0.1"
    figures = {
        "sensitivity_angle_ratio.png": sweep_figure(rows, parameters, "srs_gamma",
                                                    effect_metric, "activation_scale",
                                                    relative_to="srs_gamma=0"),
        "sensitivity_srs_share.png": sweep_figure(
            [r for r in rows if r["srs_gamma"] > 0], parameters, "srs_gamma", share_metric,
            "activation_scale"),
    }
    for name, figure in figures.items():
        provenance.save_figure(figure, opts.out / name, dpi=110)
    ratios = relative([r for r in rows if r["status"] == "ok"], effect_metric,
                      "srs_gamma=0", parameters)

    def ratio(gamma, scale, direction):
        return next(r[effect_metric] for r in ratios if r["srs_gamma"] == gamma
                    and r["activation_scale"] == scale and r["direction"] == direction)

    lo = min(ratios, key=lambda r: r[effect_metric])
    hi = max(ratios, key=lambda r: r[effect_metric])
    shares = [r[share_metric] for r in rows if r["srs_gamma"] > 0]
    numbers = {"cells": report.cells, "done": report.done, "workers": report.workers,
               "wall_seconds": report.wall_seconds,
               "angle_ratio_min": lo[effect_metric], "angle_ratio_max": hi[effect_metric],
               "srs_share_of_force_change_min": min(shares),
               "srs_share_of_force_change_max": max(shares)}

    def at(r):
        return (f"gamma {r['srs_gamma']:g}, activation x{r['activation_scale']:g}, "
                f"{r['direction']}")

    from srs_drake.muscle.srs import GETZ_FORCE_PER_NM, OPTIMAL_SARCOMERE_LENGTH_UM
    from srs_drake.perturbation.simulate import PerturbationOptions

    ms = f"{PerturbationOptions().duration * 1e3:g} ms"
    directions = plan.sensitivity_directions
    half_sarcomere_nm = 1000.0 * OPTIMAL_SARCOMERE_LENGTH_UM / 2.0

    def by_direction(gamma):
        return " and ".join(f"{ratio(gamma, 1.0, d):.3f} ({d})" for d in directions)

    bullets = []
    if SRS_GAMMA in gammas and 1.0 in scales:
        bullets.append(f"- At the SPEC's gamma and the least-effort baseline, the largest "
                       f"joint-angle change at {ms} is {by_direction(SRS_GAMMA)} times its "
                       "value without SRS.")
    tenth = 0.1 * SRS_GAMMA
    if tenth in gammas and 1.0 in scales:
        bullets.append(f"- At a tenth of that gamma ({tenth:.4g}; whole-muscle estimates are "
                       "of that order, Cui et al. 2008, a literature comparison not computed "
                       f"here) it is {by_direction(tenth)}.")
    bullets.append(f"- Over the whole sweep the ratio runs from {lo[effect_metric]:.3f} "
                   f"({at(lo)}) to {hi[effect_metric]:.3f} ({at(hi)}); SRS carries "
                   f"{min(shares):.1%} to {max(shares):.1%} of the muscles' force change at "
                   f"{ms}.")
    lines = [
        "## Sensitivity of the SRS effect (parameter sweep)",
        "",
        f"{report.cells} forward simulations of {ms} ({len(gammas)} values of "
        f"gamma from {gammas[0]:.4g} to {gammas[-1]:.4g}, "
        f"{len(scales)} baseline activation scale(s) from {scales[0]:g} to {scales[-1]:g} "
        f"times the least-effort activations, direction(s) {', '.join(directions)}) ran as "
        f"one `srs-drake sweep` on {report.workers} local Dask workers in "
        f"{report.wall_seconds:.1f} s ({report.done} finished, {report.fell} fell, "
        f"{report.failed} failed). Each "
        "worker builds the Diagram once and sets every cell's parameters in its Context. A "
        "scaled baseline holds the posture with a constant generalized force for the torque "
        "the scaled muscles miss (zero at scale 1; `srs_drake/perturbation/runner.py`). "
        f"Tendon stiffness x1; the SPEC's gamma is {GETZ_FORCE_PER_NM:g} x "
        f"{half_sarcomere_nm:g} = {SRS_GAMMA:.4g}.",
        "",
        f"![largest joint-angle change at {ms} relative to no SRS](sensitivity_angle_ratio.png)",
        "",
        f"![SRS share of the force change at {ms}](sensitivity_srs_share.png)",
        "",
        *bullets,
        "",
        "Files: `sensitivity/results.parquet` and `results.csv` (one row a cell), "
        "`sensitivity/summary.json`; redraw with `srs-drake sweep-plot DIR/sensitivity --x "
        "srs_gamma --y activation_scale --metric max_abs_angle_change_deg.0.1 "
        "--relative-to srs_gamma=0`.",
        "",
    ]
    return lines, numbers


def _balance_section(opts: StudyOptions, progress) -> tuple[list[str], dict]:
    """The whole balance response under delayed COM feedback, and what SRS buys (issue
    12): the four default runs and the bisections of ``sweep.bisection``."""
    import numpy as np

    from srs_drake.perturbation.feedback_gains import DEFAULT_SAMPLE_PERIOD
    from srs_drake.perturbation.output import write_perturbation_outputs
    from srs_drake.perturbation.simulate import PerturbationOptions
    from srs_drake.sweep.bisection import balance_margins

    plan = opts.plan
    duration = plan.balance_duration
    runner = None
    results = {}
    for direction, srs in plan.balance_runs():
        progress(f"balance response: {direction}, SRS {'on' if srs else 'off'}")
        from srs_drake.perturbation.runner import PerturbationRunner

        runner = runner or PerturbationRunner()
        options = PerturbationOptions(direction=direction, srs_gamma=None if srs else 0.0,
                                      duration=duration, feedback="default")
        result = runner.run(options)
        name = f"{direction}_{'srs' if srs else 'no_srs'}"
        write_perturbation_outputs(result, opts.out / "balance" / name)
        results[(direction, srs)] = result
    total = _bisection_rounds(plan)
    margins = balance_margins(
        duration=duration, directions=plan.balance_directions,
        gain_tolerance=plan.gain_tolerance, delay_tolerance=plan.delay_tolerance,
        workers=plan.bisection_workers,
        progress=lambda k, cells: progress(
            f"what SRS buys: bisection round {k} of at most {total} ({cells} simulations)"))
    for k in range(margins["rounds"], total):  # rounds the bisections did not need
        progress(f"what SRS buys: round {k + 1} not needed")
    provenance.write_json(opts.out / "balance" / "margins.json", margins)
    provenance.save_figure(_balance_figure(results), opts.out / "balance_traces.png", dpi=110)

    def margin(quantity, direction, srs):
        return next(m for m in margins["margins"] if m["quantity"] == quantity
                    and m["direction"] == direction and m["srs"] == srs)

    def shown_margin(m, unit_scale=1.0, unit="", digits=3):
        if m["bound"] == "below":
            return f"<= {m['value'] * unit_scale:.{digits}g}{unit} (holds at the interval's end)"
        if m["bound"] == "above":
            return f">= {m['value'] * unit_scale:.{digits}g}{unit} (holds at the interval's end)"
        return (f"{m['value'] * unit_scale:.{digits}g} +/- {m['tolerance'] * unit_scale:.2g}"
                f"{unit}")

    table = ["| platform | SRS | peak COM excursion [cm] | at [s] | COM within support | "
             "COP leaves the foot at [s] | min. gain scale | max. delay [ms] |",
             "|---|---|---|---|---|---|---|---|"]
    numbers = {"runs": {}, "margins": margins}
    for direction, srs in plan.balance_runs():
        fb = results[(direction, srs)].feedback["measures"]  # summary.json's "feedback"
        ex = fb["com_excursion_m"]
        g = margin("feedback_gain_scale", direction, srs)
        d = margin("feedback_delay", direction, srs)
        table.append(f"| {direction} | {'on' if srs else 'off'} | {ex['peak'] * 100:+.2f} | "
                     f"{ex['time_of_peak']:.3f} | "
                     f"{'yes' if fb['com_within_base_of_support'] else 'no'} | "
                     f"{'-' if fb['cop_first_outside_s'] is None else fb['cop_first_outside_s']} | "
                     f"{shown_margin(g)} | {shown_margin(d, 1e3, '', 4)} |")
        numbers["runs"][f"{direction}_{'srs' if srs else 'no_srs'}"] = fb
    first = results[plan.balance_runs()[0]].feedback["measures"]
    gains, support = first["gains"], first["base_of_support_m"]
    held = ", ".join(first["held_coordinates"])
    share = {k: float(np.round(v, 3)) for k, v in first["srs_share_of_force_over_time"].items()}

    def ratio(quantity, direction):
        on, off = margin(quantity, direction, True), margin(quantity, direction, False)
        if on["value"] is None or off["value"] is None or not off["value"]:
            return float("nan")
        return on["value"] / off["value"]

    lines = [
        "## The whole balance response: delayed COM feedback on SRS muscles",
        "",
        f"Forward simulations of {duration:g} s with the "
        "muscles' excitation following the delayed COM kinematics relative to the platform "
        "(Welch and Ting 2008) through activation dynamics (De Groote et al. 2016): "
        f"`srs-drake perturb --feedback default --duration {duration:g}`. Default gains (README: "
        "feedback; `srs_drake/perturbation/feedback_gains.py`): delay "
        f"{gains['delay_s'] * 1e3:g} ms sampled every {gains['sample_period_s'] * 1e3:g} ms; "
        + "; ".join(f"{m} ({e['sway']} sway): {e['position']:.3g}/m, {e['velocity']:.3g} s/m, "
                    f"{e['acceleration']:.3g} s^2/m" for m, e in gains["muscles"].items())
        + f". Held still (the ankle strategy of Welch and Ting's inverted pendulum): {held}. "
        f"Base of support {support['heel'] * 100:+.1f} to {support['toe'] * 100:+.1f} cm "
        "from the ankle (heel to the toes joint). The SRS element scales with the onset "
        "activation a_b throughout (SPEC 2.3).",
        "",
        "![COM excursion and ankle excitations, with and without SRS](balance_traces.png)",
        "",
        *table,
        "",
        "The foot is welded to the platform; where the center of pressure leaves the foot "
        "(column 6) a real foot would roll or lift, so the response after that time is "
        "less credible (SPEC 4).",
        "",
        f"The minimum gain scale is the smallest factor on every gain that keeps the COM "
        f"within the base of support for {duration:g} s; the maximum delay the longest "
        f"delay at the nominal gains that does (bisections: gain scale to "
        f"{margins['gain_tolerance']:.3g}, delay to {margins['delay_tolerance_s'] * 1e3:g} "
        f"ms on the delay line's {DEFAULT_SAMPLE_PERIOD * 1e3:g} ms grid; each value +/- "
        f"half its final bracket). {margins['cells']} simulations in "
        f"{margins['rounds']} rounds "
        + (f"on {margins['workers']} local Dask workers (the sweep's)" if margins["workers"]
           else "in this process")
        + f", {margins['wall_seconds']:.1f} s in all.",
        "",
        *(f"- {d.capitalize()} platform ({'forward' if d == 'backward' else 'backward'} "
          f"sway): with SRS the feedback needs {ratio('feedback_gain_scale', d):.2f} times "
          f"the gain it needs without, and tolerates {ratio('feedback_delay', d):.2f} times "
          "the delay." for d in plan.balance_directions),
        f"- SRS share of the muscle force ({plan.balance_runs()[0][0]}, SRS on) over time: "
        + ", ".join(f"{v:.1%} at {k} s" for k, v in share.items()) + ".",
        "",
        "Files: `balance/<direction>_<srs|no_srs>/` (`kinematics.csv` with COM, excitation "
        "and activation traces; `summary.json`; `perturb.png`) and `balance/margins.json` "
        "(every bisection's runs).",
        "",
    ]
    return lines, numbers


def _balance_figure(results: dict):
    from matplotlib.figure import Figure

    directions = list(dict.fromkeys(d for d, _ in results))
    fig = Figure(figsize=(4.5 * len(directions), 6.5), layout="constrained")
    ax = fig.subplots(2, len(directions), sharex=True, squeeze=False)
    for col, direction in enumerate(directions):
        for srs, style in ((True, "-"), (False, "--")):
            r = results[(direction, srs)]
            t = r.time * 1e3
            label = "SRS" if srs else "no SRS"
            ax[0, col].plot(t, r.feedback["com"][:, 0] * 100, ls=style, label=label)
            names = list(r.muscle_names)
            for m in ("soleus_r", "tib_ant_r"):
                if m in names:
                    ax[1, col].plot(t, r.feedback["excitation"][:, names.index(m)], ls=style,
                                    label=f"{m}, {label}")
        ax[0, col].set_title(f"{direction} platform translation")
        ax[0, col].set_ylabel("COM displacement rel. to platform [cm]")
        ax[1, col].set_ylabel("excitation")
        ax[1, col].set_xlabel("time since onset [ms]")
        for a in ax[:, col]:
            a.grid(True, lw=0.3)
            a.legend(fontsize=7)
    return fig


WALK_START, WALK_WINDOW = 0.975, 0.05  # s: 50 ms around mid-stance of the right leg
WALK_ID_LOWPASS_HZ = 6.0
"""The low-pass cutoff of the coordinates in the walking trial's inverse dynamics: a
property of the data files (``srs_drake/data/subject01_walk1/README.md``), set by
``LOWPASS_HZ`` of ``tests/reference/make_opensim_walking_trial_files.py`` that made
them (a test keeps the two equal)."""


def _walking_section(opts: StudyOptions, progress) -> tuple[list[str], list[dict]]:
    from srs_drake.fit.run import FitRequest, active_bounds, run_fit, write_fit_outputs

    rows, outcomes = [], {}
    for srs in opts.plan.walking_srs:
        progress(f"walking data: {'SRS' if srs else 'no SRS'}")
        outcome = run_fit(FitRequest(trial="subject01-walk", model="subject01_leg3d",
                                     start=WALK_START, window=WALK_WINDOW, srs=srs,
                                     onset="steady", check_consistency=False))
        folder = opts.out / f"walking_{'srs' if srs else 'no_srs'}"
        write_fit_outputs(outcome, folder)
        outcomes[srs] = outcome
        s = outcome.solution
        bounds = active_bounds(outcome)
        rows.append({
            "srs": srs, "weight": s.weight, "status": s.status,
            **{f"rmse_{c}_Nm": float(v) for c, v in zip(outcome.trial.coordinates, s.rmse)},
            "rmse_mean_Nm": float(np.mean(s.rmse)),
            "mean_activation": float(np.mean(s.activations)),
            "muscles_on_a_bound": len(bounds),
            "muscles_at_max_activation": sum(any("maximum" in b for b in v)
                                             for v in bounds.values()),
            "muscles_at_length_tolerance": sum(any("mm" in b for b in v)
                                               for v in bounds.values()),
            "warnings": list(outcome.problem.warnings),
            "min_tendon_force_N": float(s.min_tendon_force.min()),
        })
    first = outcomes[opts.plan.walking_srs[0]]
    coords = first.trial.coordinates
    table = ["| model | weight (pick) | " + " | ".join(f"RMSE {c} [N m]" for c in coords)
             + " | mean RMSE [N m] | muscles on a bound (at "
             f"{first.problem.options.max_activation:g} / at "
             f"{first.request.length_tolerance_mm:g} mm) |",
             "|" + "---|" * (4 + len(coords))]
    for r in rows:
        table.append(f"| {'SRS' if r['srs'] else 'no SRS'} | {r['weight']:.3g} | "
                     + " | ".join(f"{r[f'rmse_{c}_Nm']:.3f}" for c in coords)
                     + f" | {r['rmse_mean_Nm']:.3f} | {r['muscles_on_a_bound']} "
                     f"({r['muscles_at_max_activation']} / {r['muscles_at_length_tolerance']})"
                     " |")
    better = min(rows, key=lambda r: r["rmse_mean_Nm"])
    other = max(rows, key=lambda r: r["rmse_mean_Nm"])
    comparison = (
        [f"The {'SRS' if better['srs'] else 'no-SRS'} model fits these torques better "
         f"(mean RMSE {better['rmse_mean_Nm']:.3f} against {other['rmse_mean_Nm']:.3f} N m).",
         ""] if len(rows) > 1 else [])
    trial = first.trial
    n_muscles = first.problem.p.size
    window = f"{WALK_WINDOW * 1e3:g} ms"
    folders = ", ".join(f"`walking_{'srs' if srs else 'no_srs'}/`" for srs in opts.plan.walking_srs)
    lines = [
        "## Real data: walking (OpenSim's Gait2392 example, subject01)",
        "",
        f"**Walking, not a perturbation.** {WALK_WINDOW * 1e3:g} ms of the right leg's stance "
        f"({WALK_START:g}-{WALK_START + WALK_WINDOW:g} s of walking trial 1) of the "
        "ScaleTool-scaled subject01, fitted with its own right-leg model "
        f"(`subject01_leg3d`: {len(coords)} free coordinates, {n_muscles} muscles): "
        "inverse-dynamics torques from OpenSim's InverseDynamicsTool (GRF applied, "
        f"coordinates filtered at {WALK_ID_LOWPASS_HZ:g} Hz), MTU lengths and "
        "moment arms from its MuscleAnalysis (written by "
        "`tests/reference/make_opensim_walking_trial_files.py`; data CC BY 3.0, the OpenSim "
        "authors). The fibers start in a steady state (`--onset steady`: the MTUs move at the "
        "window's start), activations are constant, and each model is fitted at its "
        "trade-off pick.",
        "",
        *(f"![walking, {'SRS' if srs else 'no SRS'}](walking_{'srs' if srs else 'no_srs'}/fit.png)"
          for srs in opts.plan.walking_srs),
        "",
        *table,
        "",
        *comparison,
        f"What this can show: which constant muscle state best explains {window} of walking "
        "torques with these muscle models, how much of the torque a constant state cannot "
        "follow, and where the bounds bind. What it cannot show: anything about short-range "
        "stiffness in a perturbation response. Walking has no perturbation onset, the SRS "
        "reference taken at the window's start is arbitrary, and real activations change "
        f"within {window} of stance, so a worse or better fit with SRS here is no test of the "
        "paper's hypothesis.",
        "",
        *(f"Warning from the fit: {w}" for w in rows[0]["warnings"]),
        "",
        f"Files: {folders} (summary.json, activations, torques, "
        f"figures); trial files read: {len(trial.meta.get('files', []))}, with sha256 in "
        "each summary.json.",
        "",
    ]
    return lines, rows


def _claims_section(opts: StudyOptions, stretch_numbers: dict, perturb_rows: list[dict],
                    fit_rows: list[dict], balance_numbers: dict) -> tuple[list[str], list]:
    from srs_drake.paper_claims import claims, claims_markdown

    by_activation = {float(stem.removeprefix("stretch_a")): rows
                     for stem, rows in stretch_numbers.items()}
    first = next(iter(balance_numbers["runs"].values()))
    rows = claims(by_activation, perturb_rows, fit_rows, first["base_of_support_m"])
    lines = [
        "## What this reproduces of De Groote et al. 2017",
        "",
        "De Groote, Allen and Ting (2017), J Biomech 55:71 (PMC5436583): each quantitative "
        "claim beside this run's number (from the sections below) and a verdict computed by "
        "the stated criterion. Paper values come from its abstract or from SPEC.md; "
        "literature values of ankle stiffness are cited in the row. A claim the package "
        "cannot test says why.",
        "",
        *claims_markdown(rows),
        "",
    ]
    return lines, rows


def run_study(opts: StudyOptions) -> Path:
    """Run every analysis and write ``report.md``; returns its path."""
    from srs_drake.progress import StepProgress

    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    plan = opts.plan
    with StepProgress(study_steps(plan), "srs-drake study") as progress:
        stretch_lines, stretch_numbers = _stretch_section(opts, progress)
        perturb_lines, perturb_rows = _perturbation_section(opts, progress)
        outcomes: dict = {}
        fit_lines, fit_rows = _torque_fit_section(opts, outcomes, progress)
        chain_lines, chain_rows = _chain_section(opts, outcomes, progress)
        sensitivity_lines, sensitivity_numbers = _sensitivity_section(opts, progress)
        balance_lines, balance_numbers = _balance_section(opts, progress)
        walking_lines, walking_rows = _walking_section(opts, progress)
        whole_lines, whole_numbers = whole_trials_section(opts, progress)
        gamma_lines, gamma_rows = identified_gamma_section(opts, outcomes, progress)
    claims_lines, claims_rows = _claims_section(opts, stretch_numbers, perturb_rows, fit_rows,
                                                balance_numbers)
    v = provenance.versions()
    quick = ([f"**Quick run** (`--quick`): the reduced plan ({plan.describe()}). Its numbers "
              "check the code paths; the study's numbers come from the full run "
              "(`srs-drake study` without `--quick`).", ""] if plan.quick else
             [f"Plan: {plan.describe()}.", ""])
    lines = [
        "# srs-drake study report",
        "",
        f"srs-drake {v['srs-drake']}, drake {v['drake']}, numpy {v['numpy']}, "
        f"Python {v['python']} ({v['platform']}).",
        f"Command: `{provenance.command_line()}`.",
        "",
        f"Muscle curves: `{DEFAULT_CURVE_SET}` ({CURVE_SETS[DEFAULT_CURVE_SET].description}; "
        "SPEC 2.1). A muscle never pushes: every tendon force reported here is >= 0.",
        "",
        *quick,
        *claims_lines,
        *stretch_lines,
        *perturb_lines,
        *fit_lines,
        *chain_lines,
        *sensitivity_lines,
        *balance_lines,
        *walking_lines,
        *whole_lines,
        *gamma_lines,
        f"Total wall time: {time.perf_counter() - start:.1f} s.",
        "",
    ]
    report = provenance.write_text(out / "report.md", "\n".join(lines))
    provenance.write_json(out / "study.json", {"stretch": stretch_numbers,
                                               "perturbation": perturb_rows,
                                               "torque_fit": fit_rows,
                                               "fit_chain": chain_rows,
                                               "sensitivity": sensitivity_numbers,
                                               "balance": balance_numbers,
                                               "walking": walking_rows,
                                               "whole_trials": whole_numbers,
                                               "identified_srs_gamma": gamma_rows,
                                               "paper_claims": claims_rows,
                                               "plan": dataclasses.asdict(plan),
                                               "curve_set": DEFAULT_CURVE_SET, "versions": v,
                                               "command": provenance.command_line()})
    return report
