"""Synthetic caches for the render tests (no solver): a resting pool, a thread with split levels,
a droplet on a slab, a hot/cold pair. Each is written with the real CacheWriter and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.cache import CORE_ATTRIBUTES, CacheReader, CacheWriter, Manifest
from pipeline.constants import ZERO_CELSIUS as KELVIN
from pipeline.shot.render import RenderSpec

SPACING = 0.004  # m
RHO = 900.0  # kg/m^3, paraffin

SIZE = (160, 120)
OBJECTS = [
    {"name": "wax", "kind": "object", "material": "paraffin"},
    {"name": "slab", "kind": "collider", "material": None},
]
MELT_C = {0: 55.0}


def particles(x, *, phase, temperature_c, split_level=None, velocity=None, obj=0) -> dict[str, np.ndarray]:
    x = np.asarray(x, "f4")
    n = len(x)
    level = np.zeros(n, "u1") if split_level is None else np.asarray(split_level, "u1")
    spacing = SPACING / np.cbrt(2.0**level)  # a split halves the mass (seed eq. 26-27)
    return {
        "id": np.arange(n, dtype="i8"),
        "position": x,
        "velocity": np.zeros((n, 3), "f4") if velocity is None else np.asarray(velocity, "f4"),
        "mass": (RHO * spacing**3).astype("f4"),
        "radius": (spacing / 2).astype("f4"),
        "h": (2 * spacing).astype("f4"),
        "density": np.full(n, RHO, "f4"),
        "temperature": np.full(n, temperature_c + KELVIN, "f4"),
        "phase": np.full(n, phase, "u1"),
        "split_level": level,
        "object": np.full(n, obj, "i2"),
    }


def merge(*parts: dict) -> dict[str, np.ndarray]:
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    out["id"] = np.arange(len(out["id"]), dtype="i8")
    return out


def grid(lo, hi, spacing=SPACING) -> np.ndarray:
    axes = [np.arange(a + spacing / 2, b, spacing) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def ball(centre, radius, spacing=SPACING) -> np.ndarray:
    c = np.asarray(centre)
    g = grid(c - radius, c + radius, spacing)
    return g[np.linalg.norm(g - c, axis=1) <= radius]


def jitter(x, amount=0.06, seed=0):
    return x + np.random.default_rng(seed).normal(0, amount * SPACING, np.shape(x))


def slab(half=0.05, thickness=0.008):
    return particles(grid((-half, -thickness, -half), (half, 0.0, half)), phase=2, temperature_c=20.0, obj=1)


def resting_pool():
    wax = particles(jitter(grid((-0.024, 0.0, -0.024), (0.024, 0.012, 0.024))), phase=1, temperature_c=70.0)
    return merge(wax, slab())


def thread_with_split_levels():
    """A blob hanging a thread that thins by splitting as it falls (levels 0 at top .. 3 at tip)."""
    blob = particles(jitter(ball((0.0, 0.05, 0.0), 0.012)), phase=1, temperature_c=65.0)
    pts, levels, vel = [], [], []
    y = 0.037
    for level in range(4):
        step = SPACING / np.cbrt(2.0**level)
        for _ in range(4):
            pts.append((0.0, y, 0.0))
            levels.append(level)
            vel.append((0.0, -0.08 * (1 + level), 0.0))
            y -= step * 0.9
    thread = particles(np.array(pts), phase=1, temperature_c=65.0, split_level=levels, velocity=vel)
    return merge(blob, thread, slab())


def droplet_on_slab():
    c = np.array([0.0, 0.0, 0.0])
    drop = ball(c, 0.016)
    drop = drop[drop[:, 1] > 0.0]
    return merge(particles(jitter(drop, seed=1), phase=1, temperature_c=60.0), slab())


def hot_cold_pair():
    cold = particles(jitter(ball((-0.018, 0.014, 0.0), 0.013), seed=2), phase=0, temperature_c=20.0)
    hot = particles(jitter(ball((0.018, 0.014, 0.0), 0.013), seed=3), phase=1, temperature_c=95.0)
    return merge(cold, hot, slab())


CASES = {
    "resting_pool": resting_pool,
    "thread_split_levels": thread_with_split_levels,
    "droplet_on_slab": droplet_on_slab,
    "hot_cold_pair": hot_cold_pair,
}

CAMERAS = {  # position, look_at
    "resting_pool": ((0.0, 0.07, 0.11), (0.0, 0.0, 0.0)),
    "thread_split_levels": ((0.0, 0.035, 0.12), (0.0, 0.03, 0.0)),
    "droplet_on_slab": ((0.0, 0.045, 0.08), (0.0, 0.004, 0.0)),
    "hot_cold_pair": ((0.0, 0.05, 0.11), (0.0, 0.01, 0.0)),
}


def case_spec(name: str, **overrides) -> RenderSpec:
    pos, at = CAMERAS[name]
    raw = {
        "resolution": SIZE,
        "camera": {"position": pos, "look_at": at, "fov_deg": 40.0},
        "colliders": {"mode": "particles"},
        "lights": ({"name": "flame", "position": (0.03, 0.06, -0.04)},),
        "key_light": {"shadow_resolution": 512},
        "splats": {"shape": "ellipsoid" if name == "thread_split_levels" else "sphere"},
    }
    raw.update(overrides)
    return RenderSpec.model_validate(raw)


def write_case_cache(name: str, folder: Path, controls: list[dict] | None = None) -> CacheReader:
    """`controls`: manifest flow-control entries (pipeline/cache/schema.py); None writes none."""
    arrays = CASES[name]()
    manifest = Manifest(
        shot_name=name,
        shot_hash="synthetic",
        code_version="tests",
        fps=24.0,
        frame_start=1,
        frame_end=1,
        attributes=CORE_ATTRIBUTES,
        solver={},
        objects=OBJECTS,
        controls=controls,
    )
    writer = CacheWriter(folder, manifest, overwrite=True)
    writer.write_frame(1, arrays)
    writer.finalize("complete")
    return CacheReader(folder)
