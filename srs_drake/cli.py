"""The ``srs-drake`` command line."""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

from srs_drake import __version__
from srs_drake.cli_options import add_integrator_arguments, integrator_options
from srs_drake.errors import SrsDrakeError
from srs_drake.process_end import (
    CLOSED_PIPE_STATUS,
    ClosedPipeGuard,
    causes,
    import_drake_with_stop_signals_held,
    install_signal_handlers,
    interrupted,
    stdout_closed,
)
from srs_drake.sweep.commands import add_sweep_commands


def _add_stretch(sub) -> None:
    p = sub.add_parser(
        "stretch",
        help="ramp-and-hold stretch of one muscle-tendon unit, with and without SRS",
        description="Stretch test (SPEC section 6): static equilibrium with the fiber at its "
        "optimal length, then a constant-speed MTU stretch and a hold.",
    )
    p.add_argument("--muscle", default="soleus_r", help="built-in muscle (default soleus_r)")
    p.add_argument("--activation", type=float, default=0.1, help="constant activation (0.1)")
    p.add_argument("--speed", type=float, action="append", metavar="S",
                   help="MTU stretch speed in optimal fiber lengths per second; repeatable "
                   "(default 0.8 and 0.4)")
    p.add_argument("--ramp-duration", type=float, default=0.05, metavar="SECONDS",
                   help="ramp duration in s (0.05)")
    p.add_argument("--hold", type=float, default=0.1, metavar="SECONDS",
                   help="hold duration in s (0.1)")
    p.add_argument("--no-srs", action="store_true", help="run only without SRS")
    p.add_argument("--out", type=Path, default=Path("results/stretch"),
                   help="output folder (results/stretch)")
    _add_overwrite(p)
    p.set_defaults(func=_run_stretch)


def _run_stretch(args) -> int:
    from srs_drake.muscle.table import builtin_muscles
    from srs_drake.stretch import StretchProtocol, run_stretch_protocol, summarize
    from srs_drake.stretch_output import write_stretch_outputs

    parameters = builtin_muscles([args.muscle])
    protocol = StretchProtocol(
        muscle=args.muscle,
        activation=args.activation,
        speeds=tuple(args.speed) if args.speed else StretchProtocol.speeds,
        ramp_duration=args.ramp_duration,
        hold=args.hold,
        with_srs=not args.no_srs,
    )
    start = time.perf_counter()
    result = run_stretch_protocol(protocol, parameters)
    wall = time.perf_counter() - start
    paths = write_stretch_outputs(result, args.out, wall_seconds=wall)
    print(f"{'srs':>3} {'speed':>6} {'F0 [N]':>8} {'ratio@ramp':>10} {'stretch@ramp':>12} "
          f"{'crosses delta':>13}")
    for r in summarize(result):
        crossing = (f"{r['crossing_time_s'] * 1e3:.1f} ms" if r["crossing_time_s"] is not None
                    else "no")
        print(f"{int(r['srs']):>3} {r['speed_lM0_per_s']:>6g} "
              f"{r['pre_stretch_tendon_force_N']:>8.1f} {r['force_ratio_end_of_ramp']:>10.3f} "
              f"{r['fiber_stretch_end_of_ramp']:>12.5f} {crossing:>13}")
    print(f"wrote {_names(args, paths.values())} ({wall:.2f} s)")
    return 0


