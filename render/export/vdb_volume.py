"""Cache -> one .vdb per frame: `density` (kg/m^3), `temperature` (K) and `vel` (m/s) grids.

The splat runs here (splat.py, numpy 2); OpenVDB's own writer runs out of process under the
interpreter [export.vdb].python (default /usr/bin/python3, Debian's python3-openvdb), fed .npy
files and one JSON line per frame (vdb_writer.py). Splatting frame n+1 overlaps writing frame n.

    density       FloatGrid, class fog volume, kg/m^3 (physical: wax ~ 900, scale it in the shader)
    temperature   FloatGrid, class fog volume, K (mass-weighted mean; 0 = no fluid)
    vel           Vec3SGrid, class unknown, vector type contravariant relative, m/s

Boundary (collider/wall) particles are not fluid and are left out. Files: vdb/<shot>.<frame:04d>.vdb.
"""

from __future__ import annotations

import json
import logging
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from pipeline.cache import CacheReader, free_space
from pipeline.errors import RunFailure, StageUnavailable
from pipeline.shot import LoadedShot, ShotError, ShotProblem
from pipeline.shot.export import VdbSpec

from .fluid import fluid_selection, frames_to_export, open_cache_of
from .scratch import belongs_to_a_live_export, make_scratch, pid_alive, scratch_pattern
from .splat import SplatTooLarge, VoxelBlock, splat

log = logging.getLogger("tallow")

STAGE = "vdb"
WRITER = Path(__file__).with_name("vdb_writer.py")
WRITER_MISSING = 3  # vdb_writer.py's exit status when its interpreter lacks pyopenvdb
FIX = "apt-get install python3-openvdb (Debian/Ubuntu), or set [export.vdb].python to an interpreter that has pyopenvdb"

GRIDS = {  # name -> (grid class, vector type, unit, description)
    "density": ("fog volume", None, "kg/m^3", "kernel-weighted splat of particle mass"),
    "temperature": ("fog volume", None, "K", "mass-weighted mean particle temperature"),
    "vel": ("unknown", "contravariant relative", "m/s", "mass-weighted mean particle velocity"),
}


class VdbWriterUnavailable(StageUnavailable):
    """No interpreter with pyopenvdb: the message names the fix."""


def probe_writer(python: str) -> dict:
    """Check that `python` runs and has pyopenvdb; returns the versions it reports."""
    try:
        proc = subprocess.run([python, str(WRITER), "--probe"], capture_output=True, text=True, timeout=60)
    except (FileNotFoundError, PermissionError, NotADirectoryError) as exc:
        raise VdbWriterUnavailable(
            f"stage 'vdb': [export.vdb].python = {python!r} cannot be run ({exc.strerror or exc}); "
            f"the VDB writer needs an interpreter with pyopenvdb: {FIX}"
        ) from None
    if proc.returncode == WRITER_MISSING:
        raise VdbWriterUnavailable(f"stage 'vdb': {python} has no pyopenvdb; install it: {FIX}")
    if proc.returncode != 0:
        raise VdbWriterUnavailable(
            f"stage 'vdb': {python} failed to start the VDB writer "
            f"(exit {proc.returncode}): {proc.stderr.strip()[-500:]}; {FIX}"
        )
    return json.loads(proc.stdout)


