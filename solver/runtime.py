"""Taichi runtime: initialised once, from the shot/CLI arch, never at import.

The offline cache (compiled kernels) lives in one place: $TALLOW_CACHE_DIR/taichi, default
~/.cache/tallow/taichi.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

log = logging.getLogger("tallow")
_state: dict = {}


def cache_dir() -> Path:
    root = Path(os.environ.get("TALLOW_CACHE_DIR", Path.home() / ".cache" / "tallow"))
    return root / "taichi"


def _cuda_driver_present() -> bool:
    import ctypes.util

    return ctypes.util.find_library("cuda") is not None or Path("/usr/local/nvidia/lib64/libcuda.so.1").exists()


def loop_threads() -> int:
    """How many threads a CPU range-for splits into contiguous parts (1 on a GPU)."""
    import taichi as ti

    cfg = ti.lang.impl.current_cfg()
    return int(cfg.cpu_max_num_threads) if cfg.arch in (ti.x64, ti.arm64) else 1


def init(arch: str = "auto", *, debug: bool = False) -> str:
    """Initialise Taichi once for this process; returns the arch name actually used.

    fast_math is on: it lets LLVM reassociate float sums (Taichi 1.7.4 sets reassoc, ninf, nsz; not
    nnan), and only then does it vectorise the neighbour sums 8-wide (the force, XSPH and DFSPH
    solver passes; measured on the 28k dam break: forces 8.4 -> 5.2 ms, correct 14.6 -> 8.6 ms per
    substep). The NaN watchdog tests the bits of a float, which no fast-math flag folds.

    A second call with another arch re-initialises (tests run CPU only; the CLI calls once).
    """
    import taichi as ti

    if _state.get("arch_request") == arch and _state.get("debug") == debug:
        return _state["arch"]
    # GPU means CUDA, asked for only where its driver exists: Taichi's other GPU backends
    # (OpenGL/Vulkan) probe the display stack and can crash a process that has loaded GL.
    gpu = [ti.cuda] if _cuda_driver_present() else []
    if arch == "gpu" and not gpu:
        raise RuntimeError("arch 'gpu': no CUDA driver (libcuda) on this machine; use --arch cpu or auto")
    choices = {"auto": gpu + [ti.cpu], "gpu": gpu, "cpu": [ti.cpu]}[arch]
    cache = cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    last_error = None
    for candidate in choices:
        try:
            ti.init(
                arch=candidate,
                default_fp=ti.f32,
                default_ip=ti.i32,
                offline_cache=True,
                fast_math=True,
                offline_cache_file_path=str(cache),
                log_level=ti.WARN,
                debug=debug,
                random_seed=0,
                cpu_max_num_threads=os.cpu_count(),
            )
            used = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
            if arch == "gpu" and used in ("x64", "arm64"):
                raise RuntimeError("no GPU backend available")
            _state.update(arch_request=arch, arch=used, debug=debug)
            log.info("taichi %s on %s (offline cache %s)", ".".join(map(str, ti.__version__)), used, cache)
            return used
        except Exception as exc:  # try the next candidate
            last_error = exc
    raise RuntimeError(f"could not initialise Taichi for arch={arch!r}: {last_error}")


def reset() -> None:
    """Free every field and compiled kernel: the next `init` starts a fresh Taichi program. A
    process that builds many simulations (a test session) calls it between them: Taichi's LLVM
    backend holds at most 512 field trees per program, and a simulation materialises about 8."""
    import taichi as ti

    ti.reset()
    _state.clear()