def _add_perturb(sub) -> None:
    p = sub.add_parser("perturb", help="platform perturbation of the standing model",
                       description="Forward simulation of a support-surface translation of the "
                       "standing2d model at constant baseline activations (SPEC 4), or with "
                       "delayed COM feedback to the muscles (--feedback).")
    p.add_argument("--direction", default="backward",
                   help="forward or backward platform translation (default backward)")
    p.add_argument("--no-srs", action="store_true", help="plain Hill muscles (gamma = 0)")
    p.add_argument("--tendon-stiffness-scale", type=float, default=1.0, metavar="X",
                   help="multiply every tendon's stiffness kT (default 1)")
    p.add_argument("--duration", type=float, default=0.1, metavar="SECONDS",
                   help="simulated time after onset (default 0.1 s)")
    p.add_argument("--srs-gamma", type=float, metavar="GAMMA",
                   help="SRS stiffness gamma of every muscle (default: SPEC 2.3's "
                   "0.208 x 1350 = 280.8)")
    p.add_argument("--srs-delta", type=float, metavar="DELTA",
                   help="SRS elastic limit delta in optimal fiber lengths (default 7.7/1350)")
    p.add_argument("--platform", type=Path, metavar="FILE",
                   help="measured platform motion (CSV or .mot: time and position, velocity "
                   "or acceleration) instead of the designed ramp-and-hold")
    p.add_argument("--activations", type=Path, metavar="CSV",
                   help="baseline activations (muscle,activation), e.g. from srs-drake fit, "
                   "instead of the least-effort balance")
    p.add_argument("--feedback", metavar="GAINS.json|default",
                   help="delayed COM feedback to the muscles' excitation (Welch and Ting "
                   "2008), with activation dynamics: 'default' (the package's gains) or a "
                   "gains file; every coordinate but the ankle is held (README: feedback)")
    p.add_argument("--feedback-gain-scale", type=float, default=1.0, metavar="X",
                   help="multiply every feedback gain (default 1)")
    p.add_argument("--feedback-delay", type=float, metavar="SECONDS",
                   help="feedback delay (default: the gains file's; 0.1 s for 'default')")
    p.add_argument("--hold", metavar="COORD[,COORD...]|none",
                   help="coordinates held still (exactly) during the run; default: with "
                   "--feedback every coordinate but the ankle, else none")
    add_integrator_arguments(p)
    p.add_argument("--figure", action="store_true",
                   help="also draw perturb.png (matplotlib; about a second more)")
    p.add_argument("--out", type=Path, default=Path("results/perturb"), help="output folder")
    _add_overwrite(p)
    p.set_defaults(func=_run_perturb)


def _run_perturb(args) -> int:
    from srs_drake.perturbation.output import format_summary, write_perturbation_outputs
    from srs_drake.perturbation.simulate import (
        PerturbationOptions,
        simulate_perturbation,
        summarize,
    )

    activations = None
    if args.activations:
        from srs_drake.fit.run import read_activations
        from srs_drake.musculoskeletal.model_files import load_model_description

        names = load_model_description("standing2d").muscle_names
        activations = tuple(read_activations(args.activations, names).tolist())
    options = PerturbationOptions(
        direction=args.direction, srs=not args.no_srs,
        tendon_stiffness_scale=args.tendon_stiffness_scale, duration=args.duration,
        platform=str(args.platform) if args.platform else "ramp", activations=activations,
        srs_gamma=args.srs_gamma, srs_delta=args.srs_delta, feedback=args.feedback,
        feedback_gain_scale=args.feedback_gain_scale, feedback_delay=args.feedback_delay,
        hold=_hold(args.hold), **integrator_options(args))
    result = simulate_perturbation(options)
    paths = write_perturbation_outputs(result, args.out, figure=args.figure)
    print(format_summary(summarize(result)))
    print(f"wrote {_names(args, paths.values())}")
    return 0


