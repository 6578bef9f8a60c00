"""The ``srs-drake sweep`` and ``srs-drake sweep-plot`` commands (``srs_drake.cli``)."""

from __future__ import annotations

from pathlib import Path

from srs_drake.cli_options import add_integrator_arguments, integrator_options
from srs_drake.errors import SrsDrakeError
from srs_drake.sweep.cells import SAMPLE_PERIOD


def add_sweep_commands(sub) -> None:
    """Add both commands to the ``srs-drake`` subparsers."""
    _add_sweep(sub)
    _add_sweep_plot(sub)


def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep", help="perturbation cells over a grid or a random design, on Dask",
        description="Forward perturbation simulations over a grid of parameters (the "
        "product of every --param NAME=v1,v2,...) or a Latin-hypercube design (--sample N "
        "with --param NAME=lo:hi), on a local Dask cluster or an existing one. Rows are "
        "written to DIR/results.parquet and DIR/results.csv as cells finish (a cell is "
        "counted once its row is on disk); running the same command again finishes an "
        "interrupted sweep, or one whose cluster went away (its scheduler, or every worker "
        "for 20 s: the sweep then stops with one error line). One sweep at a time writes "
        "into a folder.")
    p.add_argument("--param", action="append", required=True, metavar="NAME=VALUES",
                   help="a parameter and its values (v1,v2,...) or range (lo:hi); "
                   "repeatable. Names: srs_gamma, srs_delta, tendon_stiffness_scale, "
                   "activation_scale, peak_acceleration [m/s^2], peak_velocity [m/s], "
                   "excursion [m], direction, model, feedback_gain_scale, feedback_delay "
                   "[s] (these two with --feedback)")
    p.add_argument("--sample", type=int, metavar="N",
                   help="N Latin-hypercube points over the ranges (instead of a grid)")
    p.add_argument("--seed", type=int, default=0, help="seed of --sample (default 0)")
    p.add_argument("--duration", type=float, default=0.1, metavar="SECONDS",
                   help="simulated time of every cell (default 0.1 s)")
    p.add_argument("--no-srs", action="store_true", help="plain Hill muscles in every cell")
    p.add_argument("--feedback", metavar="GAINS.json|default",
                   help="delayed COM feedback in every cell (as perturb --feedback)")
    p.add_argument("--sample-period", type=float, default=SAMPLE_PERIOD, metavar="SECONDS",
                   help="the sampling of each cell's response for its measures (default "
                   "5 ms; perturb samples every 1 ms; the angle changes at 50 and 100 ms do "
                   "not depend on it)")
    add_integrator_arguments(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="local Dask workers (default: the number of cores)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask scheduler, e.g. tcp://host:8786 (refused "
                       "unless it accepts a connection within 10 s and answers as a Dask "
                       "scheduler within 5 s more)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run the failed cells of an earlier run again (not the ones that "
                   "fell: a physical outcome is a result)")
    p.add_argument("--out", type=Path, default=Path("results/sweep"), help="output folder")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a sweep of another design in --out (without it, refused; "
                   "a sweep that is running is never replaced)")
    p.set_defaults(func=_run_sweep, incremental=True)  # its folder is its own: store.py


