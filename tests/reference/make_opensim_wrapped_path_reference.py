"""OpenSim 4.6 MTU lengths, moment arms and lengthening speeds of whole wrapped models.

Development script: it needs the ``opensim`` package (``pip install opensim``, 4.6)
and ``scipy``; the package and its default tests need neither. For every model
in ``tests/fixtures/opensim_wrapped_paths/`` (``MODELS``; their sources,
licences and sha256 are in that folder's ``README.md``) it writes
``tests/fixtures/opensim_wrapped_paths/<stem>.json`` with

``provenance``
    script, OpenSim version and build, Python version, model file name and
    sha256, date, seed, coordinates locked by this script (variant below).
``coordinates``
    every coordinate (model order): name, joint, motion type, range [lo, hi]
    (rad or m), default value, locked and clamped flags, ``dependent_of`` (the
    independent coordinates of the ``CoordinateCouplerConstraint`` whose
    dependent coordinate it is, else null) and ``speed_is_value_rate`` (false
    where OpenSim's generalized speed is not the derivative of the coordinate's
    value: the shoulder's ``ScapulothoracicJoint``). ``free_coordinates``:
    neither locked nor dependent, in model order. ``body_transforms_default``:
    X_GB (row-major 4x4) of every body at the default pose.
``constraints``, ``wrap_objects``, ``muscles``
    every constraint (couplers with their function and scale factor), every
    wrap object of the model (type, frame, active, quadrant, placement,
    dimensions) and every muscle (model order) with its ``PathWrap`` list.
``poses``
    ``N_SPAN + 1`` poses: first the model's defaults, then pose k = 0..N_SPAN-1
    setting every free coordinate c to lo_c + perm_c[k] / (N_SPAN - 1) (hi_c - lo_c),
    perm_c a permutation of 0..N_SPAN-1 drawn per coordinate from
    ``numpy.random.default_rng(SEED)`` (so each range is spanned, ends
    included). Locked coordinates stay at their default value. A dependent
    coordinate is set to s f(q_ind) (f the coupler's function, s its
    ``scale_factor``), also at the default pose; the residual is checked
    after realizing (``coupler_residual`` and ``qerr_max``). Per pose: ``q``
    (every coordinate), ``length`` (``GeometryPath::getLength``),
    ``moment_arm`` (per muscle, ``GeometryPath::computeMomentArm(state,
    coordinate)`` for each free coordinate, in ``free_coordinates`` order),
    ``wrapped`` (per muscle, the wrap objects whose two ``PathWrapPoint``s are
    in ``GeometryPath::getCurrentPath``), ``wrap_length`` and ``wrap_points``
    (their length on the surface and the two points in the wrap body's frame)
    and ``final_path_length_minus_length`` (see ``checks``).
``motion``
    25 frames with ``q``, ``u`` (every coordinate), ``length`` and ``speed``
    (``GeometryPath::getLengtheningSpeed``) per muscle, and ``wrapped``. For
    the Moco walking subject: OpenSim's ``coordinates.sto`` (values only;
    ``u`` is the derivative of a not-a-knot cubic spline through all rows of
    each column); for the other models: every free coordinate a sinusoid
    inside its range, with exact speeds. Dependent coordinates follow the
    coupler, u_dep = s (df/dq_ind) u_ind.
``summary``, ``checks``
    per wrap object, in how many poses (and motion frames) it wraps and for
    which muscles; and the script's own checks: coupler residuals; moment arm
    against a difference of the length; the length of the final path (its
    points' body-frame locations) against ``getLength``; speed against the
    moment arms and against a difference of the length along the motion.
    These show three properties of OpenSim 4.6 that an implementation matching
    it must reproduce: (1) ``computeMomentArm`` and ``getLengtheningSpeed``
    are sums over the straight segments of the current path with the wrap
    points held fixed on the wrap body (and same-body segments left out of
    the moment arm), which differ from -dL/dq and dL/dt wherever the wrapped
    path is not tangent-continuous (a single ``WrapCylinder`` keeps its 2-D
    tangent points without the axial adjustment, ellipsoids are approximate)
    or two moving path points share a body; (2) with two or more PathWraps on
    one path, ``getLength`` uses ground locations of wrap points cached in an
    earlier iteration (``PathWrapPoint::setLocation`` does not invalidate
    ``Point::getLocationInGround``), up to millimetres away from the final
    path's; (3) a moment arm about a coordinate of a ``ScapulothoracicJoint``
    is per unit generalized speed, not per unit coordinate value.

A model with a constraint that is not a coupler (the shoulder model's ``AC``
``PointConstraint``) also gets ``moment_arm_couplers_only``: the same call on a
copy of the model in which only the couplers are enforced. OpenSim's
``MomentArmSolver`` takes the coordinate's motion from ``projectU`` of all
enforced constraints, so with ``AC`` enforced a moment arm about a clavicle
or scapula coordinate includes the motion that the constraint's velocity
equation imposes on the other coordinates (at the spanning poses the position
constraint itself is not satisfied: poses are not assembled).

``ThoracoscapularShoulderModel_glenohumeral`` is a model file this script DERIVES from
the shoulder (``_derive_glenohumeral``: text edits of the source, then loaded in OpenSim
to check) so that srs-drake can import it whole: the ``ScapulothoracicJoint`` replaced
by a ``WeldJoint`` holding the scapula at its pose in the thorax at the default state
(computed with OpenSim), the ``AC`` ``PointConstraint`` removed, non-physical inertias
and zero tendon slack lengths replaced, and every coordinate but ``plane_elv``,
``shoulder_elv`` and ``axial_rot`` locked at its default in the file, so the
humeral-head spheres are exercised by the glenohumeral joint alone. Its JSON records
the derivation (``provenance.derived_from``) and ``checks.derived_vs_source``: the
source evaluated with the same locks (in memory) at the same poses and motion has the
same lengths, moment arms and speeds to within ``DERIVED_TOL`` (the script fails
otherwise).

Floats are written as Python's ``repr`` of the double (nothing rounded).
Runs in about a minute. Run from the repository root::

    /tmp/osimvenv/bin/python tests/reference/make_opensim_wrapped_path_reference.py
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import math
import platform
import re
import time
from pathlib import Path

import numpy as np
import opensim as osim
from opensim_tools import read_storage_file
from scipy.interpolate import CubicSpline

REPO = Path(__file__).resolve().parents[2]
FIXTURE_DIR = REPO / "tests" / "fixtures" / "opensim_wrapped_paths"
SCRIPT = "tests/reference/make_opensim_wrapped_path_reference.py"
MOCO_DIR = (REPO / ".." / "shared" / "data" / "moco_example3d_walking").resolve()

N_SPAN = 13  # spanning poses (plus the default pose)
SEED = 20261221
N_FRAMES = 25
FD_STEP = 1e-6  # central-difference step for the moment-arm check [rad or m]
FD_TOL = 1e-6  # |r + dL/dq| above this is listed in checks [m]
STALE_TOL = 1e-12  # final-path length minus getLength above this is recorded [m]
RATE_STEP = 1e-7  # time step of the dL/dt check [s]
SPEED_TOL, SPEED_REL_TOL = 1e-6, 1e-4  # speed check: listed above TOL + REL_TOL |dL/dt|
# synthetic motion: q = c + A sin(2 pi f t + phi), t in [0, T_SYNTH]
T_SYNTH = 1.0
AMP_FRACTION = 0.25  # A <= this fraction of the range ...
AMP_CAP = {"rotational": 0.6, "translational": 0.1, "coupled": 0.6}  # ... and <= this
MOCO_EDGE_ROWS = 20  # frames avoid the first and last rows of coordinates.sto

MODELS = {
    "arm26": {"file": "arm26.osim", "motion": "synthetic"},
    "leg6dof9musc": {"file": "leg6dof9musc.osim", "motion": "synthetic"},
    "subject_walk_scaled": {"file": "subject_walk_scaled.osim", "motion": "moco"},
    # muscles from ground, a carpal chain moved by four couplers (conditional path points
    # of coupled coordinates), Schutte1993Muscle_Deprecated
    "wrist": {"file": "wrist.osim", "motion": "synthetic"},
    "ThoracoscapularShoulderModel": {
        "file": "ThoracoscapularShoulderModel.osim",
        "motion": "synthetic",
    },
    # a model file DERIVED from the shoulder by this script (``_derive_glenohumeral``):
    # scapula welded where the ScapulothoracicJoint holds it at the defaults, AC removed,
    # non-physical inertias replaced, every coordinate but the glenohumeral ones locked at its
    # default in the file; its paths are checked against the source's with the same locks
    "ThoracoscapularShoulderModel_glenohumeral": {
        "file": "ThoracoscapularShoulderModel_glenohumeral.osim",
        "motion": "synthetic",
        "derived_from": "ThoracoscapularShoulderModel.osim",
        "keep_free": ["plane_elv", "shoulder_elv", "axial_rot"],
    },
}

MOTION_TYPE = {1: "rotational", 2: "translational", 3: "coupled"}
WRAP_DIMENSIONS = ("radius", "length", "dimensions", "inner_radius", "outer_radius")


# --------------------------------------------------------------------- helpers


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _vec(v, n: int = 3) -> list[float]:
    return [float(v.get(i)) for i in range(n)]


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.replace("(", " ").replace(")", " ").split()]


def _load(path: Path, couplers_only: bool = False, lock_all_but: list[str] | None = None):
    """Load a model; with ``couplers_only`` every non-coupler constraint is not enforced;
    with ``lock_all_but`` every other coordinate is locked at its default value."""
    model = osim.Model(str(path))
    if lock_all_but is not None:
        cs = model.updCoordinateSet()
        for i in range(cs.getSize()):
            if cs.get(i).getName() not in lock_all_but:
                cs.get(i).set_locked(True)
    if couplers_only:
        cs = model.updConstraintSet()
        for i in range(cs.getSize()):
            if osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i)) is None:
                cs.get(i).set_isEnforced(False)
    state = model.initSystem()
    model.realizeVelocity(state)
    return model, state


class Couplers:
    """The model's CoordinateCouplerConstraints: q_dep = s f(q_ind...)."""

    def __init__(self, model):
        self.items = []
        cs = model.getConstraintSet()
        for i in range(cs.getSize()):
            cc = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
            if cc is None:
                continue
            names = cc.getIndependentCoordinateNames()
            ind = [names.get(k) for k in range(names.getSize())]
            scale = osim.PropertyHelper.getValueDouble(cc.getPropertyByName("scale_factor"))
            self.items.append(
                {
                    "name": cc.getName(),
                    "dependent": cc.getDependentCoordinateName(),
                    "independent": ind,
                    "function": cc.getFunction(),
                    "scale": float(scale),
                    "enforced": bool(cc.get_isEnforced()),
                }
            )
        self.dependent = {c["dependent"]: c for c in self.items}

    def value(self, c, q: dict[str, float]) -> float:
        x = osim.Vector(len(c["independent"]), 0.0)
        for k, n in enumerate(c["independent"]):
            x.set(k, q[n])
        return c["scale"] * c["function"].calcValue(x)

    def speed(self, c, q: dict[str, float], u: dict[str, float]) -> float:
        x = osim.Vector(len(c["independent"]), 0.0)
        for k, n in enumerate(c["independent"]):
            x.set(k, q[n])
        total = 0.0
        for k, n in enumerate(c["independent"]):
            total += c["function"].calcDerivative(osim.StdVectorInt([k]), x) * u[n]
        return c["scale"] * total

    def complete(self, q: dict[str, float], u: dict[str, float] | None = None) -> None:
        """Set every dependent coordinate (and speed) from its independent ones, in place."""
        for c in self.items:  # couplers do not chain in these models
            q[c["dependent"]] = self.value(c, q)
            if u is not None:
                u[c["dependent"]] = self.speed(c, q, u)


