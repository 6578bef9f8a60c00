"""Exact muscle geometry beyond joints that the plant approximates.

Some OpenSim joints cannot be Drake joints exactly (``srs_drake.osim.drake_model``):

* a knee whose translations are functions of its rotation coordinate (gait2392): the
  plant has a best-fit fixed-axis hinge, which differs from OpenSim's motion by a
  translation only (``HingeCorrection``);
* a CustomJoint whose rotations are non-linear functions of its coordinate
  (Rajagopal's ``walker_knee``): a best-fit fixed-axis hinge, which differs by a rigid
  motion (``RigidCorrection``);
* the joint of a coupler's dependent coordinate (Rajagopal's patella): welded in the
  plant, while OpenSim moves it as the coupler function of the independent coordinate
  (``RigidCorrection`` driven through the coupler).

In each case the exact pose of the joint's plant child body C in its plant parent P is a
known function of one plant coordinate q, ``X_PC_exact(q)``, while the plant has
``X_PC_plant(q)``. A point on C or beyond it (C's outboard subtree) is placed where
OpenSim has it by the rigid map ``E(q) = X_PC_exact(q) X_PC_plant(q)^-1 = [R_E | delta]``
of P::

    p_P_exact = R_E(q) p_P_plant + delta(q)

In world, with ``X_WP = [R_WP | o]``, ``r = p_W_plant - o``, ``r_P = R_WP^T r``,
``s = R_WP p_P_exact`` and ``Rt = R_WP R_E R_WP^T``, the point is ``o + s`` and its
translational velocity Jacobian (w.r.t. v) is::

    J_exact = J_o - [s]x J_w + Rt (J_plant - J_o + [r]x J_w) + R_WP (R_E' r_P + delta') e_q

(``J_o``, ``J_w``: translational and angular Jacobians of P's origin and frame, ``e_q``
the row selecting q's velocity). With ``R_E = I`` this is the translation-only case,
``J_exact = J_plant - [R_WP delta]x J_w + R_WP delta' e_q``, which ``HingeCorrection``
keeps computing as before. For AutoDiffXd, ``E`` and ``E'`` carry their derivatives
through q's (``E'`` and ``E''`` times q's derivatives), so the Jacobian of the corrected
geometry is exact too.

Corrections are applied from the outermost (smallest subtree) inwards, so a point beyond
two corrected joints (leg6dof9musc's patella on its tibia, beyond the knee) is corrected
by each in turn: the inner correction maps the already-corrected points, with their
Jacobians, like any other point moving with C's subtree.

Joint kinematics are OpenSim's ``CustomJoint`` (``OpenSim/Simulation/SimbodyEngine/
CustomJoint.cpp`` and ``SpatialTransform.cpp``): ``X_FM = [R1 R2 R3 | sum_i f_i a_i]``,
rotations body-fixed, translations in F (as in ``srs_drake.osim.kinematics``); a
coupler sets its dependent coordinate to ``scale_factor * f(q_independent)``
(``OpenSim/Simulation/SimbodyEngine/CoordinateCouplerConstraint.cpp``).
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.multibody.tree import JacobianWrtVariable

from srs_drake.osim.functions import function_from_dict


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rotation_about(axis, angle):
    k = _skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


# -- second-order jets of 4x4 transforms: (X, dX/dq, d2X/dq2) ---------------------------


def _jet_mul(a, b):
    """Product rule to second order: (AB, A'B + AB', A''B + 2A'B' + AB'')."""
    return (a[0] @ b[0], a[1] @ b[0] + a[0] @ b[1],
            a[2] @ b[0] + 2.0 * (a[1] @ b[1]) + a[0] @ b[2])


def _jet_const(X):
    return (np.asarray(X, dtype=float), np.zeros((4, 4)), np.zeros((4, 4)))


def _jet_inv(a):
    """Inverse of a rigid transform jet: ``Y = X^-1``, ``Y' = -Y X' Y``,
    ``Y'' = -(Y' X' Y + Y X'' Y + Y X' Y')``."""
    X = a[0]
    R, p = X[:3, :3], X[:3, 3]
    Y = np.eye(4)
    Y[:3, :3] = R.T
    Y[:3, 3] = -R.T @ p
    dY = -Y @ a[1] @ Y
    d2Y = -(dY @ a[1] @ Y + Y @ a[2] @ Y + Y @ a[1] @ dY)
    return (Y, dY, d2Y)


def _rotation_jet(axis, angle, d_angle, d2_angle):
    """``Rot(a, theta(q))`` with ``Rot' = K Rot theta'``, ``Rot'' = K Rot theta'' +
    K K Rot theta'^2`` (K the axis' cross-product matrix), as 4x4 jets."""
    K = _skew(axis)
    R = _rotation_about(axis, angle)
    out = [np.zeros((4, 4)) for _ in range(3)]
    out[0][:3, :3] = R
    out[0][3, 3] = 1.0
    out[1][:3, :3] = K @ R * d_angle
    out[2][:3, :3] = K @ R * d2_angle + K @ K @ R * d_angle ** 2
    return tuple(out)


def _translation_jet(v, dv, d2v):
    out = [np.zeros((4, 4)) for _ in range(3)]
    out[0][:] = np.eye(4)
    out[0][:3, 3] = v
    out[1][:3, 3] = dv
    out[2][:3, 3] = d2v
    return tuple(out)


def _function_jet(fn, x, dx, d2x):
    """``f(x(q))`` to second order: ``f' x'`` and ``f'' x'^2 + f' x''``."""
    value, slope = fn.scalar(x)
    return value, slope * dx, fn.curvature(x) * dx * dx + slope * d2x


# -- corrections ------------------------------------------------------------------------


class HingeCorrection:
    """``delta(q)`` of one hinge-approximated, translation-coupled joint, in its plant-parent
    body (floats): the ``R_E = I`` case (module doc)."""

    rotation = False

    def __init__(self, spec: dict):
        self.joint = spec.get("joint", "")
        self.coordinate = spec["coordinate"]
        self.forward = spec["direction"] == "forward"
        self.plant_parent = spec["plant_parent"]
        self.outboard_bodies = tuple(spec["outboard_bodies"])
        self.axis = np.array(spec["axis"], dtype=float)
        self.R_fixed = np.array(spec["R_fixed"], dtype=float)
        self.center = np.array(spec["center"], dtype=float)
        self.p0 = np.array(spec["p0"], dtype=float)
        self.t_const = np.array(spec["translation_constant"], dtype=float)
        self.t_axes = [(np.array(a["axis"], dtype=float), function_from_dict(a["function"]))
                       for a in spec["translation_axes"]]
        self.R_parent_offset = np.array(spec["R_parent_offset"], dtype=float)
        self.R_child_offset = np.array(spec["R_child_offset"], dtype=float)
        self._axis_cross = _skew(self.axis)

    def delta(self, q: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``delta(q)``, ``d delta/dq`` and ``d^2 delta/dq^2`` in the plant-parent body frame.

        With ``t(q)`` the joint's translation and ``h(q) = c + R(q) (p0 - c)`` the hinge's
        image of the child origin (``h' = K (h - c)``, ``K`` the axis' cross-product
        matrix): forward joints ``delta = R_po (t - h)``; reversed ones
        ``delta = M w`` with ``w = h - t``, ``M = R_co R(q)^T`` and ``M' = -M K``, so
        ``delta' = M (w' - K w)`` and ``delta'' = M (w'' - 2 K w' + K K w)``.
        """
        t = self.t_const.copy()
        dt = np.zeros(3)
        d2t = np.zeros(3)
        for a, f in self.t_axes:
            value, slope = f.scalar(q)
            t += value * a
            dt += slope * a
            d2t += f.curvature(q) * a
        K = self._axis_cross
        rot = _rotation_about(self.axis, q)
        arm = rot @ (self.p0 - self.center)
        h = self.center + arm
        dh = K @ arm
        d2h = K @ dh
        if self.forward:
            P = self.R_parent_offset
            return P @ (t - h), P @ (dt - dh), P @ (d2t - d2h)
        R = rot @ self.R_fixed
        w, dw, d2w = h - t, dh - dt, d2h - d2t
        M = self.R_child_offset @ R.T
        return M @ w, M @ (dw - K @ w), M @ (d2w - 2.0 * (K @ dw) + K @ (K @ w))


