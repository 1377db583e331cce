"""Run by /usr/bin/python3 (pyopenvdb, numpy 1.x): print a JSON summary of each .vdb given."""

import json
import sys

import numpy as np
import pyopenvdb as vdb


def summary(path):
    grids, file_meta = vdb.readAll(path)
    out = {"path": path, "metadata": {k: v for k, v in file_meta.items()}, "grids": {}}
    for g in grids:
        info = {
            "class": g.gridClass,
            "type": g.valueTypeName,
            "vector_type": g.vectorType,
            "voxel_size": list(g.transform.voxelSize()),
            "active": g.activeVoxelCount(),
            "unit": dict(g.metadata).get("unit"),
        }
        if g.activeVoxelCount():
            lo, hi = g.evalActiveVoxelBoundingBox()
            shape = tuple(h - l + 1 for l, h in zip(lo, hi))
            values = np.zeros(shape + ((3,) if g.valueTypeName == "vec3s" else ()), np.float32)
            g.copyToArray(values, ijk=lo)
            info.update(
                bbox=[list(lo), list(hi)],
                sum=float(values.sum(dtype=np.float64)),
                min=float(values.min()),
                max=float(values.max()),
            )
            if g.valueTypeName == "float":
                active = values[values != 0]
                info.update(
                    active_min=float(active.min()),
                    active_max=float(active.max()),
                    nonzero=int(active.size),
                    bbox_voxels=int(values.size),
                )
            else:
                info.update(component_sums=[float(values[..., c].sum(dtype=np.float64)) for c in range(3)])
        out["grids"][g.name] = info
    return out


print(json.dumps([summary(p) for p in sys.argv[1:]]))
