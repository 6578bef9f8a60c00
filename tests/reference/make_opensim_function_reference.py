"""Reference values of OpenSim's own Function classes, with the XML a model file holds.

Development script: it needs the ``opensim`` package (``pip install opensim``),
which the package and its default tests do not. For each case it builds an
OpenSim function (``Constant``, ``LinearFunction``, ``PiecewiseLinearFunction``,
``PiecewiseConstantFunction``, ``SimmSpline``, ``NaturalCubicSpline``,
``GCVSpline`` of degree 5 and 3, ``PolynomialFunction`` and ``MultiplierFunction``
around several of them, including one around another), with the Python API or
taken literally from a model file, and records:

* ``xml``: the function's element as OpenSim 4.6 serializes it inside a model;
* ``x``: evaluation points: the knots, points 1e-13 and 1e-6 either side of
  each knot, the interval midpoints and a grid that goes past both ends;
* ``value``, ``first_derivative``, ``second_derivative``: ``calcValue`` and
  ``calcDerivative`` with derivComponents ``[0]`` and ``[0, 0]`` (``null`` where
  OpenSim throws).

The recorded values are those of the function OpenSim reads back from the
recorded ``xml``; the script checks that this copy evaluates bit for bit like
the function it built, that it serializes to the same ``xml``, and (section
``checks``) the conventions written in ``conventions``. It writes
``tests/fixtures/opensim_functions.json`` atomically; a second run gives the
same bytes. It takes about 1 s.

The model files are never copied into the repository; by default they are read
from ``<repo>/../shared/``. Run from the repository root::

    python tests/reference/make_opensim_function_reference.py
    python tests/reference/make_opensim_function_reference.py --shared-dir /path/to/shared
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import re
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SHARED_DIR = REPO.parent / "shared"
OUT = REPO / "tests" / "fixtures" / "opensim_functions.json"
SCRIPT = "tests/reference/make_opensim_function_reference.py"

GAIT10 = "models/gait10dof18musc.osim"
SUBJECT01 = "data/gait2392_subject01/subject01_simbody.osim"

# OpenSim's EQUAL_WITHIN_ERROR tolerance (ROUNDOFF_ERROR in SimmMacros.h).
ROUNDOFF_ERROR = 2e-13
# Offsets of the points placed either side of every knot: one inside OpenSim's
# roundoff tolerance, one well outside it.
KNOT_OFFSETS = (1e-13, 1e-6)

# Knots of the constructed piecewise functions: at most 6 significant digits,
# because OpenSim writes arrays of doubles with 6 (see CONVENTIONS["xml"]).
PIECEWISE_X = [-1.5, -0.6, 0.0, 0.25, 1.1, 2.0]
PIECEWISE_Y = [0.3, -0.45, 0.1, 0.8, 0.75, -0.2]
# Eight unevenly spaced samples of a smooth function, y = sin(x) + 0.2 x
# rounded to 6 significant digits, for the GCVSplines.
GCV_X = [0.0, 0.3, 0.7, 1.2, 1.6, 2.1, 2.5, 3.0]
POLY_COEFFICIENTS = [0.5, -1.25, 0.75, 0.2]  # 0.5 x^3 - 1.25 x^2 + 0.75 x + 0.2

CONVENTIONS = {
    "evaluation": (
        "value = Function.calcValue(Vector(1, x)); first_derivative = "
        "calcDerivative(StdVectorInt([0]), x); second_derivative = calcDerivative([0, 0], x); "
        "null where OpenSim throws (no class here throws for orders 1 and 2; SimmSpline, and "
        "so MultiplierFunction around it, throws for order 3 'derivative order must be 1 or 2', "
        "see max_derivative_order)"
    ),
    "xml": (
        "the element printed by OpenSim (Object.printToXML, OpenSimDocument wrapper and one "
        "level of tab indentation removed). A function in an unnamed slot (MovingPathPoint "
        "x_location, MultiplierFunction <function>) has no name attribute; the function of a "
        "TransformAxis is written name=\"function\". Arrays of doubles (x, y, weights, "
        "coefficients of SimmSpline, PiecewiseLinearFunction, PiecewiseConstantFunction, "
        "GCVSpline and LinearFunction) are written as ' v1 v2 ...' with 6 significant digits "
        "(%g); single doubles (Constant value, MultiplierFunction scale) and the "
        "PolynomialFunction coefficients (a SimTK::Vector, no leading space) with 17 (%.17g). "
        "Every case is evaluated on the function OpenSim reads back from this xml"
    ),
    "Constant": "<Constant><value>v</value></Constant>; derivatives 0",
    "LinearFunction": (
        "<LinearFunction><coefficients> slope intercept</coefficients></LinearFunction>: "
        "f = slope * x + intercept; second derivative 0"
    ),
    "PolynomialFunction": (
        "<PolynomialFunction><coefficients>c_n ... c_1 c_0</coefficients>: highest order "
        "first (OpenSim writes a comment saying so), f = c_n x^n + ... + c_1 x + c_0; "
        "PolynomialFunction(Vector([c3, c2, c1, c0])) for degree 3"
    ),
    "PiecewiseLinearFunction": (
        "straight lines between knots; outside the knots the first / last segment continues "
        "(slope b[0] / b[n-2]). With |x - x[0]| <= 2e-13 or |x - x[n-1]| <= 2e-13 (inside "
        "[x0, xn]) the end value is returned; else OpenSim binary-searches k (i = 0, j = n; "
        "loop: k = (i + j) // 2; if x < x[k]: j = k elif x > x[k+1]: i = k else stop) and "
        "returns y[k] + (x - x[k]) * b[k], b[k] = (y[k+1] - y[k]) / max(1e-7, x[k+1] - x[k]). "
        "The first derivative is b[k] from the same search, so at an interior knot it is the "
        "slope of whichever neighbouring segment the search stops in; second derivative 0"
    ),
    "PiecewiseConstantFunction": (
        "f = y[0] for x < x[0] or |x - x[0]| <= 2e-13; f = y[n-1] for x > x[n-1] or "
        "|x - x[n-1]| <= 2e-13 (so just below the last knot it is already y[n-1]); otherwise "
        "y[k] with k from the binary search described for PiecewiseLinearFunction, i.e. the "
        "value of the knot on the left (x[k] <= x < x[k+1]); exactly at an interior knot x[m] "
        "the search may stop with k = m - 1 or k = m depending on its path (see checks."
        "piecewise_constant_model for which knots of the case give which). "
        "Derivatives are 0 everywhere, at the jumps too"
    ),
    "SimmSpline": (
        "cubic spline through the knots; NOT natural: the second derivative at the end knots "
        "is not 0. Outside the knots it continues linearly with the end slope (second "
        "derivative 0 there, so it jumps at the end knots); derivative orders 1 and 2 only"
    ),
    "NaturalCubicSpline": (
        "not a class of its own in OpenSim 4.6: the XML element NaturalCubicSpline (like "
        "natCubicSpline) is read as a SimmSpline, evaluates exactly as one, and is written "
        "back as <SimmSpline>"
    ),
    "GCVSpline": (
        "<GCVSpline><half_order>m</half_order><error_variance>e</error_variance><x/><y/> "
        "[<weights/><coefficients/>]: degree 2m - 1. OpenSim ignores the stored weights and "
        "coefficients when evaluating: it refits SimTK::SplineFitter.fitFromErrorVariance("
        "2m - 1, x, y, e) (fitFromGCV if e < 0). With e = 0 the spline interpolates the "
        "points (natural spline of degree 2m - 1); outside [x0, xn] it continues as the "
        "polynomial of degree m - 1 that matches it at the end knot: quadratic for degree 5 "
        "(constant second derivative), linear for degree 3. Weights and coefficients are "
        "written back only if they were read from the XML. Built through OpenSim's XML reader "
        "because GCVSpline.addPoint leaves uninitialized weights (garbage in the XML)"
    ),
    "MultiplierFunction": (
        "<MultiplierFunction><function><Inner>...</Inner></function><scale>s</scale>"
        "</MultiplierFunction>: value = inner value * s and each derivative = inner "
        "derivative * s (exactly, one multiplication); may be nested"
    ),
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class XmlIO:
    """Serialize OpenSim functions to XML fragments and read them back with OpenSim."""

    def __init__(self, work: Path):
        self.work = work
        self.version = None
        self._keep = []  # objects OpenSim made from files; keep them alive

    def to_xml(self, fn) -> str:
        path = self.work / "out.xml"
        fn.printToXML(str(path))
        lines = path.read_text().splitlines()
        head = re.fullmatch(r'<OpenSimDocument Version="(\d+)">', lines[1])
        assert lines[0].startswith("<?xml") and head and lines[-1] == "</OpenSimDocument>"
        self.version = head.group(1)
        body = lines[2:-1]
        assert all(line.startswith("\t") for line in body), body
        return "\n".join(line[1:] for line in body)

    def from_xml(self, fragment: str):
        assert self.version is not None
        path = self.work / "in.xml"
        path.write_text('<?xml version="1.0" encoding="UTF-8" ?>\n'
                        f'<OpenSimDocument Version="{self.version}">\n'
                        f"{fragment}\n</OpenSimDocument>\n")
        obj = osim.OpenSimObject.makeObjectFromFile(str(path))
        self._keep.append(obj)
        fn = osim.Function.safeDownCast(obj)
        assert fn is not None, fragment
        return fn


def evaluate(fn, xs):
    arg = osim.Vector(1, 0.0)
    out = {"value": [], "first_derivative": [], "second_derivative": []}
    for x in xs:
        arg.set(0, x)
        out["value"].append(fn.calcValue(arg))
        for key, comps in (("first_derivative", [0]), ("second_derivative", [0, 0])):
            try:
                out[key].append(fn.calcDerivative(osim.StdVectorInt(comps), arg))
            except Exception:  # OpenSim refuses this derivative
                out[key].append(None)
    return out


def supports_third_derivative(fn, xs) -> bool:
    try:
        fn.calcDerivative(osim.StdVectorInt([0, 0, 0]), osim.Vector(1, xs[len(xs) // 2]))
    except Exception:  # OpenSim refuses this derivative
        return False
    return True


def knot_grid(knots) -> list[float]:
    """Knots, points either side of each, interval midpoints and a grid past both ends."""
    pts = set(knots)
    for k in knots:
        for d in KNOT_OFFSETS:
            pts.update((k - d, k + d))
    pts.update((a + b) / 2 for a, b in zip(knots[:-1], knots[1:]))
    span = knots[-1] - knots[0]
    pts.update(np.linspace(knots[0] - 0.3 * span, knots[-1] + 0.3 * span, 41).tolist())
    return sorted(float(p) for p in pts)


def free_grid() -> list[float]:
    """Points for functions without knots: -3..3 and points around 0 and 1."""
    pts = set(np.linspace(-3.0, 3.0, 61).tolist())
    for c in (0.0, 1.0):
        for d in KNOT_OFFSETS:
            pts.update((c - d, c + d))
    return sorted(float(p) for p in pts)


def xy_function(cls, xs, ys):
    fn = cls()
    for x, y in zip(xs, ys):
        fn.addPoint(x, y)
    return fn


def multiplier(inner, scale: float):
    """MultiplierFunction around a copy of ``inner`` (the MultiplierFunction adopts the copy)."""
    copy = inner.clone()
    copy.thisown = False
    return osim.MultiplierFunction(copy, scale)


def knots_of(fragment: str) -> list[float]:
    x = re.search(r"<x>([^<]*)</x>", fragment)
    return [float(v) for v in x.group(1).split()]


def g6(v: float) -> float:
    return float(f"{v:.6g}")


def search_k(knots, x: float) -> int:
    """OpenSim's binary search of Piecewise{Linear,Constant}Function (x inside the knots)."""
    i, j = 0, len(knots)
    while True:
        k = (i + j) // 2
        if x < knots[k]:
            j = k
        elif x > knots[k + 1]:
            i = k
        else:
            return k


