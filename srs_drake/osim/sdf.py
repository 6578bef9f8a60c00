"""Write a ``DrakeModelSpec`` as SDFormat, loadable with Drake's ``Parser``.

Link frames are the OpenSim body frames. OpenSim's ground frame (y up) is the
model frame ``opensim_ground``, rotated +90 deg about x in the SDF model frame
so that OpenSim's y axis is Drake's z (up), x stays forward and OpenSim's z
(to the right) is Drake's -y. Massless intermediate links carry a zero
inertial. Joint limits are left out (Drake ignores them in continuous plants);
ranges are in ``model.json``.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import escape

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from srs_drake.osim.drake_model import DrakeModelSpec, JointSpec, LinkSpec

GROUND_FRAME = "opensim_ground"


def _num(x: float) -> str:
    x = float(x)
    return "0" if x == 0 else repr(x)


def pose_text(X: np.ndarray) -> str:
    rpy = RollPitchYaw(RotationMatrix(X[:3, :3])).vector()
    return " ".join(_num(v) for v in (*X[:3, 3], *rpy))


def _link(link: LinkSpec) -> str:
    moments = "".join(f"<{tag}>{_num(v)}</{tag}>"
                      for tag, v in zip(("ixx", "iyy", "izz", "ixy", "ixz", "iyz"), link.inertia))
    return (
        f'    <link name="{link.name}">\n'
        f'      <pose relative_to="{GROUND_FRAME}">{pose_text(link.X_model_link)}</pose>\n'
        f"      <inertial>\n"
        f"        <pose>{' '.join(_num(v) for v in link.mass_center)} 0 0 0</pose>\n"
        f"        <mass>{_num(link.mass)}</mass>\n"
        f"        <inertia>{moments}</inertia>\n"
        f"      </inertial>\n"
        f"    </link>\n"
    )


def _joint(joint: JointSpec) -> str:
    kind = {"revolute": "revolute", "prismatic": "prismatic", "fixed": "fixed"}[joint.kind]
    out = (
        f'    <joint name="{joint.name}" type="{kind}">\n'
        f"      <parent>{joint.parent}</parent>\n"
        f"      <child>{joint.child}</child>\n"
        f'      <pose relative_to="{joint.child}">{pose_text(joint.X_child_joint)}</pose>\n'
    )
    if joint.kind != "fixed":
        out += (f"      <axis><xyz>{' '.join(_num(v) for v in joint.axis)}</xyz>"
                f"<dynamics><damping>0</damping></dynamics></axis>\n")
    return out + "    </joint>\n"


def sdf_text(spec: DrakeModelSpec, header_comment: str) -> str:
    parts = [
        '<?xml version="1.0"?>\n',
        f"<!--\n{escape(header_comment)}\n-->\n",
        '<sdf version="1.9">\n',
        f'  <model name="{spec.name}">\n',
        f'    <frame name="{GROUND_FRAME}">\n'
        f'      <pose relative_to="__model__">0 0 0 {_num(math.pi / 2)} 0 0</pose>\n'
        f"    </frame>\n",
    ]
    parts += [_link(link) for link in spec.links]
    parts += [_joint(joint) for joint in spec.joints]
    parts.append("  </model>\n</sdf>\n")
    return "".join(parts)
