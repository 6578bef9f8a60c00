"""Trials: inverse-dynamics torques, MTU lengths and moment arms over time.

A ``Trial`` holds, on one time grid, the inverse-dynamics (ID) torques about
K coordinates, the MTU lengths of N muscles and their moment arms about the K
coordinates, and optionally the kinematics and the platform motion. Trials
come from OpenSim's files (``load_opensim_trial``), from kinematics through
the package's own model (``trial_from_kinematics``), or from a forward
simulation of the perturbed-standing Diagram (``synthetic_trial``); synthetic
trials say so in their name, ``synthetic`` flag and description.
"""

from __future__ import annotations

import dataclasses
import stat
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from srs_drake.errors import SrsDrakeError
from srs_drake.opensim_tables import OpenSimTable, TrialFileError, read_table
from srs_drake.text_files import input_status


@dataclasses.dataclass
class Trial:
    name: str
    synthetic: bool
    description: str
    time: np.ndarray  # (T,) s
    coordinates: tuple[str, ...]  # K
    id_torques: np.ndarray  # (T, K) N m (N for translations)
    muscles: tuple[str, ...]  # N
    mtu_length: np.ndarray  # (T, N) m
    moment_arms: np.ndarray  # (T, N, K) m
    kinematics: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)  # rad or m
    platform: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    meta: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        self.coordinates = tuple(self.coordinates)
        self.muscles = tuple(self.muscles)
        T, K, N = self.time.size, len(self.coordinates), len(self.muscles)
        for name, arr, shape in (("id_torques", self.id_torques, (T, K)),
                                 ("mtu_length", self.mtu_length, (T, N)),
                                 ("moment_arms", self.moment_arms, (T, N, K))):
            arr = np.asarray(arr, dtype=float)
            if arr.shape != shape:
                raise SrsDrakeError(f"trial {self.name}: {name} has shape {arr.shape}, expected "
                                    f"{shape}")
            if not np.all(np.isfinite(arr)):
                raise SrsDrakeError(f"trial {self.name}: {name} has non-finite values")
            setattr(self, name, arr)
        if T < 2 or np.any(np.diff(self.time) <= 0):
            raise SrsDrakeError(f"trial {self.name}: time must increase strictly (>= 2 samples)")

    @property
    def label(self) -> str:
        return f"{self.name} (synthetic)" if self.synthetic else self.name

    @property
    def torque_label(self) -> str:
        """What the trial's torques are, for figures and tables."""
        if self.synthetic:
            return "synthetic (model-generated) torques"
        return self.meta.get("torque_label", "inverse dynamics")

    def select(self, muscles: Sequence[str] | None = None,
               coordinates: Sequence[str] | None = None) -> Trial:
        """The trial restricted to some muscles and coordinates (in the order given)."""
        muscles = tuple(muscles) if muscles is not None else self.muscles
        coordinates = tuple(coordinates) if coordinates is not None else self.coordinates
        for m in muscles:
            if m not in self.muscles:
                raise SrsDrakeError(f"trial {self.name} has no muscle {m!r}; it has "
                                    f"{', '.join(self.muscles)}")
        for c in coordinates:
            if c not in self.coordinates:
                raise SrsDrakeError(f"trial {self.name} has no coordinate {c!r}; it has "
                                    f"{', '.join(self.coordinates)}")
        mi = [self.muscles.index(m) for m in muscles]
        ci = [self.coordinates.index(c) for c in coordinates]
        return dataclasses.replace(
            self, coordinates=coordinates, muscles=muscles,
            id_torques=self.id_torques[:, ci], mtu_length=self.mtu_length[:, mi],
            moment_arms=self.moment_arms[:, mi][:, :, ci])

    def resample(self, times: np.ndarray) -> Trial:
        """Values at ``times`` (within the trial) by cubic interpolation (continuous second
        derivative); MTU velocities come from the same splines (``mtu_velocity``)."""
        times = np.asarray(times, dtype=float)
        if times[0] < self.time[0] - 1e-12 or times[-1] > self.time[-1] + 1e-12:
            raise SrsDrakeError(f"trial {self.name} covers {self.time[0]:g}..{self.time[-1]:g} s, "
                                f"not {times[0]:g}..{times[-1]:g} s")

        def interp(values):
            flat = values.reshape(values.shape[0], -1)
            spline = _spline(self.time, flat)
            out = np.array([spline.value(t).ravel() for t in times])
            return out.reshape((times.size,) + values.shape[1:])

        return dataclasses.replace(
            self, time=times, id_torques=interp(self.id_torques),
            mtu_length=interp(self.mtu_length), moment_arms=interp(self.moment_arms),
            kinematics={k: interp(v[:, None])[:, 0] for k, v in self.kinematics.items()},
            platform={k: interp(v[:, None])[:, 0] for k, v in self.platform.items()})

    def mtu_velocity(self, times: np.ndarray | None = None) -> np.ndarray:
        """``dlMT/dt`` at ``times`` (default: the trial's), from the cubic spline."""
        times = self.time if times is None else np.asarray(times, dtype=float)
        spline = _spline(self.time, self.mtu_length)
        return np.array([spline.EvalDerivative(t, 1).ravel() for t in times])


