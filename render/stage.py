"""The render stage: an existing cache -> PNG frames (+ EXR AOVs, + a contact sheet).

    render_stage(shot, dirs, options) -> {"frames", "seconds_per_frame", ...}

Reads `dirs.cache` with the cache reader only (never the solver), renders frames
options.frames[0]..[1] to `dirs.render/<shot>.<frame:04d>.png`. A frame of that range that is
missing or damaged stops the stage before it writes anything (a `FrameError`, exit status 2)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from pipeline.cache import CacheError, CacheReader

from .camera import view_camera
from .collider_meshes import shot_collider_meshes
from .context import create_context
from .controls import control_curves
from .lights import scene_lights
from .output import contact_sheet, frame_path, write_exr, write_png
from .renderer import Renderer
from .scene import CACHE_ATTRIBUTES, build_scene

log = logging.getLogger("tallow")


def object_tables(manifest, shot) -> tuple[dict[int, float], set[int]]:
    """From the cache's object list: melting point (°C) per object index, and the collider indices."""
    melt, colliders = {}, set()
    for i, obj in enumerate(manifest.objects):
        if obj.get("kind") == "collider":
            colliders.add(i)
        elif obj.get("name") in shot.materials:
            melt[i] = shot.materials[obj["name"]].melting_point_c
    return melt, colliders


def render_stage(shot, dirs, options) -> dict:
    spec = shot.spec.render
    reader = CacheReader(dirs.cache)
    if reader.manifest.shot_name != shot.name:
        raise CacheError(f"{dirs.cache}: a cache of shot {reader.manifest.shot_name!r}, not {shot.name!r}")
    # every frame validated before anything is written; a missing or damaged one is bad input, as in export
    frames = reader.require(list(range(options.frames[0], options.frames[1] + 1)))
    # the manifest's curves too, checked before anything is written (a malformed entry: CacheError)
    controls = control_curves(reader.manifest.controls) if spec.controls.show else []
    dirs.render.mkdir(parents=True, exist_ok=True)

    gl = create_context()
    gl_renderer = gl.describe()
    log.info("render: GL renderer %s, version %s (%s backend)", gl.renderer, gl.version, gl.backend)
    melt, collider_objects = object_tables(reader.manifest, shot)
    meshes = shot_collider_meshes(shot) if spec.colliders.mode == "mesh" else []
    lights = scene_lights(spec, getattr(shot.spec, "heat_sources", ()))
    domain = (np.array(shot.spec.domain.min), np.array(shot.spec.domain.max))
    camera = view_camera(spec.camera, spec.resolution, domain)
    renderer = Renderer(gl, spec)
    written: list[tuple[int, Path]] = []
    pass_totals: dict[str, float] = {}
    t_start = time.perf_counter()
    try:
        for done, frame in enumerate(frames, 1):
            t0 = time.perf_counter()
            arrays = reader.read(frame, CACHE_ATTRIBUTES)
            t_read = time.perf_counter()
            scene = build_scene(
                arrays, spec, melt_by_object=melt, collider_objects=collider_objects, meshes=meshes, controls=controls
            )
            t_scene = time.perf_counter()
            result = renderer.render(scene, camera, lights)
            t_gpu = time.perf_counter()
            png = frame_path(dirs.render, shot.name, frame, "png")
            if spec.output.exr:
                write_exr(frame_path(dirs.render, shot.name, frame, "exr"), result.aovs())
            if spec.output.png:
                write_png(png, result.beauty_srgb8())
                written.append((frame, png))
            times = {
                "read": t_read - t0,
                "pre_render": t_scene - t_read,
                **result.timings,
                "write": time.perf_counter() - t_gpu,
            }
            for k, v in times.items():
                pass_totals[k] = pass_totals.get(k, 0.0) + v
            log.info(
                "render frame %d: %d particles, %.2f s (%s)",
                frame,
                scene.fluid.count,
                time.perf_counter() - t0,
                ", ".join(f"{k} {v:.3f}" for k, v in times.items()),
            )
            if options.progress is not None:
                options.progress("render", done, len(frames), f"frame {frame}")
    finally:
        renderer.release()
        gl.release()
    elapsed = time.perf_counter() - t_start
    figures = {
        "frames": len(frames),
        "seconds_per_frame": round(elapsed / len(frames), 3),
        "resolution": list(spec.resolution),
        "gl_renderer": gl_renderer,
        "pass_seconds_per_frame": {k: round(v / len(frames), 4) for k, v in pass_totals.items()},
    }
    # a batch renders in frame chunks and makes the sheet once, over every chunk (pipeline/batch/tasks.py)
    if spec.output.preview == "contact_sheet" and written and options.extra.get("contact_sheet", True):
        sheet = contact_sheet(
            written,
            dirs.render / f"{shot.name}.contact_sheet.png",
            spec.output.contact_sheet_columns,
            spec.output.contact_sheet_max_frames,
        )
        figures["contact_sheet"] = str(sheet)
    return figures


def render_arrays(
    gl,
    arrays: dict,
    spec,
    *,
    melt_by_object=None,
    collider_objects=None,
    meshes=(),
    controls=(),
    bounds=None,
    renderer: Renderer | None = None,
):
    """One frame of cache arrays -> FrameResult, outside the stage (tests, benchmarks).
    `controls`: the manifest's `controls` entries; `bounds` frames camera presets and near/far;
    default: the scene's own box."""
    scene = build_scene(
        arrays,
        spec,
        melt_by_object=melt_by_object,
        collider_objects=collider_objects,
        meshes=list(meshes),
        controls=control_curves(list(controls)),
    )
    camera = view_camera(spec.camera, spec.resolution, bounds or scene.bounds())
    renderer = renderer or Renderer(gl, spec)
    return renderer.render(scene, camera, scene_lights(spec))
