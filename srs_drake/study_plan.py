"""What ``srs-drake study`` runs: the full protocol, or a reduced one for a quick check.

The full plan is the study of the README's main command: every cell of the
perturbation grid (SPEC 4), every trial, window and model variant of the torque fit
(SPEC 5), the figure-5 chain, the sensitivity sweep, the balance response with its
bisections, and the walking fit. ``srs-drake study --quick`` runs the reduced plan:
the same sections, code paths and report, on fewer cells (one platform direction
where a section has two, the 50 ms window only where the chain does not need the
100 ms one, two gammas of the sweep, coarser bisection tolerances, a shorter balance
run). A quick report says at its top that it is one; its numbers are not the study's.
"""

from __future__ import annotations

import dataclasses
import itertools

from srs_drake.fit.chain import WINDOWS as CHAIN_WINDOWS
from srs_drake.fit.table import TRIALS as FIT_TRIALS
from srs_drake.fit.table import VARIANTS
from srs_drake.fit.table import WINDOWS as FIT_WINDOWS
from srs_drake.perturbation.platform import DIRECTIONS

FIT_VARIANTS = tuple(VARIANTS)
"""(SRS on, tendon stiffness scale): the model variants of SPEC 5."""
CHAIN_WINDOW = max(CHAIN_WINDOWS)  # s: the figure-5 chain simulates with the 100 ms fits


@dataclasses.dataclass(frozen=True)
class StudyPlan:
    """The cells of every section (module doc). Times in seconds."""

    name: str
    perturbation_directions: tuple[str, ...] = DIRECTIONS
    fit_trials: tuple[str, ...] = FIT_TRIALS
    fit_windows: tuple[float, ...] = FIT_WINDOWS
    fit_variants: tuple[tuple[bool, float], ...] = FIT_VARIANTS
    sensitivity_gamma_factors: tuple[float, ...] = (0.0, 0.1, 0.5, 1.0, 2.0)
    """Gammas of the sweep, in multiples of the SPEC's (``muscle.srs.SRS_GAMMA``)."""
    sensitivity_activation_scales: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0)
    sensitivity_directions: tuple[str, ...] = ("backward", "forward")
    balance_directions: tuple[str, ...] = ("backward", "forward")
    balance_duration: float = 0.6
    gain_tolerance: float = 1.0 / 64.0
    delay_tolerance: float = 0.005
    walking_srs: tuple[bool, ...] = (False, True)
    whole_walking_srs: tuple[bool, ...] = (False, True)
    whole_walking_window: float = 0.5  # s of the walking stance fitted time-varying
    whole_moco_walk: bool = True  # the Moco example's stance, time-varying, with its EMG
    whole_feedback_duration: float = 0.6  # s of the feedback response fitted back
    bisection_workers: int | None = None
    """Where the bisections run: None, on a local Dask cluster (the sweep's); 0, in this
    process (the quick plan: its sensitivity sweep already runs on a cluster)."""

    @property
    def quick(self) -> bool:
        return self.name == "quick"

    def perturbation_cells(self) -> list[dict]:
        """The grid {no SRS, SRS} x {tendon stiffness x1, x2} x directions."""
        return [dict(srs=srs, tendon_stiffness_scale=k, direction=d)
                for d, (srs, k) in itertools.product(
                    self.perturbation_directions,
                    [(srs, k) for srs in (False, True) for k in (1.0, 2.0)])]

    def balance_runs(self) -> list[tuple[str, bool]]:
        return [(d, srs) for d in self.balance_directions for srs in (True, False)]

    def fits(self) -> int:
        """Torque fits of the comparison: trial x window x variant x {pick, w = 0}."""
        return len(self.fit_trials) * len(self.fit_windows) * len(self.fit_variants) * 2

    def chain_runs(self) -> int:
        return len(self.fit_trials) * len(self.fit_variants) * 2

    @property
    def sensitivity_gammas(self) -> tuple[float, ...]:
        from srs_drake.muscle.srs import SRS_GAMMA

        return tuple(f * SRS_GAMMA for f in self.sensitivity_gamma_factors)

    def sensitivity_cells(self) -> int:
        return (len(self.sensitivity_gamma_factors) * len(self.sensitivity_activation_scales)
                * len(self.sensitivity_directions))

    def describe(self) -> str:
        """One line of what the plan runs, for the report's head."""
        return (f"perturbation cells {len(self.perturbation_cells())}; torque fits "
                f"{self.fits()} (trials {len(self.fit_trials)} x windows "
                f"{len(self.fit_windows)} x variants {len(self.fit_variants)} x 2 effort "
                f"settings); chain simulations {self.chain_runs()}; sweep cells "
                f"{self.sensitivity_cells()}; balance runs {len(self.balance_runs())} of "
                f"{self.balance_duration:g} s, bisections to {self.gain_tolerance:.3g} in gain "
                f"scale and {self.delay_tolerance * 1e3:g} ms in delay; walking fits "
                f"{len(self.walking_srs)}; whole-trial fits {len(self.whole_walking_srs)} of "
                f"{self.whole_walking_window * 1e3:g} ms walking"
                f"{', the Moco example' if self.whole_moco_walk else ''} and 1 balance "
                f"response; SRS "
                f"gain identified on {len(self.fit_trials)} trials")


FULL = StudyPlan("full")

QUICK = StudyPlan(
    "quick",
    perturbation_directions=("backward",),
    fit_trials=("synthetic-backward", "opensim-backward"),
    fit_windows=(CHAIN_WINDOW,),
    fit_variants=((False, 1.0), (True, 1.0)),
    sensitivity_gamma_factors=(0.0, 1.0),
    sensitivity_activation_scales=(1.0,),
    sensitivity_directions=("backward",),
    balance_directions=("backward",),
    balance_duration=0.3,
    gain_tolerance=0.5,
    delay_tolerance=0.1,
    walking_srs=(True,),
    whole_walking_srs=(True,),
    whole_walking_window=0.05,
    whole_moco_walk=False,
    whole_feedback_duration=0.15,
    bisection_workers=0,
)
