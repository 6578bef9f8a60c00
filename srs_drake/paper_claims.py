"""The paper, claim by claim: De Groote, Allen and Ting (2017) beside this study's numbers.

De Groote F, Allen JL, Ting LH (2017), "Contribution of muscle short-range stiffness
to initial changes in joint kinetics and kinematics during perturbations to standing
balance: a simulation study", J Biomech 55:71-77 (PMC5436583). ``claims`` takes the
numbers a study computed (stretch tests, the perturbation grid, the torque fits, the
balance runs) and returns one row per quantitative claim: the claim, the paper's value
with its source, this run's value, and a verdict computed from the two by the criterion
the row states. A claim this package cannot test says why (``not testable here``).

Where a paper value is given, it is quoted from the paper's abstract or from SPEC.md
(which states the paper's model and protocol); the project's sources do not hold the
paper's figures and tables, so claims known only as statements are tested in the
direction they state and say so. Literature values of ankle stiffness: Loram and Lakie
(2002), J Physiol 545:1041: intrinsic ankle stiffness 91 +/- 23 % (mean +/- SD) of the
load stiffness m g h; Casadio, Morasso and Sanguineti (2005), Gait Posture 21:410:
about 64 % of m g h.
"""

from __future__ import annotations

import math

from srs_drake.muscle.srs import SRS_DELTA, SRS_GAMMA
from srs_drake.perturbation.options import STIFFNESS_ROTATION

PAPER_GAMMA, PAPER_DELTA = 280.0, 5.7e-3
"""The paper's SRS constants (SPEC 2.3), from Getz et al. (1998)."""
PAPER_TORQUE_RMSE_REDUCTION = {"knee": 0.56, "hip": 0.47}
"""Abstract: SRS "reduced root mean square errors between simulated and experimental
torques by 56% and 47%" (sagittal knee and hip), fitting the subjects' torques."""
LORAM_LAKIE_2002_MGH = (0.91, 0.23)  # mean, SD: intrinsic ankle stiffness / (m g h)
CASADIO_2005_MGH = 0.64  # intrinsic ankle stiffness / (m g h), about
SMALL_ANGLE_DEG = 1.0
"""SPEC 1: in measured data the joint angles change "by well under a degree" in the
first 50 ms while hip and knee torques change a lot."""
HALF_BAND = (0.4, 0.6)  # "about half": the ratio SRS / no SRS within this band
TWO_PHASES_RATIO = 2.0  # "much shallower": the second phase's rate below half the first's

AGREES, DIFFERS, UNTESTABLE = "agrees", "differs", "not testable here"
NO_DATA = ("the paper's subjects' perturbation recordings are not public, so this package "
           "cannot fit or simulate them")
NOT_IN_SOURCES = "not in this project's sources (the paper's figures and tables)"


def _row(claim, paper, package, verdict, note=""):
    return {"claim": claim, "paper": paper, "package": package, "verdict": verdict,
            "note": note}


def _cell(rows, direction, srs, k=1.0):
    return next((r for r in rows if r["direction"] == direction and r["srs"] == srs
                 and r["tendon_stiffness_scale"] == k), None)


def _largest_angle(row, t):
    return max(abs(row[f"{j}_change_deg_{t}"]) for j in ("ankle", "knee", "hip"))


def _constants_claim():
    g, d = SRS_GAMMA / PAPER_GAMMA - 1, SRS_DELTA / PAPER_DELTA - 1
    ok = abs(g) <= 0.01 and abs(d) <= 0.01
    return _row("SRS constants from single-fiber data (Getz et al. 1998)",
                f"gamma = {PAPER_GAMMA:g}, delta = {PAPER_DELTA:g} (SPEC 2.3)",
                f"gamma = {SRS_GAMMA:.4g}, delta = {SRS_DELTA:.3e}",
                AGREES if ok else DIFFERS,
                f"criterion: within 1 % (the paper rounds); {g:+.2%} and {d:+.2%}")


