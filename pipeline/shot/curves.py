"""Flow-control curves (seed section 3.5): an artist's polyline, from the shot or a file, as
world-space points in metres with Y up, and resampled into evenly spaced nodes.

`load_shot` reads every curve once to refuse a bad one at check time (naming the key); the solver
reads them again with the same functions, so that what check accepted is what the run steers by.
Taichi-free; numpy, and `pxr` only for a USD curve file, are imported where they are used, so that
`tallow check` on a shot without USD curves stays light.

Files:
- USD (.usda/.usdc/.usd): the `BasisCurves` prim at `prim` (linear or cubic: its control points,
  at the default time), curve number `curve` by `curveVertexCounts`, moved by the prim's
  local-to-world transform, then scaled by the stage's metersPerUnit and turned from Z up to
  Y up, (x, y, z) -> (x, z, -y), when the stage says upAxis = "Z".
- OBJ: `v` vertices and `l` polyline records. OBJ has no units: its numbers are taken as metres,
  Y up, as they stand. `prim` names an `o` or `g` group (None: every `l` record of the file),
  `curve` picks among that group's records in file order.
"""

from __future__ import annotations

import math
import re
import typing
from collections.abc import Iterator
from pathlib import Path

from .terms.control import CURVE_SUFFIXES, CurveSource

if typing.TYPE_CHECKING:
    import numpy as np

    from .model import Shot

USD_SUFFIXES = (".usda", ".usdc", ".usd")


class CurveReadError(Exception):
    """A curve that cannot become a polyline: what was expected, what was found, and which key of
    the curve's table to name (`file`, `prim`, `curve` or `points`), so that load_shot can say
    `terms.path_control.paths[0].prim` rather than a traceback."""

    def __init__(self, expected: str, got: str | None, key_suffix: str):
        self.expected, self.got, self.key_suffix = expected, got, key_suffix
        super().__init__(f"{key_suffix}: {expected}" + (f" (got {got})" if got is not None else ""))


def control_curves(spec: Shot) -> Iterator[tuple[str, str, CurveSource]]:
    """Every path and contour of the shot as (key prefix, "path" | "contour", source), in file
    order: the one walk that check and the solver share, so their key paths agree."""
    paths = spec.terms.path_control
    for i, p in enumerate(paths.paths if paths is not None else ()):
        yield f"terms.path_control.paths[{i}]", "path", p
    shapes = spec.terms.shape_control
    for i, c in enumerate(shapes.contours if shapes is not None else ()):
        yield f"terms.shape_control.contours[{i}]", "contour", c


def curve_file(source: CurveSource, shot_path: str | Path) -> Path:
    """The curve's file, resolved relative to the shot file (as mesh paths are)."""
    return (Path(shot_path).parent / source.file).resolve()


def read_polyline(source: CurveSource, shot_path: str | Path) -> np.ndarray:
    """The curve's points, (N, 3) float64, metres, world space, Y up; N >= 2, all finite."""
    import numpy as np

    if source.file is None:
        pts = np.asarray(source.points, dtype=np.float64).reshape(-1, 3)
        return _checked(pts, "points", "the inline points")
    file = curve_file(source, shot_path)
    suffix = file.suffix.lower()
    if suffix not in CURVE_SUFFIXES:
        raise CurveReadError(f"a curve file ending in {CURVE_SUFFIXES}", repr(source.file), "file")
    if not file.is_file():
        raise CurveReadError(f"an existing file relative to the shot ({file})", repr(source.file), "file")
    pts = _read_usd(source, file) if suffix in USD_SUFFIXES else _read_obj(source, file)
    return _checked(pts, "file", f"{source.file}, curve {source.curve}")


def _checked(pts: np.ndarray, key_suffix: str, what: str) -> np.ndarray:
    import numpy as np

    if len(pts) < 2:
        raise CurveReadError("a curve of at least two points", f"{what}: {len(pts)} point(s)", key_suffix)
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise CurveReadError("finite point coordinates", f"{what}: point {k} is {pts[k].tolist()}", key_suffix)
    return pts


