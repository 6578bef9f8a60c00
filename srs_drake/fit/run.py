"""``srs-drake fit``: load a trial, solve the activation problem, check and write it."""

from __future__ import annotations

import csv
import dataclasses
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from srs_drake import provenance
from srs_drake.errors import SrsDrakeError, shown
from srs_drake.fit import consistency as muscle_simulation
from srs_drake.fit.consistency import simulate_muscles
from srs_drake.fit.problem import (
    IDENTIFIABLE,
    SOLVERS,
    ActivationProblem,
    FitOptions,
    FitSolution,
)
from srs_drake.fit.response_trial import FEEDBACK_TRIAL_NAMES
from srs_drake.fit.synthetic import TRIAL_NAMES, synthetic_trial
from srs_drake.fit.tradeoff import TradeOff, sweep
from srs_drake.fit.trial import Trial, load_opensim_trial
from srs_drake.musculoskeletal.model_files import ModelDescription, load_model_description
from srs_drake.text_files import input_status, read_text


@dataclasses.dataclass(frozen=True)
class FitRequest:
    trial: str = "synthetic-backward"  # a synthetic trial name or a folder of OpenSim files
    model: str = "standing2d"
    window: float = 0.05
    srs: bool = True
    tendon_stiffness_scale: float = 1.0
    weight: float | None = None  # None: trade-off sweep
    check_consistency: bool = True
    start: float | None = None  # s in the trial's time; None: its first sample
    max_activation: float | None = None  # None: 0.3 constant (SPEC 5), 1 time-varying
    onset: str | None = None  # None: isometric constant, free time-varying (FitOptions)
    length_tolerance_mm: float = 0.5  # SPEC 5: |lMT - recorded lMT| bound
    files: dict | None = None  # explicit trial files: id, lengths, moment_arms (list), ik
    activations: str = "constant"  # or "time-varying"
    mesh_interval: float | None = None  # s; None: the form's default (FitOptions)
    activation_dynamics: bool = False
    solver: str | None = None  # None: "reduced" constant, "snopt" time-varying
    identify: str | None = None  # "srs_gamma": solved for with constant activations

    @property
    def resolved_solver(self) -> str:
        if self.solver is not None:
            return self.solver
        return "snopt" if self.activation_dynamics or self.onset == "free" else "reduced"

    @property
    def resolved_onset(self) -> str:
        if self.onset is not None:
            return self.onset
        return "isometric" if self.activations == "constant" else "steady"


@dataclasses.dataclass
class FitOutcome:
    request: FitRequest
    trial: Trial
    problem: ActivationProblem
    solution: FitSolution
    tradeoff: TradeOff | None
    consistency: dict | None


@lru_cache(maxsize=8)
def _synthetic(name: str, model: str, duration: float) -> Trial:
    return synthetic_trial(name, model=model, duration=duration)


@lru_cache(maxsize=4)
def _feedback(name: str, duration: float) -> Trial:
    from srs_drake.fit.response_trial import feedback_response_trial, feedback_trial_direction

    return feedback_response_trial(feedback_trial_direction(name), duration=duration)


def fit_coordinates(description: ModelDescription) -> tuple[str, ...]:
    return tuple(c for c in description.free_coordinates if c != "platform_tx")


OPENSIM_TRIALS = {"opensim-backward": "backward", "opensim-forward": "forward"}
"""Built-in trials made by OpenSim 4.6 (no SRS) for the standing2d model; see
``srs_drake/data/opensim_standing_trials/README.md``."""


def opensim_trial_folder(name: str) -> Path:
    """The folder of a built-in OpenSim-made trial (``OPENSIM_TRIALS``)."""
    from importlib.resources import files

    return Path(str(files("srs_drake") / "data" / "opensim_standing_trials"
                    / OPENSIM_TRIALS[name]))


WALKING_TRIALS = {"subject01-walk": ("subject01_walk1", "subject01_leg3d"),
                  "moco-walk": ("moco_walk_right_stance", "rajagopal_leg")}
"""Built-in real data, as OpenSim's tools write it, each with its model (second item):
OpenSim's Gait2392 example subject01, walking trial 1, 0.6-1.4 s (the right leg's stance);
OpenSim Moco's 3-D walking example, 0.48-0.88 s (right-leg stance), with its EMG."""
WALKING_LABELS = {"subject01-walk": "subject01 walking (Gait2392 example, OpenSim 4.6)",
                  "moco-walk": "Moco 3-D walking example, right stance (OpenSim 4.6)"}