def _phases_claim(stretch: dict[float, list[dict]]):
    low = min(stretch)
    srs = sorted((r for r in stretch[low] if r["srs"]), key=lambda r: r["speed_lM0_per_s"])
    slow, fast = srs[0], srs[-1]
    before, after = (fast["force_rate_before_crossing_N_per_s"],
                     fast["force_rate_after_crossing_N_per_s"])
    if before is None:
        return _row("Fig. 2: with SRS a fast stretch shows two phases, a slow one blurs them",
                    "steep rise up to the critical stretch, then a much shallower one (SPEC 6)",
                    f"activation {low:g}: the {fast['speed_lM0_per_s']:g} lM0/s ramp does not "
                    "cross delta within the ramp", DIFFERS,
                    f"criterion: the fast ramp crosses delta and its force rate falls by "
                    f"{TWO_PHASES_RATIO:g}x or more after it")
    ratio = before / after if after > 0 else math.inf
    slow_crosses = slow["crossing_time_s"] is not None and slow is not fast
    ok = ratio >= TWO_PHASES_RATIO and not slow_crosses
    return _row("Fig. 2: with SRS a fast stretch shows two phases, a slow one blurs them",
                "steep rise up to the critical stretch, then a much shallower one (SPEC 6)",
                f"activation {low:g}, {fast['speed_lM0_per_s']:g} lM0/s: crosses delta at "
                f"{fast['crossing_time_s'] * 1e3:.1f} ms; force rate {before:.0f} N/s before, "
                f"{after:.0f} N/s after ({ratio:.1f}x); {slow['speed_lM0_per_s']:g} lM0/s "
                f"{'crosses too' if slow_crosses else 'does not cross within the ramp'}",
                AGREES if ok else DIFFERS,
                f"criterion: rate ratio >= {TWO_PHASES_RATIO:g} and the slow ramp stays "
                "below delta")


def _small_angles_claim(grid):
    cells = [r for r in grid if r["srs"] and r["tendon_stiffness_scale"] == 1.0]
    worst = max(cells, key=lambda r: _largest_angle(r, 0.05))
    angle = _largest_angle(worst, 0.05)
    hk = max(abs(r[f"{j}_torque_change_Nm_0.05"]) for r in cells for j in ("hip", "knee"))
    return _row("Joint angles change by well under a degree in the first 50 ms, while hip "
                "and knee torques change a lot",
                f"< {SMALL_ANGLE_DEG:g} deg in measured data (SPEC 1)",
                f"largest change at 50 ms with SRS: {angle:.3f} deg ({worst['direction']}); "
                f"hip and knee torque changes up to {hk:.1f} N m",
                AGREES if angle < SMALL_ANGLE_DEG else DIFFERS,
                "model from least-effort baseline activations, not activations fitted to a "
                f"subject's torques; {NO_DATA}")


def _reduction_claims(grid):
    ratios = {}
    for d in dict.fromkeys(r["direction"] for r in grid):
        on, off = _cell(grid, d, True), _cell(grid, d, False)
        if on is None or off is None:
            continue
        for t in ("0.05", "0.1"):
            base = _largest_angle(off, t)
            ratios[(d, t)] = _largest_angle(on, t) / base if base > 0 else math.nan
    shown = "; ".join(f"{d} {float(t) * 1e3:g} ms: {v:.2f}" for (d, t), v in ratios.items())
    reduces = all(v < 1 for v in ratios.values())
    half = all(HALF_BAND[0] <= v <= HALF_BAND[1] for v in ratios.values())
    return [
        _row("SRS provides stability during the response delay: smaller initial joint-angle "
             "changes", "stated in the abstract; the values " + NOT_IN_SOURCES,
             f"largest angle change, SRS / no SRS (kT x1): {shown}",
             AGREES if reduces else DIFFERS, "criterion: every ratio < 1"),
        _row("... by about half", NOT_IN_SOURCES + "; tested as a ratio of "
             f"{HALF_BAND[0]:g}-{HALF_BAND[1]:g}", f"ratios {shown}",
             AGREES if half else DIFFERS,
             f"criterion: every ratio within {HALF_BAND[0]:g}-{HALF_BAND[1]:g}"),
    ]


