"""Out-of-process VDB writer: run by an interpreter that has pyopenvdb (Debian python3-openvdb).

Debian's pyopenvdb is built against numpy 1.x and crashes under numpy 2, the main environment's.
So this script imports nothing of tallow; it reads plain .npy files (never pickles) and writes .vdb
files with OpenVDB's own writer.

    python3 vdb_writer.py --probe   prints {"openvdb": [..], "numpy": ".."} or exits 3 naming the fix
    python3 vdb_writer.py           reads one JSON job per stdin line, answers one JSON line each:
        {"out": "/abs/f.vdb", "voxel_size": 0.004, "metadata": {...},
         "grids": [{"name": "density", "file": "/abs/x.npy", "origin": [i, j, k],
                    "class": "fog volume", "vector_type": null, "metadata": {"unit": "kg/m^3"}}]}
        -> {"ok": true, "out": ..., "active_voxels": {...}}  or  {"ok": false, "error": "..."}
A grid's voxel (i, j, k) is centred at (i, j, k) * voxel_size (a linear transform, no offset).
Each .vdb is written to a temporary name and renamed, so a file exists whole or not at all.
"""

import json
import os
import sys

MISSING = 3
FIX = (
    "the VDB writer needs pyopenvdb in this interpreter: apt-get install python3-openvdb "
    "(Debian/Ubuntu), or set [export.vdb].python to an interpreter that has it"
)


def _import_openvdb():
    try:
        import numpy  # noqa: F401  (pyopenvdb needs it; fail with the same message)
        import pyopenvdb
    except ImportError as exc:
        sys.stderr.write(f"{sys.executable}: {exc}; {FIX}\n")
        sys.exit(MISSING)
    return pyopenvdb


def _grid(vdb, np, spec, voxel_size):
    values = np.load(spec["file"], allow_pickle=False)
    vector = values.ndim == 4
    grid = vdb.Vec3SGrid() if vector else vdb.FloatGrid()
    if values.size:  # voxels equal to the background (zero) stay inactive
        grid.copyFromArray(values, ijk=tuple(spec["origin"]), tolerance=(0.0, 0.0, 0.0) if vector else 0.0)
    grid.name = spec["name"]
    grid.gridClass = spec["class"]
    if spec.get("vector_type"):
        grid.vectorType = spec["vector_type"]
    grid.transform = vdb.createLinearTransform(voxelSize=voxel_size)
    for key, value in (spec.get("metadata") or {}).items():
        grid[key] = value
    return grid


def write_job(vdb, np, job) -> dict:
    grids = [_grid(vdb, np, spec, job["voxel_size"]) for spec in job["grids"]]
    out = job["out"]
    tmp = f"{os.path.dirname(out)}/.{os.path.basename(out)}.{os.getpid()}.tmp"
    try:
        vdb.write(tmp, grids=grids, metadata=job.get("metadata") or {})
        os.replace(tmp, out)
    except BaseException:  # a full or read-only disk: no half-written file left behind
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    for spec in job["grids"]:
        os.unlink(spec["file"])
    return {"ok": True, "out": out, "active_voxels": {g.name: g.activeVoxelCount() for g in grids}}


def main(argv) -> int:
    vdb = _import_openvdb()
    import numpy as np

    if "--probe" in argv:
        print(
            json.dumps(
                {"openvdb": list(vdb.LIBRARY_VERSION), "numpy": np.__version__, "python": sys.version.split()[0]}
            )
        )
        return 0
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            reply = write_job(vdb, np, json.loads(line))
        except Exception as exc:  # report and go on: the parent decides whether to stop
            reply = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
