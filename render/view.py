"""`tallow view CACHE`: one frame's particles in a pyvista window, or rendered off-screen to a PNG.

The fluid particles are drawn as spheres coloured by one attribute (a scalar of the cache's table, or
a derived one: `speed` = |velocity| in m/s, `temperature_c` in °C), with a scalar bar titled with the
attribute's unit; the boundary particles (phase 2: colliders and walls) in translucent grey, or, given
the shot, the colliders' meshes. Off-screen, VTK picks EGL (OSMesa with TALLOW_GL_BACKEND=osmesa, and
when EGL fails) through VTK_DEFAULT_OPENGL_WINDOW unless that is set already; no X server is needed.
Reads the cache only; writes nothing but the PNG (temp file + rename).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.cache import PHASES, CacheError, CacheReader, Frame
from pipeline.errors import BadInput

BOUNDARY = PHASES["boundary"]
BACKGROUND = "white"
COLLIDER_GREY = (0.6, 0.6, 0.65)
VIEW_DIRECTION = (1.0, 0.7, 1.6)  # from the front right, above: Y up, as the render's three-quarter view


@dataclass(frozen=True)
class Derived:
    unit: str
    needs: str
    description: str

    def values(self, name: str, frame: Frame, sel) -> np.ndarray:
        if name == "speed":
            return np.linalg.norm(frame["velocity"][sel].astype(np.float64), axis=1)
        return frame["temperature"][sel].astype(np.float64) - 273.15  # temperature_c


DERIVED = {
    "speed": Derived("m/s", "velocity", "|velocity|"),
    "temperature_c": Derived("°C", "temperature", "temperature in degrees Celsius"),
}


def color_choices(reader: CacheReader) -> dict[str, str]:
    """What `--color` can name: every scalar attribute of the cache's table and the derived ones, with units."""
    m = reader.manifest
    names = {a.name for a in m.attributes}
    out = {a.name: a.unit for a in m.attributes if a.shape == () and a.name != "id"}
    out.update({k: d.unit for k, d in DERIVED.items() if d.needs in names})
    return out


def choose_frame(reader: CacheReader, frame: int | None) -> int:
    """`frame`, or the last frame on disk; the frame itself is validated when it is opened."""
    if frame is not None:
        return frame
    on_disk = reader.frames()
    if not on_disk:
        m = reader.manifest
        raise CacheError(f"{reader.folder}: no frames on disk (the run covers {m.frame_start}-{m.frame_end})")
    return on_disk[-1]


def _offscreen_window() -> None:
    """Pick VTK's off-screen window before the first one is made (VTK falls back to OSMesa itself)."""
    backend = os.environ.get("TALLOW_GL_BACKEND", "egl").split(",")[0].strip().lower()
    window = "vtkOSOpenGLRenderWindow" if backend == "osmesa" else "vtkEGLRenderWindow"
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", window)


def _check_screenshot(path: Path) -> None:
    if path.suffix.lower() != ".png":
        raise BadInput(f"--screenshot {path}: expected a .png file name")
    if not path.parent.is_dir():
        raise BadInput(f"--screenshot {path}: expected an existing folder, {path.parent} is not one")
    if path.is_dir():
        raise BadInput(f"--screenshot {path}: expected a file name, got a folder")


def view(
    cache: Path,
    frame: int | None = None,
    color: str = "temperature",
    screenshot: Path | None = None,
    size: tuple[int, int] = (1280, 720),
    shot=None,
) -> dict:
    """Show (or, with `screenshot`, render off-screen to that PNG) one frame; returns what was drawn."""
    reader = CacheReader(cache)
    choices = color_choices(reader)
    if color not in choices:
        raise BadInput(f"--color {color!r}: expected one of {', '.join(sorted(choices))} (this cache's attributes)")
    if screenshot is not None:
        _check_screenshot(screenshot)
        _offscreen_window()
    elif not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise BadInput("tallow view: no display ($DISPLAY is not set); pass --screenshot PNG to render off-screen")
    f = choose_frame(reader, frame)
    with reader.frame(f) as fr:  # a missing or damaged frame: its FrameError (exit 2) names the file
        return _draw(reader, fr, color, choices[color], screenshot, size, shot)


