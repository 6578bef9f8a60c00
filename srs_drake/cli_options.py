"""Command-line options shared by several ``srs-drake`` commands (``perturb``, ``sweep``).

Kept free of heavy imports: the parsers are built for every command, ``--help`` included.
"""

from __future__ import annotations

import argparse

DEFAULT_INTEGRATOR = "radau5"  # as srs_drake.perturbation.integrate.RADAU5
DEFAULT_ACCURACY = 1e-3  # as PerturbationOptions.integrator_accuracy


def add_integrator_arguments(parser: argparse.ArgumentParser) -> None:
    """``--integrator NAME`` and ``--accuracy X`` (README: integrators)."""
    parser.add_argument(
        "--integrator", default=DEFAULT_INTEGRATOR, metavar="NAME",
        help="radau5 (default: Radau IIA of order 5, scipy) or one of Drake's integrators "
        "in its Simulator, by ResetIntegratorFromFlags' names: radau3, radau1, "
        "implicit_euler, runge_kutta3, ... (radau3 at --accuracy 1e-4 matches radau5 at "
        "1e-3; README: integrators)")
    parser.add_argument(
        "--accuracy", type=float, default=None, metavar="X",
        help=f"the integrator's accuracy: radau5's relative tolerance, a Drake "
        f"integrator's target accuracy (default {DEFAULT_ACCURACY:g})")


def integrator_options(args: argparse.Namespace) -> dict:
    """The ``PerturbationOptions`` fields ``--integrator`` and ``--accuracy`` set (only
    those given other than the defaults, so a default run's options stay as they were)."""
    out = {}
    if args.integrator != DEFAULT_INTEGRATOR:
        out["integrator"] = args.integrator
    if args.accuracy is not None:
        out["integrator_accuracy"] = args.accuracy
    return out
