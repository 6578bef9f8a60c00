"""Summaries of a model for ``srs-drake model-info`` and ``srs-drake paths``."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.musculoskeletal.paths import MusclePaths
from srs_drake.musculoskeletal.plant import MusculoskeletalModel
from srs_drake.musculoskeletal.posture import gravity_torques
from srs_drake.osim.drake_model import PLATFORM, PLATFORM_JOINT


def platform_link(meta: dict) -> str | None:
    """The platform link srs-drake added (``--root platform:BODY``), from the model's own
    metadata: the root option and a link that stands for no OpenSim body; None if none.
    (An OpenSim body that happens to be called ``platform`` is a body like any other.)"""
    root = str(meta.get("options", {}).get("root", ""))
    if not root.startswith("platform:"):
        return None
    for b in meta["bodies"]:
        if b["name"] == PLATFORM and b.get("opensim_body", b["name"]) is None:
            return b["name"]
    return None


def model_info(model: MusculoskeletalModel) -> dict:
    """Bodies, joints, coordinates (a coupled one with its coupling), muscles, wrap
    objects, approximations, total mass (and standing data if any).

    ``bodies`` are every OpenSim body of the model (massless ones included) and
    ``total_mass_kg`` is their sum; the platform link of a standing model
    (``platform_link``) is reported apart, as ``platform``, and is not in the total;
    ``massless_links`` are the links between the degrees of freedom of a joint."""
    d = model.description
    meta = d.meta
    platform = platform_link(meta)
    coupled = {c["name"]: c["coupled"] for c in meta["coordinates"] if c.get("coupled")}

    def is_body(b) -> bool:
        if b["name"] == platform:
            return False
        return b["opensim_body"] is not None if "opensim_body" in b else b["mass"] > 0

    bodies = [b for b in meta["bodies"] if is_body(b)]
    info = {
        "name": d.name,
        "directory": str(d.directory),
        "source": meta.get("source"),
        "total_mass_kg": float(sum(b["mass"] for b in bodies)),
        "bodies": [{"name": b["name"], "mass_kg": b["mass"], "mass_center_m": b["mass_center"],
                    "mass_scale": b["mass_scale"]} for b in bodies],
        "platform": None if platform is None else {
            "name": platform,
            "mass_kg": next(b["mass"] for b in meta["bodies"] if b["name"] == platform),
            "joint": PLATFORM_JOINT,
            "root": meta["options"]["root"],
            "note": "added by import-osim --root platform:BODY; not in total_mass_kg"},
        "massless_links": [b["name"] for b in meta["bodies"]
                           if not is_body(b) and b["name"] != platform],
        "joints": meta["joints"],
        "coordinates": [
            {"name": c.name, "motion_type": c.motion_type, "default": c.default_value,
             "range": list(c.range), "locked": c.locked,
             **({"locked_value": c.value_if_locked} if c.locked else {}),
             **({"coupled": coupled[c.name]} if c.name in coupled else {})}
            for c in d.coordinates
        ],
        "coupled_joints": meta.get("coupled_joints", []),
        "wrap_objects": [{"name": w["name"], "kind": w["kind"], "body": w["body"],
                          "active": w["active"],
                          "muscles": [n for n, wraps in zip(d.muscle_names, d.muscle_wraps)
                                      if any(x["object"] == w["name"] for x in wraps)]}
                         for w in d.wrap_objects],
        "muscles": [
            {"name": n, "max_isometric_force_N": float(p.max_isometric_force[i]),
             "optimal_fiber_length_m": float(p.optimal_fiber_length[i]),
             "tendon_slack_length_m": float(p.tendon_slack_length[i]),
             "pennation_angle_at_optimal_rad": float(p.pennation_angle_at_optimal[i]),
             "max_contraction_velocity_lM0_per_s": float(p.max_contraction_velocity[i])}
            for p in [d.muscle_parameters] for i, n in enumerate(p.names)
        ],
        "hinge_approximations": meta.get("hinge_approximations", []),
        "dropped_muscles": meta.get("dropped_muscles", []),
    }
    posture = meta.get("standing_posture")
    if posture:
        info["standing_posture"] = posture
        info["gravity_torques_at_standing_posture_Nm"] = gravity_torques(
            model, posture["coordinates_rad"])
    return info


def format_model_info(info: dict) -> str:
    lines = [f"model {info['name']} (from {info['source']}; {info['directory']})", ""]
    lines.append(f"bodies ({len(info['bodies'])}):")
    for b in info["bodies"]:
        scale = f"  (x{b['mass_scale']:g})" if b["mass_scale"] != 1 else ""
        com = " ".join(f"{v:+.4f}" for v in b["mass_center_m"])
        lines.append(f"  {b['name']:<12} {b['mass_kg']:9.4f} kg  com [{com}] m{scale}")
    p = info.get("platform")
    lines.append(f"total mass: {info['total_mass_kg']:.4f} kg (all {len(info['bodies'])} "
                 "bodies" + ("; the platform is not included)" if p else ")"))
    if p:
        lines.append(f"platform: {p['name']} {p['mass_kg']:.4f} kg, sliding on joint "
                     f"{p['joint']} (added by --root {p['root']}; not a body of the OpenSim "
                     "model)")
    lines.append("")
    lines.append(f"joints ({len(info['joints'])}):")
    for j in info["joints"]:
        lines.append(f"  {j['name']:<22} {j['type']:<9} {j['parent']} -> {j['child']}")
    lines.append("")
    lines.append("coordinates (deg for rotations, m for translations):")
    for c in info["coordinates"]:
        k = math.degrees(1) if c["motion_type"] == "rotational" else 1.0
        state = f"locked at {c['locked_value'] * k:g}" if c["locked"] else "free"
        if "coupled" in c:
            state = (f"follows {c['coupled']['independent_coordinate']} "
                     f"({c['coupled']['constraint']})")
        lines.append(f"  {c['name']:<20} {c['motion_type']:<13} default {c['default'] * k:8.3f} "
                     f"range [{c['range'][0] * k:8.3f}, {c['range'][1] * k:8.3f}]  {state}")
    lines.append("")
    lines.append(f"muscles ({len(info['muscles'])}):  F0 [N]  lM0 [m]  lTs [m]  alpha0 [deg]")
    for m in info["muscles"]:
        lines.append(f"  {m['name']:<14} {m['max_isometric_force_N']:8.1f} "
                     f"{m['optimal_fiber_length_m']:8.4f} {m['tendon_slack_length_m']:8.4f} "
                     f"{math.degrees(m['pennation_angle_at_optimal_rad']):8.2f}")
    if info["wrap_objects"]:
        lines += ["", f"wrap objects ({len(info['wrap_objects'])}):"]
        for w in info["wrap_objects"]:
            lines.append(f"  {w['name']:<26} {w['kind']:<9} on {w['body']:<10} "
                         + ("" if w["active"] else "(inactive) ")
                         + ", ".join(w["muscles"]))
    for h in info["hinge_approximations"]:
        lines.append("")
        lo, hi = (math.degrees(v) for v in h["fit_range_rad"])
        rotation = h.get("max_rotation_error_in_fit_range_rad")
        lines.append(f"approximation: {h['joint']} is a fixed-axis hinge; child origin within "
                     f"{h['max_child_origin_error_in_fit_range_m'] * 1e3:.2f} mm of OpenSim's "
                     f"over {lo:.0f}..{hi:.0f} deg and "
                     f"{h['max_child_origin_error_over_coordinate_range_m'] * 1e3:.2f} mm over "
                     "the coordinate's range"
                     + ("" if rotation is None else
                        f", orientation within {math.degrees(rotation):.1f} deg and "
                        f"{math.degrees(h['max_rotation_error_over_coordinate_range_rad']):.1f}"
                        " deg")
                     + " (muscle geometry exact)")
    for c in info["coupled_joints"]:
        lines.append("")
        lines.append(f"approximation: {c['welded_body']} ({c['joint']}) is welded in the plant "
                     f"at {c['dependent_coordinate']} = {c['welded_at_dependent_value']:g}; its "
                     f"{c['body_mass_kg']:.3f} kg mass center moves up to "
                     f"{c['max_mass_center_displacement_m'] * 1e3:.0f} mm over "
                     f"{c['independent_coordinate']}'s range (muscle geometry exact: it follows "
                     f"{c['independent_coordinate']})")
    if "standing_posture" in info:
        p = info["standing_posture"]
        angles = ", ".join(f"{k} {v:+.2f} deg" for k, v in p["coordinates_deg"].items())
        lines += ["", f"quiet-standing posture: {angles}",
                  f"  center of mass {p['com_anterior_of_ankle_m'] * 100:.2f} cm anterior of the "
                  f"ankle, trunk lean {math.degrees(p['trunk_lean_rad']):+.2f} deg",
                  "gravity torques at that posture (generalized gravity force, N m):"]
        for k, v in info["gravity_torques_at_standing_posture_Nm"].items():
            lines.append(f"  {k:<20} {v:+10.3f}")
    return "\n".join(lines)


def parse_pose(model: MusculoskeletalModel, items,
               allow_out_of_range: bool = False) -> dict[str, float]:
    """``COORD=VALUE`` items: degrees for rotational coordinates, metres for translations.

    A value outside the coordinate's range in the model (OpenSim's ``range``) is refused
    unless ``allow_out_of_range``; a coordinate named twice is refused.
    """
    pose = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep:
            raise SrsDrakeError(f"--pose {item!r}: expected COORD=VALUE")
        info = model.description.coordinate(name.strip())
        if info.locked:
            raise SrsDrakeError(f"--pose {item!r}: coordinate {info.name!r} is locked in model "
                                f"{model.name}")
        if info.name in pose:
            raise SrsDrakeError(f"--pose {item!r}: coordinate {info.name!r} is given twice")
        try:
            v = float(value)
        except ValueError:
            raise SrsDrakeError(f"--pose {item!r}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise SrsDrakeError(f"--pose {item!r}: value must be finite")
        rotational = info.motion_type == "rotational"
        v_si = math.radians(v) if rotational else v
        lo, hi = info.range
        if not (lo <= v_si <= hi or allow_out_of_range):
            shown = (f"[{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg" if rotational
                     else f"[{lo:.4g}, {hi:.4g}] m")
            raise SrsDrakeError(f"--pose {item!r}: outside the coordinate's range {shown} in "
                                f"model {model.name}; pass --allow-out-of-range to evaluate it")
        pose[info.name] = v_si
    return pose


def path_table(model: MusculoskeletalModel, pose: Mapping[str, float]) -> dict:
    """MTU length and moment arms about every free coordinate at a pose."""
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    q = model.positions(pose)
    paths.get_input_port().FixValue(context, np.r_[q, np.zeros(model.plant.num_velocities())])
    length = paths.GetOutputPort("mtu_length").Eval(context)
    arms = paths.moment_arm_matrix(context)
    coords = model.free_coordinates()
    return {
        "pose": {c: float(q[model.position_index(c)]) for c in coords},
        "mtu_length": {m: float(length[i]) for i, m in enumerate(model.description.muscle_names)},
        "moment_arm": {m: {c: float(arms[i, model.velocity_index(c)]) for c in coords}
                       for i, m in enumerate(model.description.muscle_names)},
    }


def format_path_table(table: dict) -> str:
    coords = list(table["pose"])
    header = f"{'muscle':<14} {'lMT [m]':>9} " + " ".join(f"{c:>16}" for c in coords)
    lines = ["pose: " + ", ".join(f"{c}={v:.6g}" for c, v in table["pose"].items()),
             "moment arms in m (r = -dlMT/dq)", header]
    for m, length in table["mtu_length"].items():
        lines.append(f"{m:<14} {length:9.5f} " + " ".join(
            f"{table['moment_arm'][m][c]:16.5f}" for c in coords))
    return "\n".join(lines)
