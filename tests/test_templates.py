"""Start-up: building the perturbation Diagram makes no pydrake stack walk
(``srs_drake.templates``; SPEC 7, start-up). Counted in a fresh interpreter, where every
template is instantiated for the first time, by wrapping pydrake's module lookup."""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import pydrake.common.cpp_template as ct
calls = []
original = ct._get_module_from_stack
def counting(frame=2):
    calls.append(frame)
    return original(frame + 1)
ct._get_module_from_stack = counting
from srs_drake.perturbation.runner import PerturbationRunner
runner = PerturbationRunner("standing2d")
runner.setup_for(0.005, ("knee_angle_r",))  # the feedback Diagram's systems too
print(len(calls))
"""


def test_building_the_diagrams_walks_no_stack():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=120, check=True)
    assert int(out.stdout.split()[-1]) == 0


def test_instantiate_gives_pydrakes_module_for_the_frame():
    """The replacement answers what pydrake's own lookup answers, for this module."""
    from pydrake.common import cpp_template

    from srs_drake.templates import _module_of_frame

    def ask(lookup):
        return lookup(1)  # the frame of ``ask``'s caller: this test's module

    assert ask(_module_of_frame) is ask(cpp_template._get_module_from_stack)
    assert ask(_module_of_frame) is sys.modules[__name__]