def _spline(t, values):
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        t, np.asarray(values, dtype=float).T, False)


# -- OpenSim files ------------------------------------------------------------


GRID_TOLERANCE = 0.01
"""Time grids are one grid when they agree within this fraction of the ID file's sampling
interval (OpenSim's filtered ID times differ from the IK's by about 1e-6 s)."""


def _one(candidates: list[Path], folder: Path, role: str, option: str) -> Path | None:
    """The single candidate file for a role; an error listing them when there are more."""
    if len(candidates) > 1:
        raise TrialFileError(
            f"{folder}: {len(candidates)} candidate {role} files: "
            f"{', '.join(p.name for p in candidates)}; choose one with {option}")
    return candidates[0] if candidates else None


def _is_analysis_output(path: Path) -> bool:
    return "_MuscleAnalysis_" in path.name or path.name.endswith(("_Length.sto",))


def trial_files(folder: str | Path, coordinates: Sequence[str],
                chosen: dict | None = None) -> dict:
    """The files of a trial folder by role: ``id``, ``lengths``, ``moment_arms``
    (coordinate -> file) and ``ik`` (or None). ``chosen`` overrides any role with explicit
    paths (``moment_arms``: a list of ``*_MomentArm_<coordinate>.sto`` files). A role with
    two candidates is an error listing them."""
    folder = Path(folder)
    chosen = {k: v for k, v in (chosen or {}).items() if v}
    # input_status, not Path.is_dir: a path the OS refuses (too long) is an error naming it.
    status = input_status(folder, "trial folder", TrialFileError)
    is_folder = status is not None and stat.S_ISDIR(status.st_mode)
    if not is_folder and set(chosen) < {"id", "lengths", "moment_arms"}:
        raise TrialFileError(f"{folder}: not a folder of OpenSim trial files")

    def given(path) -> Path:
        path = Path(path)
        if not path.is_absolute() and input_status(path, "file", TrialFileError) is None:
            path = folder / path
        status = input_status(path, "file", TrialFileError)
        if status is None or stat.S_ISDIR(status.st_mode):
            raise TrialFileError(f"{path}: no such file")
        return path  # read_table refuses what is not a regular file of the allowed size

    files: dict = {}
    if "lengths" in chosen:
        files["lengths"] = given(chosen["lengths"])
    else:
        files["lengths"] = _one(sorted(folder.glob("*_Length.sto")), folder,
                                "Muscle Analysis length", "--lengths")
    analysis = files["lengths"] is not None or "moment_arms" in chosen or any(
        folder.glob("*_MomentArm_*.sto"))
    if not analysis:
        # No Muscle Analysis: the lengths and moment arms come from the model at the IK's
        # poses (``load_opensim_trial``).
        files["moment_arms"] = {}
    elif files["lengths"] is None:
        raise TrialFileError(f"{folder}: no Muscle Analysis length file (*_Length.sto)")
    explicit_arms = {}
    for path in map(given, chosen.get("moment_arms", ())):
        coordinate = next((c for c in coordinates if path.name.endswith(f"_MomentArm_{c}.sto")),
                          None)
        if coordinate is None:
            raise TrialFileError(f"{path}: not a moment-arm file of any of the coordinates "
                                 f"{', '.join(coordinates)} (*_MomentArm_<coordinate>.sto)")
        explicit_arms[coordinate] = path
    for c in coordinates if analysis else ():
        files.setdefault("moment_arms", {})
        path = explicit_arms.get(c) or _one(sorted(folder.glob(f"*_MomentArm_{c}.sto")),
                                            folder, f"{c} moment-arm", "--moment-arms")
        if path is None:
            raise TrialFileError(f"{folder}: no Muscle Analysis moment-arm file for coordinate "
                                 f"{c!r} (*_MomentArm_{c}.sto)")
        files["moment_arms"][c] = path
    if "id" in chosen:
        files["id"] = given(chosen["id"])
    else:
        candidates = [p for p in sorted(folder.glob("*.sto")) if not _is_analysis_output(p)
                      and any(label.endswith(("_moment", "_force"))
                              for label in read_table(p, require_in_degrees=False).labels)]
        files["id"] = _one(candidates, folder, "Inverse Dynamics", "--id")
        if files["id"] is None:
            raise TrialFileError(f"{folder}: no Inverse Dynamics file (a .sto with "
                                 "<coordinate>_moment columns)")
    if "ik" in chosen:
        files["ik"] = given(chosen["ik"])
    else:
        # Motion files of these coordinates (a ground-reaction .mot has none of them).
        candidates = [p for p in sorted(folder.glob("*.mot"))
                      if set(read_table(p, require_in_degrees=False).labels) & set(coordinates)]
        files["ik"] = _one(candidates, folder, "Inverse Kinematics", "--ik")
    return files


