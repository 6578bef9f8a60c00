"""Extract the built-in muscle tables from OpenSim's gait models.

Reads the right-leg muscles of ``gait10dof18musc.osim`` (9) and
``gait2392_millard2012muscle.osim`` (43; the trunk muscles, whose paths reach
the torso, are left out) with the standard-library XML parser (OpenSim is not
needed), and writes their max isometric force, optimal fiber length, tendon
slack length, pennation angle at optimal length and max contraction velocity
to ``srs_drake/data/<model>_right_leg.json`` with the model's attribution.
The ``.osim`` files themselves are not committed.

Run from the repository root::

    python models/extract_muscle_table.py [--models-dir ../shared/models]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MODELS = ROOT.parent / "shared" / "models"
DATA = ROOT / "srs_drake" / "data"
MODELS = {
    # model name: (file, expected number of right-leg muscles, credit line)
    "gait10dof18musc": (
        "gait10dof18musc.osim", 9,
        "a planar 10-DOF, 18-muscle gait model by Ajay Seth, closely based on the gait2392 "
        "model",
    ),
    "gait2392": (
        "gait2392_millard2012muscle.osim", 43,
        "the 23-DOF, 92-muscle gait2392 model (Millard2012EquilibriumMuscle version)",
    ),
}
TRUNK_BODIES = {"torso"}

PROPERTIES = {
    "max_isometric_force": "max_isometric_force",
    "optimal_fiber_length": "optimal_fiber_length",
    "tendon_slack_length": "tendon_slack_length",
    "pennation_angle_at_optimal": "pennation_angle_at_optimal",
    "max_contraction_velocity": "max_contraction_velocity",
}


def _path_bodies(element) -> set[str]:
    bodies = set()
    for frame in element.iter("socket_parent_frame"):
        bodies.add((frame.text or "").strip().rsplit("/", 1)[-1])
    return bodies


def extract(osim_path: Path, expected: int) -> list[dict]:
    root = ET.parse(osim_path).getroot()
    force_set = root.find("./Model/ForceSet/objects")
    if force_set is None:
        raise ValueError(f"{osim_path}: no Model/ForceSet/objects element")
    muscles = []
    for element in force_set:
        name = element.get("name", "")
        if not name.endswith("_r") or element.find("max_isometric_force") is None:
            continue
        if _path_bodies(element) & TRUNK_BODIES:
            continue
        row: dict = {"name": name, "opensim_class": element.tag}
        for key, tag in PROPERTIES.items():
            child = element.find(tag)
            if child is None or child.text is None:
                raise ValueError(f"{osim_path}: muscle {name!r} has no <{tag}>")
            row[key] = float(child.text)
        muscles.append(row)
    if len(muscles) != expected:
        raise ValueError(
            f"{osim_path}: expected {expected} right-leg muscles, found {len(muscles)}")
    return muscles


def write_table(model: str, models_dir: Path) -> Path:
    filename, expected, credit = MODELS[model]
    osim = models_dir / filename
    muscles = extract(osim, expected)
    data = {
        "source": f"{filename}, OpenSim example model (right-leg muscles)",
        "source_sha256": hashlib.sha256(osim.read_bytes()).hexdigest(),
        "license": "CC BY 3.0 (https://creativecommons.org/licenses/by/3.0/)",
        "attribution": (
            f"Muscle parameters from the OpenSim model {model}, {credit}, by Delp, Loan, Hoy, "
            "Zajac, Topp, Rosen, Thelen, Anderson and Seth (lower-extremity joints after Delp "
            "et al. 1990, IEEE Trans Biomed Eng 37:757). Distributed with OpenSim by the "
            "OpenSim authors under CC BY 3.0; values copied unchanged."
        ),
        "generated_by": "models/extract_muscle_table.py",
        "units": {
            "max_isometric_force": "N",
            "optimal_fiber_length": "m",
            "tendon_slack_length": "m",
            "pennation_angle_at_optimal": "rad",
            "max_contraction_velocity": "optimal fiber lengths per second",
        },
        "muscles": muscles,
    }
    out = DATA / f"{model}_right_leg.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(out)
    print(f"wrote {out} ({len(muscles)} muscles)")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models-dir", type=Path, default=DEFAULT_MODELS)
    args = parser.parse_args()
    for model in MODELS:
        write_table(model, args.models_dir)


if __name__ == "__main__":
    main()