def piecewise_constant_model(xs, ys, x: float) -> float:
    n = len(xs)
    if x < xs[0] or abs(x - xs[0]) <= ROUNDOFF_ERROR:
        return ys[0]
    if x > xs[-1] or abs(x - xs[-1]) <= ROUNDOFF_ERROR:
        return ys[n - 1]
    return ys[search_k(xs, x)]


def piecewise_linear_model(xs, ys, x: float) -> tuple[float, float]:
    n = len(xs)
    b = [(ys[i + 1] - ys[i]) / max(1e-7, xs[i + 1] - xs[i]) for i in range(n - 1)]
    b.append(b[-1])
    if x < xs[0]:
        return ys[0] + (x - xs[0]) * b[0], b[0]
    if x > xs[-1]:
        return ys[-1] + (x - xs[-1]) * b[-1], b[-1]
    if abs(x - xs[0]) <= ROUNDOFF_ERROR:
        return ys[0], b[0]
    if abs(x - xs[-1]) <= ROUNDOFF_ERROR:
        return ys[-1], b[-1]
    k = search_k(xs, x)
    return ys[k] + (x - xs[k]) * b[k], b[k]


def literal_source(shared: Path, rel: str, element: str, fragment: str) -> dict:
    """Provenance of a function taken from a model file; checks the file holds ``fragment``."""
    text = (shared / rel).read_text()
    assert " ".join(fragment.split()) in " ".join(text.split()), (rel, fragment)
    return {"file": Path(rel).name, "shared_path": f"shared/{rel}", "element": element,
            "literal": True}


