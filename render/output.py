"""Frame files: PNG (sRGB 8-bit), EXR with AOVs (OpenEXR's own Python binding), contact sheets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from pipeline.cache import WriteFailed, atomic_write_bytes


def frame_path(folder: Path, shot: str, frame: int, ext: str) -> Path:
    return Path(folder) / f"{shot}.{frame:04d}.{ext}"


def linear_to_srgb(rgb: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 transfer function on [0, 1] (values clamped)."""
    c = np.clip(rgb, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def to_8bit(rgb_linear: np.ndarray) -> np.ndarray:
    return np.round(linear_to_srgb(rgb_linear) * 255).astype(np.uint8)


def write_png(path: Path, rgb: np.ndarray) -> Path:
    """`rgb`: linear float RGB, or 8-bit sRGB already encoded (uint8, e.g. FrameResult.beauty_srgb8)."""
    import io

    buf = io.BytesIO()
    pixels = rgb if rgb.dtype == np.uint8 else to_8bit(rgb)
    Image.fromarray(pixels, "RGB").save(buf, format="PNG")
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def write_exr(path: Path, aovs: dict[str, np.ndarray]) -> Path:
    """Channels: R G B (beauty, linear), A (1 where wax or a collider covers the pixel, 0 on the
    background: the colour there is the shot's background, not premultiplied), Z (eye depth m,
    0 = no fluid), N.X N.Y N.Z (view-space normal), thickness (m). ZIP compressed, float32, scanline."""
    import OpenEXR

    rgba = np.concatenate([aovs["beauty"], aovs["alpha"][..., None]], axis=-1)
    channels = {
        "RGBA": np.ascontiguousarray(rgba, dtype=np.float32),
        "Z": np.ascontiguousarray(aovs["depth"], dtype=np.float32),
        "thickness": np.ascontiguousarray(aovs["thickness"], dtype=np.float32),
    }
    for i, axis in enumerate("XYZ"):
        channels[f"N.{axis}"] = np.ascontiguousarray(aovs["normal"][..., i], dtype=np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))
        tmp.replace(path)
    except Exception as exc:  # a full or read-only disk: no half-written file, the old one kept
        tmp.unlink(missing_ok=True)
        raise WriteFailed(path, exc) from None
    return path


def contact_sheet(
    frames: list[tuple[int, Path]], out: Path, columns: int, max_frames: int, thumb_width: int = 320
) -> Path | None:
    """A grid of evenly picked frames, each labelled with its frame number."""
    if not frames:
        return None
    step = max(1, math.ceil(len(frames) / max_frames))
    picked = frames[::step][:max_frames]
    thumbs = []
    for number, path in picked:
        with Image.open(path) as im:
            w, h = im.size
            th = max(1, round(h * thumb_width / w))
            thumbs.append((number, im.convert("RGB").resize((thumb_width, th), Image.LANCZOS)))
    th = thumbs[0][1].height
    cols = min(columns, len(thumbs))
    rows = math.ceil(len(thumbs) / cols)
    sheet = Image.new("RGB", (cols * thumb_width, rows * th), (0, 0, 0))
    draw = ImageDraw.Draw(sheet)
    for i, (number, im) in enumerate(thumbs):
        x, y = (i % cols) * thumb_width, (i // cols) * th
        sheet.paste(im, (x, y))
        draw.text((x + 4, y + 2), str(number), fill=(255, 255, 255))
    import io

    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    atomic_write_bytes(Path(out), buf.getvalue())
    return Path(out)