def _hold(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    if text.strip().lower() == "none":
        return ()
    names = tuple(n.strip() for n in text.split(","))
    if any(not n for n in names) or len(set(names)) != len(names):
        raise SrsDrakeError(f"--hold {text!r}: a comma-separated list of distinct coordinates "
                            "or 'none'")
    return names


def _add_fit(sub) -> None:
    p = sub.add_parser("fit", help="muscle activations that reproduce ID torques",
                       description="The activation problem (SPEC 5): direct collocation for "
                       "the activations that best reproduce a trial's inverse-dynamics "
                       "torques, constant over a short window after a perturbation or "
                       "time-varying over a whole trial, with a trade-off sweep over the "
                       "effort weight.")
    p.add_argument("--trial", default="synthetic-backward",
                   help="synthetic-forward, synthetic-backward (made by the package's own "
                   "model, SRS on), opensim-forward, opensim-backward (made by OpenSim 4.6, "
                   "no SRS), subject01-walk (real walking data of OpenSim's Gait2392 example; "
                   "with --model subject01_leg3d), moco-walk (OpenSim Moco's 3-D walking "
                   "example, right stance; with --model rajagopal_leg --onset steady), or a "
                   "folder of OpenSim files (ID .sto, "
                   "Muscle Analysis "
                   "_Length.sto and _MomentArm_<coord>.sto)")
    p.add_argument("--model", default="standing2d",
                   help="standing2d (two legs in one: muscle forces and leg masses doubled; "
                   "whole-body torques, the perturbation study), standing2d_one_leg (one leg: "
                   "per-leg ID torques such as OpenSim's), leg3d (gait2392 right leg), "
                   "subject01_leg3d (the scaled subject01 of OpenSim's Gait2392 example), "
                   "rajagopal_leg (right leg of OpenSim Moco's scaled Rajagopal walking "
                   "subject, wrapped paths) or a model folder")
    p.add_argument("--window", type=float, default=0.05, metavar="SECONDS",
                   help="window length (default 0.05 s)")
    p.add_argument("--start", type=float, default=None, metavar="SECONDS",
                   help="window start in the trial's time (default: its first sample)")
    p.add_argument("--id", default=None, metavar="FILE",
                   help="the Inverse Dynamics .sto of a folder trial (when it holds several)")
    p.add_argument("--lengths", default=None, metavar="FILE",
                   help="the Muscle Analysis _Length.sto of a folder trial")
    p.add_argument("--moment-arms", nargs="+", default=None, metavar="FILE",
                   help="the Muscle Analysis _MomentArm_<coordinate>.sto files of a folder "
                   "trial")
    p.add_argument("--ik", default=None, metavar="FILE",
                   help="the Inverse Kinematics .mot of a folder trial")
    p.add_argument("--activations", choices=("constant", "time-varying"),
                   default="constant",
                   help="constant: one activation per muscle for the window (default; the "
                   "first 50-100 ms after a perturbation, windows up to 0.5 s); "
                   "time-varying: one per muscle and knot (whole trials, windows up to 2 s)")
    p.add_argument("--mesh-interval", type=float, default=None, metavar="SECONDS",
                   help="collocation interval (default 0.001 s constant, 0.01 s "
                   "time-varying)")
    p.add_argument("--activation-dynamics", action="store_true",
                   help="time-varying only: excitations as controls through De Groote "
                   "2016's activation dynamics (15/60 ms); the effort is then of excitations")
    p.add_argument("--solver", choices=("reduced", "snopt", "ipopt"), default=None,
                   help="reduced: reduced-space Levenberg-Marquardt, SNOPT certifies its "
                   "optimum (the default wherever it applies: no activation dynamics, an "
                   "isometric or steady onset); snopt, ipopt: Drake's solver on the whole "
                   "DirectCollocation program from a cold start (snopt is the default "
                   "otherwise)")
    p.add_argument("--max-activation", type=float, default=None, metavar="A",
                   help="upper bound of the activations (default 0.3 constant, SPEC 5; 1 "
                   "time-varying; the lower bound is each muscle's minimum activation, 0.01)")
    p.add_argument("--onset", choices=("isometric", "steady", "free"), default=None,
                   help="state at the window's start: isometric fibers (default for constant "
                   "activations; quiet standing before a perturbation), steady tendon force, "
                   "fibers moving with the MTUs (walking and other moving trials; default for "
                   "time-varying activations), or free (as in MocoInverse; snopt or ipopt)")
    p.add_argument("--identify", choices=("srs_gamma",), default=None,
                   help="constant activations: also solve for this SRS parameter (bounded "
                   "[0, 2000]), with a profile of the optimal cost over it")
    p.add_argument("--length-tolerance-mm", type=float, default=0.5, metavar="MM",
                   help="how far the MTU lengths may move from the recording (default 0.5 mm)")
    p.add_argument("--no-srs", action="store_true", help="plain Hill muscles")
    p.add_argument("--tendon-stiffness-scale", type=float, default=1.0, metavar="X")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--weight", type=float, metavar="W",
                       help="one effort weight (N^2 m^2 s) instead of the sweep")
    group.add_argument("--tradeoff", action="store_true", help="sweep the weight (default)")
    p.add_argument("--out", type=Path, default=Path("results/fit"), help="output folder")
    _add_overwrite(p)
    p.set_defaults(func=_run_fit)