def _on_grid(table: OpenSimTable, grid: np.ndarray, tolerance: float, reference: OpenSimTable
             ) -> np.ndarray:
    """The table's data on ``grid``: as read when its times are the grid within
    ``tolerance``, else by cubic interpolation (continuous second derivative); an error
    when it does not cover the grid."""
    t = table.time
    if t.size == grid.size and np.max(np.abs(t - grid)) <= tolerance:
        return table.data
    if t[0] > grid[0] + tolerance or t[-1] < grid[-1] - tolerance:
        raise TrialFileError(
            f"time grids differ: {reference.path.name} has {grid.size} rows from "
            f"{float(grid[0])!r} to {float(grid[-1])!r} s, {table.path.name} has {t.size} rows "
            f"from {float(t[0])!r} to {float(t[-1])!r} s, which does not cover it (tolerance "
            f"{tolerance:.3g} s)")
    inside = np.clip(grid, t[0], t[-1])
    spline = _spline(t, table.data)
    return np.array([spline.value(x).ravel() for x in inside])


def _paths_at_poses(model, kinematics: dict, times: np.ndarray, muscles, coordinates):
    """MTU lengths and moment arms of ``model`` (``MusclePaths``) at the poses."""
    from srs_drake.musculoskeletal.paths import MusclePaths

    missing = [c for c in model.free_coordinates() if c not in kinematics]
    names = list(model.description.muscle_names)
    unknown = [m for m in muscles if m not in names]
    if unknown:
        raise TrialFileError(f"model {model.description.name} has no muscle {unknown[0]!r}")
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    index = [names.index(m) for m in muscles]
    columns = [model.velocity_index(c) for c in coordinates]
    nv = model.plant.num_velocities()
    lengths = np.zeros((times.size, len(muscles)))
    arms = np.zeros((times.size, len(muscles), len(coordinates)))
    for k in range(times.size):
        q = model.positions({c: float(v[k]) for c, v in kinematics.items()
                             if c in model.free_coordinates()})
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        lengths[k] = paths.GetOutputPort("mtu_length").Eval(context)[index]
        arms[k] = paths.moment_arm_matrix(context)[index][:, columns]
    return lengths, arms, missing


MAX_MTU_LENGTH = 1.5
"""m: no human muscle-tendon unit is longer (the longest, sartorius, is about 0.6 m); a
recorded length beyond this looks like millimetres."""
MAX_MOMENT_ARM = 0.2
"""m: no human muscle's moment arm about a joint comes near this (the largest, about the
hip and knee, are under 0.1 m); larger recorded moment arms look like millimetres. For
translational coordinates the moment arm is dimensionless and bounded by 1."""