def _run_sweep(args) -> int:
    from srs_drake.sweep.design import grid, parse_params, sample
    from srs_drake.sweep.plot import sweep_figure
    from srs_drake.sweep.run import run_sweep

    values, ranges = parse_params(args.param)
    if args.sample is None and ranges:
        raise SrsDrakeError(f"--param {next(iter(ranges))}: a range needs --sample N")
    if args.workers is not None and args.workers < 1:
        raise SrsDrakeError(f"--workers {args.workers}: at least 1")
    cells = sample(ranges, args.sample, args.seed, values) if args.sample is not None \
        else grid(values)
    from srs_drake.musculoskeletal.model_files import load_model_description
    from srs_drake.perturbation.simulate import PerturbationOptions

    for model in values.get("model", []):
        load_model_description(model)  # an unknown model is refused before any cell runs
    base = {"duration": args.duration, "srs": not args.no_srs,
            "sample_period": args.sample_period}
    if args.feedback is not None:
        base["feedback"] = args.feedback
    base.update(integrator_options(args))
    for cell in cells:  # every cell's options are checked before any runs
        PerturbationOptions(**{**base, **cell})
    if args.feedback not in (None, "default"):  # a gains file is read before any cell runs
        from srs_drake.perturbation.feedback_gains import load_feedback_gains

        for model in values.get("model", ["standing2d"]):
            load_feedback_gains(Path(args.feedback),
                                load_model_description(model).muscle_names)
    parameters = [*values, *ranges]
    report = run_sweep(cells, parameters, args.out, base=base, workers=args.workers,
                       scheduler=args.scheduler, overwrite=args.overwrite,
                       retry_failed=args.retry_failed)
    print(f"{report.cells} cells: {report.done} done, {report.fell} fell, {report.failed} "
          f"failed, {report.resumed} from the earlier run; {report.ran} ran in "
          f"{report.wall_seconds:.1f} s ({report.cells_per_second:.2f} cells/s on "
          f"{report.workers} workers, {report.scheduler})")
    from srs_drake import provenance
    from srs_drake.sweep import store

    rows = store.read_rows(args.out)
    numeric = [p for p in parameters if p not in ("direction", "model")]
    written = [args.out / store.PARQUET, args.out / store.CSV, args.out / store.SUMMARY]
    ok = [r for r in rows if r["status"] == "ok"]
    if ok and numeric:  # the figure of the first two parameters, at the last report time
        x = numeric[0]
        y = numeric[1] if len(numeric) > 1 else next((p for p in parameters if p != x), None)
        metric = sorted(k for k in ok[0] if k.startswith("max_abs_angle_change_deg."))[-1]
        written.append(args.out / f"{metric}.png")
        provenance.save_figure(sweep_figure(rows, parameters, x, metric, y), written[-1],
                               dpi=110)
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _add_sweep_plot(sub) -> None:
    p = sub.add_parser("sweep-plot", help="a figure of a sweep's results",
                       description="Heat map (two parameters on a grid) or line family of a "
                       "measure of a sweep folder.")
    p.add_argument("folder", type=Path, help="the sweep's --out folder")
    p.add_argument("--x", required=True, help="parameter on the x axis")
    p.add_argument("--y", help="second parameter (heat map rows or one line each)")
    p.add_argument("--metric", default="max_abs_angle_change_deg.0.1",
                   help="a measure column (default max_abs_angle_change_deg.0.1)")
    p.add_argument("--relative-to", metavar="NAME=VALUE",
                   help="divide by the cell with this parameter value (e.g. srs_gamma=0)")
    p.add_argument("--figure", type=Path, help="output file (default: FOLDER/<metric>.png)")
    p.set_defaults(func=_run_sweep_plot)


def _run_sweep_plot(args) -> int:
    import json

    from srs_drake import provenance
    from srs_drake.sweep import store
    from srs_drake.sweep.plot import sweep_figure

    design_file = args.folder / store.DESIGN
    if not design_file.is_file():
        raise SrsDrakeError(f"{args.folder}: not a sweep folder (no {store.DESIGN})")
    from srs_drake.text_files import read_text

    try:
        design = json.loads(read_text(design_file, f"sweep's {store.DESIGN}",
                                      max_bytes=store.DESIGN_BYTES))
        parameters = design["design"]["parameters"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise SrsDrakeError(f"{design_file}: not a sweep design ({type(err).__name__}: "
                            f"{err})") from None
    rows = store.read_rows(args.folder)
    figure = sweep_figure(rows, parameters, args.x, args.metric, args.y, args.relative_to)
    path = args.figure or args.folder / (
        f"{args.metric}_by_{args.x}" + (f"_and_{args.y}" if args.y else "")
        + (f"_relative_to_{args.relative_to.replace('=', '_')}" if args.relative_to else "")
        + ".png")
    provenance.save_figure(figure, path, dpi=110)
    print(f"wrote {path}")
    return 0