# ---------------------------------------------------------------- model parts


def _coordinates(model, couplers: Couplers) -> list[dict]:
    out = []
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        dep = couplers.dependent.get(c.getName())
        out.append(
            {
                "name": c.getName(),
                "joint": c.getJoint().getName(),
                "motion_type": MOTION_TYPE.get(int(c.getMotionType()), str(c.getMotionType())),
                "range": [float(c.getRangeMin()), float(c.getRangeMax())],
                "default_value": float(c.getDefaultValue()),
                "locked": bool(c.getDefaultLocked()),
                "clamped": bool(c.getDefaultClamped()),
                "dependent_of": list(dep["independent"]) if dep else None,
            }
        )
    return out


def _constraints(model, couplers: Couplers) -> list[dict]:
    out = []
    cs = model.getConstraintSet()
    by_name = {c["name"]: c for c in couplers.items}
    for i in range(cs.getSize()):
        con = cs.get(i)
        rec = {
            "name": con.getName(),
            "type": con.getConcreteClassName(),
            "enforced": bool(con.get_isEnforced()),
        }
        cc = by_name.get(con.getName())
        if cc is not None:
            rec.update(
                {
                    "dependent": cc["dependent"],
                    "independent": cc["independent"],
                    "function": cc["function"].getConcreteClassName(),
                    "scale_factor": cc["scale"],
                }
            )
        out.append(rec)
    return out


def _wrap_objects(model) -> list[dict]:
    out = []
    for comp in model.getComponentsList():
        wo = osim.WrapObject.safeDownCast(comp)
        if wo is None:
            continue
        dims = {}
        for prop in WRAP_DIMENSIONS:
            if wo.hasProperty(prop):
                vals = _floats(wo.getPropertyByName(prop).toString())
                dims[prop] = vals[0] if len(vals) == 1 else vals
        out.append(
            {
                "name": wo.getName(),
                "type": wo.getConcreteClassName(),
                "frame": wo.getFrame().getName(),
                "active": bool(wo.get_active()),
                "quadrant": wo.get_quadrant(),
                "translation": _vec(wo.get_translation()),
                "xyz_body_rotation": _vec(wo.get_xyz_body_rotation()),
                "dimensions": dims,
            }
        )
    return out