def _draw(reader: CacheReader, fr: Frame, color: str, unit: str, screenshot: Path | None, size, shot) -> dict:
    import pyvista as pv

    phase = fr["phase"]
    fluid = np.flatnonzero(phase != BOUNDARY)
    boundary = np.flatnonzero(phase == BOUNDARY)
    position = fr["position"]
    plotter = pv.Plotter(off_screen=screenshot is not None, window_size=list(size))
    plotter.set_background(BACKGROUND)
    title = f"{color} [{unit}]"
    point_size = _point_size(position[fluid] if len(fluid) else position, fr["radius"], size[1])
    if len(fluid):
        cloud = pv.PolyData(np.ascontiguousarray(position[fluid], dtype=np.float32))
        values = DERIVED[color].values(color, fr, fluid) if color in DERIVED else fr[color][fluid]
        cloud.point_data[title] = values
        bar = {"title": title, "color": "black", "vertical": True, "fmt": "%.4g", "position_x": 0.78}
        style = {"cmap": "inferno"}
        if len(values) and float(np.ptp(values)) == 0.0:  # one value (a fresh frame): mid-scale, not the black end
            v = float(values[0])
            style["clim"] = [v - max(abs(v) * 1e-3, 1e-9), v + max(abs(v) * 1e-3, 1e-9)]
        if np.issubdtype(np.asarray(values).dtype, np.integer):  # codes and counts: one colour per value
            lo, hi = (0, 1) if color == "phase" else (int(values.min()), int(values.max()))
            names = {0: "solid", 1: "liquid"} if color == "phase" else {}
            style = {
                "cmap": "viridis",
                "clim": [lo - 0.5, hi + 0.5],
                "n_colors": hi - lo + 1,
                "annotations": {float(v): names.get(v, str(v)) for v in range(lo, hi + 1)},
            }
            bar["n_labels"] = 0
        plotter.add_mesh(
            cloud,
            scalars=title,
            render_points_as_spheres=True,
            point_size=point_size,
            scalar_bar_args=bar,
            **style,
        )
    colliders = 0
    if shot is not None and shot.spec.colliders:
        from .export.usd_colliders import collider_mesh

        for i, collider in enumerate(shot.spec.colliders):
            mesh = collider_mesh(collider.shape, shot.assets.get(f"colliders[{i}].shape.path"))
            faces = np.column_stack([np.full(len(mesh.faces), 3), mesh.faces]).ravel()
            plotter.add_mesh(pv.PolyData(np.asarray(mesh.vertices), faces), color=COLLIDER_GREY, opacity=0.5)
            colliders += 1
    elif len(boundary):
        walls = pv.PolyData(np.ascontiguousarray(position[boundary], dtype=np.float32))
        plotter.add_mesh(walls, color=COLLIDER_GREY, opacity=0.25, point_size=max(1.0, point_size / 2))
    m = reader.manifest
    time_s = fr.meta.get("time", (fr.frame - m.frame_start) / m.fps)
    plotter.add_text(f"{m.shot_name}  frame {fr.frame}  t = {time_s:.3f} s", font_size=10, color="black")
    focus = position[fluid] if len(fluid) else position
    if len(focus):
        lo, hi = focus.min(axis=0), focus.max(axis=0)
        plotter.view_vector(VIEW_DIRECTION, viewup=(0.0, 1.0, 0.0))
        plotter.reset_camera(bounds=[lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]])
    info = {
        "cache": str(reader.folder),
        "frame": fr.frame,
        "color": color,
        "unit": unit,
        "fluid_particles": int(len(fluid)),
        "boundary_particles": int(len(boundary)),
        "colliders": colliders,
    }
    if screenshot is None:
        plotter.show(title=f"tallow view {m.shot_name} {fr.frame}")
        return info
    tmp = screenshot.with_name(f".{screenshot.stem}.{os.getpid()}.tmp.png")
    try:
        plotter.screenshot(str(tmp))
        info["window"] = plotter.ren_win.GetClassName()  # which off-screen window VTK made
        os.replace(tmp, screenshot)
    finally:
        tmp.unlink(missing_ok=True)
        plotter.close()
    info["screenshot"] = str(screenshot)
    return info


def _point_size(position: np.ndarray, radius: np.ndarray, height_px: int) -> float:
    """Sphere diameter in pixels for particles of the median radius when the view frames `position`."""
    if len(position) == 0:
        return 4.0
    extent = float(np.linalg.norm(position.max(axis=0) - position.min(axis=0))) or 1.0
    return float(np.clip(2.0 * float(np.median(radius)) / extent * height_px * 1.1, 2.0, 40.0))