def data_folder(name: str) -> Path:
    from importlib.resources import files

    return Path(str(files("srs_drake") / "data" / name))


def opensim_trial_activations() -> dict[str, float]:
    """The activations OpenSim's model held in the built-in OpenSim-made trials: its
    least-effort static activations, solved by SNOPT in the script that made the trials
    (``activations.json``), not by OpenSim's StaticOptimization."""
    import json

    path = opensim_trial_folder("opensim-backward").parent / "activations.json"
    return json.loads(path.read_text())["activations"]


def load_trial(request: FitRequest, description: ModelDescription) -> Trial:
    if request.trial in OPENSIM_TRIALS:
        if description.name != "standing2d":
            raise SrsDrakeError(f"the OpenSim-made trials are of the standing2d model, not "
                                f"{description.name!r}")
        coords = fit_coordinates(description)
        trial = load_opensim_trial(opensim_trial_folder(request.trial),
                                   description.muscle_names, coords)
        trial.name = f"{request.trial} (OpenSim 4.6, no SRS)"
        trial.meta["true_activations"] = opensim_trial_activations()
        trial.meta["direction"] = OPENSIM_TRIALS[request.trial]
        trial.meta["torque_label"] = "OpenSim model's muscle torques (OpenSim-made trial)"
        return trial
    if request.trial in WALKING_TRIALS:
        label = WALKING_LABELS[request.trial]
        folder, model = WALKING_TRIALS[request.trial]
        if description.name != model:
            raise SrsDrakeError(f"trial {request.trial} is of the scaled subject; fit it with "
                                f"--model {model}, not {description.name!r}")
        request = dataclasses.replace(request, trial=str(data_folder(folder)))
        trial = _load_folder(request, description)
        trial.name = label
        emg = load_emg(data_folder(folder), trial.muscles)
        if emg is not None:
            trial.meta["emg"] = emg
        trial.meta["torque_label"] = "inverse dynamics (OpenSim, walking)"
        return trial
    if request.trial in FEEDBACK_TRIAL_NAMES:
        if description.name != "standing2d":
            raise SrsDrakeError(f"the feedback-response trials are of the standing2d model, "
                                f"not {description.name!r}")
        return _feedback(request.trial, round(max(0.1, request.window) + (request.start or 0.0),
                                              3))
    if request.trial in TRIAL_NAMES:
        if description.name not in ("standing2d", "leg3d"):
            raise SrsDrakeError(f"synthetic trials exist for the built-in models, not "
                                f"{description.name!r}; give a folder of OpenSim files")
        return _synthetic(request.trial, description.name, max(0.1, request.window))
    if input_status(request.trial, "trial folder") is None and not request.files:
        builtin = ", ".join([*TRIAL_NAMES, *OPENSIM_TRIALS, *WALKING_TRIALS,
                             *FEEDBACK_TRIAL_NAMES])
        raise SrsDrakeError(f"--trial {request.trial}: neither a built-in trial ({builtin}) "
                            "nor a folder of OpenSim trial files")
    return _load_folder(request, description)


def load_emg(folder: Path, muscles) -> dict | None:
    """The EMG beside a built-in trial (``electromyography.sto`` with ``emg_muscles.json``,
    which model muscles each channel stands for; see the folder's README): {"time",
    "channels": {muscle: envelope}, "by_channel": {channel: [muscles]}, "basis"}; None
    when the folder has none."""
    import json

    mapping_file = Path(folder) / "emg_muscles.json"
    if not mapping_file.exists():
        return None
    from srs_drake.opensim_tables import read_table

    mapping = json.loads(mapping_file.read_text())
    table = read_table(Path(folder) / mapping["emg_file"], require_in_degrees=False,
                       what="EMG table")
    channels, by_channel = {}, {}
    for channel, names in mapping["channels"].items():
        kept = [m for m in names if m in muscles]
        if kept and table.has(channel):
            by_channel[channel] = kept
            for m in kept:
                channels[m] = table.column(channel)
    return {"time": table.time, "channels": channels, "by_channel": by_channel,
            "basis": mapping.get("basis", {})}


