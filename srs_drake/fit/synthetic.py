"""Synthetic trials for the built-in models, from the perturbed-standing simulation.

``synthetic-forward`` / ``synthetic-backward``: the standing2d model's forward
simulation of a platform translation (``srs_drake.perturbation``) at its
baseline activations, SRS on. Its ID torques are the muscles' generalized
forces (the only actuators), its MTU lengths and moment arms those of
``MusclePaths`` along the simulated motion. The SRS law is the smooth one of
width ``SRS_SMOOTHING_WIDTH``, as in the fit, so a fit can recover the
activations exactly.

For leg3d the same simulated hip, knee and ankle angles are applied to the
3D leg (hip adduction and rotation at 0); its torques are the standing
model's per leg (half of them: that model's muscles stand for two legs) and
zero about the hip's adduction and rotation axes, and its MTU lengths and
moment arms are leg3d's own.

Optional Gaussian noise is added to the torques (``noise_Nm``).
"""

from __future__ import annotations

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.fit.trial import Trial
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import load_model
from srs_drake.perturbation.simulate import JOINTS, PerturbationOptions, simulate_perturbation

SRS_SMOOTHING_WIDTH = 1e-4
TRIAL_NAMES = ("synthetic-forward", "synthetic-backward")


def _paths_along(model, q: np.ndarray, v: np.ndarray, coordinates):
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    cols = [model.velocity_index(c) for c in coordinates]
    T, N = q.shape[0], len(model.description.muscle_names)
    lengths = np.zeros((T, N))
    arms = np.zeros((T, N, len(coordinates)))
    for k in range(T):
        paths.get_input_port().FixValue(context, np.r_[q[k], v[k]])
        lengths[k] = paths.GetOutputPort("mtu_length").Eval(context)
        arms[k] = paths.moment_arm_matrix(context)[:, cols]
    return lengths, arms


def synthetic_trial(name: str = "synthetic-backward", model: str = "standing2d",
                    duration: float = 0.1, noise_Nm: float = 0.0, seed: int = 0,
                    srs_smoothing_width: float = SRS_SMOOTHING_WIDTH) -> Trial:
    """A synthetic trial (module doc); ``name`` is one of ``TRIAL_NAMES``."""
    if name not in TRIAL_NAMES:
        raise SrsDrakeError(f"unknown synthetic trial {name!r}; known: {', '.join(TRIAL_NAMES)}")
    if model not in ("standing2d", "leg3d"):
        raise SrsDrakeError(f"synthetic trials exist for standing2d and leg3d, not {model!r}")
    direction = name.split("-", 1)[1]
    sim = simulate_perturbation(PerturbationOptions(
        direction=direction, srs=True, duration=duration, srs_smoothing_width=srs_smoothing_width,
        integrator_accuracy=1e-6))
    standing = load_model("standing2d")
    flex = tuple(JOINTS.values())  # ankle, knee, hip coordinates
    coords = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
    torques = np.column_stack([sim.generalized_muscle_forces[:, standing.velocity_index(c)]
                               for c in coords])
    meta = {"simulation": sim.options.label(), "true_activations":
            dict(zip(sim.muscle_names, sim.baseline.activations.tolist())),
            "srs_smoothing_width": srs_smoothing_width, "model": model}
    if model == "standing2d":
        lengths, arms = _paths_along(standing, sim.positions, sim.velocities, coords)
        muscles = standing.description.muscle_names
        kin = {c: sim.positions[:, standing.position_index(c)] for c in
               standing.free_coordinates()}
        platform = sim.platform
        description = (f"synthetic: standing2d forward simulation, {direction} platform "
                       "translation, SRS on, baseline activations")
    else:
        leg = load_model("leg3d")
        coords = tuple(c for c in leg.free_coordinates())
        q = np.tile(leg.positions(), (sim.time.size, 1))
        v = np.zeros((sim.time.size, leg.plant.num_velocities()))
        for c in flex:
            q[:, leg.position_index(c)] = sim.positions[:, standing.position_index(c)]
            v[:, leg.velocity_index(c)] = sim.velocities[:, standing.velocity_index(c)]
        lengths, arms = _paths_along(leg, q, v, coords)
        per_leg = {c: 0.5 * torques[:, i] for i, c in
                   enumerate(("hip_flexion_r", "knee_angle_r", "ankle_angle_r"))}
        torques = np.column_stack([per_leg.get(c, np.zeros(sim.time.size)) for c in coords])
        muscles = leg.description.muscle_names
        kin = {c: q[:, leg.position_index(c)] for c in coords}
        platform = sim.platform
        meta.pop("true_activations")
        description = (f"synthetic: leg3d driven by the standing2d simulation's hip, knee and "
                       f"ankle angles ({direction} translation); per-leg torques, none about "
                       "hip adduction and rotation")
    if noise_Nm > 0:
        torques = torques + np.random.default_rng(seed).normal(0.0, noise_Nm, torques.shape)
        description += f"; Gaussian torque noise sd {noise_Nm:g} N m (seed {seed})"
        meta["noise_Nm"] = noise_Nm
    return Trial(name=f"{name} ({model})", synthetic=True, description=description,
                 time=sim.time, coordinates=coords, id_torques=torques, muscles=muscles,
                 mtu_length=lengths, moment_arms=arms, kinematics=kin, platform=platform,
                 meta=meta)
