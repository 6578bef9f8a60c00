"""Muscle paths over wrap surfaces, as OpenSim's ``GeometryPath::applyWrapObjects`` builds them.

A muscle's path is the polyline through its active points until a wrap object of its
``PathWrapSet`` inserts two wrap points, Q and T, fixed in the wrap object's body, with the
length on the surface between them (``wrapping`` computes one segment's wrap). OpenSim's
procedure, reproduced here (OpenSim 4.6, ``GeometryPath.cpp``):

* the path's wraps are taken in the order listed; for each, its own wrap points are first
  removed from the current path, then every segment between the first and the last active
  point of its ``range`` (wrap points of other objects included, the arc of one object
  excepted) is tested; the first segment whose wrap is *mandatory* (the straight segment
  crosses the surface) is taken; otherwise, of the segments that *wrap*, the one that
  lengthens the path least (``|P Q| + arc + |T S| - |P S|``);
* with one wrap on the path this is done once; with two or more, up to 8 passes, until the
  path's length changes by less than 0.5 mm from one pass to the next; after the first pass,
  if the first wrap found no wrap and the second had a point inside its surface, the two
  swap places for the next passes.

Length, lengthening speed and moment arms of the final path::

    lMT = sum over straight segments |x_k+1 - x_k| + sum over wraps arc
    dlMT/dv = sum over straight segments u_k^T (J_k+1 - J_k)

with ``J`` of a wrap point the translational Jacobian of the material point of the wrap
object's body at Q (or T): the arc, fixed on that body, does not change with ``v`` at fixed
Q and T, and the segment directions are those of OpenSim's ``getPointForceDirections``, so
``-dlMT/dv`` is what OpenSim's ``MomentArmSolver`` computes and ``dlMT/dv . v`` its
``getLengtheningSpeed``. A wrap object's frame W enters as four path-layout points on its
body (its origin and the tips of its three unit axes), so that whatever moves body points
(moving points excluded) moves the frame too: ``x = o + A c`` for a point with coordinates
``c`` in W, ``A = [e_x - o, e_y - o, e_z - o]``, and ``J_x = J_o + sum_i c_i (J_e_i - J_o)``.

Arrays may hold floats or pydrake ``AutoDiffXd`` (dtype object); decisions are taken on the
values, as the wrap kernels do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from srs_drake.errors import SrsDrakeError
from srs_drake.musculoskeletal import wrapping
from srs_drake.musculoskeletal.wrapping import INSIDE_RADIUS, MANDATORY_WRAP, NO_WRAP, WRAPPED

CONVERGENCE = 0.0005  # m, GeometryPath::applyWrapObjects
MAX_PASSES = 8  # with two or more wraps on the path


@dataclass(frozen=True)
class WrapSurface:
    """A wrap object of the model, with the layout index of its first frame point."""

    name: str
    kind: str
    body: str
    translation: np.ndarray
    rotation: np.ndarray  # R_BW
    quadrant: str
    active: bool
    size: dict
    frame_point: int  # layout index of the origin; the x, y, z axis tips follow

    def frame_locations(self) -> np.ndarray:
        """Body-frame locations of the origin and of the three unit-axis tips (4, 3)."""
        return np.vstack([self.translation, self.translation + self.rotation.T])


@dataclass(frozen=True)
class MuscleWraps:
    """Float bookkeeping of one muscle's path wraps."""

    muscle: int
    points: np.ndarray  # layout indices of the muscle's path points, in path order (all)
    objects: tuple[int, ...]  # per wrap: index into the surfaces
    methods: tuple[str, ...]
    ranges: tuple[tuple[int, int], ...]  # per wrap: first, last point (0-based, inclusive)


def _kernel(surface: WrapSurface, method: str, single_wrap: bool):
    kind, size, quadrant = surface.kind, surface.size, surface.quadrant
    if kind == "cylinder":
        return lambda P, S: wrapping.wrap_cylinder(P, S, size["radius"], size["length"],
                                                   quadrant, single_wrap)
    if kind == "sphere":
        return lambda P, S: wrapping.wrap_sphere(P, S, size["radius"], quadrant)
    if kind == "ellipsoid":
        from srs_drake.musculoskeletal.wrap_ellipsoid import wrap_ellipsoid

        return lambda P, S: wrap_ellipsoid(P, S, size["dimensions"], quadrant, method)
    if kind == "torus":
        from srs_drake.musculoskeletal.wrap_torus import wrap_torus

        return lambda P, S: wrap_torus(P, S, size["inner_radius"], size["outer_radius"],
                                       quadrant, single_wrap)
    raise SrsDrakeError(f"wrap object {surface.name!r}: unknown kind {kind!r}")


