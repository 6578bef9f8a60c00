"""Forward simulation of a platform perturbation of the standing model (SPEC 4, 6): the
public entry point.

The model stands in its quiet-standing posture (``model.json``), the muscles in static
equilibrium at the baseline activations, which stay constant; the SRS reference is
captured there. At ``t = 0`` the platform starts to move.

Integrator: Radau IIA of order 5 (``integrate``) at accuracy 1e-3, steps of at most
10 ms, or one of Drake's in its ``Simulator`` (``PerturbationOptions.integrator``); the
system is stiff (slack muscles at their minimum activation, SRS springs in series with the
tendons). The SRS law is the exact piecewise one by default (``srs_smoothing_width =
0``): the integrator handles its kinks. What accuracy 1e-3 gives up against 1e-6, and
what 1e-6 costs: measured in the ``integrate`` module doc (``benchmarks/accuracy.py``). The
smooth law of the activation problem (width 1e-4) would change the knee's angle change at
100 ms by 2.6 % and the ankle's by 0.5 % against the piecewise law
(``tests/test_perturbation.py``).

The states are sampled every ``sample_period`` (and at the report times 50 and 100 ms)
from the integrator's continuous extension; the measured quantities (torques, COP, force
components) are read from the Diagram at each sample (``measures``).

The layers, each in its own module, none importing this one:

* ``options``: what a run is asked to do (``PerturbationOptions``);
* ``diagram``: the Diagram (plant, muscles, platform, feedback);
* ``runner``: the experiment, ``PerturbationRunner``: one Diagram and Context per model,
  what is fixed per model (``standing``: posture geometry, weight moment) and per
  parameter set (baselines), and ``run(options) -> PerturbationResult``;
* ``integrate``: the integration drivers (radau5 and Drake's Simulator);
* ``measures``: the one pass that reads the measured quantities from the Diagram;
* ``result``: ``PerturbationResult`` and its summary.
"""

from __future__ import annotations

from srs_drake.perturbation.options import (
    JOINTS,
    MAX_DURATION,
    MAX_FEEDBACK_DELAY,
    REPORT_TIMES,
    STIFFNESS_ROTATION,
    PerturbationOptions,
    integrator_names,
    muscle_parameters_for,
    platform_trajectory,
    ramp_design,
)
from srs_drake.perturbation.result import PerturbationResult, force_shares, summarize
from srs_drake.perturbation.runner import simulate_perturbation
from srs_drake.perturbation.standing import (
    BALANCE_WARNING_NM,
    mgh_above_ankle,
    posture_geometry,
    warn_if_out_of_balance,
)

__all__ = [
    "BALANCE_WARNING_NM",
    "JOINTS",
    "MAX_DURATION",
    "MAX_FEEDBACK_DELAY",
    "REPORT_TIMES",
    "STIFFNESS_ROTATION",
    "PerturbationOptions",
    "PerturbationResult",
    "force_shares",
    "integrator_names",
    "mgh_above_ankle",
    "muscle_parameters_for",
    "platform_trajectory",
    "posture_geometry",
    "ramp_design",
    "simulate_perturbation",
    "summarize",
    "warn_if_out_of_balance",
]