def _muscles(model, wrap_types: dict[str, str]) -> list[dict]:
    out = []
    ms = model.getMuscles()
    for i in range(ms.getSize()):
        mu = ms.get(i)
        gp = mu.getGeometryPath()
        pws = gp.getWrapSet()
        wraps = []
        for k in range(pws.getSize()):
            pw = pws.get(k)
            wo = pw.getWrapObject()
            wraps.append(
                {
                    "name": pw.getName(),
                    "wrap_object": pw.getWrapObjectName(),
                    "type": wrap_types[pw.getWrapObjectName()],
                    "body": wo.getFrame().getName(),
                    "range": [int(pw.getStartPoint()), int(pw.getEndPoint())],
                    "method": pw.getMethodName(),
                }
            )
        pps = gp.getPathPointSet()
        out.append(
            {
                "name": mu.getName(),
                "class": mu.getConcreteClassName(),
                "n_path_points": int(pps.getSize()),
                "path_wraps": wraps,
            }
        )
    return out


# ---------------------------------------------------------------- evaluation


class Evaluator:
    """Sets states of one loaded model and reads its muscle paths."""

    def __init__(self, model, default_state, couplers: Couplers):
        self.model = model
        self.default_state = default_state
        self.couplers = couplers
        cs = model.getCoordinateSet()
        self.coords = [cs.get(i) for i in range(cs.getSize())]
        self.names = [c.getName() for c in self.coords]
        ms = model.getMuscles()
        self.muscles = [ms.get(i) for i in range(ms.getSize())]
        self.paths = [m.getGeometryPath() for m in self.muscles]
        self.muscle_names = [m.getName() for m in self.muscles]

    def state(self, q: dict[str, float], u: dict[str, float] | None = None):
        s = osim.State(self.default_state)
        for c in self.coords:
            n = c.getName()
            if not c.getLocked(s):
                c.setValue(s, q[n], False)
            if u is not None:
                c.setSpeedValue(s, u[n])
        self.model.realizeVelocity(s)
        for c in self.coords:  # what was set is what the state holds
            assert c.getValue(s) == q[c.getName()], (c.getName(), c.getValue(s))
        return s

    def residuals(self, s) -> tuple[float, float]:
        """(max |q_dep - s f(q_ind)| over couplers, max |QErr| of all enforced constraints)."""
        q = {c.getName(): c.getValue(s) for c in self.coords}
        res = 0.0
        for c in self.couplers.items:
            res = max(res, abs(q[c["dependent"]] - self.couplers.value(c, q)))
        qerr = s.getQErr()
        qerr_max = max((abs(qerr.get(i)) for i in range(qerr.size())), default=0.0)
        return float(res), float(qerr_max)

    def lengths(self, s) -> list[float]:
        return [float(p.getLength(s)) for p in self.paths]

    def wrapped(self, s) -> tuple[dict[str, list[str]], dict[str, dict[str, float]]]:
        wrapped, wrap_length = {}, {}
        for name, p in zip(self.muscle_names, self.paths):
            cp = p.getCurrentPath(s)
            counts: dict[str, int] = {}
            lengths: dict[str, float] = {}
            for k in range(cp.getSize()):
                w = osim.PathWrapPoint.safeDownCast(cp.get(k))
                if w is None:
                    continue
                wn = w.getWrapObject().getName()
                counts[wn] = counts.get(wn, 0) + 1
                lengths[wn] = lengths.get(wn, 0.0) + float(w.getWrapLength(s))
            names = [wn for wn, n in counts.items() if n == 2]
            assert all(n == 2 for n in counts.values()), (name, counts)
            wrapped[name] = names
            if names:
                wrap_length[name] = {wn: lengths[wn] for wn in names}
        return wrapped, wrap_length

    def moment_arms(self, s, free: list[str]) -> dict[str, list[float]]:
        """Per muscle, computeMomentArm about each free coordinate, in ``free`` order."""
        cs = self.model.getCoordinateSet()
        coords = [cs.get(n) for n in free]
        return {
            name: [float(p.computeMomentArm(s, c)) for c in coords]
            for name, p in zip(self.muscle_names, self.paths)
        }

    def wrap_points(self, s, wrapped) -> dict[str, dict[str, list[list[float]]]]:
        """Per wrapping muscle, the two PathWrapPoint locations (wrap body frame) per wrap."""
        out = {}
        for name, p in zip(self.muscle_names, self.paths):
            if not wrapped[name]:
                continue
            cp = p.getCurrentPath(s)
            pts: dict[str, list[list[float]]] = {}
            for k in range(cp.getSize()):
                w = osim.PathWrapPoint.safeDownCast(cp.get(k))
                if w is not None:
                    pts.setdefault(w.getWrapObject().getName(), []).append(_vec(w.getLocation(s)))
            out[name] = pts
        return out

    def final_path_lengths(self, s) -> list[float]:
        """Length of the final current path: straight segments between the points' body-frame
        locations mapped to ground with their frames' current transforms, plus the wrap
        lengths (OpenSim's getLength takes the points' cached ground locations instead)."""
        out = []
        for p in self.paths:
            cp = p.getCurrentPath(s)
            pts = [cp.get(k) for k in range(cp.getSize())]
            total = 0.0
            for a, b in zip(pts[:-1], pts[1:]):
                wa = osim.PathWrapPoint.safeDownCast(a)
                wb = osim.PathWrapPoint.safeDownCast(b)
                if wa is not None and wb is not None and (
                    wa.getWrapObject().getName() == wb.getWrapObject().getName()
                ):
                    total += float(wb.getWrapLength(s))
                    continue
                pa = a.getParentFrame().findStationLocationInGround(s, a.getLocation(s))
                pb = b.getParentFrame().findStationLocationInGround(s, b.getLocation(s))
                total += math.dist(_vec(pa), _vec(pb))
            out.append(total)
        return out


def _span_values(coords: list[dict], free: list[str]) -> list[dict[str, float]]:
    rng = np.random.default_rng(SEED)
    by_name = {c["name"]: c for c in coords}
    perms = {n: rng.permutation(N_SPAN) for n in free}
    poses = []
    for k in range(N_SPAN):
        q = {}
        for n in free:
            lo, hi = by_name[n]["range"]
            j = int(perms[n][k])
            q[n] = hi if j == N_SPAN - 1 else lo + (j / (N_SPAN - 1)) * (hi - lo)
        poses.append(q)
    return poses


def _full_q(coords: list[dict], couplers: Couplers, values: dict[str, float]) -> dict:
    q = {c["name"]: c["default_value"] for c in coords}
    q.update(values)
    couplers.complete(q)
    return q