def _run_fit(args) -> int:
    from srs_drake.fit.run import FitRequest, run_fit, write_fit_outputs

    files = {"id": args.id, "lengths": args.lengths, "moment_arms": args.moment_arms,
             "ik": args.ik}
    request = FitRequest(trial=str(args.trial), model=args.model, window=args.window,
                         srs=not args.no_srs,
                         tendon_stiffness_scale=args.tendon_stiffness_scale,
                         weight=args.weight, start=args.start,
                         max_activation=args.max_activation, onset=args.onset,
                         length_tolerance_mm=args.length_tolerance_mm,
                         activations=args.activations, mesh_interval=args.mesh_interval,
                         activation_dynamics=args.activation_dynamics, solver=args.solver,
                         identify=args.identify,
                         files={k: v for k, v in files.items() if v} or None)
    outcome = run_fit(request, progress=lambda m: print(f"[srs-drake fit] {m}",
                                                        file=sys.stderr, flush=True))
    paths = write_fit_outputs(outcome, args.out)
    s = outcome.solution
    t = outcome.tradeoff
    if t is not None:
        print(f"trade-off: {len(t.solutions)} weights in {t.sweep_seconds:.3f} s, "
              f"{len(t.failed)} did not converge"
              + (" (" + ", ".join(f"w = {f.weight:.3g}: {f.status}" for f in t.failed) + ")"
                 if t.failed else "") + f"; pick certified in {t.pick_seconds:.3f} s")
    if s.solver == "reduced":
        snopt_words = (f"SNOPT exit {s.snopt.exit_code} ({s.snopt.exit_message}), "
                       f"{s.snopt.major_iterations} major iterations" if s.snopt
                       else "uncertified")
        print(f"trial {outcome.trial.label}: weight {s.weight:.4g}, {s.status}: reduced space "
              f"{s.reduced_status} in {s.reduced_iterations} iterations, {snopt_words}; "
              f"{s.solve_seconds:.3f} s for this point")
    else:
        r = s.report
        started = "from the cold start" if s.start == "cold" else f"started at {s.start}"
        print(f"trial {outcome.trial.label}: weight {s.weight:.4g}, {s.status}: {r.solver} "
              f"{started}, exit {r.exit_code} ({r.exit_message}), "
              f"{r.major_iterations} iterations; {s.solve_seconds:.3f} s for this point")
    if s.identified:
        ident = s.identified
        print(f"identified srs_gamma {ident['srs_gamma']:.4g} (interval "
              f"{ident['srs_gamma_interval'][0]:.4g} to {ident['srs_gamma_interval'][1]:.4g}, "
              f"cost within {ident['interval_fraction']:g} of its minimum)")
    import numpy as np

    print("torque RMSE [N m]: " + ", ".join(
        f"{c} {v:.4f}" for c, v in zip(outcome.trial.coordinates, s.rmse))
          + f", mean {float(np.mean(s.rmse)):.4f}")
    print(f"mean activation {float(np.mean(s.activations)):.4f}")
    from srs_drake.fit.run import active_bounds

    bounds = active_bounds(outcome)
    print(f"active bounds ({len(bounds)} of {len(outcome.trial.muscles)} muscles): "
          + ("; ".join(f"{m}: {', '.join(b)}" for m, b in bounds.items()) or "none"))
    print(f"wrote {_names(args, paths.values())}")
    return 0


def _add_study(sub) -> None:
    p = sub.add_parser("study", help="run every analysis and write a report",
                       description="Run every analysis of the package on the built-in default "
                       "model and write DIR/report.md with its figures and key numbers.")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (results)")
    _add_overwrite(p)
    p.add_argument("--low-activation", type=float, default=0.03,
                   help="the low activation of the stretch test (0.03)")
    p.add_argument("--quick", action="store_true",
                   help="the reduced plan: every section on fewer cells, for a check of "
                   "the code paths (about a minute; its numbers are not the study's)")
    p.set_defaults(func=_run_study)