class WrapLayout:
    """Which muscles wrap over which surfaces, and the frame points the surfaces need."""

    def __init__(self, wrap_objects, muscle_wraps, muscle_points: list[np.ndarray],
                 first_frame_point: int):
        self.surfaces: list[WrapSurface] = []
        index = {}
        next_point = first_frame_point
        for w in wrap_objects:
            from srs_drake.osim.model import body_fixed_xyz

            active = bool(w["active"])
            surface = WrapSurface(
                name=w["name"], kind=w["kind"], body=w["body"],
                translation=np.asarray(w["translation"], dtype=float),
                rotation=body_fixed_xyz(np.asarray(w["rotation"], dtype=float)),
                quadrant=w["quadrant"], active=active,
                size={k: (np.asarray(v, dtype=float) if isinstance(v, list) else float(v))
                      for k, v in w["size"].items()},
                frame_point=next_point if active else -1)
            if active:
                next_point += 4
            index[w["name"]] = len(self.surfaces)
            self.surfaces.append(surface)
        self.n_frame_points = next_point - first_frame_point
        self.muscles: list[MuscleWraps] = []
        for m, wraps in enumerate(muscle_wraps):
            if not wraps:
                continue
            points = muscle_points[m]
            n = len(points)
            ranges = []
            for w in wraps:
                first, last = (int(r) for r in w["range"])
                ranges.append((first - 1 if first >= 1 else 0, last - 1 if last >= 1 else n - 1))
            self.muscles.append(MuscleWraps(
                muscle=m, points=np.asarray(points, dtype=int),
                objects=tuple(index[w["object"]] for w in wraps),
                methods=tuple(w["method"] for w in wraps), ranges=tuple(ranges)))
        self._kernels: dict = {}

    def frame_points(self) -> list[tuple[str, np.ndarray]]:
        """(body, location) of each frame point, in layout order."""
        out = []
        for s in self.surfaces:
            if s.active:
                out.extend((s.body, loc) for loc in s.frame_locations())
        return out

    def kernel(self, obj: int, method: str, single_wrap: bool):
        key = (obj, method, single_wrap)
        found = self._kernels.get(key)
        if found is None:
            found = self._kernels[key] = _kernel(self.surfaces[obj], method, single_wrap)
        return found

    def batch_key(self, obj: int, method: str, single_wrap: bool) -> tuple:
        """Which segments one kernel call may evaluate together: all cylinders of one
        quadrant rule (their sizes per segment); each other surface alone."""
        surface = self.surfaces[obj]
        if surface.kind == "cylinder":
            return ("cylinder", surface.quadrant, single_wrap)
        return (obj, method, single_wrap)

    def batch_kernel(self, key: tuple, objects: list[int]):
        """The kernel for a ``batch_key`` and the surfaces of its rows."""
        if key[0] == "cylinder":
            radius = np.array([self.surfaces[o].size["radius"] for o in objects])
            length = np.array([self.surfaces[o].size["length"] for o in objects])
            return lambda P, S: wrapping.wrap_cylinders(P, S, radius, length, key[1], key[2])
        return self.kernel(*key)


def _values(x):
    return wrapping._value(x)


@dataclass
class _Wrap:
    """A wrap inserted in a path: its Q and T in the wrap frame and the arc between them."""

    obj: int
    q: np.ndarray
    t: np.ndarray
    arc: object


class _MusclePath:
    """One muscle's current path while wraps are applied (OpenSim's ``path`` array).

    ``nodes``: layout point indices (>= 0) and wrap points ``-(2 j + 1)`` (Q of wrap j)
    and ``-(2 j + 2)`` (T of wrap j).
    """

    def __init__(self, spec: MuscleWraps, active: np.ndarray):
        self.spec = spec
        self.active = active  # per path point of the muscle
        self.nodes = [int(i) for i in spec.points[active]]
        self.wraps: dict[int, _Wrap] = {}
        self.order = list(range(len(spec.objects)))
        self.result = [NO_WRAP] * len(spec.objects)
        self.ground: dict[int, np.ndarray] = {}  # wrap node -> cached ground location
        self.done = False
        self.last_length = math.inf

    def remove(self, j: int) -> None:
        if j in self.wraps:
            k = self.nodes.index(-(2 * j + 1))
            del self.nodes[k:k + 2]
            del self.wraps[j]

    def candidates(self, j: int) -> list[int] | None:
        """Segments (index of their first node) to test for wrap j; None: OpenSim's early
        return (no active point in the range)."""
        first, last = self.spec.ranges[j]
        act = np.flatnonzero(self.active[first:last + 1])
        if act.size == 0:
            return None
        start = self.nodes.index(int(self.spec.points[first + act[0]]))
        end = self.nodes.index(int(self.spec.points[first + act[-1]]))
        out = []
        for k in range(start, end):
            a, b = self.nodes[k], self.nodes[k + 1]
            if a < 0 and b < 0 and (-a - 1) // 2 == (-b - 1) // 2:
                continue  # the arc of one wrap object
            out.append(k)
        return out