class RigidCorrection:
    """``E(q) = X_PC_exact(q) X_PC_plant(q)^-1`` of one joint (module doc), from its
    ``geometry_corrections`` entry (kind ``"rigid"``, written by
    ``srs_drake.osim.drake_model.RigidFit.geometry_correction`` and
    ``CoupledWeld.geometry_correction``).

    The joint's own coordinate is ``theta(q) = q`` or, for a coupler's dependent
    coordinate, ``theta(q) = scale_factor * f(q)`` of the independent plant coordinate q.
    Exact: ``X_FM(theta) = [R1(f1) R2(f2) R3(f3) | sum_i f_i(theta) a_i]``; plant: a hinge
    ``[Rot(a, q) R0 | c + Rot(a, q)(p0 - c)]`` or a weld ``X_FM0``; both between the
    OpenSim parent and child bodies as ``X_PF X_FM X_CM^-1``, inverted for a joint the
    plant walks from child to parent.
    """

    rotation = True

    def __init__(self, spec: dict):
        self.joint = spec["joint"]
        self.coordinate = spec["coordinate"]
        self.forward = spec["direction"] == "forward"
        self.plant_parent = spec["plant_parent"]
        self.outboard_bodies = tuple(spec["outboard_bodies"])
        self.axes = []
        for a in spec["joint_axes"]:
            axis = np.array(a["axis"], dtype=float)
            if a["rotation"]:
                axis = axis / np.linalg.norm(axis)  # as kinematics.rotation_about
            self.axes.append((bool(a["rotation"]), axis, function_from_dict(a["function"])))
        coupler = spec.get("coupler")
        self.coupler = None if coupler is None else (
            function_from_dict(coupler["function"]), float(coupler["scale_factor"]))
        self.X_parent_offset = np.array(spec["X_parent_offset"], dtype=float)
        self.X_child_offset = np.array(spec["X_child_offset"], dtype=float)
        plant = spec["plant"]
        self.plant_kind = plant["kind"]
        if self.plant_kind == "hinge":
            self.hinge_axis = np.array(plant["axis"], dtype=float)
            self.R0 = np.array(plant["R0"], dtype=float)
            self.center = np.array(plant["center"], dtype=float)
            self.p0 = np.array(plant["p0"], dtype=float)
        elif self.plant_kind == "weld":
            self.X_FM0 = np.array(plant["X_FM"], dtype=float)
        else:
            raise ValueError(f"geometry correction of {self.joint}: unknown plant kind "
                             f"{self.plant_kind!r}")
        self._X_CM_inv = _jet_const(np.linalg.inv(self.X_child_offset))
        self._X_PF = _jet_const(self.X_parent_offset)

    def joint_coordinate(self, q: float) -> tuple[float, float, float]:
        """``theta(q)`` and its first two derivatives."""
        if self.coupler is None:
            return q, 1.0, 0.0
        fn, scale = self.coupler
        value, d1, d2 = _function_jet(fn, q, 1.0, 0.0)
        return scale * value, scale * d1, scale * d2

    def exact_X_FM(self, q: float):
        """OpenSim's ``X_FM(theta(q))`` as a jet in q."""
        th = self.joint_coordinate(q)
        jet = _jet_const(np.eye(4))
        t = [np.zeros(3), np.zeros(3), np.zeros(3)]
        for is_rotation, axis, fn in self.axes:
            f = _function_jet(fn, *th)
            if is_rotation:
                jet = _jet_mul(jet, _rotation_jet(axis, *f))
            else:
                for k in range(3):
                    t[k] = t[k] + f[k] * axis
        return _jet_mul(_translation_jet(*t), jet)

    def plant_X_FM(self, q: float):
        """The plant's ``X_FM(q)`` as a jet in q."""
        if self.plant_kind == "weld":
            return _jet_const(self.X_FM0)
        c = _translation_jet(self.center, np.zeros(3), np.zeros(3))
        rot = _rotation_jet(self.hinge_axis, q, 1.0, 0.0)
        rest = np.eye(4)
        rest[:3, :3] = self.R0
        rest[:3, 3] = self.p0 - self.center
        return _jet_mul(_jet_mul(c, rot), _jet_const(rest))

    def _parent_child(self, X_FM):
        X = _jet_mul(_jet_mul(self._X_PF, X_FM), self._X_CM_inv)
        return X if self.forward else _jet_inv(X)

    def E(self, q: float):
        """``E(q)``, ``E'(q)``, ``E''(q)`` (4x4) in the plant-parent body frame."""
        return _jet_mul(self._parent_child(self.exact_X_FM(q)),
                        _jet_inv(self._parent_child(self.plant_X_FM(q))))


