"""Flow-control curves (seed §3.5) as UsdGeom.BasisCurves, from the cache manifest's `controls`.

One static prim per curve under /World/controls: `type` linear, `wrap` periodic for a closed curve
(a contour; the last node joins the first) and nonperiodic for an open one (a path), `points` the
nodes the run used (m), `curveVertexCounts` [len(points)], one constant display width, a
`displayColor` per kind, and the custom attributes `tallow:kind` (token "path" | "contour") and
the ranges in metres: `tallow:influence` (R) for a path, `tallow:inner` (h1) / `tallow:outer` (h2)
for a contour. A shot can read such a prim back as a curve: `file` = the .usdc, `prim` = its path.
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..controls import ControlCurve
from .usd_scene import prim_name

# m: the drawn thickness of a curve in viewers. The curves are guides, not geometry; 1 mm reads
# as a thin line at shot scale (a wax block is a few cm) without hiding the particles under it.
DISPLAY_WIDTH = 0.001
DISPLAY_COLORS = {"path": (0.10, 0.80, 1.00), "contour": (1.00, 0.30, 0.80)}  # linear RGB, per kind
RANGE_DOCS = {
    "influence": "path influence range R in m: control particles within R of a node are steered (seed eq. 30-32)",
    "inner": "contour inner range h1 in m: particles within h1 of a node are pushed along its repulsion (eq. 37)",
    "outer": "contour outer range h2 in m: particles between h1 and h2 are pulled towards the node (eq. 36)",
}


def _unique_prim_name(curve: ControlCurve, taken: set[str]) -> str:
    """prim_name(name); a path and a contour may share a name, so a clash gets the kind appended."""
    name = prim_name(curve.name)
    if name in taken:
        name = prim_name(f"{curve.name}_{curve.kind}")
    base, k = name, 2
    while name in taken:
        name, k = f"{base}_{k}", k + 1
    taken.add(name)
    return name


def author_control(stage: Usd.Stage, path: str, curve: ControlCurve) -> UsdGeom.BasisCurves:
    points = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(curve.points, dtype=np.float32))
    widths = Vt.FloatArray([DISPLAY_WIDTH])
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateWrapAttr(UsdGeom.Tokens.periodic if curve.closed else UsdGeom.Tokens.nonperiodic)
    curves.CreatePointsAttr(points).SetDocumentation("the curve's nodes as the run used them, in m")
    curves.CreateCurveVertexCountsAttr(Vt.IntArray([len(curve.points)]))
    curves.CreateWidthsAttr(widths).SetDocumentation("display width in m (a guide, not the range)")
    curves.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    curves.CreateExtentAttr(UsdGeom.Curves.ComputeExtent(points, widths))
    color = curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant)
    color.Set(Vt.Vec3fArray([Gf.Vec3f(*DISPLAY_COLORS[curve.kind])]))
    prim = curves.GetPrim()
    closed = "closed" if curve.closed else "open"
    prim.SetDocumentation(f"tallow flow-control {curve.kind} {curve.name!r} ({closed}, {len(curve.points)} nodes)")
    kind = prim.CreateAttribute("tallow:kind", Sdf.ValueTypeNames.Token, custom=True)
    kind.Set(curve.kind)
    kind.SetDocumentation("path: a flow path (seed §3.5.1); contour: a shape contour (seed §3.5.2)")
    for key, value in curve.ranges.items():
        attr = prim.CreateAttribute(f"tallow:{key}", Sdf.ValueTypeNames.Float, custom=True)
        attr.Set(value)
        attr.SetDocumentation(RANGE_DOCS[key])
        attr.SetCustomDataByKey("tallow:unit", "m")
    return curves


def author_controls(stage: Usd.Stage, parent: str, curves: list[ControlCurve]) -> list[str]:
    """A Scope at `parent` with one BasisCurves per curve; nothing at all when there are none."""
    if not curves:
        return []
    scope = UsdGeom.Scope.Define(stage, parent)
    scope.GetPrim().SetDocumentation("tallow flow-control curves (seed §3.5), static, from the cache manifest")
    taken: set[str] = set()
    paths = []
    for curve in curves:
        path = f"{parent}/{_unique_prim_name(curve, taken)}"
        author_control(stage, path, curve)
        paths.append(path)
    return paths
