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
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from srs_drake.fit.opensim_files import (
    OpenSimTable,
    TrialFileError,
    check_same_time_grid,
    read_table,
    to_radians,
)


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
                raise ValueError(f"trial {self.name}: {name} has shape {arr.shape}, expected "
                                 f"{shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"trial {self.name}: {name} has non-finite values")
            setattr(self, name, arr)
        if T < 2 or np.any(np.diff(self.time) <= 0):
            raise ValueError(f"trial {self.name}: time must increase strictly (>= 2 samples)")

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
                raise ValueError(f"trial {self.name} has no muscle {m!r}; it has "
                                 f"{', '.join(self.muscles)}")
        for c in coordinates:
            if c not in self.coordinates:
                raise ValueError(f"trial {self.name} has no coordinate {c!r}; it has "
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
            raise ValueError(f"trial {self.name} covers {self.time[0]:g}..{self.time[-1]:g} s, "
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


def _find(folder: Path, pattern: str, what: str) -> list[Path]:
    found = sorted(folder.glob(pattern))
    if not found:
        raise TrialFileError(f"{folder}: no {what} file ({pattern})")
    return found


def load_opensim_trial(folder: str | Path, muscles: Sequence[str], coordinates: Sequence[str],
                       rotational: dict[str, bool] | None = None) -> Trial:
    """A trial from a folder of OpenSim outputs.

    Inverse Dynamics: a ``.sto`` with ``<coordinate>_moment`` (or ``_force``) columns;
    Muscle Analysis: ``*_Length.sto`` and ``*_MomentArm_<coordinate>.sto``;
    kinematics (optional): an Inverse Kinematics ``.mot``. All must share one time
    grid. ``rotational`` says which coordinates are angles (default: all).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise TrialFileError(f"{folder}: not a folder of OpenSim trial files")
    lengths = read_table(_find(folder, "*_Length.sto", "Muscle Analysis length")[0])
    arms: dict[str, OpenSimTable] = {}
    for c in coordinates:
        path = folder.glob(f"*_MomentArm_{c}.sto")
        path = next(iter(sorted(path)), None)
        if path is None:
            raise TrialFileError(f"{folder}: no Muscle Analysis moment-arm file for coordinate "
                                 f"{c!r} (*_MomentArm_{c}.sto)")
        arms[c] = read_table(path)
    id_table = None
    for path in sorted(folder.glob("*.sto")):
        if "_MuscleAnalysis_" in path.name or path.name.endswith("_Length.sto"):
            continue
        table = read_table(path)
        if any(label.endswith(("_moment", "_force")) for label in table.labels):
            id_table = table
            break
    if id_table is None:
        raise TrialFileError(f"{folder}: no Inverse Dynamics file (a .sto with "
                             "<coordinate>_moment columns)")
    ik_paths = sorted(folder.glob("*.mot"))
    ik = read_table(ik_paths[0]) if ik_paths else None
    tables = [t for t in (id_table, lengths, *arms.values(), ik) if t is not None]
    time = check_same_time_grid(tables)
    rotational = rotational or {}
    torques = []
    for c in coordinates:
        label = f"{c}_moment" if id_table.has(f"{c}_moment") else f"{c}_force"
        torques.append(id_table.column(label))
    mtu = np.column_stack([lengths.column(m) for m in muscles])
    moment_arms = np.stack([np.column_stack([arms[c].column(m) for c in coordinates])
                            for m in muscles], axis=1)
    kinematics = {}
    if ik is not None:
        for c in ik.labels:
            kinematics[c] = to_radians(ik, c, rotational.get(c, not c.endswith(("_tx", "_ty",
                                                                              "_tz"))))
    return Trial(name=folder.name, synthetic=False,
                 description=f"OpenSim files in {folder}", time=time, coordinates=coordinates,
                 id_torques=np.column_stack(torques), muscles=tuple(muscles), mtu_length=mtu,
                 moment_arms=moment_arms, kinematics=kinematics,
                 meta={"files": [str(t.path.name) for t in tables]})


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