def correction_from_spec(spec: dict) -> HingeCorrection | RigidCorrection:
    """The correction a ``geometry_corrections`` entry describes (no ``kind``: the
    translation-only hinge of earlier model files)."""
    if spec.get("kind", "hinge") == "hinge":
        return HingeCorrection(spec)
    return RigidCorrection(spec)


def _autodiff(values, slopes, dq):
    flat = [AutoDiffXd(float(v), float(s) * dq) for v, s in zip(np.ravel(values),
                                                               np.ravel(slopes))]
    return np.array(flat, dtype=object).reshape(np.shape(values))


def apply_correction(plant, ctx, corr, parent, q, vi: int, idx: np.ndarray,
                     P: np.ndarray, J: np.ndarray, is_float: bool) -> None:
    """Move the points ``idx`` (world positions ``P``, translational Jacobians ``J`` w.r.t.
    v, modified in place) from the plant's geometry to OpenSim's (module doc).

    ``plant``/``ctx`` of the system's scalar type, ``parent`` the plant-parent body, ``q``
    the plant coordinate (float or AutoDiffXd) whose velocity index is ``vi``.
    """
    world = plant.world_frame()
    body = plant.get_body(parent.index())
    qv = float(q) if is_float else q.value()
    X_WP = plant.EvalBodyPoseInWorld(ctx, body)
    R_WP = X_WP.rotation().matrix()
    if not corr.rotation:
        delta, ddelta, d2delta = corr.delta(qv)
        if not is_float:
            # delta(q) and its slope as AutoDiffXd vectors (chain rule through q).
            dq = q.derivatives()
            delta = np.array([AutoDiffXd(d, s * dq) for d, s in zip(delta, ddelta)],
                             dtype=object)
            ddelta = np.array([AutoDiffXd(s, c * dq) for s, c in zip(ddelta, d2delta)],
                              dtype=object)
        shift = R_WP @ delta
        Jw = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, body.body_frame(), np.zeros(3), world, world)[:3]
        extra = -_skew(shift) @ Jw
        column = R_WP @ ddelta
        P[idx] = P[idx] + shift
        J[idx] = J[idx] + extra
        J[idx, :, vi] = J[idx, :, vi] + column
        return
    E, dE, d2E = corr.E(qv)
    R_E, delta = E[:3, :3], E[:3, 3]
    dR_E, ddelta = dE[:3, :3], dE[:3, 3]
    if not is_float:
        dq = q.derivatives()
        R_E = _autodiff(R_E, dR_E, dq)
        delta = _autodiff(delta, ddelta, dq)
        dR_E = _autodiff(dR_E, d2E[:3, :3], dq)
        ddelta = _autodiff(ddelta, d2E[:3, 3], dq)
    o = X_WP.translation()
    Jspatial = plant.CalcJacobianSpatialVelocity(
        ctx, JacobianWrtVariable.kV, body.body_frame(), np.zeros(3), world, world)
    Jw, Jo = Jspatial[:3], Jspatial[3:]
    r = P[idx] - o  # (n, 3), world
    r_P = r @ R_WP  # rows R_WP^T r
    p_exact = r_P @ R_E.T + delta  # rows R_E r_P + delta, in P
    s = p_exact @ R_WP.T
    Rt = R_WP @ R_E @ R_WP.T
    S = np.array([_skew(si) for si in s])  # (n, 3, 3)
    Rr = np.array([_skew(ri) for ri in r])
    J_rel = J[idx] - Jo + Rr @ Jw
    J_new = Jo - S @ Jw + np.matmul(Rt, J_rel)
    column = (r_P @ dR_E.T + ddelta) @ R_WP.T  # rows R_WP (R_E' r_P + delta')
    J_new[:, :, vi] = J_new[:, :, vi] + column
    P[idx] = o + s
    J[idx] = J_new


def bind_corrections(plant, specs, point_bodies, coordinate_slot) -> list[tuple]:
    """The corrections of a model's ``geometry_corrections`` that move some point, as
    ``(correction, plant-parent body, q index, v index, point indices)``, outermost first.

    ``point_bodies``: the body of each point (all of them: path points and any other point
    fixed in a body); ``coordinate_slot(name)``: ``(q index, v index, locked value)``, the
    indices None for a coordinate that is not a plant coordinate (then the joint is exact in
    the plant and nothing is moved). In a tree two subtrees are nested or disjoint, so a
    point beyond two corrected joints is mapped by the outer one first, then the inner one
    (module doc).
    """
    bound = []
    for spec in specs:
        corr = correction_from_spec(spec)
        qi, vi, _ = coordinate_slot(corr.coordinate)
        if qi is None:
            continue
        idx = np.array([i for i, body in enumerate(point_bodies)
                        if body in corr.outboard_bodies], dtype=int)
        if idx.size:
            bound.append((corr, plant.GetBodyByName(corr.plant_parent), qi, vi, idx))
    bound.sort(key=lambda c: len(c[0].outboard_bodies))
    return bound
