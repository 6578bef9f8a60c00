"""The ``srs-drake`` command line."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from srs_drake import __version__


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
    print(f"wrote {paths['csv']}, {paths['png']}, {paths['json']} ({wall:.2f} s)")
    return 0


def _add_study(sub) -> None:
    p = sub.add_parser("study", help="run every analysis and write a report",
                       description="Run every analysis of the package on the built-in default "
                       "model and write DIR/report.md with its figures and key numbers.")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (results)")
    p.add_argument("--low-activation", type=float, default=0.03,
                   help="the low activation of the stretch test (0.03)")
    p.set_defaults(func=_run_study)


def _run_study(args) -> int:
    from srs_drake.study import StudyOptions, run_study

    report = run_study(StudyOptions(out=args.out, low_activation=args.low_activation))
    print(f"wrote {report}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="srs-drake",
        description="Hill-type muscles with short-range stiffness (SRS) on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"srs-drake {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_stretch(sub)
    _add_study(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:
        print(f"srs-drake {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