def _run_study(args) -> int:
    from srs_drake.study import StudyOptions, run_study

    report = run_study(StudyOptions(out=args.out, low_activation=args.low_activation,
                                    quick=args.quick))
    print(f"wrote {_names(args, [report])}")
    return 0


def _assignments(items, what: str) -> dict[str, float]:
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep:
            raise SrsDrakeError(f"{what} {item!r}: expected NAME=VALUE")
        key = key.strip()
        if key in out:
            raise SrsDrakeError(f"{what} {item!r}: {key!r} is given twice")
        try:
            out[key] = float(value)
        except ValueError:
            raise SrsDrakeError(f"{what} {item!r}: {value!r} is not a number") from None
        if not math.isfinite(out[key]):
            raise SrsDrakeError(f"{what} {item!r}: the value must be finite")
    return out


def _add_import_osim(sub) -> None:
    p = sub.add_parser("import-osim", help="turn an OpenSim .osim model into an srs-drake model",
                       description="Read an OpenSim 4 model (no OpenSim needed) and write "
                       "DIR/model.sdf (Drake Parser), DIR/muscles.json and DIR/model.json.")
    p.add_argument("file", type=Path, help="the .osim file")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    _add_overwrite(p)
    p.add_argument("--name", help="model name (default: the file's stem)")
    p.add_argument("--root", default="ground",
                   help="ground (default), weld:<body> or platform:<body>")
    p.add_argument("--keep-bodies", nargs="+", metavar="BODY",
                   help="bodies to keep (default all); muscles on removed bodies are dropped")
    p.add_argument("--muscles", nargs="+", metavar="MUSCLE", help="muscles to keep")
    p.add_argument("--lock", action="append", metavar="COORD=DEG",
                   help="weld a coordinate at a value (deg, or m for translations); within "
                   "the coordinate's range unless --allow-out-of-range")
    p.add_argument("--allow-out-of-range", action="store_true",
                   help="accept --lock values outside the coordinates' ranges")
    p.add_argument("--mass-scale", action="append", metavar="BODY=X")
    p.add_argument("--force-scale", action="append", metavar="MUSCLE=X",
                   help="scale a muscle's max isometric force ('*' for all)")
    p.add_argument("--skip-unsupported", action="store_true",
                   help="leave out unsupported elements that do not shape the kept joints "
                   "(listed in a warning) instead of failing; a muscle whose path cannot be "
                   "represented is left out whole; a constraint on kept bodies is still an "
                   "error")
    p.set_defaults(func=_run_import_osim)


def _run_import_osim(args) -> int:
    import math

    from srs_drake.musculoskeletal.model_files import write_model_directory
    from srs_drake.osim.drake_model import BuildOptions, build_spec
    from srs_drake.osim.reader import read_osim

    name = args.name if args.name is not None else args.file.stem
    if not name.strip() or any(c in name for c in "/\\") or not name.isprintable():
        raise SrsDrakeError(f"--name {name!r}: a model name must be a non-empty printable name "
                            "without '/' or '\\' (it names the Drake model and the files)")
    osim = read_osim(args.file, skip_unsupported=args.skip_unsupported)  # warnings: main
    locks = {}
    for name, value in _assignments(args.lock, "--lock").items():
        if name not in osim.coordinates:
            raise SrsDrakeError(f"--lock: unknown coordinate {name!r} in {args.file.name}")
        rotational = osim.coordinates[name].motion_type == "rotational"
        locks[name] = math.radians(value) if rotational else value
    options = BuildOptions(
        name=name,
        root=args.root,
        keep_bodies=tuple(args.keep_bodies) if args.keep_bodies else None,
        muscles=tuple(args.muscles) if args.muscles else None,
        lock=locks,
        mass_scale=_assignments(args.mass_scale, "--mass-scale"),
        force_scale=_assignments(args.force_scale, "--force-scale"),
        allow_lock_out_of_range=args.allow_out_of_range,
    )
    spec = build_spec(osim, options)
    paths = write_model_directory(spec, osim, args.out, f"srs-drake import-osim {args.file.name}")
    _check_loads(args.out, args.file.name)
    print(f"wrote {_names(args, paths.values())}: {len(spec.links)} links, "
          f"{sum(j.coordinate is not None for j in spec.joints)} degrees of freedom, "
          f"{len(spec.muscles)} muscles")
    if spec.dropped_muscles:
        print(f"dropped {len(spec.dropped_muscles)} muscle(s) on removed bodies: "
              f"{', '.join(spec.dropped_muscles)}")
    for status in ("on removed bodies", "not enforced in the file"):
        names = [c["name"] for c in spec.constraints if c["status"].startswith(status)]
        if names:
            print(f"left out {len(names)} constraint(s) {status} (no effect on the model): "
                  f"{', '.join(names)}")
    for fit in spec.hinge_fits:
        print(f"{fit.joint}: fixed-axis hinge, child origin within "
              f"{fit.max_error_in_fit_range * 1e3:.2f} mm over the fit range "
              "(muscle geometry exact)")
    return 0