def _fd_check(ev: Evaluator, coords, q, record, free) -> tuple[float, list, int, list]:
    """Compare r with -dL/dq from a difference of getLength (dependents through the coupler).

    The difference is central, or one-sided inward at a range end (OpenSim evaluates
    MovingPathPoints at the coordinate clamped to its range). Returns the largest
    |r + dL/dq|, where it is, how many pairs were skipped because a wrap switches
    inside the difference, and every pair with |r + dL/dq| > FD_TOL.
    """
    by_name = {c["name"]: c for c in coords}
    worst, where, skipped, big = 0.0, None, 0, []
    for n in free:
        lo_r, hi_r = by_name[n]["range"]
        hi, lo = dict(q), dict(q)
        hi[n] = min(q[n] + FD_STEP, hi_r) if q[n] < hi_r else q[n]
        lo[n] = max(q[n] - FD_STEP, lo_r) if q[n] > lo_r else q[n]
        step = hi[n] - lo[n]
        ev.couplers.complete(hi)
        ev.couplers.complete(lo)
        s_hi, s_lo = ev.state(hi), ev.state(lo)
        L_hi, L_lo = ev.lengths(s_hi), ev.lengths(s_lo)
        w_hi, _ = ev.wrapped(s_hi)
        w_lo, _ = ev.wrapped(s_lo)
        for i, m in enumerate(ev.muscle_names):
            if w_hi[m] != w_lo[m] or w_hi[m] != record["wrapped"][m]:
                skipped += 1  # a wrap switches on or off inside the difference
                continue
            r = record["moment_arm"][m][free.index(n)]
            minus_dldq = -(L_hi[i] - L_lo[i]) / step
            err = abs(r - minus_dldq)
            if err > FD_TOL:
                big.append(
                    {
                        "pose": record["name"],
                        "muscle": m,
                        "coordinate": n,
                        "moment_arm": r,
                        "minus_dL_dq": minus_dldq,
                        "wrapped": record["wrapped"][m],
                    }
                )
            if err > worst:
                worst, where = err, [record["name"], m, n]
    return worst, where, skipped, big


def _poses(ev: Evaluator, ev_couplers_only, coords, free) -> tuple[list[dict], dict]:
    defaults = {c["name"]: c["default_value"] for c in coords}
    specs = [("default", {n: defaults[n] for n in free})]
    specs += [(f"span_{k:02d}", v) for k, v in enumerate(_span_values(coords, free))]
    poses = []
    fd_worst, fd_where, fd_skipped, fd_big = 0.0, None, 0, []
    stale_max: dict[str, list] = {}
    res_max, qerr_max = 0.0, 0.0
    for name, values in specs:
        q = _full_q(coords, ev.couplers, values)
        s = ev.state(q)
        res, qerr = ev.residuals(s)
        res_max = max(res_max, res)
        qerr_max = max(qerr_max, qerr)
        wrapped, wrap_length = ev.wrapped(s)
        lengths = ev.lengths(s)
        final = ev.final_path_lengths(s)
        stale = {
            m: f - L for m, L, f in zip(ev.muscle_names, lengths, final) if abs(f - L) > STALE_TOL
        }
        for m, d in stale.items():
            if abs(d) > abs(stale_max.get(m, [0.0])[0]):
                stale_max[m] = [d, name]
        record = {
            "name": name,
            "q": {n: q[n] for n in ev.names},
            "coupler_residual": res,
            "qerr_max": qerr,
            "length": dict(zip(ev.muscle_names, lengths)),
            "moment_arm": ev.moment_arms(s, free),
            "wrapped": wrapped,
            "wrap_length": wrap_length,
            "wrap_points": ev.wrap_points(s, wrapped),
            "final_path_length_minus_length": stale,
        }
        if ev_couplers_only is not None:
            s2 = ev_couplers_only.state(q)
            assert ev_couplers_only.lengths(s2) == ev.lengths(s)
            record["moment_arm_couplers_only"] = ev_couplers_only.moment_arms(s2, free)
        fd_ev = ev_couplers_only if ev_couplers_only is not None else ev
        fd_record = dict(record)
        if ev_couplers_only is not None:
            fd_record["moment_arm"] = record["moment_arm_couplers_only"]
        worst, where, skipped, big = _fd_check(fd_ev, coords, q, fd_record, free)
        fd_skipped += skipped
        fd_big += big
        if worst >= fd_worst:
            fd_worst, fd_where = worst, where
        poses.append(record)
    checks = {
        "coupler_residual_max": res_max,
        "qerr_max_all_enforced_constraints": qerr_max,
        "final_path_length_minus_length": {
            "description": (
                "per muscle, the largest (final_path_length - getLength) over the poses, "
                f"where above {STALE_TOL} m, with its pose. The final path's length uses the "
                "PathWrapPoints' body-frame locations; getLength sums distances between the "
                "points' cached ground locations (Point::getLocationInGround), and "
                "PathWrapPoint::setLocation does not invalidate that cache, so a path with two "
                "or more PathWraps (iterated up to 8 times) can use wrap-point ground "
                "locations from an earlier iteration"
            ),
            "per_muscle": stale_max,
        },
        "moment_arm_vs_central_difference": {
            "description": (
                "max |r + dL/dq| over poses, muscles and free coordinates; dL/dq a central "
                f"difference of getLength with step {FD_STEP} (one-sided inward at a range "
                "end; dependent coordinates moved through their coupler), skipping muscles "
                "whose wrapped set changes inside the difference; r is "
                "moment_arm_couplers_only where present; pairs_above_tolerance lists every "
                "pair with |r + dL/dq| > tolerance (OpenSim's computeMomentArm is a "
                "virtual-work sum over the path's segments, which differs from -dL/dq where "
                "several wraps on one path are not solved jointly)"
            ),
            "max_abs_error": fd_worst,
            "worst_pose_muscle_coordinate": fd_where,
            "skipped_pairs": fd_skipped,
            "tolerance": FD_TOL,
            "pairs_above_tolerance": fd_big,
        },
    }
    return poses, checks


# --------------------------------------------------------------------- motion


def _synthetic_motion(coords, free, couplers: Couplers):
    rng = np.random.default_rng(SEED + 1)
    by_name = {c["name"]: c for c in coords}
    t = np.linspace(0.0, T_SYNTH, N_FRAMES)
    params = {}
    qs = {n: np.full(N_FRAMES, by_name[n]["default_value"]) for n in by_name}
    us = {n: np.zeros(N_FRAMES) for n in by_name}
    for i, n in enumerate(free):
        lo, hi = by_name[n]["range"]
        amp = min(AMP_FRACTION * (hi - lo), AMP_CAP[by_name[n]["motion_type"]])
        center = min(max(by_name[n]["default_value"], lo + amp), hi - amp)
        freq = 0.5 + 0.25 * (i % 5)
        phase = float(rng.uniform(0.0, 2.0 * math.pi))
        w = 2.0 * math.pi * freq
        qs[n] = center + amp * np.sin(w * t + phase)
        us[n] = amp * w * np.cos(w * t + phase)
        params[n] = {"center": center, "amplitude": amp, "frequency_hz": freq, "phase": phase}
    frames = []
    for k in range(N_FRAMES):
        q = {n: float(qs[n][k]) for n in by_name}
        u = {n: float(us[n][k]) for n in by_name}
        couplers.complete(q, u)
        frames.append((float(t[k]), q, u))
    info = {
        "kind": "synthetic",
        "description": (
            "each free coordinate q = center + amplitude sin(2 pi frequency_hz t + phase), "
            "u its exact derivative; amplitude = min("
            f"{AMP_FRACTION} (hi - lo), {AMP_CAP}[motion type]), center = default value "
            "clipped to [lo + amplitude, hi - amplitude]; locked coordinates at their "
            "default with u = 0; dependent coordinates q = s f(q_ind), u = s f'(q_ind) u_ind"
        ),
        "sinusoids": params,
    }
    return frames, info


