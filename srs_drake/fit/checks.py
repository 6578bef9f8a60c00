"""Checks of a trial against the model it is fitted with.

The MTU lengths and moment arms a trial records (OpenSim's Muscle Analysis)
should be the model's own at the trial's poses: srs-drake's muscle geometry
equals OpenSim's to 1e-15 m (``tests/test_muscle_paths.py``), so a larger
difference means a different model or a different scaling of the subject than
the one that made the trial.
"""

from __future__ import annotations

import warnings

import numpy as np

from srs_drake.fit.trial import Trial

LENGTH_MISMATCH_M = 2e-3
"""A recorded MTU length further than this from the model's at the trial's pose warns."""


MOMENT_ARM_MISMATCH_M = 5e-3
"""A recorded moment arm further than this from the model's at the trial's pose warns."""


def path_mismatch(trial: Trial, model, samples: int = 5) -> tuple[dict[str, float],
                                                                   dict[str, float]]:
    """Per muscle, the largest |recorded - model| MTU length and moment arm (over the
    trial's coordinates that are free in the model) [m] at ``samples`` poses of the
    trial (its kinematics; coordinates it lacks at the model's defaults). Empty when
    the trial has no kinematics of the model's coordinates."""
    from srs_drake.musculoskeletal.paths import MusclePaths

    coords = [c for c in model.free_coordinates() if c in trial.kinematics]
    if not coords:
        return {}, {}
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    names = list(model.description.muscle_names)
    index = [names.index(m) for m in trial.muscles]
    free = set(model.free_coordinates())
    shared = [j for j, c in enumerate(trial.coordinates) if c in free]
    columns = [model.velocity_index(trial.coordinates[j]) for j in shared]
    nv = model.plant.num_velocities()
    worst_length = np.zeros(len(trial.muscles))
    worst_arm = np.zeros(len(trial.muscles))
    for k in np.unique(np.linspace(0, trial.time.size - 1, samples).round().astype(int)):
        q = model.positions({c: float(trial.kinematics[c][k]) for c in coords})
        paths.get_input_port().FixValue(context, np.r_[q, np.zeros(nv)])
        ours = paths.GetOutputPort("mtu_length").Eval(context)[index]
        arms = paths.moment_arm_matrix(context)[index][:, columns]
        worst_length = np.maximum(worst_length, np.abs(trial.mtu_length[k] - ours))
        if shared:
            worst_arm = np.maximum(worst_arm,
                                   np.abs(trial.moment_arms[k][:, shared] - arms).max(axis=1))
    return (dict(zip(trial.muscles, worst_length.tolist())),
            dict(zip(trial.muscles, worst_arm.tolist())))


def length_mismatch(trial: Trial, model, samples: int = 5) -> dict[str, float]:
    """Per muscle, the largest |recorded - model| MTU length [m] (``path_mismatch``)."""
    return path_mismatch(trial, model, samples)[0]


def _warning(trial: Trial, model, what: str, limit: float, mismatch: dict) -> str | None:
    bad = sorted(((m, d) for m, d in mismatch.items() if d > limit), key=lambda item: -item[1])
    if not bad:
        return None
    return (f"trial {trial.label}: recorded {what} differ from model "
            f"{model.description.name}'s at the trial's poses by more than "
            f"{limit * 1e3:g} mm for {len(bad)} of {len(mismatch)} muscles ("
            + ", ".join(f"{m} {d * 1e3:.1f} mm" for m, d in bad[:6])
            + (", ..." if len(bad) > 6 else "")
            + "): is it the model (and the scaling) that made the trial?")


def check_trial_against_model(trial: Trial, model) -> list[str]:
    """Warnings (also issued with ``warnings.warn``) for muscles whose recorded lengths
    differ from the model's by more than ``LENGTH_MISMATCH_M``, or whose recorded moment
    arms differ by more than ``MOMENT_ARM_MISMATCH_M``."""
    if trial.synthetic:
        return []
    lengths, arms = path_mismatch(trial, model)
    messages = [m for m in (_warning(trial, model, "MTU lengths", LENGTH_MISMATCH_M, lengths),
                            _warning(trial, model, "moment arms", MOMENT_ARM_MISMATCH_M, arms))
                if m]
    for message in messages:
        warnings.warn(message, UserWarning, stacklevel=2)
    return messages
