"""Platform motion: the designed ramp-and-hold translation, and measured ones from file.

The ramp-and-hold (SPEC 4) accelerates to the peak velocity, cruises, and
decelerates to rest, the two speed changes mirror images. Each acceleration
phase of duration ``ta`` rises to the peak acceleration ``A`` along a
smoothstep ``s(u) = 3u^2 - 2u^3`` over ``tj``, holds ``A``, and falls back
over ``tj``; position is then piecewise quintic and three times continuously
differentiable. With excursion ``D``, peak velocity ``V``, total duration
``T`` and peak acceleration ``A`` the four numbers fix the shape exactly::

    D = V (T - ta)            ->  ta = T - D / V
    V = A (ta - tj)           ->  tj = ta - V / A

which needs ``V T / 2 <= D < V T`` (so that ``0 < ta <= T / 2``) and
``V / ta < A <= 2 V / ta`` (so that ``0 < tj <= ta / 2``); otherwise
``design_ramp_and_hold`` says which numbers cannot be met together.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from srs_drake.errors import SrsDrakeError, shown
from srs_drake.text_files import read_text, text_lines

G = 9.80665
DIRECTIONS = ("forward", "backward")


@dataclasses.dataclass(frozen=True)
class RampAndHold:
    """A designed ramp-and-hold translation along the platform's x axis (SI units)."""

    excursion: float = 0.12
    peak_velocity: float = 0.30
    peak_acceleration: float = 0.45 * G
    duration: float = 0.5
    direction: str = "backward"

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise SrsDrakeError(f"unknown direction {self.direction!r}; use 'forward' or "
                                "'backward'")
        for name in ("excursion", "peak_velocity", "peak_acceleration", "duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SrsDrakeError(f"platform {name} must be positive, got {shown(value)}")

    @property
    def sign(self) -> float:
        return 1.0 if self.direction == "forward" else -1.0

    def phases(self) -> tuple[float, float]:
        """``(ta, tj)``: acceleration-phase and jerk-ramp durations (module doc)."""
        D, V, A, T = self.excursion, self.peak_velocity, self.peak_acceleration, self.duration
        ta = T - D / V
        problems = []
        if not (0.0 < ta <= T / 2 + 1e-12):
            problems.append(
                f"excursion {D:g} m with peak velocity {V:g} m/s needs a duration between "
                f"{D / V:g} and {2 * D / V:g} s, not {T:g} s")
        else:
            tj = ta - V / A
            if not (0.0 < tj <= ta / 2 + 1e-12):
                problems.append(
                    f"peak acceleration {A:g} m/s^2 must lie between {V / ta:g} and "
                    f"{2 * V / ta:g} m/s^2 for peak velocity {V:g} m/s, excursion {D:g} m and "
                    f"duration {T:g} s")
        if problems:
            raise SrsDrakeError("platform motion cannot meet all four numbers together: "
                                + "; ".join(problems))
        return ta, ta - V / A

    def trajectory(self, hold_until: float | None = None) -> PiecewisePolynomial:
        """Position of the platform [m] from t = 0 (onset), held after ``duration``."""
        ta, tj = self.phases()
        A, T = self.sign * self.peak_acceleration, self.duration
        smooth_up = np.array([0.0, 0.0, 3.0, -2.0])  # s(u), u in [0, 1]
        smooth_down = np.array([1.0, 0.0, -3.0, 2.0])  # 1 - s(u)
        segments = [  # (duration, acceleration polynomial in u = local time / duration)
            (tj, A * smooth_up), (ta - 2 * tj, np.array([A])), (tj, A * smooth_down),
            (T - 2 * ta, np.array([0.0])),
            (tj, -A * smooth_up), (ta - 2 * tj, np.array([-A])), (tj, -A * smooth_down),
        ]
        hold = max((hold_until or T) - T, 1.0)
        breaks = [0.0]
        polys = []
        x, v = 0.0, 0.0
        for length, a_u in segments:
            if length <= 1e-15:
                continue
            # Acceleration in local time tau = u * length, then integrate twice.
            a_tau = a_u / length ** np.arange(a_u.size)
            v_tau = np.concatenate([[v], a_tau / np.arange(1, a_tau.size + 1)])
            x_tau = np.concatenate([[x], v_tau / np.arange(1, v_tau.size + 1)])
            polys.append(Polynomial(x_tau))
            powers = length ** np.arange(x_tau.size)
            x = float(x_tau @ powers)
            v = float(v_tau @ powers[:v_tau.size])
            breaks.append(breaks[-1] + length)
        polys.append(Polynomial(np.array([x])))
        breaks.append(breaks[-1] + hold)
        return PiecewisePolynomial(polys, breaks)

    def check(self) -> dict[str, float]:
        """Excursion, peak velocity, peak acceleration and duration of the trajectory."""
        traj = self.trajectory()
        t = np.linspace(0.0, self.duration, 20001)
        x = np.array([traj.value(ti)[0, 0] for ti in t])
        v = np.array([traj.EvalDerivative(ti, 1)[0, 0] for ti in t])
        a = np.array([traj.EvalDerivative(ti, 2)[0, 0] for ti in t])
        moving = np.flatnonzero(np.abs(v) > 1e-9)
        return {"excursion": abs(x[-1]), "peak_velocity": float(np.abs(v).max()),
                "peak_acceleration": float(np.abs(a).max()),
                "duration": float(t[moving[-1]] - t[moving[0]]) if moving.size else 0.0}


POSITION_COLUMNS = ("position", "platform_position", "platform_tx", "x", "displacement")
VELOCITY_COLUMNS = ("velocity", "platform_velocity", "v")
ACCELERATION_COLUMNS = ("acceleration", "platform_acceleration", "a")


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Header (lower case) and numbers of a CSV or an OpenSim ``.mot``/``.sto`` file (the
    latter read by ``srs_drake.opensim_tables.read_table``)."""
    if path.suffix.lower() in (".mot", ".sto"):
        from srs_drake.opensim_tables import read_table

        table = read_table(path, require_in_degrees=False, what="platform file")
        header = ["time", *(label.lower() for label in table.labels)]
        if len(set(header)) != len(header):
            raise SrsDrakeError(f"{path}: two columns differ only in case "
                                f"({', '.join(table.labels)})")
        return header, np.column_stack([table.time, table.data])
    # Read once and bounded (text_files.read_input and text_lines: a regular file within
    # the platform file's size and line limits); the rows are parsed into one array.
    lines = [line for line in text_lines(read_text(path, "platform file"), path,
                                         "platform file")
             if line.strip() and not line.startswith("#")]
    if not lines:
        raise SrsDrakeError(f"{path}: empty file")
    rows = csv.reader(lines)
    header = [h.strip() for h in next(rows)]
    other = next((sep for sep in (";", "\t") if len(header) == 1 and sep in header[0]), None)
    if other:
        raise SrsDrakeError(f"{path}: columns separated by {other!r}; a platform CSV file "
                            "separates them by commas")
    lowered = [h.lower() for h in header]
    for j, name in enumerate(lowered):
        if not name:
            raise SrsDrakeError(f"{path}: column {j + 1} has no name")
        if name in lowered[:j]:
            raise SrsDrakeError(f"{path}: column {header[j]!r} appears twice")
    numbers = np.empty((len(lines) - 1, len(header)))
    count = 0
    for k, row in enumerate(rows):
        if not any(v.strip() for v in row):
            continue
        where = f"{path}: data row {k + 1}"
        if len(row) != len(header):
            raise SrsDrakeError(f"{where} has {len(row)} values for {len(header)} columns "
                                f"({', '.join(header)})")
        try:
            numbers[count] = [float(v) for v in row]
        except ValueError:
            bad = next(v for v in row if not _is_number(v))
            raise SrsDrakeError(f"{where}: {bad.strip()!r} is not a number") from None
        count += 1
    if count < 2:
        raise SrsDrakeError(f"{path}: expected at least two rows of {len(header)} columns")
    return lowered, numbers[:count]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def load_platform_trajectory(path: str | Path) -> PiecewisePolynomial:
    """Measured platform motion: a CSV or ``.mot``/``.sto`` file with a ``time`` column [s]
    and a position [m], velocity [m/s] or acceleration [m/s^2] column.

    Position is interpolated by a cubic spline with continuous second derivative and
    not-a-knot ends (a cubic motion is reproduced exactly);
    velocity or acceleration are integrated (trapezoid rule) from rest at the first
    sample. Time must increase strictly, every value be finite and there be at least four
    samples and at most ``MAX_PLATFORM_SAMPLES``; errors name the file, row and column.
    The file is read once and bounded (``text_files.read_input`` and ``text_lines``: a
    regular file within ``SIZE_LIMITS["platform file"]`` bytes and
    ``LINE_LIMITS["platform file"]`` lines).

    A velocity or acceleration file is refused when one of its own samples accelerates
    more than ``MAX_PLATFORM_ACCELERATION`` (the velocity's change from one sample to the
    next, the acceleration's value), with the time and, for a spike of one sample, the
    samples beside it: integration smooths such a spike (a one-sample acceleration spike
    to about half its height), so the motion simulated would hide it. A position file's
    own accelerations are its spline's (checked by ``check_platform_motion``), which a
    one-sample outlier raises rather than hides. ``check_platform_motion`` then checks the
    motion the simulation uses against the simulation it drives.
    """
    path = Path(path)
    header, data = _read_table(path)
    if "time" not in header:
        raise SrsDrakeError(f"{path}: missing column 'time' (columns: {', '.join(header)})")
    t = data[:, header.index("time")]
    for j, name in enumerate(header):
        bad = ~np.isfinite(data[:, j])
        if bad.any():
            raise SrsDrakeError(f"{path}: column {name!r} has a non-finite value at row "
                                f"{int(np.flatnonzero(bad)[0]) + 1}")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise SrsDrakeError(f"{path}: column 'time' does not increase at row {k + 2} "
                            f"({t[k]:g} then {t[k + 1]:g})")
    found = {kind: next((c for c in cols if c in header), None) for kind, cols in
             (("position", POSITION_COLUMNS), ("velocity", VELOCITY_COLUMNS),
              ("acceleration", ACCELERATION_COLUMNS))}
    file_time = t
    samples = None  # (column, the accelerations of the file's own samples, their times)
    if found["position"]:
        x = data[:, header.index(found["position"])]
    elif found["velocity"]:
        v = data[:, header.index(found["velocity"])]
        x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
        samples = found["velocity"], np.diff(v) / np.diff(t), t
    elif found["acceleration"]:
        a = data[:, header.index(found["acceleration"])]
        v = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))])
        x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
        samples = found["acceleration"], a, t
    else:
        raise SrsDrakeError(f"{path}: missing a platform column: one of position "
                            f"({', '.join(POSITION_COLUMNS)}), velocity or acceleration; "
                            f"columns are {', '.join(header)}")
    x = x - x[0]
    t = t - t[0]
    if t.size < 4:
        raise SrsDrakeError(f"{path}: {t.size} samples; a measured platform motion needs at "
                            "least four (its spline is cubic)")
    if t.size > MAX_PLATFORM_SAMPLES:
        raise SrsDrakeError(f"{path}: {t.size} samples, more than the {MAX_PLATFORM_SAMPLES} "
                            "a platform file may have (10 minutes at 1 kHz; its spline takes "
                            "about 2 kB a sample): give the part of the recording to simulate")
    # Not-a-knot ends: a clamped zero end slope would force a moving recording to rest at
    # its last sample (an acceleration spike that is not in the data).
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(t, x.reshape(1, -1), False)
    if samples is not None:
        _check_samples(path, *samples, traj, file_time[0])
    return traj


def _check_samples(path: Path, column: str, a: np.ndarray, t: np.ndarray,
                   traj: PiecewisePolynomial, start: float) -> None:
    """Refuse a velocity or acceleration file whose own samples accelerate more than
    ``MAX_PLATFORM_ACCELERATION`` (``load_platform_trajectory``'s doc). ``a`` holds the
    acceleration samples (one per sample, or per interval of a velocity file) and ``t``
    the file's times."""
    over = np.abs(a) > MAX_PLATFORM_ACCELERATION
    if not over.any():
        return
    k = int(np.argmax(np.abs(a)))
    velocity = a.size < t.size
    if velocity:
        where = (f"changes by {a[k] * (t[k + 1] - t[k]):.4g} m/s between {t[k]:g} and "
                 f"{t[k + 1]:g} s in the file, an acceleration of {abs(a[k]):.4g} m/s^2")
        at = 0.5 * (t[k] + t[k + 1])
    else:
        where = f"has {a[k]:.4g} m/s^2 at {t[k]:g} s in the file"
        at = t[k]
    beside = [float(a[j]) for j in (k - 1, k + 1) if 0 <= j < a.size]
    limit = f"more than 3 g ({MAX_PLATFORM_ACCELERATION:.4g} m/s^2)"
    if beside and all(abs(b) <= MAX_PLATFORM_ACCELERATION for b in beside):
        used = abs(traj.EvalDerivative(at - start, 2)[0, 0])
        raise SrsDrakeError(
            f"{path}: column {column!r} {where}, {limit}, in a spike of one "
            f"{'interval' if velocity else 'sample'} (beside it: "
            f"{' and '.join(f'{b:.3g}' for b in beside)} m/s^2; the motion integrated from "
            f"the file smooths it to {used:.3g} m/s^2): an outlier or unfiltered noise; "
            "remove it or filter the recording")
    raise SrsDrakeError(f"{path}: column {column!r} {where}, {limit}: this looks like "
                        "millimetres or unfiltered noise; give metres or filter the recording")


MAX_PLATFORM_SAMPLES = 600_001
"""Samples a platform file may have: 10 minutes at 1 kHz (SPEC 4 simulates 0.1 s). Drake's
spline of the motion holds about 2 kB a sample (1.1 GB at this limit)."""
MAX_PLATFORM_EXCURSION = 1.0
"""m: a platform file moving further than this looks like millimetres (SPEC 4's ramp: 0.12 m)."""
MAX_PLATFORM_ACCELERATION = 3 * 9.81
"""m/s^2 (3 g): measured support-surface perturbations stay well below (SPEC 4: 2.8 m/s^2)."""


def check_platform_motion(traj: PiecewisePolynomial, path: Path, duration: float) -> None:
    """Refuse a measured platform motion that cannot be what the user meant: one that ends
    before the simulated ``duration`` (the platform would be forced to rest there), moves
    more than ``MAX_PLATFORM_EXCURSION`` or accelerates more than
    ``MAX_PLATFORM_ACCELERATION`` (both look like millimetres, or like unfiltered noise).

    The acceleration checked is the one the simulation uses: ``traj``'s second derivative,
    at every break and at 2001 times across it (a cubic spline's acceleration is linear
    between breaks, so its largest value is found exactly); the file's own samples are
    checked by ``load_platform_trajectory``."""
    end = traj.end_time()
    if end < duration - 1e-9:
        raise SrsDrakeError(f"{path}: the platform motion ends at {end:g} s, before the "
                            f"simulated duration {duration:g} s; give a file that covers it "
                            "or a shorter --duration")
    breaks = np.asarray(traj.get_segment_times())
    t = np.unique(np.concatenate([np.linspace(0.0, end, 2001), breaks,
                                  0.5 * (breaks[1:] + breaks[:-1])]))
    x = traj.vector_values(t)[0]
    a = traj.derivative(2).vector_values(t)[0]
    i = int(np.argmax(np.abs(x)))
    if abs(x[i]) > MAX_PLATFORM_EXCURSION:
        raise SrsDrakeError(f"{path}: the platform moves {abs(x[i]):.4g} m (at {t[i]:g} s), "
                            f"more than {MAX_PLATFORM_EXCURSION:g} m: this looks like "
                            "millimetres; the file's position must be in metres")
    k = int(np.argmax(np.abs(a)))
    if abs(a[k]) > MAX_PLATFORM_ACCELERATION:
        raise SrsDrakeError(
            f"{path}: the platform accelerates at {abs(a[k]):.4g} m/s^2 (at {t[k]:g} s), "
            f"more than 3 g ({MAX_PLATFORM_ACCELERATION:.4g} m/s^2): this looks like "
            "millimetres or unfiltered position noise; give metres, filter the position, "
            "or give velocity or acceleration")


def stationary_platform(until: float = 1.0) -> PiecewisePolynomial:
    """A platform at rest (for quiet-standing checks)."""
    return PiecewisePolynomial.ZeroOrderHold([0.0, until], np.zeros((1, 2)))