def emg_correlations(s: FitSolution, emg: dict, muscles) -> dict[str, dict]:
    """Per EMG channel, Pearson r between its envelope (resampled onto the knots) and the
    mean fitted activation of the muscles it stands for (time-varying fits)."""
    out = {}
    index = {m: i for i, m in enumerate(muscles)}
    for channel, names in emg["by_channel"].items():
        envelope = np.interp(s.times, emg["time"], emg["channels"][names[0]])
        fitted = s.activations[:, [index[m] for m in names]].mean(axis=1)
        r = float(np.corrcoef(envelope, fitted)[0, 1]) if np.std(fitted) > 0 else float("nan")
        out[channel] = {"muscles": names, "r": r, "basis": emg["basis"].get(channel, "")}
    return out


def _load_folder(request: FitRequest, description: ModelDescription) -> Trial:
    coords = fit_coordinates(description)
    rotational = {c.name: c.motion_type == "rotational" for c in description.coordinates}
    from srs_drake.musculoskeletal.plant import load_model

    return load_opensim_trial(request.trial, description.muscle_names, coords, rotational,
                              files=request.files, model=load_model(request.model))


def consistency_check(problem: ActivationProblem, solution: FitSolution) -> dict:
    """Forward-simulate the muscles along the optimized MTU lengths at the found
    activations and compare with the collocation's tendon forces and torques."""
    steady = problem.options.onset in ("steady", "free")  # start from the collocation
    accuracy = muscle_simulation.ACCURACY
    forces = simulate_muscles(
        problem.p, solution.activations, solution.times, solution.mtu_length,
        accuracy=accuracy,
        initial_force=solution.normalized_tendon_force[0] if steady else None,
        reference=solution.srs_reference if steady else None)
    torques = np.array([problem.arms[j].T @ forces[j] for j in range(problem.M)])

    def rel_rms(a, b):
        return float(np.sqrt(np.mean((a - b) ** 2)) / max(np.sqrt(np.mean(b ** 2)), 1e-12))

    return {"tendon_force_relative_rms": rel_rms(forces, solution.tendon_force),
            "torque_relative_rms": rel_rms(torques, solution.torques),
            "method": f"{muscle_simulation.method(accuracy)} along the optimized MTU lengths"}


def run_fit(request: FitRequest, progress=None) -> FitOutcome:
    # The options first: a bad one is refused before any trial is loaded or simulated.
    if not (math.isfinite(request.length_tolerance_mm) and request.length_tolerance_mm > 0):
        raise SrsDrakeError(f"length_tolerance_mm (--length-tolerance-mm) must be positive, "
                            f"got {shown(request.length_tolerance_mm)}")
    if request.weight is not None and not (math.isfinite(request.weight)
                                           and request.weight >= 0):
        raise SrsDrakeError(f"weight must be a non-negative number, got "
                            f"{shown(request.weight)}")
    options = FitOptions(window=request.window, srs=request.srs,
                         tendon_stiffness_scale=request.tendon_stiffness_scale,
                         start=request.start, max_activation=request.max_activation,
                         onset=request.resolved_onset,
                         mtu_length_tolerance=request.length_tolerance_mm * 1e-3,
                         activations=request.activations, knot_interval=request.mesh_interval,
                         activation_dynamics=request.activation_dynamics)
    solver = request.resolved_solver
    if solver not in SOLVERS:
        raise SrsDrakeError(f"unknown solver {solver!r}; use {', '.join(SOLVERS)}")
    if solver == "reduced" and (options.activation_dynamics or options.onset == "free"):
        raise SrsDrakeError("--solver reduced has no activation dynamics and needs an "
                            "isometric or steady onset; use snopt or ipopt")
    if request.identify is not None:
        if request.identify not in IDENTIFIABLE:
            raise SrsDrakeError(f"--identify {request.identify}: unknown parameter; use "
                                f"{', '.join(IDENTIFIABLE)}")
        if options.time_varying or not request.srs:
            raise SrsDrakeError(f"--identify {request.identify} needs constant activations "
                                "and the SRS model (no --no-srs)")
    description = load_model_description(request.model)
    from srs_drake.musculoskeletal.plant import load_model

    load_model(request.model)  # a model folder Drake cannot parse is refused before any work
    trial = load_trial(request, description)
    problem = ActivationProblem(trial, description.muscle_parameters, options)
    if trial.kinematics and not trial.synthetic:
        from srs_drake.fit.checks import check_trial_against_model
        from srs_drake.musculoskeletal.plant import load_model

        problem.warnings.extend(check_trial_against_model(trial, load_model(request.model)))
    if request.weight is None:
        tradeoff = sweep(problem, progress=progress, solver=solver)
        solution = tradeoff.chosen
    else:
        tradeoff = None
        solution = problem.solve(request.weight, solver=solver)
    if request.identify is not None:
        from srs_drake.fit.identify import identify

        solution = identify(problem, solution, request.identify, solver=solver,
                            progress=progress)
    consistency = consistency_check(problem, solution) if request.check_consistency else None
    return FitOutcome(request, trial, problem, solution, tradeoff, consistency)