def _moco_motion(coords, couplers: Couplers):
    path = MOCO_DIR / "coordinates.sto"
    header, labels, data, _rows = read_storage_file(path)
    assert "inDegrees=no" in header, header
    t_all = data[:, 0]
    columns = {}
    for j, label in enumerate(labels[1:], start=1):
        parts = label.strip("/").split("/")
        assert parts[0] == "jointset" and parts[-1] == "value", label
        columns[parts[-2]] = data[:, j]
    rows = np.round(
        np.linspace(MOCO_EDGE_ROWS, len(t_all) - 1 - MOCO_EDGE_ROWS, N_FRAMES)
    ).astype(int)
    by_name = {c["name"]: c for c in coords}
    splines = {n: CubicSpline(t_all, v, bc_type="not-a-knot") for n, v in columns.items()}
    frames, file_vs_coupler, file_vs_coupler_deg = [], 0.0, 0.0
    for r in rows:
        q = {n: by_name[n]["default_value"] for n in by_name}
        u = {n: 0.0 for n in by_name}
        for n, v in columns.items():
            q[n] = float(v[r])
            u[n] = float(splines[n](t_all[r], 1))
        in_file = {c["dependent"]: q[c["dependent"]] for c in couplers.items}
        couplers.complete(q, u)
        for n, v in in_file.items():
            file_vs_coupler = max(file_vs_coupler, abs(v - q[n]))
            file_vs_coupler_deg = max(file_vs_coupler_deg, abs(v - math.degrees(q[n])))
        frames.append((float(t_all[r]), q, u))
    missing = [n for n in by_name if n not in columns]
    info = {
        "kind": "recorded",
        "source": "OpenSim Moco example3DWalking coordinates.sto (IK after RRA, radians)",
        "source_file": "../shared/data/moco_example3d_walking/coordinates.sto",
        "source_sha256": _sha256(path),
        "rows_used": [int(r) for r in rows],
        "description": (
            "q: the file's values at the rows used; u: derivative of a not-a-knot cubic "
            "spline (scipy.interpolate.CubicSpline) through all rows of each column, at the "
            "row's time (the file has no speeds); coordinates not in the file stay at "
            "their default with u = 0; dependent coordinates q = s f(q_ind) and "
            "u = s f'(q_ind) u_ind (replacing the file's values)"
        ),
        "coordinates_not_in_file": missing,
        "max_abs_file_dependent_minus_coupler": file_vs_coupler,
        "max_abs_file_dependent_minus_coupler_in_degrees": file_vs_coupler_deg,
        "note": (
            "the file's knee_angle_r_beta and knee_angle_l_beta columns hold the coupler's "
            "value in degrees although the header says inDegrees=no (see "
            "max_abs_file_dependent_minus_coupler_in_degrees); they are not used"
        ),
    }
    return frames, info


def _motion(ev: Evaluator, ev_check: Evaluator, coords, free, kind: str):
    if kind == "moco":
        frames, info = _moco_motion(coords, ev.couplers)
    else:
        frames, info = _synthetic_motion(coords, free, ev.couplers)
    out = {"times": [], "q": [], "u": [], "length": [], "speed": [], "wrapped": []}
    res_max, speed_check, speed_where = 0.0, 0.0, None
    dldt_worst, dldt_where, dldt_big = 0.0, None, []
    for t, q, u in frames:
        s = ev.state(q, u)
        dldt = _length_rate(ev, s)
        res, _ = ev.residuals(s)
        res_max = max(res_max, res)
        lengths = ev.lengths(s)
        speeds = [float(p.getLengtheningSpeed(s)) for p in ev.paths]
        wrapped, _ = ev.wrapped(s)
        out["times"].append(t)
        out["q"].append({n: q[n] for n in ev.names})
        out["u"].append({n: u[n] for n in ev.names})
        out["length"].append(dict(zip(ev.muscle_names, lengths)))
        out["speed"].append(dict(zip(ev.muscle_names, speeds)))
        out["wrapped"].append(wrapped)
        # speed = -sum_j r_j u_j over the free coordinates (couplers included in r)
        r = ev_check.moment_arms(ev_check.state(q, u), free)
        for m, v in zip(ev.muscle_names, speeds):
            pred = -sum(rj * u[n] for rj, n in zip(r[m], free))
            if abs(pred - v) >= speed_check:
                speed_check, speed_where = abs(pred - v), [t, m]
        for m, v, fd in zip(ev.muscle_names, speeds, dldt):
            err = abs(v - fd)
            if err >= dldt_worst:
                dldt_worst, dldt_where = err, [t, m]
            if err > SPEED_TOL + SPEED_REL_TOL * abs(fd):
                dldt_big.append(
                    {"time": t, "muscle": m, "speed": v, "dL_dt": fd, "wrapped": wrapped[m]}
                )
    info.update(out)
    checks = {
        "coupler_residual_max": res_max,
        "speed_vs_moment_arms": {
            "description": (
                "max |getLengtheningSpeed + sum_j computeMomentArm_j u_j| over frames and "
                "muscles, j over the free coordinates (moment arms of the couplers-only "
                "model where the model has other constraints)"
            ),
            "max_abs_error": speed_check,
            "worst_time_muscle": speed_where,
        },
        "speed_vs_length_difference": {
            "description": (
                "getLengtheningSpeed against dL/dt = (L(Q + h QDot) - L(Q - h QDot)) / (2 h), "
                f"h = {RATE_STEP} s, Q and QDot the state's generalized coordinates and their "
                "derivatives (so also right where u is not qdot); pairs_above_tolerance lists "
                f"|speed - dL/dt| > {SPEED_TOL} + {SPEED_REL_TOL} |dL/dt|"
            ),
            "max_abs_error": dldt_worst,
            "worst_time_muscle": dldt_where,
            "pairs_above_tolerance": dldt_big,
        },
    }
    return info, checks


def _length_rate(ev: Evaluator, s) -> list[float]:
    """dL/dt of every path by a central difference along the state's QDot."""
    q0, qd = s.getQ(), s.getQDot()
    out = []
    lengths = []
    for sign in (1.0, -1.0):
        s2 = osim.State(s)
        qn = osim.Vector(q0.size(), 0.0)
        for i in range(q0.size()):
            qn.set(i, q0.get(i) + sign * RATE_STEP * qd.get(i))
        s2.setQ(qn)
        ev.model.realizePosition(s2)
        lengths.append(ev.lengths(s2))
    for lp, lm in zip(*lengths):
        out.append((lp - lm) / (2.0 * RATE_STEP))
    return out


# -------------------------------------------------------------------- summary


def _summary(wrap_objects, muscles, poses, motion) -> dict:
    used_by: dict[str, list[str]] = {w["name"]: [] for w in wrap_objects}
    for m in muscles:
        for pw in m["path_wraps"]:
            if m["name"] not in used_by[pw["wrap_object"]]:
                used_by[pw["wrap_object"]].append(m["name"])
    per = {}
    for w in wrap_objects:
        n = w["name"]
        pose_muscles: dict[str, int] = {}
        n_poses = 0
        for p in poses:
            hit = [m for m, ws in p["wrapped"].items() if n in ws]
            n_poses += bool(hit)
            for m in hit:
                pose_muscles[m] = pose_muscles.get(m, 0) + 1
        n_frames = sum(any(n in ws for ws in f.values()) for f in motion["wrapped"])
        per[n] = {
            "type": w["type"],
            "frame": w["frame"],
            "used_by": used_by[n],
            "poses_wrapping": n_poses,
            "muscles_wrapping": pose_muscles,  # muscle -> number of poses it wraps in
            "pose_muscle_pairs": sum(pose_muscles.values()),
            "motion_frames_wrapping": n_frames,
        }
    return {
        "n_poses": len(poses),
        "n_motion_frames": len(motion["times"]),
        "n_wrap_objects": len(wrap_objects),
        "n_wrap_objects_used_by_a_path": sum(bool(v) for v in used_by.values()),
        "n_wrap_objects_wrapping_in_some_pose": sum(v["poses_wrapping"] > 0 for v in per.values()),
        "never_wrapping_in_poses": [k for k, v in per.items() if v["poses_wrapping"] == 0],
        "unused_by_any_path": [k for k, v in used_by.items() if not v],
        "per_wrap_object": per,
    }