def check_plausible_paths(mtu: np.ndarray, moment_arms: np.ndarray, time: np.ndarray,
                          muscles: Sequence[str], coordinates: Sequence[str],
                          rotational: dict[str, bool], length_file, moment_arm_files) -> None:
    """Refuse recorded MTU lengths outside ``(0, MAX_MTU_LENGTH]`` and moment arms beyond
    ``MAX_MOMENT_ARM`` (1 for translations), naming the file, muscle, coordinate and time."""
    bad = (mtu <= 0) | (mtu > MAX_MTU_LENGTH)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise TrialFileError(f"{length_file}: muscle {muscles[i]!r} has MTU length "
                             f"{mtu[k, i]:.6g} m at time {time[k]:g} s, outside (0, "
                             f"{MAX_MTU_LENGTH:g}] m: Muscle Analysis lengths are in metres "
                             "(is this file in millimetres?)")
    for j, c in enumerate(coordinates):
        limit = MAX_MOMENT_ARM if rotational.get(c, True) else 1.0
        over = np.abs(moment_arms[:, :, j]) > limit
        if over.any():
            k, i = np.argwhere(over)[0]
            raise TrialFileError(f"{moment_arm_files[c]}: muscle {muscles[i]!r} has moment arm "
                                 f"{moment_arms[k, i, j]:.6g} about {c} at time {time[k]:g} s, "
                                 f"beyond {limit:g} {'m' if limit != 1.0 else '(m/m)'}: "
                                 "Muscle Analysis moment arms are in metres (is this file in "
                                 "millimetres?)")


def load_opensim_trial(folder: str | Path, muscles: Sequence[str], coordinates: Sequence[str],
                       rotational: dict[str, bool] | None = None,
                       files: dict | None = None, model=None) -> Trial:
    """A trial from a folder of OpenSim outputs (``trial_files`` finds them).

    Inverse Dynamics: a ``.sto`` with ``<coordinate>_moment`` (or ``_force``) columns;
    Muscle Analysis: ``*_Length.sto`` and ``*_MomentArm_<coordinate>.sto``; kinematics
    (optional): an Inverse Kinematics ``.mot``. The trial's time grid is the ID file's;
    files on another grid (another rate, OpenSim's filtered ID times) are interpolated
    onto it, and a file that does not cover it is an error giving both spans in full
    precision. ``rotational`` says which coordinates are angles (default: all).
    ``meta["files"]`` records every file read, with its role and the sha256 of the very
    bytes parsed (each file is read once: a file changed while the trial is loaded is
    recorded as the bytes its data came from). A folder without
    Muscle Analysis files (IK and ID only) takes its MTU lengths and moment arms from
    ``model`` (a ``MusculoskeletalModel`` of the subject) at the IK's poses (SPEC 5).
    """
    folder = Path(folder)
    paths = trial_files(folder, coordinates, files)
    id_table = read_table(paths["id"])
    ik = read_table(paths["ik"]) if paths["ik"] is not None else None
    from_model = paths["lengths"] is None
    if from_model and (ik is None or model is None):
        raise TrialFileError(f"{folder}: no Muscle Analysis files, and "
                             + ("no Inverse Kinematics .mot to compute them from" if ik is None
                                else "no model given to compute them with"))
    lengths = None if from_model else read_table(paths["lengths"])
    arms = {c: read_table(p) for c, p in paths["moment_arms"].items()}
    grid = id_table.time
    tolerance = GRID_TOLERANCE * float(np.median(np.diff(grid)))

    def columns(table: OpenSimTable, labels: Sequence[str]) -> np.ndarray:
        for label in labels:
            table.column(label)  # the error names the file and the column
        data = _on_grid(table, grid, tolerance, id_table)
        return np.column_stack([data[:, table.labels.index(label)] for label in labels])

    for c in coordinates:
        if not (id_table.has(f"{c}_moment") or id_table.has(f"{c}_force")):
            raise TrialFileError(f"{paths['id']}: missing column '{c}_moment' (or '{c}_force' "
                                 f"for a translation); columns: {', '.join(id_table.labels)}")
    torque_labels = [f"{c}_moment" if id_table.has(f"{c}_moment") else f"{c}_force"
                     for c in coordinates]
    torques = columns(id_table, torque_labels)
    rotational = rotational or {}
    kinematics = {}
    if ik is not None:
        data = _on_grid(ik, grid, tolerance, id_table)
        for j, c in enumerate(ik.labels):
            values = data[:, j]
            if rotational.get(c, not c.endswith(("_tx", "_ty", "_tz"))) and ik.in_degrees:
                values = np.radians(values)
            kinematics[c] = values
    meta_extra = {}
    if from_model:
        mtu, moment_arms, missing = _paths_at_poses(model, kinematics, grid, muscles,
                                                    coordinates)
        meta_extra["lengths_and_moment_arms"] = (
            f"computed by srs-drake (MusclePaths) with model {model.description.name} at the "
            "IK poses" + (f"; coordinates not in the IK held at their defaults: "
                          f"{', '.join(missing)}" if missing else ""))
    else:
        mtu = columns(lengths, muscles)
        moment_arms = np.stack([columns(arms[c], muscles) for c in coordinates], axis=2)
        check_plausible_paths(mtu, moment_arms, grid, muscles, coordinates, rotational,
                              paths["lengths"], paths["moment_arms"])
    records = [{"role": role, "file": str(table.path), "sha256": table.sha256}
               for role, table in (("inverse dynamics", id_table),
                                   ("muscle analysis lengths", lengths),
                                   *((f"muscle analysis moment arms {c}", arms[c])
                                     for c in paths["moment_arms"]),
                                   ("inverse kinematics", ik)) if table is not None]
    return Trial(name=folder.name, synthetic=False,
                 description=f"OpenSim files in {folder}", time=grid, coordinates=coordinates,
                 id_torques=torques, muscles=tuple(muscles), mtu_length=mtu,
                 moment_arms=moment_arms, kinematics=kinematics,
                 meta={"files": records, "grid_tolerance_s": tolerance, **meta_extra})