def constructed(how: str) -> dict:
    return {"file": None, "constructed": how, "literal": False}


def build_cases(shared: Path, io: XmlIO):
    """Yield (name, function built, source, note, grid) for every case."""
    gait10 = osim.Model(str(shared / GAIT10))
    subject = osim.Model(str(shared / SUBJECT01))
    io._keep += [gait10, subject]

    def transform_function(model, joint, axis):
        cj = osim.CustomJoint.safeDownCast(model.getJointSet().get(joint))
        return cj.getSpatialTransform().getTransformAxis(axis).get_function().clone()

    def moving_point_function(model, muscle, point, which):
        path = model.getMuscles().get(muscle).getGeometryPath()
        mpp = osim.MovingPathPoint.safeDownCast(path.getPathPointSet().get(point))
        return getattr(mpp, f"get_{which}_location")().clone()

    free = free_grid()
    api = "OpenSim Python API"

    fn = osim.Constant(-0.0123456789)
    yield "constant", fn, constructed(f"{api}: Constant(-0.0123456789)"), "", free

    fn = osim.LinearFunction(1.25, -0.35)
    yield ("linear", fn, constructed(f"{api}: LinearFunction(1.25, -0.35)"),
           "LinearFunction(slope, intercept); coefficients written slope first", free)

    for name, cls in (("piecewise_linear", osim.PiecewiseLinearFunction),
                      ("piecewise_constant", osim.PiecewiseConstantFunction)):
        fn = xy_function(cls, PIECEWISE_X, PIECEWISE_Y)
        yield (name, fn, constructed(f"{api}: {cls.__name__}() and addPoint"), "",
               knot_grid(PIECEWISE_X))

    fn = transform_function(gait10, "knee_r", 3)
    knee_xml = io.to_xml(fn)
    src = literal_source(shared, GAIT10, "CustomJoint knee_r / TransformAxis translation1 "
                         "/ SimmSpline name=\"function\"", knee_xml)
    yield "simm_spline_knee_r_tx", fn, src, "", knot_grid(knots_of(knee_xml))

    natural_xml = knee_xml.replace("SimmSpline", "NaturalCubicSpline")
    fn = io.from_xml(natural_xml)
    src = constructed("the knee_r translation1 SimmSpline of gait10dof18musc.osim with its "
                      "element renamed NaturalCubicSpline, read by OpenSim's XML reader")
    src["file"] = Path(GAIT10).name
    yield ("natural_cubic_spline_knee_r_tx", fn, src,
           "OpenSim reads <NaturalCubicSpline> as a SimmSpline and writes it back as "
           "<SimmSpline>; xml is the input, xml_written_by_opensim OpenSim's output",
           knot_grid(knots_of(knee_xml)), natural_xml)

    gcv_y = [g6(math.sin(x) + 0.2 * x) for x in GCV_X]
    xs = " " + " ".join(f"{v:g}" for v in GCV_X)
    ys = " " + " ".join(f"{v:g}" for v in gcv_y)
    for degree in (5, 3):
        base = (f"<GCVSpline>\n\t<half_order>{(degree + 1) // 2}</half_order>\n"
                f"\t<error_variance>0</error_variance>\n\t<x>{xs}</x>\n\t<y>{ys}</y>\n")
        fn = io.from_xml(base + "</GCVSpline>")
        evaluate(fn, [GCV_X[0]])  # makes OpenSim fit the spline and fill its coefficients
        how = (f"OpenSim XML reader: GCVSpline degree {degree}, error_variance 0, 8 points "
               "of sin(x) + 0.2 x rounded to 6 significant digits")
        note = ""
        if degree == 3:
            # The full form, as OpenSim writes a GCVSpline built from data: weights
            # (all 1) and coefficients (OpenSim's own fit, 6 digits). They do not
            # change the values (checked in main()).
            coefs = osim.GCVSpline.safeDownCast(fn).getCoefficients()
            coefs = [coefs.get(i) for i in range(coefs.getSize())]
            full = (base + "\t<weights>" + " 1" * len(GCV_X) + "</weights>\n"
                    "\t<coefficients> " + " ".join(f"{c:g}" for c in coefs)
                    + "</coefficients>\n</GCVSpline>")
            fn = io.from_xml(full)
            how += "; with weights (all 1) and coefficients (OpenSim's fit) in the XML"
            note = "weights and coefficients are in the XML but OpenSim does not use them"
        yield f"gcv_spline_degree{degree}", fn, constructed(how), note, knot_grid(GCV_X)

    poly = osim.PolynomialFunction(osim.Vector(POLY_COEFFICIENTS))
    yield ("polynomial_degree3", poly,
           constructed(f"{api}: PolynomialFunction(Vector({POLY_COEFFICIENTS}))"),
           "coefficients highest order first: 0.5 x^3 - 1.25 x^2 + 0.75 x + 0.2", free)

    fn = transform_function(subject, "knee_r", 3)
    mknee_xml = io.to_xml(fn)
    src = literal_source(shared, SUBJECT01, "CustomJoint knee_r / TransformAxis translation1 "
                         "/ MultiplierFunction name=\"function\" (ScaleTool output)", mknee_xml)
    yield ("multiplier_simm_spline_knee_r_tx", fn, src, "", knot_grid(knots_of(mknee_xml)))
    knee_multiplier = fn

    fn = moving_point_function(subject, "rect_fem_r", "rect_fem_r-P3", "x")
    rf_xml = io.to_xml(fn)
    src = literal_source(shared, SUBJECT01, "Thelen2003Muscle rect_fem_r / MovingPathPoint "
                         "rect_fem_r-P3 / x_location (ScaleTool output)", rf_xml)
    yield ("multiplier_simm_spline_rect_fem_r_p3_x", fn, src, "", knot_grid(knots_of(rf_xml)))

    fn = multiplier(osim.LinearFunction(1.25, -0.35), 0.97)
    yield ("multiplier_linear", fn,
           constructed(f"{api}: MultiplierFunction(LinearFunction(1.25, -0.35), 0.97)"), "", free)

    fn = multiplier(osim.Constant(0.0123), 1.02457704)
    yield ("multiplier_constant", fn,
           constructed(f"{api}: MultiplierFunction(Constant(0.0123), 1.02457704) (the scale "
                       "of the Constant MultiplierFunctions of hip_r in subject01_simbody.osim)"),
           "", free)

    fn = multiplier(poly, 1.1)
    yield ("multiplier_polynomial", fn,
           constructed(f"{api}: MultiplierFunction(PolynomialFunction(...), 1.1)"), "", free)

    fn = multiplier(knee_multiplier, 0.9)
    src = constructed(f"{api}: MultiplierFunction(<case multiplier_simm_spline_knee_r_tx>, 0.9)")
    src["file"] = Path(SUBJECT01).name
    yield ("multiplier_of_multiplier", fn, src, "OpenSim accepts a MultiplierFunction inside a "
           "MultiplierFunction", knot_grid(knots_of(mknee_xml)))


