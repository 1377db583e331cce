"""Headless OpenGL: EGL first (Mesa llvmpipe on CPU machines, the vendor driver on a GPU), then
OSMesa; never an X server. The renderer string goes into the log of every render."""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
from dataclasses import dataclass
from functools import cache
from importlib import resources

import moderngl

log = logging.getLogger("tallow")

GL_VERSION = 330
BACKENDS = ("egl", "osmesa")


class GLUnavailable(RuntimeError):
    """No headless GL context could be made."""


@dataclass
class GL:
    ctx: moderngl.Context
    backend: str

    @property
    def renderer(self) -> str:
        return self.ctx.info["GL_RENDERER"]

    @property
    def version(self) -> str:
        return self.ctx.info["GL_VERSION"]

    def describe(self) -> str:
        return f"{self.renderer} | OpenGL {self.version} | backend {self.backend}"

    def program(self, vertex: str, fragment: str, defines: dict[str, str] | None = None) -> moderngl.Program:
        """A program from shader files in render/shaders, with `#include` and `#define`s resolved."""
        return self.ctx.program(
            vertex_shader=shader_source(vertex, defines), fragment_shader=shader_source(fragment, defines)
        )

    def release(self) -> None:
        self.ctx.release()


def create_context(backends: tuple[str, ...] | None = None) -> GL:
    """The first backend that works, in the order of `TALLOW_GL_BACKEND` (comma list) or EGL, OSMesa."""
    order = backends or tuple(os.environ.get("TALLOW_GL_BACKEND", ",".join(BACKENDS)).split(","))
    errors = []
    for backend in order:
        try:
            if backend == "osmesa":
                ctx = _osmesa_context()
            else:
                ctx = moderngl.create_standalone_context(require=GL_VERSION, backend=backend)
        except Exception as exc:  # each backend fails in its own way (missing library, no device)
            errors.append(f"{backend}: {exc}")
            continue
        gl = GL(ctx, backend)
        log.info("render GL context: %s", gl.describe())
        return gl
    raise GLUnavailable(
        "no headless OpenGL context: "
        + "; ".join(errors)
        + " (install Mesa: libegl1 libegl-mesa0 libgl1-mesa-dri, or libosmesa6)"
    )


# OSMesa enums (GL/osmesa.h)
_OSMESA = {
    "FORMAT": 0x22,
    "RGBA": 0x1908,
    "DEPTH_BITS": 0x30,
    "PROFILE": 0x33,
    "CORE_PROFILE": 0x34,
    "MAJOR": 0x36,
    "MINOR": 0x37,
}
_GL_UNSIGNED_BYTE = 0x1401


class _OSMesaLoader:
    """Lets moderngl find GL functions in libOSMesa (glcontext has no OSMesa backend)."""

    def __init__(self, lib):
        self.lib = lib

    def load_opengl_function(self, name: str) -> int:
        return self.lib.OSMesaGetProcAddress(name.encode()) or 0

    def release(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def _osmesa_context() -> moderngl.Context:
    """A core-profile OSMesa context made current on a 16x16 buffer; we render into our own
    framebuffers, so the buffer only has to exist (and stay alive)."""
    lib = ctypes.CDLL(ctypes.util.find_library("OSMesa") or "libOSMesa.so.8")
    lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
    lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
    lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_int]
    lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
    lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
    o = _OSMESA
    attribs = (ctypes.c_int * 11)(
        o["FORMAT"],
        o["RGBA"],
        o["DEPTH_BITS"],
        24,
        o["PROFILE"],
        o["CORE_PROFILE"],
        o["MAJOR"],
        GL_VERSION // 100,
        o["MINOR"],
        GL_VERSION // 10 % 10,
        0,
    )
    handle = lib.OSMesaCreateContextAttribs(attribs, None)
    if not handle:
        raise RuntimeError("OSMesaCreateContextAttribs failed")
    buffer = ctypes.create_string_buffer(16 * 16 * 4)
    if not lib.OSMesaMakeCurrent(handle, buffer, _GL_UNSIGNED_BYTE, 16, 16):
        raise RuntimeError("OSMesaMakeCurrent failed")
    moderngl.init_context(loader=_OSMesaLoader(lib))
    ctx = moderngl.get_context()
    ctx.extra = {"osmesa": (lib, handle, buffer)}  # keep the library, context and buffer alive
    return ctx


@cache
def _shader_file(name: str) -> str:
    return resources.files("render").joinpath("shaders", name).read_text()


def shader_source(name: str, defines: dict[str, str] | None = None) -> str:
    """Shader text by file name. `#include "x.glsl"` lines pull in other files (once each);
    `defines` become `#define` lines right after `#version`."""
    seen: set[str] = set()

    def expand(fname: str) -> list[str]:
        out = []
        for line in _shader_file(fname).splitlines():
            stripped = line.strip()
            if stripped.startswith("#include"):
                inc = stripped.split('"')[1]
                if inc not in seen:
                    seen.add(inc)
                    out.extend(expand(inc))
            else:
                out.append(line)
        return out

    lines = expand(name)
    if not lines or not lines[0].startswith("#version"):
        raise ValueError(f"shader {name}: first line must be #version")
    extra = [f"#define {k} {v}" for k, v in (defines or {}).items()]
    return "\n".join([lines[0], *extra, *lines[1:]]) + "\n"
