"""Host transfers of many fields at once: one kernel per dtype instead of one per field.

Taichi compiles a `from_numpy` / `to_numpy` kernel for every field it touches, and a new
simulation's fields are new fields: a state load, a table of per-object constants or a rigid
relabel would compile (and launch) one small kernel per field. `fill` and `read` pack the fields
of one dtype into the columns of one numpy table and move it with a single kernel.

Fields are 1D (one element per particle or per object): scalars take one column, vectors n,
matrices n·m (row-major).
"""

import numpy as np
import taichi as ti

from . import loops

_NP = {ti.f32: np.float32, ti.f64: np.float64, ti.i32: np.int32, ti.i64: np.int64}


def _shape(f) -> tuple[int, int]:
    """(rows, cols) of one element: (0, 0) scalar, (n, 0) vector, (n, m) matrix."""
    if not hasattr(f, "n"):
        return 0, 0
    return (f.n, f.m) if getattr(f, "ndim", 1) == 2 else (f.n, 0)


def _width(rows: int, cols: int) -> int:
    return max(rows, 1) * max(cols, 1)


def _groups(fields) -> dict:
    """(dtype, length) -> ([index into fields], fields, ((column, rows, cols), ...), columns)."""
    groups: dict = {}
    for k, f in enumerate(fields):
        if len(f.shape) != 1:
            raise ValueError(f"transfer.fill/read take 1D fields, not shape {f.shape}")
        rows, cols = _shape(f)
        key = (f.dtype, f.shape[0])
        index, got, layout, columns = groups.get(key, ((), (), (), 0))
        groups[key] = (index + (k,), got + (f,), layout + ((columns, rows, cols),), columns + _width(rows, cols))
    return groups


def fill(pairs) -> None:
    """field[i] = array[i] for each (field, array) pair over the whole field; past an array's end
    the field is zero."""
    fields = [f for f, _ in pairs]
    for (dtype, length), (index, got, layout, columns) in _groups(fields).items():
        table = np.zeros((length, columns), dtype=_NP[dtype])
        for k, (column, rows, cols) in zip(index, layout):
            arr = np.asarray(pairs[k][1])
            if len(arr) > length:
                raise ValueError(f"{len(arr)} rows for a field of {length}")
            if len(arr):
                table[: len(arr), column : column + _width(rows, cols)] = arr.reshape(len(arr), -1)
        _fill(table, got, layout, length)


def read(fields, count: int) -> list[np.ndarray]:
    """The first `count` elements of each field, as numpy arrays of the field's dtype and shape."""
    out: list = [None] * len(fields)
    count = int(count)
    for (dtype, _), (index, got, layout, columns) in _groups(fields).items():
        table = np.empty((count, columns), dtype=_NP[dtype])
        _copy(table, got, layout, count)
        for k, (column, rows, cols) in zip(index, layout):
            shape = (count,) + tuple(d for d in (rows, cols) if d)
            out[k] = table[:, column : column + _width(rows, cols)].reshape(shape).copy()
    return out


@ti.kernel
def _fill(table: ti.types.ndarray(), fields: ti.template(), layout: ti.template(), count: ti.i32):
    ti.loop_config(serialize=loops.inline)
    for i in range(count):
        for f in ti.static(range(len(fields))):
            column, rows, cols = ti.static(layout[f])
            if ti.static(rows == 0):
                fields[f][i] = table[i, column]
            elif ti.static(cols == 0):
                for r in ti.static(range(rows)):
                    fields[f][i][r] = table[i, column + r]
            else:
                for r, c in ti.static(ti.ndrange(rows, cols)):
                    fields[f][i][r, c] = table[i, column + r * cols + c]


@ti.kernel
def _copy(table: ti.types.ndarray(), fields: ti.template(), layout: ti.template(), count: ti.i32):
    ti.loop_config(serialize=loops.inline)
    for i in range(count):
        for f in ti.static(range(len(fields))):
            column, rows, cols = ti.static(layout[f])
            if ti.static(rows == 0):
                table[i, column] = fields[f][i]
            elif ti.static(cols == 0):
                for r in ti.static(range(rows)):
                    table[i, column + r] = fields[f][i][r]
            else:
                for r, c in ti.static(ti.ndrange(rows, cols)):
                    table[i, column + r * cols + c] = fields[f][i][r, c]