def check_conventions(cases_by_name: dict) -> dict:
    """Check the statements of CONVENTIONS against the recorded values."""
    checks = {}

    c = cases_by_name["piecewise_constant"]
    assert all(v == piecewise_constant_model(PIECEWISE_X, PIECEWISE_Y, x)
               for x, v in zip(c["x"], c["value"]))
    assert set(c["first_derivative"]) == {0.0} and set(c["second_derivative"]) == {0.0}
    at_knots = [c["value"][c["x"].index(k)] for k in PIECEWISE_X]
    own = [m for m in range(1, len(PIECEWISE_X) - 1) if at_knots[m] == PIECEWISE_Y[m]]
    left = [m for m in range(1, len(PIECEWISE_X) - 1) if at_knots[m] == PIECEWISE_Y[m - 1]]
    assert sorted(own + left) == list(range(1, len(PIECEWISE_X) - 1))
    checks["piecewise_constant_model"] = (
        "the binary-search description reproduces every value exactly; values at the knots "
        f"{PIECEWISE_X}: {at_knots} (y = {PIECEWISE_Y}): interior knots {own} give their own "
        f"y[m], interior knots {left} the left value y[m-1]"
    )

    c = cases_by_name["piecewise_linear"]
    model = [piecewise_linear_model(PIECEWISE_X, PIECEWISE_Y, x) for x in c["x"]]
    assert [m[0] for m in model] == c["value"] and [m[1] for m in model] == c["first_derivative"]
    assert set(c["second_derivative"]) == {0.0}
    checks["piecewise_linear_model"] = "the description reproduces every value and slope exactly"

    c = cases_by_name["polynomial_degree3"]
    err = max(abs(v - float(np.polyval(POLY_COEFFICIENTS, x))) for x, v in zip(c["x"], c["value"]))
    assert err < 1e-12, err
    checks["polynomial_order"] = f"values match numpy.polyval(highest first) within {err:.1e}"

    c = cases_by_name["linear"]
    assert all(v == 1.25 * x - 0.35 for x, v in zip(c["x"], c["value"]))
    checks["linear"] = "value == 1.25 * x - 0.35 exactly"

    for name, inner, scale in (
            ("multiplier_linear", "linear", 0.97),
            ("multiplier_polynomial", "polynomial_degree3", 1.1),
            ("multiplier_of_multiplier", "multiplier_simm_spline_knee_r_tx", 0.9)):
        m, i = cases_by_name[name], cases_by_name[inner]
        assert m["x"] == i["x"]
        for key in ("value", "first_derivative", "second_derivative"):
            assert m[key] == [v * scale for v in i[key]], (name, key)
    checks["multiplier"] = ("value and both derivatives == inner * scale exactly (multiplier_"
                            "linear, multiplier_polynomial, multiplier_of_multiplier)")

    a, b = cases_by_name["simm_spline_knee_r_tx"], cases_by_name["natural_cubic_spline_knee_r_tx"]
    assert all(a[k] == b[k] for k in ("x", "value", "first_derivative", "second_derivative"))
    checks["natural_cubic_spline"] = "NaturalCubicSpline case equals the SimmSpline case exactly"

    for name in ("simm_spline_knee_r_tx", "multiplier_simm_spline_rect_fem_r_p3_x"):
        c = cases_by_name[name]
        k = knots_of(c["xml"])
        outside = [d for x, d in zip(c["x"], c["second_derivative"]) if x < k[0] or x > k[-1]]
        assert set(outside) <= {0.0}, name
        assert c["second_derivative"][c["x"].index(k[0])] != 0.0
    no_third = sorted(n for n, c in cases_by_name.items() if not c["third_derivative_supported"])
    assert no_third == sorted(n for n, c in cases_by_name.items() if "SimmSpline" in c["xml"]
                              or c["type"] == "NaturalCubicSpline"), no_third
    checks["third_derivative"] = f"calcDerivative([0, 0, 0]) throws only for {no_third}"
    checks["simm_spline_extrapolation"] = "second derivative 0 outside the knots, not 0 at x[0]"

    for degree, order in ((5, 2), (3, 1)):
        c = cases_by_name[f"gcv_spline_degree{degree}"]
        key = ("first_derivative", "second_derivative")[order - 1]
        for end, side in ((GCV_X[0], -1), (GCV_X[-1], 1)):
            ref = c[key][c["x"].index(end)]
            vals = [d for x, d in zip(c["x"], c[key]) if side * (x - end) > 0]
            err = max(abs(v - ref) for v in vals)
            assert err <= 1e-9 * max(1.0, abs(ref)), (degree, end, err)
        ys = [g6(math.sin(x) + 0.2 * x) for x in GCV_X]
        knot_err = max(abs(c["value"][c["x"].index(x)] - y) for x, y in zip(GCV_X, ys))
        assert knot_err < 1e-9, knot_err
    checks["gcv_extrapolation"] = ("degree 5: second derivative constant beyond both ends; "
                                   "degree 3: first derivative constant; both interpolate the "
                                   "points (error_variance 0) within 1e-9")
    return checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared-dir", type=Path, default=DEFAULT_SHARED_DIR,
                        help="directory holding models/ and data/ (default: <repo>/../shared)")
    args = parser.parse_args()
    shared = args.shared_dir.resolve()
    osim.Logger.setLevelString("error")

    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        io = XmlIO(Path(tmp))
        for item in build_cases(shared, io):
            name, built, source, note, grid = item[:5]
            direct = evaluate(built, grid)
            written = io.to_xml(built)
            xml = item[5] if len(item) > 5 else written
            # The values recorded are those of the function read back from the xml.
            fn = io.from_xml(xml)
            values = evaluate(fn, grid)
            assert values == direct, name
            assert io.to_xml(fn) == written, name
            case = {"name": name, "type": fn.getConcreteClassName(), "xml": xml}
            if xml != written:
                case["type"] = xml.split(">")[0].split()[0].lstrip("<")
                case["xml_written_by_opensim"] = written
            case["opensim_concrete_class"] = fn.getConcreteClassName()
            case["source"] = source
            if note:
                case["note"] = note
            case["max_derivative_order"] = fn.getMaxDerivativeOrder()
            case["third_derivative_supported"] = supports_third_derivative(fn, grid)
            case["x"] = grid
            case.update(values)
            cases.append(case)
        version = io.version

    by_name = {c["name"]: c for c in cases}
    checks = check_conventions(by_name)
    # GCVSpline: the stored weights and coefficients do not change the values.
    g3 = by_name["gcv_spline_degree3"]
    assert "<coefficients>" in g3["xml"]
    with tempfile.TemporaryDirectory() as tmp:
        io = XmlIO(Path(tmp))
        io.version = version
        bare = re.sub(r"\t<(weights|coefficients)>[^<]*</\1>\n", "", g3["xml"])
        assert evaluate(io.from_xml(bare), g3["x"]) == {
            k: g3[k] for k in ("value", "first_derivative", "second_derivative")}
        scrambled = re.sub(r"<coefficients>[^<]*<", "<coefficients>" + " 9" * 8 + "<",
                           g3["xml"]).replace("<weights> 1 1", "<weights> 3 0.1")
        assert evaluate(io.from_xml(scrambled), g3["x"])["value"] == g3["value"]
    checks["gcv_ignores_weights_and_coefficients"] = (
        "gcv_spline_degree3 gives the same values with weights and coefficients removed, and "
        "with other weights and coefficients")

    data = {
        "source": "OpenSim Function.calcValue / calcDerivative of OpenSim's function classes",
        "opensim_version": osim.__version__,
        "opensim_version_and_date": osim.GetVersionAndDate(),
        "opensim_document_version": version,
        "python": platform.python_version(),
        "script": SCRIPT,
        "source_files": {
            Path(rel).name: {"shared_path": f"shared/{rel}", "sha256": sha256(shared / rel)}
            for rel in (GAIT10, SUBJECT01)
        },
        "conventions": CONVENTIONS,
        "checks": checks,
        "cases": cases,
    }
    tmp_out = OUT.with_suffix(".json.tmp")
    tmp_out.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp_out, OUT)
    print(f"wrote {OUT} ({len(cases)} cases, {OUT.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