class PathEvaluator:
    """Applies the wraps to the current points and Jacobians of one evaluation."""

    def __init__(self, layout: WrapLayout, P: np.ndarray, J: np.ndarray):
        self.layout = layout
        self.P, self.J = P, J
        self._frames = {}

    def frame(self, obj: int):
        """(o, A) of a surface in world: x = o + A c."""
        found = self._frames.get(obj)
        if found is None:
            i = self.layout.surfaces[obj].frame_point
            o = self.P[i]
            A = (self.P[i + 1:i + 4] - o).T
            found = self._frames[obj] = (o, A)
        return found

    def position(self, path: _MusclePath, node: int):
        if node >= 0:
            return self.P[node]
        j = (-node - 1) // 2
        w = path.wraps[j]
        o, A = self.frame(w.obj)
        return o + A @ (w.q if node % 2 else w.t)  # -(2j+1) is odd: Q

    def local(self, obj: int, x):
        o, A = self.frame(obj)
        return A.T @ (x - o)

    def ground(self, path: _MusclePath, node: int):
        """OpenSim's ``getLocationInGround`` of a path node: a wrap point's is cached the
        first time it is asked for in a state and kept while the wrap point moves in later
        passes (``Point``'s cache variable; module doc), a path point's is its location."""
        if node >= 0:
            return self.P[node]
        found = path.ground.get(node)
        if found is None:
            found = path.ground[node] = self.position(path, node)
        return found

    def path_length(self, path: _MusclePath):
        """``calcLengthAfterPathComputation``: straight segments (between the nodes'
        ``ground`` locations) plus the wraps' arcs."""
        total = 0.0
        nodes = path.nodes
        x0 = self.ground(path, nodes[0])
        for k in range(1, len(nodes)):
            a, b = nodes[k - 1], nodes[k]
            x1 = self.ground(path, b)
            if a < 0 and b < 0 and (-a - 1) // 2 == (-b - 1) // 2:
                total = total + path.wraps[(-b - 1) // 2].arc
            else:
                d = x1 - x0
                total = total + np.sqrt(d @ d)
            x0 = x1
        return total

    def apply(self, paths: list[_MusclePath]) -> None:
        """OpenSim's passes over every muscle's wraps, the kernel calls of all muscles at
        the same step batched per wrap object."""
        n_passes = max((MAX_PASSES if len(p.spec.objects) > 1 else 1) for p in paths)
        for kk in range(n_passes):
            running = [p for p in paths
                       if not p.done and kk < (MAX_PASSES if len(p.spec.objects) > 1 else 1)]
            if not running:
                break
            for i in range(max(len(p.spec.objects) for p in running)):
                self._step(running, i)
            for p in running:
                if p.done or len(p.spec.objects) == 1:
                    p.done = True  # one wrap: one pass (OpenSim's maxIterations 1)
                    continue
                length = float(_values(np.asarray(self.path_length(p))))
                if abs(length - p.last_length) < CONVERGENCE:
                    p.done = True
                    continue
                p.last_length = length
                if kk == 0 and len(p.spec.objects) > 1 and p.result[0] == NO_WRAP \
                        and p.result[1] == INSIDE_RADIUS:
                    p.order[0], p.order[1] = 1, 0
                    p.remove(0)

    def _step(self, running: list[_MusclePath], i: int) -> None:
        """Slot ``i`` of each running path's wrap order: test, choose, insert."""
        jobs = []
        for p in running:
            if p.done or i >= len(p.order):
                continue
            j = p.order[i]
            p.result[i] = NO_WRAP
            p.remove(j)
            obj = p.spec.objects[j]
            if not self.layout.surfaces[obj].active:
                continue
            cands = p.candidates(j)
            if cands is None:
                p.done = True  # OpenSim returns: the path stays as it is
                continue
            key = self.layout.batch_key(obj, p.spec.methods[j], len(p.spec.objects) == 1)
            entries = []
            for k in cands:
                a = self.local(obj, self.position(p, p.nodes[k]))
                b = self.local(obj, self.position(p, p.nodes[k + 1]))
                entries.append((a, b, obj))
            jobs.append((p, i, j, obj, key, cands, entries))
        results = {}
        stacked = {}
        for _, _, _, _, key, _, entries in jobs:
            stacked.setdefault(key, []).extend(entries)
        for key, entries in stacked.items():
            if not entries:
                continue
            Ps = np.array([e[0] for e in entries])
            Ss = np.array([e[1] for e in entries])
            results[key] = [self.layout.batch_kernel(key, [e[2] for e in entries])(Ps, Ss), 0]
        for p, i_slot, j, obj, key, cands, _ in jobs:
            if not cands:
                continue
            res, offset = results[key]
            results[key][1] = offset + len(cands)
            codes = res.code[offset:offset + len(cands)]
            best, best_change = None, math.inf
            for n, k in enumerate(cands):
                code = int(codes[n])
                p.result[i_slot] = code
                row = offset + n
                if code == MANDATORY_WRAP:
                    best = (k, row)
                    break
                if code == WRAPPED:
                    # calcPathLengthChange, on the segment ends' ground locations
                    xa = self.ground(p, p.nodes[k])
                    xb = self.ground(p, p.nodes[k + 1])
                    o, A = self.frame(obj)
                    change = (_norm(xa - (o + A @ res.q[row])) + res.arc[row]
                              + _norm(xb - (o + A @ res.t[row])) - _norm(xb - xa))
                    change = float(_values(np.asarray(change)))
                    if change < best_change:
                        best, best_change = (k, row), change
            if best is None:
                continue
            k, row = best
            if not bool(res.wraps[row]):
                continue  # OpenSim inserts only a wrap with its surface points
            p.wraps[j] = _Wrap(obj, res.q[row], res.t[row], res.arc[row])
            p.nodes[k + 1:k + 1] = [-(2 * j + 1), -(2 * j + 2)]

    def jacobian(self, path: _MusclePath, node: int):
        if node >= 0:
            return self.J[node]
        j = (-node - 1) // 2
        w = path.wraps[j]
        c = w.q if node % 2 else w.t
        i = self.layout.surfaces[w.obj].frame_point
        J_o = self.J[i]
        return J_o + sum(c[a] * (self.J[i + 1 + a] - J_o) for a in range(3))

    def body(self, path: _MusclePath, node: int) -> str:
        if node >= 0:
            return self.layout.point_bodies[node]
        return self.layout.surfaces[path.wraps[(-node - 1) // 2].obj].body

    def length_and_gradients(self, path: _MusclePath):
        """(lMT, moment-arm gradient, speed gradient) of a wrapped path, as OpenSim computes
        ``getLength``, ``computeMomentArm`` (``-`` the first gradient) and
        ``getLengtheningSpeed`` (the second gradient times ``v``): with ``x~`` the nodes'
        ``ground`` locations, ``d_k = unit(x~_k+1 - x~_k)`` and ``J`` at the nodes' current
        locations, the moment-arm gradient sums ``d_k^T (J_k+1 - J_k)`` over segments whose
        ends are on different bodies (``GeometryPath::produceForces``), the speed gradient
        over all consecutive nodes (``computeLengtheningSpeed``, ``Point::calcSpeedBetween``)."""
        nodes = path.nodes
        total = 0.0
        arm = 0.0
        speed = 0.0
        x0, J0 = self.ground(path, nodes[0]), self.jacobian(path, nodes[0])
        b0 = self.body(path, nodes[0])
        for k in range(1, len(nodes)):
            a, b = nodes[k - 1], nodes[k]
            x1, J1 = self.ground(path, b), self.jacobian(path, b)
            b1 = self.body(path, b)
            d = x1 - x0
            seg = np.sqrt(d @ d)
            if a < 0 and b < 0 and (-a - 1) // 2 == (-b - 1) // 2:
                total = total + path.wraps[(-b - 1) // 2].arc
            else:
                total = total + seg
            term = (d / seg) @ (J1 - J0)
            speed = speed + term
            if b1 != b0:
                arm = arm + term
            x0, J0, b0 = x1, J1, b1
        return total, arm, speed


def _norm(a):
    return np.sqrt(a @ a)


def wrapped_geometry(layout: WrapLayout, P: np.ndarray, J: np.ndarray, active_mask: np.ndarray):
    """Per wrapped muscle ``(muscle, lMT, moment-arm gradient, speed gradient, wrap objects
    used)`` (``PathEvaluator.length_and_gradients``); muscles whose path ends with no wrap
    inserted are left out (their straight-line values stand, bit for bit)."""
    if not layout.muscles:
        return []
    paths = [_MusclePath(spec, active_mask[spec.points]) for spec in layout.muscles]
    evaluator = PathEvaluator(layout, P, J)
    evaluator.apply(paths)
    out = []
    for p in paths:
        if not p.wraps:
            continue
        length, arm, speed = evaluator.length_and_gradients(p)
        out.append((p.spec.muscle, length, arm, speed,
                    tuple(layout.surfaces[w.obj].name for w in p.wraps.values())))
    return out
