"""solver.transfer: many fields filled and read with one kernel per dtype and length; the round
trip gives back every scalar, vector, matrix and 64-bit id bit for bit, zeros past an array."""

import numpy as np
import pytest


def test_fill_then_read_gives_back_every_field():
    from solver import runtime

    runtime.init("cpu")
    import taichi as ti

    from solver import transfer

    n = 7
    rng = np.random.default_rng(3)
    scalar, vector, matrix = ti.field(ti.f32, n), ti.Vector.field(3, ti.f32, n), ti.Matrix.field(3, 3, ti.f32, n)
    flags, ids, short = ti.field(ti.i32, n), ti.field(ti.i64, n), ti.Vector.field(2, ti.f32, n + 2)
    data = {
        "scalar": rng.normal(size=n).astype(np.float32),
        "vector": rng.normal(size=(n, 3)).astype(np.float32),
        "matrix": rng.normal(size=(n, 3, 3)).astype(np.float32),
        "flags": rng.integers(-5, 5, n).astype(np.int32),
        "ids": (np.arange(n, dtype=np.int64) << 40) + 3,  # beyond float and 32-bit range
        "short": rng.normal(size=(3, 2)).astype(np.float32),  # fewer rows than the field
    }
    fields = {"scalar": scalar, "vector": vector, "matrix": matrix, "flags": flags, "ids": ids, "short": short}
    transfer.fill([(fields[k], data[k]) for k in fields])
    got = dict(zip(fields, transfer.read(list(fields.values()), n)))
    for k in ("scalar", "vector", "matrix", "flags", "ids"):
        assert got[k].dtype == data[k].dtype and got[k].shape == data[k].shape
        np.testing.assert_array_equal(got[k], data[k])
        np.testing.assert_array_equal(fields[k].to_numpy(), data[k])  # Taichi's own reader agrees
    whole = short.to_numpy()
    np.testing.assert_array_equal(whole[:3], data["short"])
    assert not whole[3:].any()
    transfer.fill([(scalar, np.zeros(0, np.float32)), (vector, data["vector"])])  # an empty array: zeros
    assert not scalar.to_numpy().any()
    np.testing.assert_array_equal(vector.to_numpy(), data["vector"])
    with pytest.raises(ValueError, match="rows for a field"):
        transfer.fill([(scalar, np.zeros(n + 1, np.float32))])