class WriterProcess:
    """The out-of-process writer: one JSON job per line in, one JSON reply per line out."""

    def __init__(self, python: str, scratch: Path):
        self.scratch = scratch
        self._stderr = (scratch / "writer.stderr").open("w+")
        self.proc = subprocess.Popen(
            [python, str(WRITER)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, text=True
        )

    def submit(self, job: dict) -> None:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()

    def reply(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait()
            self._stderr.seek(0)
            raise RunFailure(f"VDB writer exited (status {self.proc.returncode}): {self._stderr.read()[-800:]}")
        return json.loads(line)

    def close(self) -> None:
        if self.proc.stdin and not self.proc.stdin.closed:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self._stderr.close()


# An export's scratch folder vdb/.tallow-vdb-<host>-<pid>-<random>/ (the .npy grids on their way to
# the writer), removed when the export ends; one that a killed export left behind goes when the next
# export into that folder starts, as do the writer's half-written `.<file>.vdb.<pid>.tmp` files.
SCRATCH_PREFIX = ".tallow-vdb-"
SCRATCH_NAME = scratch_pattern(SCRATCH_PREFIX)
WRITER_TMP = re.compile(r"^\..+\.vdb\.(?P<pid>\d+)\.tmp$")


def remove_stale_scratch(out_dir: Path) -> list[Path]:
    """Remove what killed exports left in `out_dir`: scratch folders whose process on this host is
    gone (or of the older, unnamed kind) and the writer's temp files of dead writers."""
    if not out_dir.is_dir():
        return []
    removed = []
    for p in sorted(out_dir.iterdir()):
        if p.name.startswith(SCRATCH_PREFIX) and p.is_dir():
            m = SCRATCH_NAME.match(p.name)
            if m and belongs_to_a_live_export(m):
                continue  # a running export's (here or on another host)
            shutil.rmtree(p, ignore_errors=True)
        elif (m := WRITER_TMP.match(p.name)) and p.is_file() and not pid_alive(int(m["pid"])):
            p.unlink(missing_ok=True)
        else:
            continue
        log.info("vdb: removed %s, left by an export that was killed", p)
        removed.append(p)
    return removed


def frame_path(out_dir: Path, shot_name: str, frame: int) -> Path:
    return out_dir / f"{shot_name}.{frame:04d}.vdb"


def _job(block: VoxelBlock, grids: tuple[str, ...], out: Path, scratch: Path, metadata: dict) -> dict:
    arrays = {"density": block.density, "temperature": block.temperature, "vel": block.velocity}
    specs = []
    for name in grids:
        grid_class, vector_type, unit, description = GRIDS[name]
        file = scratch / f"{out.stem}.{name}.npy"
        np.save(file, np.ascontiguousarray(arrays[name], dtype=np.float32), allow_pickle=False)
        specs.append(
            {
                "name": name,
                "file": str(file),
                "origin": list(block.origin),
                "class": grid_class,
                "vector_type": vector_type,
                "metadata": {"unit": unit, "description": description},
            }
        )
    return {"out": str(out), "voxel_size": block.voxel_size, "metadata": metadata, "grids": specs}


def _splat_frame(reader: CacheReader, frame: int, voxel_size: float, grids: tuple[str, ...]) -> tuple[VoxelBlock, int]:
    with reader.frame(frame) as fr:
        sel = fluid_selection(fr)
        mass = fr["mass"][sel]
        block = splat(
            fr["position"][sel],
            mass,
            fr["h"][sel],
            voxel_size,
            temperature=fr["temperature"][sel] if "temperature" in grids else None,
            velocity=fr["velocity"][sel] if "vel" in grids else None,
        )
        return block, len(mass)


def export_vdb(
    reader: CacheReader,
    out_dir: Path,
    spec: VdbSpec,
    voxel_size: float,
    frame_range: tuple[int, int] | None = None,
    progress=None,
) -> dict:
    """Splat every frame and write it with OpenVDB out of process; returns the figures."""
    t0 = time.perf_counter()
    remove_stale_scratch(out_dir)
    versions = probe_writer(spec.python)  # before any work: a missing writer is a set-up problem
    m = reader.manifest
    frames = frames_to_export(reader, frame_range)
    out_dir.mkdir(parents=True, exist_ok=True)
    # same disk: renames stay atomic; host and pid in the name tell a killed export's from a running one's
    scratch = make_scratch(out_dir, SCRATCH_PREFIX)
    particles, mass, splat_s = 0, 0.0, 0.0
    writer = WriterProcess(spec.python, scratch)
    try:
        pending = None
        for done, f in enumerate(frames, 1):
            ts = time.perf_counter()
            block, count = _splat_frame(reader, f, voxel_size, spec.grids)
            splat_s += time.perf_counter() - ts
            particles += count
            mass += block.mass
            metadata = {
                "tallow_shot": m.shot_name,
                "frame": f,
                "fps": float(m.fps),
                "voxel_size_m": float(voxel_size),
                "units": "m, kg, s, K; Y up",
            }
            job = _job(block, spec.grids, frame_path(out_dir, m.shot_name, f), scratch, metadata)
            if pending is not None:  # the writer wrote frame f-1 while we splatted frame f
                _collect(writer, pending)
            writer.submit(job)
            pending = f
            if progress is not None:
                progress(STAGE, done - 1, len(frames), f"frame {f}")
        if pending is not None:
            _collect(writer, pending)
        if progress is not None:
            progress(STAGE, len(frames), len(frames), f"frame {frames[-1]}")
    finally:
        writer.close()
        shutil.rmtree(scratch, ignore_errors=True)
    wall = time.perf_counter() - t0
    return {
        "frames": len(frames),
        "voxel_size": voxel_size,
        "grids": list(spec.grids),
        "particles": particles,
        "mass_kg": mass,
        "particles_per_s": round(particles / wall) if wall else None,
        "splat_s": round(splat_s, 3),
        "first": str(frame_path(out_dir, m.shot_name, frames[0])),
        "openvdb": ".".join(map(str, versions["openvdb"])),
    }


def _collect(writer: WriterProcess, frame: int) -> None:
    reply = writer.reply()
    if not reply.get("ok"):
        where = free_space(writer.scratch.parent)  # the vdb folder: a full disk shows here
        raise RunFailure(f"frame {frame}: the VDB writer failed: {reply.get('error')}; {where}")


def default_voxel_size(shot: LoadedShot) -> float:
    """[export.vdb].voxel_size, else the finest object spacing."""
    return shot.spec.export.vdb.voxel_size or min(o.spacing for o in shot.spec.objects)


def vdb_stage(shot: LoadedShot, dirs, options) -> dict:
    """The `vdb` stage: the run's cache -> dirs.vdb, frames options.frames."""
    reader = open_cache_of(shot.name, dirs.cache)
    try:
        return export_vdb(
            reader, dirs.vdb, shot.spec.export.vdb, default_voxel_size(shot), options.frames, options.progress
        )
    except SplatTooLarge as exc:
        raise ShotError([ShotProblem(shot.path, "export.vdb.voxel_size", str(exc))]) from None