def model_legs(model: str) -> str:
    """What the model's muscles stand for: one leg, or two legs in one (forces doubled)."""
    scale = load_model_description(model).meta.get("options", {}).get("force_scale", {})
    if scale.get("*") == 2.0:
        return ("two legs in one: muscle forces and leg masses doubled (fit whole-body "
                "torques; for one leg's ID torques use a one-leg model)")
    return "one leg: muscle forces as in the OpenSim model"


BOUND_TOLERANCE = 1e-6  # activation, and mm of MTU-length offset


def active_bounds(outcome: FitOutcome) -> dict[str, list[str]]:
    """Per muscle, the bounds its solution sits on (within ``BOUND_TOLERANCE``):
    ``activation at minimum``/``maximum``, ``MTU length +tol``/``-tol``."""
    s, problem = outcome.solution, outcome.problem
    a_min = np.asarray(problem.p.min_activation, dtype=float)
    a_max = problem.options.max_activation
    tol_mm = problem.options.mtu_length_tolerance * 1e3
    out: dict[str, list[str]] = {}
    a = s.activations if s.activations.ndim == 2 else s.activations[None, :]
    knots = a.shape[0]
    for i, m in enumerate(outcome.trial.muscles):
        found = []
        low = int(np.sum(a[:, i] <= a_min[i] + BOUND_TOLERANCE))
        high = int(np.sum(a[:, i] >= a_max - BOUND_TOLERANCE))
        where = (lambda n: "") if knots == 1 else (lambda n: f" at {n} of {knots} knots")
        if low:
            found.append(f"activation at its minimum {a_min[i]:g}{where(low)}")
        if high:
            found.append(f"activation at the maximum {a_max:g}{where(high)}")
        if s.mtu_offset_mm[i] >= tol_mm - BOUND_TOLERANCE:
            found.append(f"MTU length +{tol_mm:g} mm from the recording")
        if s.mtu_offset_mm[i] <= -tol_mm + BOUND_TOLERANCE:
            found.append(f"MTU length -{tol_mm:g} mm from the recording")
        if found:
            out[m] = found
    return out