def _check_loads(folder: Path, source: str) -> None:
    """Load the staged model folder as a user would (Drake's parser, the plant, the muscle
    paths): a folder that does not load is never moved into place."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from srs_drake.musculoskeletal.paths import MusclePaths
    from srs_drake.musculoskeletal.plant import load_model

    def first_line(err) -> str:
        return (str(err).strip().splitlines() or [type(err).__name__])[0].replace(
            str(folder), "DIR")

    try:
        plant = MultibodyPlant(0.0)
        Parser(plant).AddModels(str(folder / "model.sdf"))
        plant.Finalize()
    except RuntimeError as err:
        raise SrsDrakeError(f"{source}: Drake refuses the model made from it "
                            f"({first_line(err)}); nothing was written") from None
    try:
        model = load_model(folder)
        MusclePaths(model.plant, model.description)
    except SrsDrakeError as err:
        raise SrsDrakeError(f"{source}: the model made from it does not load "
                            f"({first_line(err)}); nothing was written") from None


def _add_model_info(sub) -> None:
    p = sub.add_parser("model-info", help="bodies, joints, coordinates, muscles, total mass")
    p.add_argument("model", help="standing2d, leg3d, or a model folder")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_run_model_info)


def _run_model_info(args) -> int:
    import json

    from srs_drake.musculoskeletal.info import format_model_info, model_info
    from srs_drake.musculoskeletal.plant import load_model

    info = model_info(load_model(args.model))
    print(json.dumps(info, indent=2) if args.json else format_model_info(info))
    return 0


def _add_paths(sub) -> None:
    p = sub.add_parser("paths", help="MTU lengths and moment arms at a pose")
    p.add_argument("model", help="standing2d, leg3d, or a model folder")
    p.add_argument("--pose", nargs="+", action="extend", metavar="COORD=DEG", default=[],
                   help="coordinate values in deg (m for translations); others at defaults")
    p.add_argument("--allow-out-of-range", action="store_true",
                   help="accept --pose values outside the coordinates' ranges")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_run_paths)


def _run_paths(args) -> int:
    import json

    from srs_drake.musculoskeletal.info import format_path_table, parse_pose, path_table
    from srs_drake.musculoskeletal.plant import load_model

    model = load_model(args.model)
    table = path_table(model, parse_pose(model, args.pose, args.allow_out_of_range))
    if args.json:
        print(json.dumps({"mtu_length": table["mtu_length"], "moment_arm": table["moment_arm"],
                          "pose_rad_or_m": table["pose"]}, indent=2))
    else:
        print(format_path_table(table))
    return 0


def _add_overwrite(p) -> None:
    p.add_argument("--overwrite", action="store_true",
                   help="replace earlier results in --out as a whole (without it, a folder "
                   "of earlier results is refused)")


def _names(args, paths) -> str:
    """Written files as they will be named once the result set is in place."""
    final = getattr(args, "final_out", None)
    shown = []
    for path in paths:
        path = Path(path)
        try:
            shown.append(str(final / path.relative_to(args.out)) if final else str(path))
        except ValueError:
            shown.append(str(path))
    return ", ".join(shown)


class _Parser(argparse.ArgumentParser):
    """argparse with the package's one-line errors (exit status 2, as argparse's own)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="srs-drake",
        description="Hill-type muscles with short-range stiffness (SRS) on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"srs-drake {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an internal error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.commands = sub.choices
    _add_stretch(sub)
    _add_import_osim(sub)
    _add_model_info(sub)
    _add_paths(sub)
    _add_perturb(sub)
    _add_fit(sub)
    _add_study(sub)
    add_sweep_commands(sub)
    return parser


def _path_arguments(args) -> list:
    """Every argument that may name a file or folder (each string and path given)."""
    found = []
    for key, value in vars(args).items():
        if key in ("command", "func", "argv"):
            continue
        for item in value if isinstance(value, (list, tuple)) else [value]:
            if isinstance(item, (str, Path)) and str(item):
                found.append(item)
    return found


def _run(args) -> int:
    """The command, writing its results as one set when it has an ``--out``. First, a set
    that a crashed run left half-replaced at or above any path argument is made whole
    (``results.recover_paths``)."""
    from srs_drake import provenance, results

    results.recover_paths(_path_arguments(args))
    if getattr(args, "out", None) is None or getattr(args, "incremental", False):
        return args.func(args)  # no --out, or one that manages its own folder (sweep)
    command = provenance.command_argv(getattr(args, "argv", None))
    with results.result_set(args.out, command, args.overwrite) as staging:
        args.final_out, args.out = args.out, staging
        code = args.func(args)
        if code != 0:
            raise SrsDrakeError(f"{args.command} did not complete (status {code})")
    return code


def _warning_printer(command: str):
    """Warnings as one line each, ``srs-drake <command>: warning: <message>``."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"srs-drake {command}: warning: {message}", file=sys.stderr)

    return show


NO_DRAKE_COMMANDS = ("sweep-plot",)  # the others compute with Drake


def main(argv: Sequence[str] | None = None) -> int:
    """``srs-drake``: user errors as one line (exit 2), internal errors as one line with the
    way to see the traceback (exit 1), Ctrl-C as one line (exit 130), SIGTERM and SIGHUP
    the same way (exit 143 and 129); results as a set. A closed stdout (``| head``) is a
    normal end: quiet, exit 141 (``CLOSED_PIPE_STATUS``)."""
    guard = ClosedPipeGuard(sys.stdout)
    sys.stdout = guard
    restore_signals = install_signal_handlers()
    try:
        code = _main(argv)
        guard.flush()
    except BrokenPipeError:  # a write to stdout that did not pass through the guard
        if not stdout_closed():
            raise  # --debug's traceback of an internal error
        guard.closed()
        code = CLOSED_PIPE_STATUS
    finally:
        sys.stdout = guard.stream
        restore_signals()
    return CLOSED_PIPE_STATUS if guard.closed_pipe else code


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the command's own parser, with its name
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the manifest's command
    if args.command not in NO_DRAKE_COMMANDS:
        import_drake_with_stop_signals_held()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", UserWarning)
            warnings.showwarning = _warning_printer(args.command)
            return _run(args)
    except SrsDrakeError as err:
        print(f"srs-drake {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # Ctrl-C, SIGTERM, SIGHUP: exit 128 + the signal
        return interrupted(args.command, err)
    except Exception as err:  # noqa: BLE001 - the one place internal errors are reported
        if any(isinstance(e, KeyboardInterrupt) for e in causes(err)):
            return interrupted(args.command, err)  # e.g. an extension's import, interrupted
        if isinstance(err, BrokenPipeError) and stdout_closed():
            raise  # a normal end: main ends quietly
        if args.debug:
            raise
        print(f"srs-drake {args.command}: internal error: {type(err).__name__}: {err} "
              "(run 'srs-drake --debug ...' for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