def _cop_claim(grid, support):
    low = min(r["cop_min_m"] for r in grid)
    high = max(r["cop_max_m"] for r in grid)
    ok = support["heel"] <= low and high <= support["toe"]
    return _row("The center of pressure stays within the foot (a rigid foot-platform "
                "connection is credible)", "SPEC 4; COP ranges " + NOT_IN_SOURCES,
                f"COP {low * 100:+.2f} to {high * 100:+.2f} cm from the ankle in every cell; "
                f"foot {support['heel'] * 100:+.1f} to {support['toe'] * 100:+.1f} cm",
                AGREES if ok else DIFFERS, "criterion: within heel..toes joint")


def _shares_claim(grid):
    cells = [r for r in grid if r["srs"] and r["tendon_stiffness_scale"] == 1.0]
    parts = [f"{r['direction']}: SRS {r['srs_share_of_force_change_0.05']:.0%} and contractile "
             f"element {r['contractile_share_of_force_change_0.05']:.0%} of the force change, "
             f"SRS {r['srs_share_of_force_0.05']:.1%} of the force" for r in cells]
    return _row("Shares of SRS and contractile element in muscle force and its change at "
                "50 ms", NOT_IN_SOURCES, "; ".join(parts), UNTESTABLE,
                "the paper's values are not available here; " + NO_DATA)


def _rmse_claim(fits):
    parts = []
    for trial in dict.fromkeys(r["trial"] for r in fits):
        for window in sorted({r["window_s"] for r in fits if r["trial"] == trial}):
            pick = [r for r in fits if r["trial"] == trial and r["window_s"] == window
                    and r["picked"] and r["tendon_stiffness_scale"] == 1.0]
            on = next((r for r in pick if r["srs"]), None)
            off = next((r for r in pick if not r["srs"]), None)
            if on is None or off is None:
                continue
            ratio = {j: on[f"rmse_{c}_Nm"] / off[f"rmse_{c}_Nm"]
                     for j, c in (("knee", "knee_angle_r"), ("hip", "hip_flexion_r"))
                     if f"rmse_{c}_Nm" in on and off[f"rmse_{c}_Nm"] > 0}
            parts.append(f"{trial} {window * 1e3:g} ms: knee {ratio.get('knee', math.nan):.3g}, "
                         f"hip {ratio.get('hip', math.nan):.3g}")
    paper = {j: 1 - v for j, v in PAPER_TORQUE_RMSE_REDUCTION.items()}
    return _row("SRS reduces the torque-fit RMSE (knee, hip)",
                f"reduced by {PAPER_TORQUE_RMSE_REDUCTION['knee']:.0%} (knee) and "
                f"{PAPER_TORQUE_RMSE_REDUCTION['hip']:.0%} (hip) (abstract): RMSE ratio SRS / "
                f"no SRS {paper['knee']:.2f} and {paper['hip']:.2f}",
                "RMSE ratio SRS / no SRS at the pick, kT x1: " + "; ".join(parts), UNTESTABLE,
                f"{NO_DATA}; the package's trials are model-made (the synthetic ones with SRS, "
                "OpenSim's without), so the reduction only says which model made each")


def _activation_claim(fits):
    parts = []
    for trial in dict.fromkeys(r["trial"] for r in fits):
        rows = [r for r in fits if r["trial"] == trial and r["srs"]
                and r["tendon_stiffness_scale"] == 1.0 and r["window_s"] == max(
                    x["window_s"] for x in fits)]
        pick = next((r for r in rows if r["picked"]), None)
        zero = next((r for r in rows if not r["picked"]), None)
        if pick and zero:
            parts.append(f"{trial}: mean {pick['mean_activation']:.3f} at the pick, "
                         f"{zero['mean_activation']:.3f} at w = 0")
    return _row("Activations at the trade-off pick and with no effort term (w = 0)",
                NOT_IN_SOURCES, "; ".join(parts), UNTESTABLE, NO_DATA)


