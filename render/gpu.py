"""Small GL helpers shared by the passes: render targets, matrix uploads, the screen triangle."""

from __future__ import annotations

import moderngl
import numpy as np

# texture formats by role: (components, dtype)
FORMATS = {"depth": (1, "f4"), "scalar": (1, "f4"), "vector": (4, "f4"), "color8": (4, "f1")}


def mat(m: np.ndarray) -> bytes:
    """A row-major numpy matrix as the column-major bytes GLSL expects."""
    return np.ascontiguousarray(np.asarray(m, dtype="f4").T).tobytes()


def set_uniform(program: moderngl.Program, name: str, value) -> None:
    """Set a uniform if the program uses it (the GLSL compiler drops unused ones)."""
    if name not in program:
        return
    if isinstance(value, np.ndarray) and value.shape == (4, 4):
        program[name].write(mat(value))
    elif isinstance(value, np.ndarray):
        program[name].value = tuple(float(x) for x in value.ravel())
    else:
        program[name].value = value


def texture(ctx: moderngl.Context, size: tuple[int, int], role: str) -> moderngl.Texture:
    comps, dtype = FORMATS[role]
    tex = ctx.texture(size, comps, dtype=dtype)
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


class Target:
    """A framebuffer with named colour textures (and a depth buffer if asked). `coverage`: another
    target's depth buffer, attached (not owned) so draws can be limited to what it covers."""

    def __init__(
        self,
        ctx: moderngl.Context,
        size: tuple[int, int],
        roles: dict[str, str],
        depth: bool,
        coverage: Target | None = None,
    ):
        self.size = size
        self.textures = {name: texture(ctx, size, role) for name, role in roles.items()}
        self.depth = ctx.depth_renderbuffer(size) if depth else None
        self.coverage = coverage.depth if coverage is not None else None
        attached = self.depth if self.depth is not None else self.coverage
        self.fbo = ctx.framebuffer(color_attachments=list(self.textures.values()), depth_attachment=attached)

    def __getitem__(self, name: str) -> moderngl.Texture:
        return self.textures[name]

    def use_and_clear(self) -> None:
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)

    def use_and_clear_colour(self) -> None:
        """Clears the colour only: a coverage depth buffer keeps what another pass drew into it."""
        self.fbo.use()
        self.fbo.depth_mask = False
        try:
            self.fbo.clear(0.0, 0.0, 0.0, 0.0)
        finally:
            self.fbo.depth_mask = True

    def read(self, name: str) -> np.ndarray:
        """A texture as a numpy array, image rows top first: (h, w) or (h, w, c)."""
        tex = self.textures[name]
        dtype = "f4" if tex.dtype == "f4" else "u1"
        arr = np.frombuffer(tex.read(), dtype=dtype).reshape(tex.height, tex.width, tex.components)
        arr = arr[::-1]  # GL rows start at the bottom
        return arr[..., 0].copy() if tex.components == 1 else arr.copy()

    def release(self) -> None:
        self.fbo.release()
        for tex in self.textures.values():
            tex.release()
        if self.depth is not None:
            self.depth.release()


class ScreenPass:
    """A full-screen fragment program (the triangle of fullscreen.vert)."""

    def __init__(self, gl, fragment: str, defines: dict[str, str] | None = None):
        self.ctx = gl.ctx
        self.program = gl.program("fullscreen.vert", fragment, defines)
        self.vao = gl.ctx.vertex_array(self.program, [])

    def draw(self, target: Target, textures: dict[str, moderngl.Texture], uniforms: dict) -> None:
        target.use_and_clear()
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        self.render(textures, uniforms)

    def draw_layer(self, target: Target, layer_depth: float, textures: dict, uniforms: dict) -> None:
        """Into `target` (not cleared) only where its depth buffer holds exactly `layer_depth`
        (a mask program wrote it): the early depth test skips every other pixel's shading."""
        target.fbo.use()
        self.ctx.disable(moderngl.BLEND)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "=="
        try:
            self.render(textures, {**uniforms, "u_layer_z": 2.0 * layer_depth - 1.0})
        finally:
            self.ctx.depth_func = "<"
            self.ctx.disable(moderngl.DEPTH_TEST)

    def draw_covered(self, target: Target, textures: dict, uniforms: dict) -> None:
        """Clears `target`'s colour and draws only where its depth buffer (the coverage one, or its
        own) holds something, not the cleared 1.0; without one, everywhere. Uncovered pixels stay 0
        and cost nothing."""
        if target.coverage is None and target.depth is None:
            self.draw(target, textures, uniforms)
            return
        target.use_and_clear_colour()
        self.ctx.disable(moderngl.BLEND)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "!="  # against the far plane, where the cleared buffer stays
        target.fbo.depth_mask = False
        try:
            self.render(textures, {**uniforms, "u_layer_z": 1.0})
        finally:
            target.fbo.depth_mask = True
            self.ctx.depth_func = "<"
            self.ctx.disable(moderngl.DEPTH_TEST)

    def draw_mask(self, target: Target, textures: dict, uniforms: dict) -> None:
        """Clears `target` and runs this program, a mask: it writes each pixel's class as its depth."""
        target.use_and_clear()
        self.ctx.disable(moderngl.BLEND)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "1"  # always
        try:
            self.render(textures, uniforms)
        finally:
            self.ctx.depth_func = "<"
            self.ctx.disable(moderngl.DEPTH_TEST)

    def render(self, textures: dict[str, moderngl.Texture], uniforms: dict) -> None:
        """Binds `textures` and `uniforms` and draws the screen triangle into the bound framebuffer."""
        for unit, (name, tex) in enumerate(textures.items()):
            if name in self.program:
                tex.use(location=unit)
                self.program[name].value = unit
        for name, value in uniforms.items():
            set_uniform(self.program, name, value)
        self.vao.render(moderngl.TRIANGLES, vertices=3)
