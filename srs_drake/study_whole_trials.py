"""The study's sections on whole trials and on the SRS gain identified from data (issue 20).

``whole_trials_section``: time-varying activations fitted to the walking trial's right
stance (``subject01-walk``, 0.7-1.2 s, 10 ms mesh) with and without SRS, compared with
OpenSim Moco's MocoInverse on the same window where its committed reference exists
(``srs_drake/data/mocoinverse_walking``, written by
``tests/reference/make_mocoinverse_walking_reference.py``), and the whole balance
response of a ``perturb --feedback`` run fitted back (a consistency check: the package's
own model made the torques).

``identified_gamma_section``: ``fit --identify srs_gamma`` at the torque-fit section's
trade-off picks (SRS, tendon stiffness x1) of every standing trial, with the profiles.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

WALK_TV_START, WALK_TV_WINDOW, WALK_TV_MESH = 0.7, 0.5, 0.01  # s
MOCO_TV_WINDOW = 0.4  # s: the Moco example's right stance, 0.48-0.88 s, whole
WALK_TV_WEIGHT = 1.0
"""N^2 m^2: a torque error of 1 N m held for a time costs as much as one muscle fully
active for that time, as in MocoInverse with reserves of 1 N m optimal torque."""
FEEDBACK_WEIGHT = 1e-3  # N^2 m^2: the response's torques are the model's own, fit them tight
FEEDBACK_MESH = 0.01  # s


def mocoinverse_reference() -> dict | None:
    """The committed MocoInverse run (its summary and converged activations), or None."""
    from importlib.resources import files

    folder = Path(str(files("srs_drake") / "data" / "mocoinverse_walking"))
    if not (folder / "summary.json").exists():
        return None
    summary = json.loads((folder / "summary.json").read_text())
    table = np.genfromtxt(folder / "activations_tol1e-4.csv", delimiter=",", names=True)
    names = [n for n in table.dtype.names if n != "time"]
    return {"summary": summary, "time": np.asarray(table["time"]),
            "activations": {n: np.asarray(table[n]) for n in names}, "folder": folder}


def correlations(times: np.ndarray, activations: np.ndarray, muscles, reference: dict,
                 floor: float = 0.05) -> dict[str, float]:
    """Pearson r per muscle between fitted and MocoInverse activations (the reference
    interpolated onto the fit's knots), for muscles whose mean activation in either is
    above ``floor``."""
    out = {}
    for i, m in enumerate(muscles):
        if m not in reference["activations"]:
            continue
        ref = np.interp(times, reference["time"], reference["activations"][m])
        mine = activations[:, i]
        if max(ref.mean(), mine.mean()) <= floor or ref.std() == 0 or mine.std() == 0:
            continue
        out[m] = float(np.corrcoef(mine, ref)[0, 1])
    return out


def whole_trials_section(opts, progress) -> tuple[list[str], dict]:
    from srs_drake.fit.run import FitRequest, run_fit, write_fit_outputs

    plan = opts.plan
    rows, outcomes = [], {}
    window = plan.whole_walking_window
    for srs in plan.whole_walking_srs:
        progress(f"whole trial: walking, time-varying, {'SRS' if srs else 'no SRS'}")
        outcome = run_fit(FitRequest(
            trial="subject01-walk", model="subject01_leg3d", start=WALK_TV_START,
            window=window, activations="time-varying", mesh_interval=WALK_TV_MESH,
            weight=WALK_TV_WEIGHT, srs=srs, check_consistency=False))
        outcomes[srs] = outcome
        write_fit_outputs(outcome, opts.out / f"whole_walking_{'srs' if srs else 'no_srs'}")
        s = outcome.solution
        rows.append({"srs": srs, "status": s.status, "rmse_mean_Nm": float(np.mean(s.rmse)),
                     **{f"rmse_{c}_Nm": float(v) for c, v in zip(outcome.trial.coordinates,
                                                                  s.rmse)},
                     "reduced_iterations": s.reduced_iterations,
                     "reduced_seconds": s.reduced_seconds,
                     "snopt_major_iterations": s.snopt.major_iterations if s.snopt else None,
                     "solve_seconds": s.solve_seconds,
                     "mean_activation": float(np.mean(s.activations))})
    reference = mocoinverse_reference()
    moco = None
    if reference is not None and window == WALK_TV_WINDOW:
        moco = {}
        for srs, outcome in outcomes.items():
            s = outcome.solution
            moco["srs" if srs else "no_srs"] = correlations(s.times, s.activations,
                                                            outcome.trial.muscles, reference)
        # summary.json keeps each solve under "runs" (make_mocoinverse_walking_reference.py)
        moco["mocoinverse_solve_seconds"] = reference["summary"].get("runs", {}).get(
            "tol1e-4", {}).get("solve_seconds")
    emg_rows = []
    for srs in plan.whole_walking_srs if plan.whole_moco_walk else ():
        progress(f"whole trial: Moco walking example, time-varying, "
                 f"{'SRS' if srs else 'no SRS'}")
        moco_walk = run_fit(FitRequest(
            trial="moco-walk", model="rajagopal_leg", window=min(window, MOCO_TV_WINDOW),
            activations="time-varying", mesh_interval=WALK_TV_MESH, weight=WALK_TV_WEIGHT,
            srs=srs, check_consistency=False))
        folder = f"whole_moco_walk_{'srs' if srs else 'no_srs'}"
        write_fit_outputs(moco_walk, opts.out / folder)
        from srs_drake.fit.run import emg_correlations

        r = emg_correlations(moco_walk.solution, moco_walk.trial.meta["emg"],
                             moco_walk.trial.muscles)
        emg_rows.append({"srs": srs, "folder": folder, "status": moco_walk.solution.status,
                         "rmse_mean_Nm": float(np.mean(moco_walk.solution.rmse)),
                         "solve_seconds": moco_walk.solution.solve_seconds,
                         "emg_r": {k: v["r"] for k, v in r.items()},
                         "emg_basis": {k: v["basis"] for k, v in r.items()}})
    progress("whole trial: feedback response, time-varying")
    duration = plan.whole_feedback_duration
    feedback = run_fit(FitRequest(trial="feedback-backward", window=duration,
                                  activations="time-varying", mesh_interval=FEEDBACK_MESH,
                                  onset="isometric", weight=FEEDBACK_WEIGHT,
                                  check_consistency=False))
    write_fit_outputs(feedback, opts.out / "whole_feedback")
    from srs_drake.fit.run import summary as fit_summary

    fb = fit_summary(feedback)
    recovery = fb["true_activations_rms_error"]
    numbers = {"walking": rows, "mocoinverse": moco, "moco_walk_emg": emg_rows, "feedback": {
        "duration_s": duration, "rmse_mean_Nm": float(np.mean(feedback.solution.rmse)),
        "activation_rms_error": recovery, "solve_seconds": feedback.solution.solve_seconds}}

    coords = outcomes[plan.whole_walking_srs[0]].trial.coordinates
    table = ["| model | status | " + " | ".join(f"RMSE {c} [N m]" for c in coords)
             + " | mean RMSE [N m] | reduced iterations | solve [s] |",
             "|" + "---|" * (5 + len(coords))]
    for r in rows:
        table.append(f"| {'SRS' if r['srs'] else 'no SRS'} | {r['status']} | "
                     + " | ".join(f"{r[f'rmse_{c}_Nm']:.3f}" for c in coords)
                     + f" | {r['rmse_mean_Nm']:.3f} | {r['reduced_iterations']} | "
                     f"{r['solve_seconds']:.1f} |")
    lines = [
        "## Whole trials: time-varying activations",
        "",
        f"**Walking.** {window * 1e3:g} ms of the right leg's stance ({WALK_TV_START:g}-"
        f"{WALK_TV_START + window:g} s of subject01's walking trial 1, the Gait2392 example; "
        "data CC BY 3.0, the OpenSim authors) fitted with an activation per muscle every "
        f"{WALK_TV_MESH * 1e3:g} ms (`srs-drake fit --activations time-varying`, "
        f"weight {WALK_TV_WEIGHT:g} N^2 m^2, steady onset, activations in [0.01, 1]) by the "
        "reduced-space method, certified by SNOPT on the DirectCollocation program.",
        "",
        *table,
        "",
        *(f"![walking, time-varying, {'SRS' if srs else 'no SRS'}](whole_walking_"
          f"{'srs' if srs else 'no_srs'}/activations.png)" for srs in plan.whole_walking_srs),
        "",
    ]
    if moco is not None:
        for key, label in (("no_srs", "no SRS"), ("srs", "SRS")):
            if key not in moco:
                continue
            r = moco[key]
            low = min(r.values()) if r else float("nan")
            lines.append(f"Against MocoInverse (converged at tolerance 1e-4, the same window "
                         f"and mesh; `srs_drake/data/mocoinverse_walking/`), {label}: "
                         f"{sum(v >= 0.8 for v in r.values())} of {len(r)} muscles above "
                         f"0.05 mean activation correlate at r >= 0.8 (lowest {low:.2f}): "
                         + ", ".join(f"{m} {v:.2f}" for m, v in sorted(r.items())) + ".")
            lines.append("")
        if moco.get("mocoinverse_solve_seconds"):
            lines.append(f"MocoInverse's solve took {moco['mocoinverse_solve_seconds']:.1f} s "
                         "on the machine that made the reference (its README).")
            lines.append("")
    elif reference is None:
        lines += ["No MocoInverse reference is committed: no comparison.", ""]
    for e in emg_rows:
        from_example = [k for k, b in e["emg_basis"].items() if b == "moco_example"]
        lines += [
            f"**OpenSim Moco's walking example** (`moco-walk`, right stance "
            f"0.48-{0.48 + min(window, MOCO_TV_WINDOW):g} s, `rajagopal_leg`: 40 muscles over "
            f"wrap cylinders; data Apache 2.0), time-varying, {'SRS' if e['srs'] else 'no SRS'}: "
            f"{e['status']}, mean torque RMSE {e['rmse_mean_Nm']:.3f} N m, solve "
            f"{e['solve_seconds']:.1f} s. Correlation of the fitted activations with the "
            "example's EMG per channel (the mean of the muscles a channel stands for; "
            "`emg_muscles.json`: the channels Moco's example maps, "
            f"{', '.join(from_example)}, and the others by anatomy): "
            + ", ".join(f"{k} {v:.2f}" if np.isfinite(v) else f"{k}: none (the fit holds "
                        "those muscles constant)" for k, v in e["emg_r"].items()) + ".",
            "",
            f"![Moco walking example, time-varying]({e['folder']}/activations.png)",
            "",
        ]
    worst = max((k for k in recovery if k not in ("kind", "max")), key=lambda k: recovery[k])
    lines += [
        f"**The whole balance response** (consistency check: the package's own model made "
        f"these torques). A {duration * 1e3:g} ms `perturb --feedback` run, backward, SRS "
        "on, fitted back with time-varying activations (isometric onset, weight "
        f"{FEEDBACK_WEIGHT:g} N^2 m^2): mean torque RMSE "
        f"{numbers['feedback']['rmse_mean_Nm']:.2g} N m; activations off the simulation's by "
        f"{recovery['max']:.3f} RMS at most ({worst}). Nine muscles share three torques, so "
        "the fit returns the least-effort share of the torques, and the simulation's "
        "feedback does not distribute activation by least effort: matching torques does not "
        "recover the muscles' shares.",
        "",
        "![feedback response, time-varying fit](whole_feedback/activations.png)",
        "",
    ]
    return lines, numbers


def identified_gamma_section(opts, outcomes: dict, progress) -> tuple[list[str], list[dict]]:
    """``--identify srs_gamma`` at the torque-fit picks (module doc)."""
    from srs_drake import provenance
    from srs_drake.fit.identify import identify
    from srs_drake.fit.run import profile_figure
    from srs_drake.muscle.srs import SRS_GAMMA

    rows = []
    window = max(opts.plan.fit_windows)
    for trial in opts.plan.fit_trials:
        key = (trial, window, True, 1.0, False)
        if key not in outcomes:
            continue
        progress(f"SRS gain identified: {trial}, {window * 1e3:g} ms")
        outcome = outcomes[key]
        solution = identify(outcome.problem, outcome.solution)
        ident = solution.identified
        name = f"identified_gamma_{trial}"
        provenance.save_figure(profile_figure(ident, outcome.trial.label),
                               opts.out / f"{name}.png", dpi=110)
        provenance.write_json(opts.out / f"{name}.json", ident)
        rows.append({"trial": trial, "window_s": window, "srs_gamma": ident["srs_gamma"],
                     "interval": ident["srs_gamma_interval"], "weight": ident["weight"],
                     "status": solution.status, "made_with": "OpenSim 4.6, no SRS (gamma 0)"
                     if trial.startswith("opensim") else f"srs-drake, gamma {SRS_GAMMA:g}"})
    lines = [
        "## The SRS gain identified from data",
        "",
        f"`srs-drake fit --identify srs_gamma` at each trial's trade-off pick ({window * 1e3:g} "
        "ms, SRS, tendon stiffness x1): gamma is a decision variable of the constant problem, "
        "bounded to [0, 2000]; the profile of the optimal cost over gamma gives the interval "
        "where the cost stays within 5 % of its minimum.",
        "",
        "| trial | made with | identified gamma | interval (cost within 5 %) | status |",
        "|---|---|---|---|---|",
        *(f"| {r['trial']} | {r['made_with']} | {r['srs_gamma']:.4g} | "
          f"{r['interval'][0]:.4g}-{r['interval'][1]:.4g} | {r['status']} |" for r in rows),
        "",
        *(f"![profile {r['trial']}](identified_gamma_{r['trial']}.png)" for r in rows),
        "",
    ]
    return lines, rows
