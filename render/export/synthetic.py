"""Synthetic caches for the export tests and `tallow bench export` (no solver involved).

A "blob" of liquid particles on a jittered lattice falls and warms; "drip" is a second, smaller
fluid object; "plate" is a collider sampled as boundary particles (phase 2). The fluid count
changes between frames: particles split (new ids) and evaporate (ids removed), as in a real run.
`controls=` writes flow-control curves into the manifest (CONTROLS: a path and a closed contour).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.cache import CORE_ATTRIBUTES, PHASES, CacheWriter, Manifest

OBJECTS = [
    {"name": "blob", "kind": "object", "material": "paraffin"},
    {"name": "plate", "kind": "collider", "material": ""},
    {"name": "drip", "kind": "object", "material": "paraffin"},
]
DENSITY = 900.0  # kg/m^3, paraffin

# manifest `controls` entries (pipeline/cache/schema.py): a path down the blob's side onto the
# plate, and a closed contour (a square ring) on the plate around the drip
CONTROLS = [
    {
        "name": "runnel",
        "kind": "path",
        "closed": False,
        "points": [[-0.05, 0.14, 0.0], [-0.062, 0.1, 0.003], [-0.07, 0.05, 0.004], [-0.09, 0.013, 0.0]],
        "ranges": {"influence": 0.016},
    },
    {
        "name": "rim-1",
        "kind": "contour",
        "closed": True,
        "points": [[0.045, 0.013, -0.015], [0.085, 0.013, -0.015], [0.085, 0.013, 0.025], [0.045, 0.013, 0.025]],
        "ranges": {"inner": 0.008, "outer": 0.024},
    },
]


def _lattice(n: int, spacing: float, corner, rng) -> np.ndarray:
    side = int(np.ceil(n ** (1 / 3)))
    g = np.arange(side) * spacing
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)[:n]
    return pts + np.asarray(corner) + rng.uniform(-0.1, 0.1, pts.shape) * spacing


def frame_arrays(i: int, n: int, spacing: float, boundary: int, rng) -> dict[str, np.ndarray]:
    """Frame number i (0-based): n fluid particles give or take splits and evaporation."""
    split = (i * n) // 20  # splitting adds particles with new ids ...
    gone = (i * n) // 40  # ... and evaporation removes the oldest ids
    blob = _lattice(n, spacing, (-0.05, 0.1, -0.05), np.random.default_rng(1))[gone:]
    ids = np.arange(gone, n, dtype=np.int64)
    child = blob[:split] + spacing * 0.25
    new_ids = n + np.arange(split, dtype=np.int64) + i * n  # never reused
    drip_n = max(1, n // 10)
    drip = _lattice(drip_n, spacing, (0.06, 0.12, 0.0), np.random.default_rng(2))
    plate = _lattice(boundary, spacing, (-0.1, 0.0, -0.1), np.random.default_rng(3)) if boundary else np.zeros((0, 3))
    position = np.concatenate([blob, child, drip, plate]) + np.array([0.0, -0.002 * i, 0.0])
    count = len(position)
    fluid = count - len(plate)
    parent = np.zeros(len(blob))
    parent[:split] = 1  # a split parent keeps its id, gives half its volume to the child
    level = np.concatenate([parent, np.ones(split), np.zeros(drip_n), np.zeros(len(plate))])
    radius = spacing / 2 / (2 ** (level / 3))  # so splitting conserves mass; evaporation removes it
    mass = DENSITY * (2 * radius) ** 3
    velocity = rng.normal(0.0, 0.05, (count, 3)) + np.array([0.0, -0.05 * i, 0.0])
    temperature = 293.15 + 60.0 * rng.random(count) + i
    phase = np.full(count, PHASES["liquid"])
    phase[fluid:] = PHASES["boundary"]
    obj = np.concatenate([np.zeros(len(blob) + split), np.full(drip_n, 2), np.ones(len(plate))])
    return {
        "id": np.concatenate([ids, new_ids, 10**9 + np.arange(drip_n), 2 * 10**9 + np.arange(len(plate))]).astype(
            np.int64
        ),
        "position": position.astype(np.float32),
        "velocity": velocity.astype(np.float32),
        "mass": mass.astype(np.float32),
        "radius": radius.astype(np.float32),
        "h": (4.0 * radius).astype(np.float32),
        "density": np.full(count, DENSITY, np.float32),
        "temperature": temperature.astype(np.float32),
        "phase": phase.astype(np.uint8),
        "split_level": level.astype(np.uint8),
        "object": obj.astype(np.int16),
    }


def write_synthetic_cache(
    folder: Path,
    particles: int = 2000,
    frames: tuple[int, int] = (1001, 1004),
    fps: float = 24.0,
    spacing: float = 0.004,
    boundary: int = 300,
    shot_name: str = "synthetic",
    seed: int = 0,
    controls: list[dict] | None = None,
) -> dict[int, dict[str, np.ndarray]]:
    """Write the cache and return what each frame holds (the reference the tests compare with).
    `controls`: the manifest's flow-control curves (e.g. CONTROLS); None writes none."""
    manifest = Manifest(
        shot_name=shot_name,
        shot_hash="0" * 64,
        code_version="synthetic",
        fps=fps,
        frame_start=frames[0],
        frame_end=frames[1],
        attributes=CORE_ATTRIBUTES,
        solver={"scheme": "synthetic"},
        objects=OBJECTS,
        controls=controls,
    )
    writer = CacheWriter(folder, manifest, overwrite=True)
    rng = np.random.default_rng(seed)
    out = {}
    for i, f in enumerate(range(frames[0], frames[1] + 1)):
        out[f] = frame_arrays(i, particles, spacing, boundary, rng)
        writer.write_frame(f, out[f], meta={"time": (f - frames[0]) / fps})
    writer.finalize("complete")
    return out