def _tendon_claim(grid):
    parts = []
    for d in dict.fromkeys(r["direction"] for r in grid):
        cells = {k: (_cell(grid, d, True, k), _cell(grid, d, False, k)) for k in (1.0, 2.0)}
        if any(a is None or b is None for a, b in cells.values()):
            continue
        r = {k: _largest_angle(a, "0.1") / _largest_angle(b, "0.1") for k, (a, b) in
             cells.items()}
        parts.append(f"{d}: SRS / no SRS at 100 ms {r[1.0]:.2f} (kT x1), {r[2.0]:.2f} (kT x2)")
    return _row("Effect of a stiffer tendon (kT doubled) on what SRS does", NOT_IN_SOURCES,
                "; ".join(parts), UNTESTABLE, "the paper's values are not available here")


def _stiffness_claim(grid):
    def stiffness(srs, k):
        row = next((r for r in grid if r["srs"] == srs and r["tendon_stiffness_scale"] == k),
                   None)
        return None if row is None else row["ankle_stiffness_mgh"]

    k_srs, k_hill, k_stiff = stiffness(True, 1.0), stiffness(False, 1.0), stiffness(True, 2.0)
    mean, sd = LORAM_LAKIE_2002_MGH
    within = mean - sd <= k_srs <= mean + sd
    drivers = []
    if k_hill is not None:
        drivers.append(f"SRS gives {1 - k_hill / k_srs:.0%} of it (without SRS "
                       f"{k_hill:.3f} m g h)")
    if k_stiff is not None:
        drivers.append(f"the tendons in series limit it (twice as stiff: {k_stiff:.3f} m g h)")
    side = ("above" if k_srs > mean + sd else "below" if k_srs < mean - sd else "within")
    reading = {
        "above": "The model is stiffer than the measurements: they include the foot and "
                 "its joints in series (Loram and Lakie attribute the stiffness they "
                 "measured to the foot, Achilles tendon and aponeurosis), which the welded "
                 "rigid foot lacks, and its tendons have the generic kT of 35.",
        "below": "The model is softer than the measurements: passive tissues in parallel "
                 "(ligaments, joint capsule) are not modelled.",
        "within": "",
    }[side]
    return _row("Intrinsic ankle stiffness in quiet standing (human measurements)",
                f"{mean:.2f} +/- {sd:.2f} m g h (Loram and Lakie 2002); about "
                f"{CASADIO_2005_MGH:.2f} m g h (Casadio et al. 2005)",
                f"{k_srs:.3f} m g h with SRS ({k_srs / mean:.2f}x Loram and Lakie's mean, "
                f"{k_srs / CASADIO_2005_MGH:.2f}x Casadio's); " + "; ".join(drivers),
                AGREES if within else DIFFERS,
                "criterion: within Loram and Lakie's mean +/- SD. The package's value is "
                "the static muscle-tendon stiffness at the least-effort activations for a "
                f"{math.degrees(STIFFNESS_ROTATION):g} deg rotation, activations held. "
                + reading)


def claims(stretch: dict[float, list[dict]], grid: list[dict], fits: list[dict],
           support: dict) -> list[dict]:
    """One row per claim (module doc). ``stretch``: summary rows by activation;
    ``grid``: perturbation grid rows; ``fits``: torque-fit rows; ``support``: the base
    of support, ``{"heel": m, "toe": m}`` from the ankle."""
    return [_constants_claim(), _phases_claim(stretch), _small_angles_claim(grid),
            *_reduction_claims(grid), _cop_claim(grid, support), _shares_claim(grid),
            _rmse_claim(fits), _activation_claim(fits), _tendon_claim(grid),
            _stiffness_claim(grid)]


def claims_markdown(rows: list[dict]) -> list[str]:
    """The report's table and a computed count of the verdicts."""
    lines = ["| claim | paper | this run | verdict | criterion, or why not testable |",
             "|---|---|---|---|---|"]
    for r in rows:
        cells = [r[k].replace("|", "/") for k in ("claim", "paper", "package", "verdict",
                                                   "note")]
        lines.append("| " + " | ".join(cells) + " |")
    counts = {v: sum(r["verdict"] == v for r in rows) for v in (AGREES, DIFFERS, UNTESTABLE)}
    lines += ["", f"Of {len(rows)} claims: {counts[AGREES]} agree, {counts[DIFFERS]} differ, "
              f"{counts[UNTESTABLE]} cannot be tested here."]
    return lines