def summary(outcome: FitOutcome) -> dict:
    s, trial = outcome.solution, outcome.trial
    rmse = {c: float(v) for c, v in zip(trial.coordinates, s.rmse)}
    rmse["mean"] = float(np.mean(s.rmse))
    out = {
        "trial": trial.label,
        "synthetic": trial.synthetic,
        "trial_description": trial.description,
        "trial_torques": trial.torque_label,
        "trial_files": trial.meta.get("files"),
        "window_s": [float(outcome.problem.times[0]), float(outcome.problem.times[-1])],
        "model": outcome.request.model,
        "model_legs": model_legs(outcome.request.model),
        "request": dataclasses.asdict(outcome.request),
        "rmse_nm": rmse,
        "weight": s.weight,
        "weight_units": "N^2 m^2 s (SPEC 5 objective)",
        "picked_by": "trade-off curvature" if outcome.tradeoff else "given",
        "curve_set": outcome.problem.p.curve_set,
        "status": s.status,
        "solver": s.solver_report(),
        "activations_form": outcome.problem.options.activations,
        "activation_dynamics": outcome.problem.options.activation_dynamics,
        "mesh_interval_s": outcome.problem.h,
        "effort_term": (("integral of sum e^2 dt (excitations)" if s.excitations is not None
                    else "integral of sum a^2 dt") if s.time_varying else "sum a^2"),
        "srs_onset": ("the SRS element scales with the activation at the window's start and "
                      "its reference is the fiber length there, as in the forward "
                      "simulations (SPEC 2.3)") if outcome.request.srs else None,
        "mean_activation": float(np.mean(s.activations)),
        "activations": dict(zip(trial.muscles, (s.activations.mean(axis=0) if s.time_varying
                                                else s.activations).tolist())),
        "mtu_length_offsets_mm": dict(zip(trial.muscles, s.mtu_offset_mm.tolist())),
        "min_tendon_force_N": dict(zip(trial.muscles, s.min_tendon_force.tolist())),
        "bounds": {"activation": [float(np.min(outcome.problem.p.min_activation)),
                                  outcome.problem.options.max_activation],
                   "mtu_length_tolerance_mm": outcome.problem.options.mtu_length_tolerance
                   * 1e3},
        "active_bounds": active_bounds(outcome),
        "onset": outcome.problem.options.onset,
        "warnings": list(outcome.problem.warnings),
        "tracking_cost": s.tracking_cost,
        "effort": s.effort,
        "consistency": outcome.consistency,
    }
    if s.time_varying:
        out["activations"] = {"mean": out["activations"],
                              "max": dict(zip(trial.muscles, s.activations.max(axis=0).tolist())),
                              "file": "activations.csv (time and one column per muscle)"}
    if s.identified:
        out["identified"] = {k: v for k, v in s.identified.items() if k != "profile"}
        out["identified"]["profile_file"] = "srs_gamma_profile.csv"
    if s.time_varying and trial.meta.get("emg"):
        out["emg_correlation"] = emg_correlations(s, trial.meta["emg"], trial.muscles)
    truth = trial.meta.get("true_activations_over_time")
    if s.time_varying and truth is not None:
        out["true_activations_rms_error"] = _rms_against_truth(s, truth, trial.muscles)
    if outcome.tradeoff:
        t = outcome.tradeoff
        # Counts by what each solver did (tradeoff module doc): every point's reduced-space
        # Levenberg-Marquardt solve; SNOPT on the pick only.
        out["tradeoff"] = {"points": len(t.solutions),
                           "reduced_converged": len(t.solutions) - len(t.failed),
                           "failed": [{"weight": f.weight, "status": f.status}
                                      for f in t.failed],  # the reduced solve's status
                           "snopt_certified": len(t.certified),
                           "snopt_certified_weights": [c.weight for c in t.certified],
                           "sweep_seconds": t.sweep_seconds,
                           "pick_certification_seconds": t.pick_seconds}
    if "true_activations" in trial.meta:
        out["true_activations"] = trial.meta["true_activations"]
    return out


def _rms_against_truth(s: FitSolution, truth: dict, muscles) -> dict:
    """Per muscle, the RMS difference over the knots between the fitted activations and the
    simulation's (a consistency check: the trial was made by the package's own model)."""
    t, a = np.asarray(truth["time"]), np.asarray(truth["activations"])
    ref = np.column_stack([np.interp(s.times, t, a[:, n]) for n in range(a.shape[1])])
    rms = np.sqrt(np.mean((s.activations - ref) ** 2, axis=0))
    return {"kind": "consistency check (trial made by the package's own model)",
            **dict(zip(muscles, rms.tolist())), "max": float(rms.max())}


