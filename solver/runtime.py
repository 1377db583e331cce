"""Taichi runtime: initialised once, from the shot/CLI arch, never at import.

The offline cache (compiled kernels) lives in one place: $TALLOW_CACHE_DIR/taichi, default
~/.cache/tallow/taichi.

Taichi's own output goes to stderr, so that stdout carries only a command's output (its JSON):
Taichi 1.7.4 prints its banner ("[Taichi] version ...", at `import taichi`) and "[Taichi] Starting
on arch=..." (in `ti.init`) with Python's print to sys.stdout; its C++ logger already writes to
stderr. `init` runs both inside `stdout_to_stderr()`; `quiet_taichi_import()` does the same for
the first `import taichi` of the process wherever it happens (a solver module imports taichi at
its top, and `assemble` imports those before it calls `init`).
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.util
import logging
import os
import sys
from pathlib import Path

from . import loops

log = logging.getLogger("tallow")
_state: dict = {}


def cache_root() -> Path:
    """$TALLOW_CACHE_DIR, default ~/.cache/tallow: the compiled kernels and the wall-map tables."""
    return Path(os.environ.get("TALLOW_CACHE_DIR", Path.home() / ".cache" / "tallow"))


def cache_dir() -> Path:
    return cache_root() / "taichi"


@contextlib.contextmanager
def stdout_to_stderr():
    """File descriptor 1 points at stderr inside the block and is restored after it.

    The switch is made on the descriptor, not on sys.stdout: whatever writes to fd 1 follows (C++
    included), and sys.stdout stays the object Taichi sees at import (a sys.stdout other than
    sys.__stdout__ makes Taichi take the process for a notebook and wrap every kernel call to copy
    kernel prints into it). sys.stdout is flushed on entry (what was printed before goes to stdout)
    and on exit (what was printed inside goes to stderr). Without a stdout or a stderr descriptor
    the block runs as it is.
    """
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    try:
        saved = os.dup(1)
    except OSError:
        saved = None
    if saved is not None:
        try:
            os.dup2(2, 1)
        except OSError:
            os.close(saved)
            saved = None
    try:
        yield
    finally:
        if saved is not None:
            if sys.stdout is not None:
                sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


class _QuietTaichiImport(importlib.abc.MetaPathFinder):
    """First on sys.meta_path until taichi is imported: runs that import inside stdout_to_stderr()."""

    def find_spec(self, name, path=None, target=None):
        if name != "taichi":
            return None
        with contextlib.suppress(ValueError):
            sys.meta_path.remove(self)  # one use; the finders after it find the real spec
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None and hasattr(spec.loader, "exec_module"):
            exec_module = spec.loader.exec_module

            def quiet_exec_module(module):
                with stdout_to_stderr():
                    exec_module(module)

            spec.loader.exec_module = quiet_exec_module
        return spec


def quiet_taichi_import() -> None:
    """Send the banner of this process's first `import taichi` to stderr, whichever module imports
    it (the CLI calls this first; `init` is quiet on its own). Imports nothing itself."""
    if "taichi" not in sys.modules and not any(isinstance(f, _QuietTaichiImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _QuietTaichiImport())


def _cuda_driver_present() -> bool:
    import ctypes.util

    return ctypes.util.find_library("cuda") is not None or Path("/usr/local/nvidia/lib64/libcuda.so.1").exists()


def loop_threads() -> int:
    """How many threads a CPU range-for splits into contiguous parts (1 inline or on a GPU)."""
    import taichi as ti

    cfg = ti.lang.impl.current_cfg()
    return int(cfg.cpu_max_num_threads) if cfg.arch in (ti.x64, ti.arm64) and not loops.inline else 1


def _lean_source_positions(ti) -> None:
    """Taichi's frontend formats a caret-underlined, text-wrapped source excerpt for every AST node
    it visits, used only if that node fails to compile: about 40 % of the time it takes to turn a
    kernel into IR (measured: 2.7 of 6.0 s for one small simulation's 67 kernels). Kernels of every
    new simulation go through that frontend again (the offline cache skips only the LLVM stage),
    so we keep the file, line, function and source line, and drop the excerpt's drawing."""
    from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

    if getattr(ASTTransformerContext, "_tallow_lean", False):
        return

    def get_pos_info(self, node) -> str:
        line = node.lineno + self.lineno_offset
        source = self.src[node.lineno - 1] if 0 < node.lineno <= len(self.src) else ""
        return f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n{source}\n'

    ASTTransformerContext.get_pos_info = get_pos_info
    ASTTransformerContext._tallow_lean = True


def init(arch: str = "auto", *, debug: bool = False) -> str:
    """Initialise Taichi once for this process; returns the arch name actually used.

    fast_math is on: it lets LLVM reassociate float sums (Taichi 1.7.4 sets reassoc, ninf, nsz; not
    nnan), and only then can it vectorise the neighbour sums (measured on the 28k dam break: forces
    8.4 -> 5.2 ms, correct 14.6 -> 8.6 ms per substep). Taichi's optimiser targets the host CPU by
    LLVM 15's name for it: on a CPU that LLVM 15 does not know (AMD Zen 5) that is a generic x86-64
    with SSE2 and the pair loops stay scalar; an LLVM that knows it (gstaichi's 20.1) vectorises
    them 16 wide and they are no faster (docs/benchmarks.md, "Where each solver's substep goes").
    The NaN watchdog tests the bits of a float, which no fast-math flag folds.

    A second call with another arch re-initialises (tests run CPU only; the CLI calls once).
    Taichi's banner and "Starting on arch" lines go to stderr (stdout_to_stderr).
    """
    with stdout_to_stderr():
        import taichi as ti

    if _state.get("arch_request") == arch and _state.get("debug") == debug:
        return _state["arch"]
    _lean_source_positions(ti)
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
            with stdout_to_stderr():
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