# --------------------------------------------------------------- derived model

SECOND_MOMENT_FLOOR = 0.01  # raised principal second moment, fraction of the largest one
DERIVED_TOL = 1e-12  # derived minus source paths (same locks) must stay below this [m, m/s]
TENDON_SLACK_FLOOR = 0.001  # tendon_slack_length given to a muscle that has 0 [m]


def _inertia_matrix(values) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = (float(v) for v in values)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _physical_inertia(values: list[float]) -> list[float] | None:
    """A physical replacement for an inertia ``Ixx Iyy Izz Ixy Ixz Iyz`` that is not one,
    else None.

    With I = R diag(lam) R^T (principal axes R, principal moments lam), the principal second
    moments of mass are s_i = integral x_i^2 dm = (lam_1 + lam_2 + lam_3) / 2 - lam_i; an
    inertia is physical iff every s_i >= 0 (equivalently lam_i >= 0 and each lam_i at most
    the sum of the other two). A negative s_i is raised to ``SECOND_MOMENT_FLOOR`` max_j s_j,
    the others are kept, and I' = R diag(lam') R^T with lam'_i = sum_j s'_j - s'_i: same
    principal axes, mass and mass center; only the body's dynamics can change.
    """
    lam, R = np.linalg.eigh(_inertia_matrix(values))
    s = 0.5 * lam.sum() - lam
    if s.min() >= 0.0:
        return None
    s_new = np.maximum(s, SECOND_MOMENT_FLOOR * s.max())
    inew = R @ np.diag(s_new.sum() - s_new) @ R.T
    return [float(inew[0, 0]), float(inew[1, 1]), float(inew[2, 2]),
            float(inew[0, 1]), float(inew[0, 2]), float(inew[1, 2])]


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _derive_glenohumeral(spec: dict, source_dir: Path, out_dir: Path) -> dict:
    """Write ``spec["file"]`` in ``out_dir``: the shoulder model of ``spec["derived_from"]``
    edited as text (everything else byte for byte the source's) so that srs-drake can
    import it whole, then loaded in OpenSim to check it. Returns the record of the
    derivation (``provenance.derived_from`` of the fixture).

    (a) The ``scapulothoracic`` ``ScapulothoracicJoint`` becomes a ``WeldJoint`` of the same
        name whose parent frame on the thorax is X_TS, the scapula's pose in the thorax
        frame that OpenSim computes (``Frame::findTransformBetween``) at the default state
        of the source with every coordinate but ``keep_free`` locked at its default, and
        whose child frame is the scapula's own frame (translation in m, orientation as
        body-fixed x-y-z angles from ``Rotation::convertRotationToBodyFixedXYZ``).
    (b) The ``AC`` ``PointConstraint`` (clavicle-scapula) is removed; at that state it is
        satisfied (|QErr| recorded), and with the scapula welded and the clavicle locked it
        could only restate the locks.
    (c) Every body inertia that is not physical is replaced (``_physical_inertia``).
    (d) Every coordinate but ``keep_free`` gets ``<locked>true</locked>`` (default values
        unchanged).
    (e) A muscle whose ``tendon_slack_length`` is not positive (two rigid-tendon
        ``Millard2012EquilibriumMuscle``s have 0, which srs-drake refuses) gets
        ``TENDON_SLACK_FLOOR``.

    None of these can change a muscle path: a path is a function of the body poses only,
    and the poses of the derived model at any value of ``keep_free`` are those of the source
    with the same locks (inertias and muscle parameters do not enter GeometryPath or
    MomentArmSolver). ``build`` checks it against the source's lengths, moment arms and
    speeds.
    """
    source = source_dir / spec["derived_from"]
    keep = spec["keep_free"]
    model, state = _load(source, lock_all_but=keep)
    qerr = state.getQErr()
    source_qerr = max((abs(float(qerr.get(i))) for i in range(qerr.size())), default=0.0)
    bodies = model.getBodySet()
    # Frame::findTransformBetween(s, A) of frame F is X_AF: here X_TS (scapula in thorax)
    X = bodies.get("scapula").findTransformBetween(state, bodies.get("thorax"))
    p_ts = _vec(X.p())
    xyz_ts = _vec(X.R().convertRotationToBodyFixedXYZ())
    joint = model.getJointSet().get("scapulothoracic")
    removed_coords = [joint.get_coordinates(i).getName() for i in range(joint.numCoordinates())]
    text = source.read_text()

    def weld(match: re.Match) -> str:
        ind = match.group(1)
        lines = [
            "<!--Derived by srs-drake's " + SCRIPT + ": the ScapulothoracicJoint of the "
            "source replaced by a WeldJoint holding the scapula at its pose in the thorax at "
            "the source's default coordinate values (computed with OpenSim).-->",
            '<WeldJoint name="scapulothoracic">',
            "\t<socket_parent_frame>thorax_offset</socket_parent_frame>",
            "\t<socket_child_frame>scapula_offset</socket_child_frame>",
            "\t<frames>",
            '\t\t<PhysicalOffsetFrame name="thorax_offset">',
            "\t\t\t<socket_parent>/bodyset/thorax</socket_parent>",
            f"\t\t\t<translation>{_fmt(p_ts)}</translation>",
            f"\t\t\t<orientation>{_fmt(xyz_ts)}</orientation>",
            "\t\t</PhysicalOffsetFrame>",
            '\t\t<PhysicalOffsetFrame name="scapula_offset">',
            "\t\t\t<socket_parent>/bodyset/scapula</socket_parent>",
            "\t\t\t<translation>0 0 0</translation>",
            "\t\t\t<orientation>0 0 0</orientation>",
            "\t\t</PhysicalOffsetFrame>",
            "\t</frames>",
            "</WeldJoint>",
        ]
        return "".join(ind + line + "\n" for line in lines)

    text, n = re.subn(r'(?ms)^(\t*)<ScapulothoracicJoint name="scapulothoracic">.*?'
                      r"</ScapulothoracicJoint>\n", weld, text)
    assert n == 1, n
    text, n = re.subn(
        r'(?ms)^(\t*)<PointConstraint name="AC">.*?</PointConstraint>\n',
        lambda m: m.group(1) + "<!--Derived: the source's AC PointConstraint (clavicle-"
        "scapula) removed; the scapula is welded and the clavicle locked.-->\n", text)
    assert n == 1, n
    replaced = {}

    def body(match: re.Match) -> str:
        name, block = match.group(1), match.group(0)
        old = _floats(re.search(r"<inertia>(.*?)</inertia>", block).group(1))
        new = _physical_inertia(old)
        if new is None:
            return block
        replaced[name] = {
            "old": old,
            "new": new,
            "old_principal_moments": [float(v) for v in np.linalg.eigvalsh(_inertia_matrix(old))],
            "new_principal_moments": [float(v) for v in np.linalg.eigvalsh(_inertia_matrix(new))],
        }
        return re.sub(r"<inertia>.*?</inertia>", f"<inertia>{_fmt(new)}</inertia>", block,
                      count=1)

    text = re.sub(r'(?s)<Body name="([^"]+)">.*?</Body>', body, text)
    locked, already = [], []

    def lock(match: re.Match) -> str:
        name, block = match.group(1), match.group(0)
        if name in keep:
            return block
        if "<locked>true</locked>" in block:
            already.append(name)
            return block
        locked.append(name)
        new, k = re.subn(r"<locked>false</locked>", "<locked>true</locked>", block)
        assert k == 1, (name, k)
        return new

    text = re.sub(r'(?s)<Coordinate name="([^"]+)">.*?</Coordinate>', lock, text)
    tendons = {}

    def tendon(match: re.Match) -> str:
        block = match.group(0)
        old = re.search(r"<tendon_slack_length>(.*?)</tendon_slack_length>", block)
        if old is None or float(old.group(1)) > 0.0:
            return block
        tendons[match.group(2)] = {"old": float(old.group(1)), "new": TENDON_SLACK_FLOOR}
        return block.replace(old.group(0), "<tendon_slack_length>"
                             f"{TENDON_SLACK_FLOOR!r}</tendon_slack_length>", 1)

    text = re.sub(r'(?s)<(\w+Muscle) name="([^"]+)">.*?</\1>', tendon, text)
    text, n = re.subn(r'<Model name="ThoracoscapularShoulderModel">',
                      f'<Model name="{Path(spec["file"]).stem}">', text)
    assert n == 1, n
    out = out_dir / spec["file"]
    out.write_text(text)

    # load the derived file in OpenSim and check it
    derived, dstate = _load(out)
    assert derived.getJointSet().get("scapulothoracic").getConcreteClassName() == "WeldJoint"
    assert derived.getConstraintSet().getSize() == 0
    dcs = derived.getCoordinateSet()
    free = [dcs.get(i).getName() for i in range(dcs.getSize()) if not dcs.get(i).get_locked()]
    assert free == keep, free
    for i in range(derived.getBodySet().getSize()):
        b = derived.getBodySet().get(i)
        inertia = _vec(b.getInertia().getMoments()) + _vec(b.getInertia().getProducts())
        assert _physical_inertia(inertia) is None, b.getName()
    X_src = _body_transforms(model, state)
    X_der = _body_transforms(derived, dstate)
    assert set(X_src) == set(X_der)
    pose_diff = max(float(np.abs(np.subtract(X_src[b], X_der[b])).max()) for b in X_src)
    assert pose_diff < DERIVED_TOL, pose_diff
    return {
        "file": spec["derived_from"],
        "sha256": _sha256(source),
        "how": (
            "text edits of the source file by this script (_derive_glenohumeral), the rest "
            "of the file byte for byte the source's, then loaded in OpenSim 4.6 to check: "
            "(a) the scapulothoracic ScapulothoracicJoint replaced by a WeldJoint of the same "
            "name, parent frame thorax_offset on the thorax at X_thorax_scapula (weld), child "
            "frame scapula_offset = the scapula's frame; X from OpenSim's "
            "Frame::findTransformBetween at the default state of the source with every "
            "coordinate but " + ", ".join(keep) + " locked; (b) the AC PointConstraint removed "
            "(satisfied at that state, source_qerr_at_default); (c) inertias that are not "
            "physical replaced (inertia_replaced): principal second moments s_i = tr(I)/2 - "
            "lam_i below 0 raised to " + f"{SECOND_MOMENT_FLOOR}" + " max_j s_j, principal axes, "
            "mass and mass center kept; (d) <locked>true</locked> on every coordinate but "
            + ", ".join(keep) + " (locked); (e) tendon_slack_length 0 (srs-drake refuses it) "
            f"set to {TENDON_SLACK_FLOOR} m (tendon_slack_length_replaced); model renamed. "
            "Muscle paths depend on the body poses only (not on inertias or muscle "
            "parameters), and the body poses at the default state equal the source's "
            "(checks.derived_vs_source)"
        ),
        "weld": {
            "joint": "scapulothoracic",
            "parent": "thorax",
            "child": "scapula",
            "translation": p_ts,
            "orientation_body_fixed_xyz": xyz_ts,
        },
        "removed_coordinates": removed_coords,
        "removed_constraints": ["AC"],
        "source_qerr_at_default": source_qerr,
        "inertia_replaced": replaced,
        "locked": locked,
        "already_locked": already,
        "tendon_slack_length_replaced": tendons,
        "body_transforms_default_max_abs_diff": pose_diff,
    }