# ---------------------------------------------------------------- resampling
def resample(points, spacing: float, closed: bool = False) -> np.ndarray:
    """Nodes evenly spaced by arc length, at most `spacing` apart: the solver's forces act per node,
    so a curve drawn with uneven points must not pull harder where the artist clicked more often.

    Open curves keep their first and last point, M = max(2, ceil(L / spacing) + 1) nodes. Closed
    curves count the segment back to the start in L, M = max(3, ceil(L / spacing)) nodes, and do
    not repeat the first node at the end. Repeated points (zero-length segments) are dropped first;
    a curve of zero length raises CurveReadError."""
    import numpy as np

    if not (spacing > 0 and math.isfinite(spacing)):
        raise ValueError(f"spacing must be a positive finite number, got {spacing!r}")
    pts = _deduplicated(np.asarray(points, dtype=np.float64).reshape(-1, 3), closed)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    length = float(seg.sum())
    if len(seg) == 0 or not length > 0:
        raise CurveReadError("a curve of non-zero length", f"{len(pts)} point(s), all at one place", "points")
    s = np.concatenate([[0.0], np.cumsum(seg)])
    s[-1] = length
    # the tolerance keeps L / spacing = 10.000000001 (round-off) from adding an eleventh segment
    n_seg = math.ceil(length / spacing - 1e-9)
    if closed:
        m = max(3, n_seg)
        targets = np.arange(m) * (length / m)
    else:
        m = max(2, n_seg + 1)
        targets = np.linspace(0.0, length, m)
    nodes = np.stack([np.interp(targets, s, pts[:, a]) for a in range(3)], axis=1)
    if not closed:
        nodes[0], nodes[-1] = pts[0], pts[-1]
    return nodes


def polyline_length(points, closed: bool = False) -> float:
    """Arc length of the polyline (with the closing segment when closed), in its units."""
    import numpy as np

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if closed and len(pts) > 1:
        pts = np.vstack([pts, pts[:1]])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _deduplicated(pts: np.ndarray, closed: bool) -> np.ndarray:
    import numpy as np

    if len(pts) == 0:
        return pts
    keep = np.concatenate([[True], np.any(pts[1:] != pts[:-1], axis=1)])
    pts = pts[keep]
    if closed and len(pts) > 1 and np.array_equal(pts[-1], pts[0]):
        pts = pts[:-1]  # drawn closed by repeating the start: the closing segment is implied
    return pts


# ---------------------------------------------------------------- USD
def _read_usd(source: CurveSource, file: Path) -> np.ndarray:
    import numpy as np
    from pxr import Sdf, Usd, UsdGeom

    if source.prim is None:
        raise CurveReadError("the BasisCurves prim's path (`prim`) for a USD curve file", None, "prim")
    valid = Sdf.Path.IsValidPathString(source.prim)  # True, or (False, why)
    if isinstance(valid, tuple):
        valid = valid[0]
    if not valid or not source.prim.startswith("/"):
        raise CurveReadError("an absolute USD prim path such as /World/paths", repr(source.prim), "prim")
    try:
        stage = Usd.Stage.Open(str(file))
    except Exception as exc:  # pxr.Tf.ErrorException: not a layer, unreadable, ...
        raise CurveReadError("a readable USD layer", f"{file.name}: {_tf_message(exc)}", "file") from None
    if stage is None:
        raise CurveReadError("a readable USD layer", file.name, "file")
    prim = stage.GetPrimAtPath(source.prim)
    if not prim.IsValid():
        raise CurveReadError(f"the path of a prim in {file.name}", repr(source.prim), "prim")
    if not prim.IsA(UsdGeom.BasisCurves):
        raise CurveReadError(
            "a BasisCurves prim", f"{source.prim} is a {prim.GetTypeName() or 'typeless prim'}", "prim"
        )
    curves = UsdGeom.BasisCurves(prim)
    points = curves.GetPointsAttr().Get(Usd.TimeCode.Default())
    if points is None or len(points) == 0:
        raise CurveReadError("a BasisCurves prim with authored points", f"{source.prim} has none", "prim")
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)
    counts = curves.GetCurveVertexCountsAttr().Get(Usd.TimeCode.Default())
    counts = [len(pts)] if counts is None else [int(c) for c in counts]
    if any(c < 0 for c in counts) or sum(counts) != len(pts):
        raise CurveReadError(
            "curveVertexCounts that add up to the number of points",
            f"{source.prim}: counts sum {sum(counts)}, {len(pts)} points",
            "prim",
        )
    if source.curve >= len(counts):
        raise CurveReadError(
            f"a curve index below {len(counts)} ({source.prim} holds {len(counts)} curve(s))",
            str(source.curve),
            "curve",
        )
    start = sum(counts[: source.curve])
    pts = pts[start : start + counts[source.curve]]
    xf = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    m = np.array([[xf[i][j] for j in range(4)] for i in range(4)], dtype=np.float64)
    pts = pts @ m[:3, :3] + m[3, :3]  # Gf matrices act on row vectors: p' = p M
    pts = pts * float(UsdGeom.GetStageMetersPerUnit(stage))
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        pts = np.stack([pts[:, 0], pts[:, 2], -pts[:, 1]], axis=1)
    return pts