def _cell(value):
    """A CSV cell: text as is, booleans as 0/1, None as empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return float(value)
    return value


def _csv(columns: dict[str, np.ndarray | list]) -> str:
    names = list(columns)
    lines = [",".join(names)]
    for row in zip(*(columns[n] for n in names)):
        lines.append(",".join(v if isinstance(v, str) else f"{float(v):.10g}" for v in row))
    return "\n".join(lines) + "\n"


def fit_figure(outcome: FitOutcome) -> Figure:
    s, trial = outcome.solution, outcome.trial
    K = len(trial.coordinates)
    fig = Figure(figsize=(4.0 * K, 3.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, K))
    for k, (ax, c) in enumerate(zip(axes, trial.coordinates)):
        t = (s.times - s.times[0]) * 1e3
        ax.plot(t, s.id_torques[:, k], "k-", label=trial.torque_label)
        ax.plot(t, s.torques[:, k], "r--", label="muscles (fit)")
        ax.set_title(f"{c} (RMSE {s.rmse[k]:.3f} N m)", fontsize=9)
        ax.set_xlabel("time [ms]")
        ax.grid(True, lw=0.3)
    axes[0].set_ylabel("joint torque [N m]")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{trial.label}: {'SRS' if outcome.request.srs else 'no SRS'}, kT "
                 f"x{outcome.request.tendon_stiffness_scale:g}, w = {s.weight:.3g}; curves "
                 f"{outcome.problem.p.curve_set}")
    return fig


def tradeoff_figure(tradeoff: TradeOff, title: str) -> Figure:
    fig = Figure(figsize=(5.5, 4.2), layout="constrained")
    ax = fig.subplots()
    rows = tradeoff.table()
    x = [r["effort"] for r in rows]
    y = [r["rmse_mean_Nm"] for r in rows]
    ax.loglog(x, y, "o-", ms=4)
    p = rows[tradeoff.pick]
    ax.loglog([p["effort"]], [p["rmse_mean_Nm"]], "r*", ms=14,
              label=f"pick: w = {p['weight']:.3g}")
    ax.set_xlabel("effort, sum of squared activations [-]")
    ax.set_ylabel("tracking error, mean torque RMSE [N m]")
    ax.grid(True, which="both", lw=0.3)
    ax.legend()
    ax.set_title(title, fontsize=9)
    return fig


def activations_figure(outcome: FitOutcome) -> Figure:
    """Fitted activations over time, one panel per muscle (EMG beside where the trial has
    it: ``trial.meta["emg"]`` = {"time", "channels": {muscle: envelope}})."""
    s, trial = outcome.solution, outcome.trial
    n = len(trial.muscles)
    cols = min(n, 6)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(2.6 * cols, 1.9 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False)).ravel()
    emg = trial.meta.get("emg") or {}
    truth = trial.meta.get("true_activations_over_time")
    t = s.times
    for i, (ax, m) in enumerate(zip(axes, trial.muscles)):
        if truth is not None:
            ax.plot(truth["time"], np.asarray(truth["activations"])[:, i], "k--", lw=0.8,
                    label="simulated (the trial's own)")
        ax.plot(t, s.activations[:, i], "r-", lw=1.2, label="fit")
        if s.excitations is not None:
            ax.plot(t, s.excitations[:, i], "r:", lw=0.8, label="excitation")
        if m in emg.get("channels", {}):
            env = np.asarray(emg["channels"][m], dtype=float)
            scale = float(np.max(s.activations[:, i])) / max(float(np.max(env)), 1e-12)
            ax.plot(emg["time"], env * scale, "k-", lw=0.8, label="EMG (scaled to fit's peak)")
        ax.set_title(m, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    axes[0].legend(fontsize=6)
    fig.supxlabel("time [s]", fontsize=8)
    fig.supylabel("activation", fontsize=8)
    fig.suptitle(f"{trial.label}: time-varying activations, "
                 f"{'SRS' if outcome.request.srs else 'no SRS'}, w = {s.weight:.3g}",
                 fontsize=9)
    return fig


def profile_figure(identified: dict, title: str) -> Figure:
    rows = identified["profile"]
    fig = Figure(figsize=(5.5, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.semilogy([r["srs_gamma"] for r in rows], [r["objective"] for r in rows], "o-", ms=4)
    low, high = identified["srs_gamma_interval"]
    ax.axvspan(low, high, color="0.85",
               label=f"cost within {identified['interval_fraction']:.0%} of its minimum")
    ax.axvline(identified["srs_gamma"], color="r",
               label=f"identified {identified['srs_gamma']:.4g}")
    ax.axvline(identified["nominal_srs_gamma"], color="k", ls="--",
               label=f"model's {identified['nominal_srs_gamma']:.4g}")
    ax.set_xlabel("SRS gain gamma [-]")
    ax.set_ylabel("optimal objective [N^2 m^2 s]")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: profile at w = {identified['weight']:.3g}", fontsize=9)
    return fig


def write_fit_outputs(outcome: FitOutcome, out_dir: Path) -> dict[str, Path]:
    out_dir = Path(out_dir)
    s, trial = outcome.solution, outcome.trial
    paths = {"activations": out_dir / "activations.csv", "torques": out_dir / "torques.csv",
             "summary": out_dir / "summary.json", "fit": out_dir / "fit.png"}
    torques = {"time": s.times}
    for k, c in enumerate(trial.coordinates):
        torques[f"{c}_id_Nm"] = s.id_torques[:, k]
        torques[f"{c}_sim_Nm"] = s.torques[:, k]
    figures = {"fit": fit_figure(outcome)}
    if s.time_varying:
        texts = {"activations": _csv({"time": s.times, **dict(zip(trial.muscles,
                                                                   s.activations.T))})}
        paths["tendon_forces"] = out_dir / "tendon_forces.csv"
        texts["tendon_forces"] = _csv({"time": s.times, **{
            f"{m}_N": f for m, f in zip(trial.muscles, s.tendon_force.T)}})
        if s.excitations is not None:
            paths["excitations"] = out_dir / "excitations.csv"
            texts["excitations"] = _csv({"time": s.times, **dict(zip(trial.muscles,
                                                                      s.excitations.T))})
        paths["activations_png"] = out_dir / "activations.png"
        figures["activations_png"] = activations_figure(outcome)
    else:
        texts = {"activations": _csv({"muscle": list(trial.muscles),
                                      "activation": s.activations})}
    texts["torques"] = _csv(torques)
    if s.identified:
        paths["profile_csv"] = out_dir / "srs_gamma_profile.csv"
        paths["profile_png"] = out_dir / "srs_gamma_profile.png"
        rows = s.identified["profile"]
        texts["profile_csv"] = _csv({k: [_cell(r[k]) for r in rows] for k in rows[0]})
        figures["profile_png"] = profile_figure(s.identified, trial.label)
    if outcome.tradeoff:
        paths["tradeoff_csv"] = out_dir / "tradeoff.csv"
        paths["tradeoff_png"] = out_dir / "tradeoff.png"
        rows = outcome.tradeoff.table()
        texts["tradeoff_csv"] = _csv({k: [_cell(r[k]) for r in rows] for k in rows[0]})
        figures["tradeoff_png"] = tradeoff_figure(
            outcome.tradeoff, f"{trial.label}; curves {outcome.problem.p.curve_set}")
    data = summary(outcome)
    data["versions"] = provenance.versions()
    data["command"] = provenance.command_line()
    for key, text in texts.items():
        provenance.write_text(paths[key], text)
    for key, fig in figures.items():
        provenance.save_figure(fig, paths[key], dpi=120)
    provenance.write_json(paths["summary"], data)
    return paths


def read_activations(path: str | Path, muscles) -> np.ndarray:
    """Activations from an ``activations.csv`` (header ``muscle,activation``, one row per
    muscle, as ``srs-drake fit`` writes it), in ``muscles`` order. Every muscle exactly
    once, no other names, each value in [0, 1]; errors name the file, line and muscle."""
    path = Path(path)
    text = read_text(path, "activations file")
    lines = [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip()]
    header = [h.strip().lower() for h in next(csv.reader([lines[0][1]]))] if lines else []
    if header[:1] == ["time"]:
        raise SrsDrakeError(f"{path}: a table of time-varying activations (a 'time' column, "
                            "as 'srs-drake fit --activations time-varying' writes it); "
                            "constant activations are needed here (header "
                            "'muscle,activation', 'srs-drake fit' with constant activations)")
    if header != ["muscle", "activation"]:
        found = f" (found {lines[0][1][:40]!r}; columns are separated by commas)" \
            if lines and (";" in lines[0][1] or "\t" in lines[0][1]) else ""
        raise SrsDrakeError(f"{path}: expected the header 'muscle,activation'{found}")
    values: dict[str, float] = {}
    for number, line in lines[1:]:
        fields = [f.strip() for f in next(csv.reader([line]))]
        if len(fields) != 2:
            raise SrsDrakeError(f"{path}: line {number}: expected 'muscle,activation', got "
                                f"{len(fields)} fields")
        name, value = fields
        if name in values:
            raise SrsDrakeError(f"{path}: line {number}: muscle {name!r} is listed twice")
        try:
            values[name] = float(value)
        except ValueError:
            raise SrsDrakeError(f"{path}: line {number}: {value!r} is not a number") from None
        if not (math.isfinite(values[name]) and 0.0 <= values[name] <= 1.0):
            raise SrsDrakeError(f"{path}: line {number}: activation of {name!r} must be in "
                                f"[0, 1], got {value}")
    unknown = [m for m in values if m not in muscles]
    if unknown:
        raise SrsDrakeError(f"{path}: unknown muscle {unknown[0]!r}; the model's muscles: "
                            f"{', '.join(muscles)}")
    missing = [m for m in muscles if m not in values]
    if missing:
        raise SrsDrakeError(f"{path}: no activation for muscle {missing[0]!r}")
    return np.array([values[m] for m in muscles])