def _derived_vs_source(data: dict, source: dict) -> dict:
    """Largest |derived - source| of lengths, moment arms, speeds (same poses and motion)."""
    assert data["free_coordinates"] == source["free_coordinates"]
    assert [m["name"] for m in data["muscles"]] == [m["name"] for m in source["muscles"]]
    length = arm = speed = mlength = couplers_only = 0.0
    wrapped_same = True
    for p, ps in zip(data["poses"], source["poses"], strict=True):
        assert {n: p["q"][n] for n in data["free_coordinates"]} == {
            n: ps["q"][n] for n in data["free_coordinates"]}
        for m in p["length"]:
            length = max(length, abs(p["length"][m] - ps["length"][m]))
            arm = max(arm, max(abs(a - b) for a, b in zip(p["moment_arm"][m],
                                                            ps["moment_arm"][m], strict=True)))
        wrapped_same &= p["wrapped"] == ps["wrapped"]
        for m, r in ps.get("moment_arm_couplers_only", {}).items():
            couplers_only = max(couplers_only, max(
                abs(a - b) for a, b in zip(r, ps["moment_arm"][m], strict=True)))
    mo, ms = data["motion"], source["motion"]
    assert mo["times"] == ms["times"]
    for f, fs, s, ss, w, ws in zip(mo["length"], ms["length"], mo["speed"], ms["speed"],
                                   mo["wrapped"], ms["wrapped"], strict=True):
        for m in f:
            mlength = max(mlength, abs(f[m] - fs[m]))
            speed = max(speed, abs(s[m] - ss[m]))
        wrapped_same &= w == ws
    bt = max(float(np.abs(np.subtract(data["body_transforms_default"][b],
                                      source["body_transforms_default"][b])).max())
             for b in source["body_transforms_default"])
    out = {
        "description": (
            "largest |derived - source| over poses (and motion frames) and muscles, the "
            "source loaded with every coordinate but the free ones locked at its default (in "
            "memory), evaluated with the same code at the same poses and motion; moment arms "
            "about the free coordinates (the source's with AC enforced; "
            "source_moment_arm_couplers_only_minus_moment_arm: the same with AC not enforced)"
        ),
        "source_model_sha256": source["provenance"]["model_sha256"],
        "tolerance": DERIVED_TOL,
        "length_max_abs_diff": length,
        "moment_arm_max_abs_diff": arm,
        "motion_length_max_abs_diff": mlength,
        "speed_max_abs_diff": speed,
        "body_transforms_default_max_abs_diff": bt,
        "wrapped_identical": bool(wrapped_same),
        "source_moment_arm_couplers_only_minus_moment_arm": couplers_only,
    }
    assert wrapped_same, out
    assert max(length, arm, mlength, speed) < DERIVED_TOL, out
    return out


