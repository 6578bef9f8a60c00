"""The outcome of one forward simulation of a platform perturbation, and its summary.

``PerturbationResult`` holds the sampled states and the quantities measured from them
(``measures``); ``force_shares`` and ``summarize`` derive the report's numbers from it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from srs_drake.perturbation.baseline import BaselineActivations
from srs_drake.perturbation.options import JOINTS, REPORT_TIMES, PerturbationOptions


@dataclasses.dataclass
class PerturbationResult:
    options: PerturbationOptions
    coordinates: dict[str, str]  # short joint name -> coordinate
    time: np.ndarray
    positions: np.ndarray  # (T, nq) generalized positions
    velocities: np.ndarray  # (T, nv)
    angles: dict[str, np.ndarray]  # rad, by short joint name
    torques: dict[str, np.ndarray]  # muscle torque, N m
    generalized_muscle_forces: np.ndarray  # (T, nv)
    platform: dict[str, np.ndarray]  # position, velocity, acceleration
    platform_acceleration_simulated: np.ndarray | None  # check_platform_tracking only
    cop_anterior_of_ankle: np.ndarray  # m
    muscle_names: tuple[str, ...]
    tendon_force: np.ndarray  # (T, N), N
    srs_force_along: np.ndarray  # (T, N), N, projected on the tendon
    active_force_along: np.ndarray
    passive_force_along: np.ndarray
    baseline: BaselineActivations
    posture: dict[str, float]
    ankle_stiffness_nm_per_rad: float
    ankle_stiffness_mgh: float
    mgh: float
    integration_seconds: float  # the integrator's calls only (integrate.Integration.seconds):
    # solve_ivp (radau5; each delay-line segment's with feedback), or a Drake integrator's
    # Simulator.Initialize and AdvanceTo
    total_seconds: float  # the whole simulate_perturbation call: build, baseline, post-processing
    steps: int
    integrator: dict
    curve_set: str
    balance_generalized_force: dict = dataclasses.field(default_factory=dict)  # N m
    feedback: dict | None = None  # feedback runs: traces (measures.measure_run)

    def index_at(self, t: float) -> int:
        return int(np.argmin(np.abs(self.time - t)))

    def angle_change_deg(self, joint: str, t: float) -> float:
        k = self.index_at(t)
        return math.degrees(self.angles[joint][k] - self.angles[joint][0])

    def torque_change(self, joint: str, t: float) -> float:
        k = self.index_at(t)
        return float(self.torques[joint][k] - self.torques[joint][0])


def force_shares(result: PerturbationResult, t: float) -> dict:
    """Shares of SRS and contractile element in muscle force and its change at time ``t``.

    Forces are along the tendon. Share of force: ``sum F_SRS / sum F_T`` (and the
    same for the contractile element). Share of the change since onset:
    ``sum |dF_SRS| / sum (|dF_CE| + |dF_PE| + |dF_SRS|)`` over all muscles (each
    component's part in the total amount of change), and per muscle the signed
    ``dF_SRS / dF_T``.
    """
    k = result.index_at(t)
    d = {name: arr[k] - arr[0] for name, arr in (("srs", result.srs_force_along),
                                                 ("active", result.active_force_along),
                                                 ("passive", result.passive_force_along),
                                                 ("tendon", result.tendon_force))}
    total_change = np.abs(d["srs"]).sum() + np.abs(d["active"]).sum() + \
        np.abs(d["passive"]).sum()
    per_muscle = {}
    for i, m in enumerate(result.muscle_names):
        dT = d["tendon"][i]
        per_muscle[m] = {
            "tendon_force_N": float(result.tendon_force[k, i]),
            "srs_share_of_force": float(result.srs_force_along[k, i] / result.tendon_force[k, i]),
            "contractile_share_of_force": float(result.active_force_along[k, i]
                                                / result.tendon_force[k, i]),
            "force_change_N": float(dT),
            "srs_share_of_force_change": float(d["srs"][i] / dT) if abs(dT) > 1e-6 else None,
            "contractile_share_of_force_change": float(d["active"][i] / dT)
            if abs(dT) > 1e-6 else None,
        }
    return {
        "srs_share_of_force": float(result.srs_force_along[k].sum() / result.tendon_force[k].sum()),
        "contractile_share_of_force": float(result.active_force_along[k].sum()
                                            / result.tendon_force[k].sum()),
        "srs_share_of_force_change": float(np.abs(d["srs"]).sum() / total_change)
        if total_change > 0 else 0.0,
        "contractile_share_of_force_change": float(np.abs(d["active"]).sum() / total_change)
        if total_change > 0 else 0.0,
        "muscles": per_muscle,
    }


def summarize(result: PerturbationResult) -> dict:
    """``summary.json`` content."""
    times = [t for t in REPORT_TIMES if t <= result.time[-1] + 1e-12] or [result.time[-1]]
    key = {t: f"{t:g}" for t in times}
    o = result.options
    return {
        "options": dataclasses.asdict(o),
        "angle_change_deg": {j: {key[t]: result.angle_change_deg(j, t) for t in times}
                             for j in JOINTS},
        "torque_change_Nm": {j: {key[t]: result.torque_change(j, t) for t in times}
                             for j in JOINTS},
        "cop_anterior_m": {"min": float(result.cop_anterior_of_ankle.min()),
                           "max": float(result.cop_anterior_of_ankle.max()),
                           "at_onset": float(result.cop_anterior_of_ankle[0])},
        "srs_share_of_force": {key[t]: force_shares(result, t)["srs_share_of_force"]
                               for t in times},
        "srs_share_of_force_change": {key[t]: force_shares(result, t)["srs_share_of_force_change"]
                                      for t in times},
        "contractile_share_of_force": {key[t]: force_shares(result, t)[
            "contractile_share_of_force"] for t in times},
        "contractile_share_of_force_change": {key[t]: force_shares(result, t)[
            "contractile_share_of_force_change"] for t in times},
        "muscle_shares": {key[t]: force_shares(result, t)["muscles"] for t in times},
        "ankle_stiffness_mgh": result.ankle_stiffness_mgh,
        "ankle_stiffness_Nm_per_rad": result.ankle_stiffness_nm_per_rad,
        "mgh_Nm": result.mgh,
        "baseline_activations": dict(zip(result.muscle_names,
                                         result.baseline.activations.tolist())),
        "baseline_solver": {"solver": result.baseline.solver, "status": result.baseline.status,
                            "snopt": None if result.baseline.snopt is None
                            else result.baseline.snopt.as_dict(),
                            "max_torque_residual_Nm": result.baseline.max_residual},
        "balance_generalized_force_Nm": result.balance_generalized_force,
        "posture_deg": {c: math.degrees(v) for c, v in result.posture.items()},
        "min_tendon_force_N": dict(zip(result.muscle_names,
                                       result.tendon_force.min(axis=0).tolist())),
        "curve_set": result.curve_set,
        **({"feedback": result.feedback["measures"]} if result.feedback else {}),
        "integrator": result.integrator,
        "integrator_steps": result.steps,
        "integration_seconds": result.integration_seconds,
        "total_seconds": result.total_seconds,
    }
