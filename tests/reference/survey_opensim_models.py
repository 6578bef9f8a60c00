"""Every model distributed in opensim-models through ``srs-drake import-osim``, against OpenSim.

Development script: it needs the ``opensim`` package (4.6) and a copy of
github.com/opensim-org/opensim-models (``--models DIR``: a checkout, or a bare mirror with
``--git``), neither of which the package or its tests need. For each ``.osim`` file it runs
``srs-drake import-osim FILE --root ground --skip-unsupported`` in a subprocess and records
the exit status, whether a traceback was printed, and the error line; for each model that
imports, it compares ``MusclePaths`` with OpenSim 4.6 at 8 random poses (seed 0; every free
coordinate uniform in its range, clipped to +-3; coupled coordinates from their coupler
functions): ``GeometryPath::getLength`` of every muscle and ``computeMomentArm`` about the
first 8 free coordinates. Writes ``tests/fixtures/opensim_models_survey.json``.

Run from the repository root::

    /tmp/osimvenv/bin/python tests/reference/survey_opensim_models.py --git \\
        --models /work/.mirror/opensim-org+opensim-models/repo
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "tests" / "fixtures" / "opensim_models_survey.json"
SCRIPT = "tests/reference/survey_opensim_models.py"
POSES = 8
SEED = 0


def model_files(models: Path, git: bool, work: Path) -> list[tuple[str, Path]]:
    if not git:
        return [(str(p.relative_to(models)), p) for p in sorted(models.rglob("*.osim"))]
    names = subprocess.run(["git", "ls-tree", "-r", "HEAD", "--name-only"],
                           capture_output=True, text=True, check=True, cwd=models).stdout
    out = []
    for k, name in enumerate(n for n in names.splitlines() if n.endswith(".osim")):
        path = work / f"model{k}.osim"
        path.write_bytes(subprocess.run(["git", "show", f"HEAD:{name}"], capture_output=True,
                                        check=True, cwd=models).stdout)
        out.append((name, path))
    return out


def compare(source: Path, folder: Path) -> dict:
    from srs_drake.musculoskeletal.paths import MusclePaths
    from srs_drake.musculoskeletal.plant import load_model

    m = osim.Model(str(source))
    s = m.initSystem()
    model = load_model(folder)
    paths = MusclePaths(model.plant, model.description)
    context = paths.CreateDefaultContext()
    free = [c for c in model.free_coordinates() if c != "platform_tx"]
    coordinates = m.getCoordinateSet()
    couplers = []
    for i in range(m.getConstraintSet().getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(m.getConstraintSet().get(i))
        if c is not None and c.get_isEnforced():
            couplers.append(c)
    rng = np.random.default_rng(SEED)
    names = list(model.description.muscle_names)
    worst_length = worst_arm = 0.0
    for _ in range(POSES):
        values = {}
        for c in free:
            co = coordinates.get(c)
            lo, hi = max(co.getRangeMin(), -3.0), min(co.getRangeMax(), 3.0)
            values[c] = float(rng.uniform(lo, hi))
            co.setValue(s, values[c], False)
        for c in couplers:
            independent = c.getIndependentCoordinateNames()
            x = osim.Vector(independent.getSize(), 0.0)
            for j in range(independent.getSize()):
                x.set(j, coordinates.get(independent.get(j)).getValue(s))
            coordinates.get(c.getDependentCoordinateName()).setValue(
                s, c.getFunction().calcValue(x), False)
        m.realizePosition(s)
        paths.get_input_port().FixValue(
            context, np.r_[model.positions(values), np.zeros(model.plant.num_velocities())])
        lengths = paths.GetOutputPort("mtu_length").Eval(context)
        arms = paths.moment_arm_matrix(context)
        for i, name in enumerate(names):
            muscle = m.getMuscles().get(name)
            worst_length = max(worst_length, abs(lengths[i] - muscle.getLength(s)))
            for c in free[:8]:
                arm = muscle.getGeometryPath().computeMomentArm(s, coordinates.get(c))
                worst_arm = max(worst_arm, abs(arms[i, model.velocity_index(c)] - arm))
    return {"muscles": len(names), "free_coordinates": len(free),
            "wrap_objects": len(model.description.wrap_objects),
            "max_length_error_m": worst_length, "max_moment_arm_error_m": worst_arm}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, required=True)
    parser.add_argument("--git", action="store_true", help="--models is a git repository")
    args = parser.parse_args()
    osim.Logger.setLevelString("error")
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=args.models).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name, path in model_files(args.models, args.git, work):
            folder = work / (path.stem + "_out")
            run = subprocess.run([str(Path(sys.executable).parent / "srs-drake"),
                                  "import-osim", str(path), "--out", str(folder), "--root",
                                  "ground", "--skip-unsupported"], capture_output=True,
                                 text=True, timeout=600)
            errors = [line for line in run.stderr.splitlines() if ": error:" in line]
            row = {"file": name, "exit_status": run.returncode,
                   "traceback": "Traceback" in run.stderr,
                   "error": errors[0] if errors else None}
            if run.returncode == 0:
                row.update(compare(path, folder))
            rows.append(row)
            print(f"{name}: {row.get('error') or 'imported'}"
                  + (f"; length {row['max_length_error_m']:.1e} m, moment arm "
                     f"{row['max_moment_arm_error_m']:.1e} m" if run.returncode == 0 else ""))
    imported = [r for r in rows if r["exit_status"] == 0]
    OUT.write_text(json.dumps({
        "script": SCRIPT, "opensim_version": osim.__version__,
        "python": platform.python_version(), "opensim_models_commit": commit,
        "poses": POSES, "seed": SEED, "models": rows,
        "summary": {"files": len(rows), "imported": len(imported),
                    "tracebacks": sum(r["traceback"] for r in rows),
                    "max_length_error_m": max(r["max_length_error_m"] for r in imported),
                    "max_moment_arm_error_m": max(r["max_moment_arm_error_m"]
                                                  for r in imported)},
    }, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