# ----------------------------------------------------------------------- main


def _speed_is_value_rate(model, state, names: list[str]) -> dict[str, bool]:
    """Whether each coordinate's speed value is the time derivative of its value (false for
    mobilizers whose generalized speeds are not qdot, e.g. the ScapulothoracicJoint)."""
    s = osim.State(state)
    cs = model.getCoordinateSet()
    for k, n in enumerate(names):
        c = cs.get(n)
        if c.getLocked(s):
            c.setLocked(s, False)
        c.setSpeedValue(s, 0.1 + 0.01 * k)
    model.realizeVelocity(s)
    h = 1e-7
    s2 = osim.State(s)
    q0 = s.getQ()
    qd = s.getQDot()
    qn = osim.Vector(q0.size(), 0.0)
    for i in range(q0.size()):
        qn.set(i, q0.get(i) + h * qd.get(i))
    s2.setQ(qn)
    model.realizePosition(s2)
    out = {}
    for n in names:
        c = cs.get(n)
        rate = (c.getValue(s2) - c.getValue(s)) / h
        out[n] = bool(abs(rate - c.getSpeedValue(s)) < 1e-5)
    return out


def _body_transforms(model, state) -> dict[str, list[list[float]]]:
    """X_GB of every body at ``state``: row-major 4x4 [[R_GB, p_GB], [0 0 0 1]]."""
    out = {}
    bodies = model.getBodySet()
    for i in range(bodies.getSize()):
        b = bodies.get(i)
        X = b.getTransformInGround(state)
        R, p = X.R(), X.p()
        out[b.getName()] = [[float(R.get(r, c)) for c in range(3)] + [float(p.get(r))]
                            for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
    return out


def build(stem: str, spec: dict, fixture_dir: Path) -> dict:
    path = fixture_dir / spec["file"]
    lock = spec.get("lock_all_but")
    model, state = _load(path, lock_all_but=lock)
    couplers = Couplers(model)
    coords = _coordinates(model, couplers)
    rates = _speed_is_value_rate(model, state, [c["name"] for c in coords])
    for c in coords:
        c["speed_is_value_rate"] = rates[c["name"]]
    free = [c["name"] for c in coords if not c["locked"] and c["dependent_of"] is None]
    constraints = _constraints(model, couplers)
    wrap_objects = _wrap_objects(model)
    muscles = _muscles(model, {w["name"]: w["type"] for w in wrap_objects})
    ev = Evaluator(model, state, couplers)
    ev2 = None
    if any(c["type"] != "CoordinateCouplerConstraint" for c in constraints):
        m2, s2 = _load(path, couplers_only=True, lock_all_but=lock)
        ev2 = Evaluator(m2, s2, Couplers(m2))
    poses, pose_checks = _poses(ev, ev2, coords, free)
    motion, motion_checks = _motion(ev, ev2 or ev, coords, free, spec["motion"])
    assert pose_checks["coupler_residual_max"] < 1e-12, pose_checks
    assert motion_checks["coupler_residual_max"] < 1e-12, motion_checks
    all_finite = all(
        math.isfinite(v)
        for p in poses
        for v in list(p["length"].values()) + [x for r in p["moment_arm"].values() for x in r]
    ) and all(math.isfinite(v) for f in motion["speed"] for v in f.values())
    assert all_finite
    return {
        "provenance": {
            "script": SCRIPT,
            "opensim_version": osim.__version__,
            "opensim_build": osim.GetVersionAndDate(),
            "python": platform.python_version(),
            "model_file": spec["file"],
            "model_sha256": _sha256(path),
            "model_name": model.getName(),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "seed": SEED,
            "locked_by_this_script": (
                [c["name"] for c in coords if c["name"] not in lock] if lock else []
            ),
        },
        "units": "SI: m, rad, m/s, rad/s",
        "conventions": {
            "length": "GeometryPath::getLength(state)",
            "moment_arm": (
                "GeometryPath::computeMomentArm(state, coordinate), OpenSim's MomentArmSolver "
                "(coupling vector from projectU of the enforced constraints; equals -dL/dq "
                "with dependent coordinates following their coupler)"
            ),
            "speed": "GeometryPath::getLengtheningSpeed(state) (state with q and u set)",
            "wrapped": (
                "per muscle, the wrap objects with both PathWrapPoints in "
                "GeometryPath::getCurrentPath(state), in path order"
            ),
            "wrap_length": "sum of PathWrapPoint::getWrapLength of the wrap's two points",
            "poses": (
                f"pose 0 'default': free coordinates at their defaults; poses span_00.."
                f"span_{N_SPAN - 1:02d}: free coordinate c at lo + perm_c[k]/({N_SPAN}-1) "
                "(hi - lo); locked at default; dependent = s f(q_ind); states realized to "
                "Velocity with u = 0, poses not assembled"
            ),
        },
        "coordinates": coords,
        "free_coordinates": free,
        "body_transforms_default": _body_transforms(model, state),
        "constraints": constraints,
        "wrap_objects": wrap_objects,
        "muscles": muscles,
        "poses": poses,
        "motion": motion,
        "summary": _summary(wrap_objects, muscles, poses, motion),
        "checks": {"poses": pose_checks, "motion": motion_checks},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=list(MODELS), help="models to build")
    parser.add_argument("--out-dir", type=Path, default=FIXTURE_DIR)
    args = parser.parse_args()
    osim.Logger.removeFileSink()  # no opensim.log beside the models
    osim.Logger.setLevelString("error")  # the models' missing .vtp meshes
    for stem, spec in MODELS.items():
        if args.only and stem not in args.only:
            continue
        t0 = time.perf_counter()
        if "derived_from" in spec:  # write the derived model file, then check it
            derivation = _derive_glenohumeral(spec, FIXTURE_DIR, args.out_dir)
            data = build(stem, spec, args.out_dir)
            source_spec = {"file": spec["derived_from"], "motion": spec["motion"],
                           "lock_all_but": spec["keep_free"]}
            source = build(stem, source_spec, FIXTURE_DIR)
            data["provenance"]["derived_from"] = derivation
            data["checks"]["derived_vs_source"] = _derived_vs_source(data, source)
        else:
            data = build(stem, spec, FIXTURE_DIR)
        out = args.out_dir / f"{stem}.json"
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        tmp.replace(out)
        s = data["summary"]
        c = data["checks"]
        print(
            f"{out.name}: {len(data['muscles'])} muscles, {len(data['free_coordinates'])} free "
            f"coordinates, {s['n_wrap_objects']} wrap objects ({s['n_wrap_objects_used_by_a_path']}"
            f" used, {s['n_wrap_objects_wrapping_in_some_pose']} wrapping in a pose), "
            f"{out.stat().st_size} bytes, {time.perf_counter() - t0:.1f} s"
        )
        print(f"  checks: {json.dumps(c)}")


if __name__ == "__main__":
    main()
