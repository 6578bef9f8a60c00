"""Built-in muscle tables: the right-leg muscles of OpenSim's gait models.

``gait10dof18musc`` (9 muscles, the default) and ``gait2392`` (43 leg
muscles), generated from OpenSim's ``.osim`` files by
``models/extract_muscle_table.py``; see the attribution in each data file
(CC BY 3.0, the OpenSim authors).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from functools import cache
from importlib import resources

from srs_drake.errors import SrsDrakeError
from srs_drake.muscle.parameters import MuscleParameters

DEFAULT_TABLE = "gait10dof18musc"
TABLES = ("gait10dof18musc", "gait2392")
_FIELDS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
           "pennation_angle_at_optimal", "max_contraction_velocity")


@cache
def _table(model: str) -> dict:
    if model not in TABLES:
        raise SrsDrakeError(f"unknown muscle table {model!r}; built-in tables: {', '.join(TABLES)}")
    text = resources.files("srs_drake.data").joinpath(f"{model}_right_leg.json").read_text()
    return json.loads(text)



def builtin_muscle_names(model: str = DEFAULT_TABLE) -> tuple[str, ...]:
    return tuple(m["name"] for m in _table(model)["muscles"])


def builtin_muscles(names: Sequence[str] | str | None = None, *, model: str = DEFAULT_TABLE,
                    **overrides) -> MuscleParameters:
    """Parameters of the named muscles of a built-in table (all when ``names`` is None).

    ``overrides`` go to ``MuscleParameters.create`` (e.g. ``srs_gamma=0``).
    Unknown names raise ``ValueError`` listing the known ones.
    """
    rows = {m["name"]: m for m in _table(model)["muscles"]}
    if names is None:
        names = list(rows)
    elif isinstance(names, str):
        names = [names]
    missing = [n for n in names if n not in rows]
    if missing:
        raise SrsDrakeError(
            f"unknown muscle {missing[0]!r}; built-in muscles ({model}) are: {', '.join(rows)}"
        )
    columns = {f: [rows[n][f] for n in names] for f in _FIELDS}
    return MuscleParameters.create(names=list(names), **columns, **overrides)