# -- from kinematics, with the package's model --------------------------------


def trial_from_kinematics(model, time: np.ndarray, coordinate_values: dict[str, np.ndarray],
                          coordinates: Sequence[str] | None = None,
                          platform_acceleration: np.ndarray | None = None,
                          name: str = "kinematics", synthetic: bool = False,
                          description: str = "") -> Trial:
    """MTU lengths and moment arms from ``MusclePaths``, ID torques from the plant.

    The coordinates' values are splined (continuous second derivative) for
    velocities and accelerations; the ID torques are the generalized forces
    ``M(q) vdot + C(q, v) v - tau_g(q)`` from ``CalcInverseDynamics``, with the
    platform acceleration (if the model has a platform) from
    ``platform_acceleration``.
    """
    from pydrake.multibody.tree import MultibodyForces

    from srs_drake.musculoskeletal.paths import MusclePaths

    plant = model.plant
    time = np.asarray(time, dtype=float)
    free = model.free_coordinates()
    coordinates = tuple(coordinates) if coordinates is not None else tuple(
        c for c in free if c != "platform_tx")
    q = np.tile(model.positions(), (time.size, 1))
    for c, values in coordinate_values.items():
        q[:, model.position_index(c)] = values
    spline = _spline(time, q)
    v = np.array([spline.EvalDerivative(t, 1).ravel() for t in time])
    vdot = np.array([spline.EvalDerivative(t, 2).ravel() for t in time])
    if platform_acceleration is not None and plant.HasJointNamed("platform_tx"):
        vdot[:, model.velocity_index("platform_tx")] = platform_acceleration
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    paths = MusclePaths(plant, model.description)
    paths_context = paths.CreateDefaultContext()
    N = len(model.description.muscle_names)
    torques = np.zeros((time.size, len(coordinates)))
    lengths = np.zeros((time.size, N))
    arms = np.zeros((time.size, N, len(coordinates)))
    cols = [model.velocity_index(c) for c in coordinates]
    for k in range(time.size):
        plant.SetPositions(context, q[k])
        plant.SetVelocities(context, v[k])
        forces.SetZero()
        plant.CalcForceElementsContribution(context, forces)  # gravity
        tau = plant.CalcInverseDynamics(context, vdot[k], forces)
        torques[k] = tau[cols]
        paths.get_input_port().FixValue(paths_context, np.r_[q[k], v[k]])
        lengths[k] = paths.GetOutputPort("mtu_length").Eval(paths_context)
        arms[k] = paths.moment_arm_matrix(paths_context)[:, cols]
    kin = {c: q[:, model.position_index(c)] for c in free}
    return Trial(name=name, synthetic=synthetic, description=description, time=time,
                 coordinates=coordinates, id_torques=torques,
                 muscles=model.description.muscle_names,
                 mtu_length=lengths, moment_arms=arms, kinematics=kin,
                 meta={"model": model.name, "inverse_dynamics": "MultibodyPlant"
                       ".CalcInverseDynamics on splined kinematics"})