def _tf_message(exc: Exception) -> str:
    """The first quoted reason of a Tf error, without its C++ file and line."""
    found = re.findall(r" : '(.*?)'\s*$", str(exc), flags=re.MULTILINE)
    text = found[0] if found else (str(exc).strip() or type(exc).__name__)
    return text if len(text) <= 120 else text[:117] + "..."


# ---------------------------------------------------------------- OBJ
def _read_obj(source: CurveSource, file: Path) -> np.ndarray:
    import numpy as np

    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CurveReadError("a readable OBJ text file (UTF-8)", f"{file.name}: {exc}", "file") from None
    vertices: list[tuple[float, float, float]] = []
    records: list[tuple[int, list[int], set[str]]] = []  # (line, raw indices, names in effect)
    obj_name: str | None = None
    groups: set[str] = set()
    for lineno, line in _obj_lines(text):
        words = line.split()
        if not words:
            continue
        tag, args = words[0], words[1:]
        if tag == "v":
            try:
                if len(args) < 3:
                    raise ValueError
                vertices.append((float(args[0]), float(args[1]), float(args[2])))
            except ValueError:
                raise CurveReadError(
                    "OBJ `v x y z` vertex records", f"{file.name} line {lineno}: {line.strip()[:60]!r}", "file"
                ) from None
        elif tag == "l":
            try:
                raw = [int(a.split("/")[0]) for a in args]
            except ValueError:
                raise CurveReadError(
                    "OBJ `l i j ...` records of vertex indices",
                    f"{file.name} line {lineno}: {line.strip()[:60]!r}",
                    "file",
                ) from None
            # a negative index counts back from the vertices read so far
            idx = [r - 1 if r > 0 else len(vertices) + r if r < 0 else -1 for r in raw]  # 0: no vertex
            names = groups | ({obj_name} if obj_name is not None else set())
            records.append((lineno, idx, names))
        elif tag == "o":
            obj_name, groups = (" ".join(args) or None), set()
        elif tag == "g":
            groups = set(args)
    if not records:
        raise CurveReadError("an OBJ with `l` polyline records", f"{file.name} has none", "file")
    if source.prim is not None:
        chosen = [r for r in records if source.prim in r[2]]
        if not chosen:
            known = sorted({n for r in records for n in r[2]})
            raise CurveReadError(
                f"the name of an `o`/`g` group with polylines in {file.name}, one of {known}",
                repr(source.prim),
                "prim",
            )
    else:
        chosen = records
    if source.curve >= len(chosen):
        where = f"group {source.prim!r}" if source.prim is not None else file.name
        raise CurveReadError(
            f"a curve index below {len(chosen)} ({where} holds {len(chosen)} polyline(s))", str(source.curve), "curve"
        )
    lineno, idx, _ = chosen[source.curve]
    for i in idx:
        if not 0 <= i < len(vertices):
            raise CurveReadError(
                f"vertex indices of existing vertices (1..{len(vertices)}, or negative)",
                f"{file.name} line {lineno}",
                "file",
            )
    return np.array([vertices[i] for i in idx], dtype=np.float64).reshape(-1, 3)


def _obj_lines(text: str) -> Iterator[tuple[int, str]]:
    """(line number, line without its comment), with `\\` continuations joined."""
    pending, start = "", 0
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0]
        if not pending:
            start = lineno
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        yield start, pending + line
        pending = ""
    if pending:
        yield start, pending
