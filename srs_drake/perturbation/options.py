"""What one forward simulation of a platform perturbation is asked to do (SPEC 4, 6).

``PerturbationOptions`` holds every choice of a run, checked when it is made; the helpers
turn it into what the experiment needs: the muscles' parameters, the platform's motion.
The joints reported by short name, the report times and the limits of a run are here too.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

from srs_drake.errors import SrsDrakeError, shown
from srs_drake.muscle.parameters import MuscleParameters
from srs_drake.musculoskeletal.model_files import load_model_description
from srs_drake.perturbation.integrate import RADAU5
from srs_drake.perturbation.platform import (
    DIRECTIONS,
    RampAndHold,
    check_platform_motion,
    load_platform_trajectory,
    stationary_platform,
)

JOINTS = {"ankle": "ankle_angle_r", "knee": "knee_angle_r", "hip": "hip_flexion_r"}
"""The joints a run reports, by short name: their coordinates."""

FOOT_WELD = "calcn_r_on_platform"
"""The weld of the foot to the platform, whose reaction gives the center of pressure."""

STIFFNESS_ROTATION = math.radians(0.1)
"""rad: the dorsiflexion of the static ankle stiffness measure."""

REPORT_TIMES = (0.05, 0.1)
"""s after onset: the times the summary reports (those within the run)."""

MAX_DURATION = 2.0
"""s: the longest forward simulation of a perturbation (``PerturbationOptions``)."""

MAX_FEEDBACK_DELAY = 0.3
"""s: the longest feedback delay (the delay line holds this much)."""


@functools.cache
def integrator_names() -> tuple[str, ...]:
    """``radau5`` (scipy's Radau IIA, the default) and Drake's integration schemes, by the
    names of ``ResetIntegratorFromFlags`` (``integrate`` module doc)."""
    from pydrake.systems.analysis import GetIntegrationSchemes

    return (RADAU5, *GetIntegrationSchemes())


@dataclasses.dataclass(frozen=True)
class PerturbationOptions:
    """One forward simulation. ``platform``: "ramp" (the designed ramp-and-hold in
    ``direction``), "none" (platform at rest), or a file path."""

    model: str = "standing2d"
    direction: str = "backward"
    srs: bool = True
    tendon_stiffness_scale: float = 1.0
    duration: float = 0.1
    platform: str = "ramp"
    activations: tuple[float, ...] | None = None
    integrator: str = RADAU5  # or a Drake integrator by its ResetIntegratorFromFlags name
    # (integrate module doc; integrator_names())
    integrator_accuracy: float = 1e-3
    max_step: float = 1e-2
    sample_period: float = 1e-3
    srs_smoothing_width: float = 0.0
    curve_set: str | None = None  # None: the model's (degroote2016 for the built-in models)
    srs_gamma: float | None = None  # None: the model's (SPEC 2.3: 0.208 x 1350 = 280.8)
    srs_delta: float | None = None  # None: the model's (SPEC 2.3: 7.7 / 1350 = 5.70e-3)
    activation_scale: float = 1.0  # x the least-effort baseline (module doc)
    excursion: float | None = None  # m; None: RampAndHold's (SPEC 4)
    peak_velocity: float | None = None  # m/s
    peak_acceleration: float | None = None  # m/s^2
    check_platform_tracking: bool = False  # also the platform's simulated acceleration
    feedback: str | None = None  # None: activations held; "default" or a gains file (JSON)
    feedback_gain_scale: float = 1.0  # x every feedback gain
    feedback_delay: float | None = None  # s; None: the gains file's (default 0.1 s)
    hold: tuple[str, ...] | None = None  # coordinates held still; None: with feedback,
    # every coordinate but the ankle (the ankle strategy, runner.feedback_hold), else none

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise SrsDrakeError(f"unknown direction {self.direction!r}; use 'forward' or "
                                "'backward'")
        for name in ("duration", "tendon_stiffness_scale", "integrator_accuracy", "max_step",
                     "sample_period", "activation_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SrsDrakeError(f"{name} must be positive, got {shown(value)}")
        for name in ("srs_delta", "excursion", "peak_velocity", "peak_acceleration"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise SrsDrakeError(f"{name} must be positive, got {shown(value)}")
        if self.srs_gamma is not None and not (math.isfinite(self.srs_gamma)
                                               and self.srs_gamma >= 0):
            raise SrsDrakeError(f"srs_gamma must be non-negative (0 switches SRS off), got "
                                f"{shown(self.srs_gamma)}")
        if self.activations is not None and self.activation_scale != 1.0:
            raise SrsDrakeError("activation_scale scales the least-effort baseline; it cannot "
                                "be combined with given activations")
        design = (self.excursion, self.peak_velocity, self.peak_acceleration)
        if self.platform != "ramp" and any(v is not None for v in design):
            raise SrsDrakeError("excursion, peak_velocity and peak_acceleration shape the "
                                "designed ramp; they cannot be combined with platform "
                                f"{self.platform!r}")
        if not (math.isfinite(self.feedback_gain_scale) and self.feedback_gain_scale >= 0):
            raise SrsDrakeError(f"feedback_gain_scale must be >= 0, got "
                                f"{shown(self.feedback_gain_scale)}")
        if self.feedback_delay is not None and not (
                math.isfinite(self.feedback_delay) and 0 <= self.feedback_delay
                <= MAX_FEEDBACK_DELAY):
            raise SrsDrakeError(f"feedback_delay {shown(self.feedback_delay)} s: must be in "
                                f"[0, {MAX_FEEDBACK_DELAY:g}] s")
        if self.feedback is None and (self.feedback_gain_scale != 1.0
                                      or self.feedback_delay is not None):
            raise SrsDrakeError("feedback_gain_scale and feedback_delay need feedback "
                                "('default' or a gains file)")
        if self.hold is not None and not isinstance(self.hold, tuple):
            object.__setattr__(self, "hold", tuple(self.hold))
        if self.integrator not in integrator_names():
            raise SrsDrakeError(f"unknown integrator {self.integrator!r}; use "
                                + ", ".join(integrator_names()))
        if self.duration > MAX_DURATION:
            raise SrsDrakeError(f"duration {self.duration:g} s: at most {MAX_DURATION:g} s "
                                "(SPEC 4 simulates the first 0.1 s; a feedback run the whole "
                                "response, 0.6 s)")

    def label(self) -> str:
        return (f"{'SRS' if self.srs else 'no SRS'}, kT x{self.tendon_stiffness_scale:g}, "
                f"{self.direction}")


def muscle_parameters_for(model: str, options: PerturbationOptions) -> MuscleParameters:
    """The model's muscles in the variant ``options`` asks for."""
    p = load_model_description(model).muscle_parameters
    changes = {name: getattr(options, name) for name in ("srs_gamma", "srs_delta")
               if getattr(options, name) is not None}
    if changes:
        p = p.replace(**changes)
    return p.variant(
        srs=options.srs, tendon_stiffness_scale=options.tendon_stiffness_scale,
        srs_smoothing_width=options.srs_smoothing_width, curve_set=options.curve_set)


def ramp_design(options: PerturbationOptions) -> RampAndHold:
    """The designed ramp-and-hold of ``options`` (SPEC 4's numbers unless overridden)."""
    design = {name: getattr(options, name) for name in ("excursion", "peak_velocity",
                                                        "peak_acceleration")
              if getattr(options, name) is not None}
    return RampAndHold(direction=options.direction, **design)


def platform_trajectory(options: PerturbationOptions):
    """The platform's motion ``options`` asks for, checked (a bad file fails here, before
    any Diagram is built)."""
    if options.platform == "ramp":
        return ramp_design(options).trajectory(options.duration)
    if options.platform == "none":
        return stationary_platform(max(options.duration, 1.0))
    traj = load_platform_trajectory(Path(options.platform))
    check_platform_motion(traj, Path(options.platform), options.duration)
    return traj


