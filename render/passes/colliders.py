"""Pass 8: colliders and the plate as an opaque surface: the shot's collider shapes as meshes, or
their boundary particles (phase 2) as overlapping sphere splats. Writes an opaque G-buffer (eye
depth, view normal, albedo) that shading lights and shadows; the same draw casts into shadow maps."""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from ..gpu import Target, set_uniform
from .sprites import SplatGeometry, set_camera, splat_program


class MeshGeometry:
    """Triangle soup with per-vertex normals (float32 rows: position, normal)."""

    def __init__(self, ctx: moderngl.Context, vertices: np.ndarray, normals: np.ndarray):
        self.ctx = ctx
        data = np.hstack([vertices, normals]).astype("f4")
        self.buffer = ctx.buffer(np.ascontiguousarray(data).tobytes())
        self.count = len(vertices)
        self._vaos: dict[int, moderngl.VertexArray] = {}

    def draw(self, program: moderngl.Program) -> None:
        key = id(program)
        if key not in self._vaos:
            self._vaos[key] = self.ctx.vertex_array(
                program, [(self.buffer, "3f 3f", "in_position", "in_normal")], skip_errors=True
            )
        self._vaos[key].render(moderngl.TRIANGLES, vertices=self.count)

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        self.buffer.release()


@dataclass
class ColliderGeometry:
    meshes: list[MeshGeometry] = field(default_factory=list)
    particles: SplatGeometry | None = None  # boundary particles, spheres

    @property
    def empty(self) -> bool:
        return not self.meshes and (self.particles is None or self.particles.count == 0)

    def release(self) -> None:
        for m in self.meshes:
            m.release()
        if self.particles is not None:
            self.particles.release()


class CollidersPass:
    def __init__(self, gl):
        self.ctx = gl.ctx
        self.mesh_program = gl.program("mesh.vert", "mesh.frag")
        self.splat_program = splat_program(gl, "sphere", "opaque_splat.frag")

    def draw(self, geometry: ColliderGeometry, camera, albedo) -> None:
        """Into the bound target; location 0 gets eye depth (so it also draws shadow casters)."""
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND)
        for program in (self.mesh_program, self.splat_program):
            set_camera(program, camera)
            set_uniform(program, "u_albedo", np.asarray(albedo, float))
        for mesh in geometry.meshes:
            mesh.draw(self.mesh_program)
        if geometry.particles is not None:
            geometry.particles.draw(self.splat_program)

    def run(self, geometry: ColliderGeometry, camera, albedo, target: Target) -> Target:
        target.use_and_clear()
        self.draw(geometry, camera, albedo)
        return target


def colliders_target(ctx, size) -> Target:
    return Target(ctx, size, {"depth": "depth", "normal": "vector", "albedo": "color8"}, depth=True)
