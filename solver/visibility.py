"""Visibility from point heat sources: a cube depth map per source, rasterised from the
particles themselves (seed section 3.3, "we apply the shadow map technique").

Face f = 2a + (0 for +axis, 1 for −axis) looks along ±axis a; a direction v from the source
lands on the face of its largest |v_a| at (u, w) = (v_b, v_c) / |v_a| in [−1, 1]². Every particle
(boundary ones too: colliders cast shadows; map colliders by samples of their surface, one layer
of the spacing, which are no particles) splats a sphere of world radius R = `splat` × its
radius into each face it touches: a texel whose ray passes at b < R from the centre gets the
distance of the sphere's front there, d − √(R² − b²) (atomic min). A particle is visible when
the front of its own sphere, d − R, is within `bias` × its spacing of the map at its centre's
texel. Boundary particles never move: they are rasterised once into a static map that each
update starts from (a copy instead of a clear), so only dynamic particles are splatted per
substep. Spheres rather than flat discs: on a surface seen at an angle, a neighbour's flat disc at
its centre distance would hide a particle by sin θ × spacing.
"""

import numpy as np
import taichi as ti

from . import loops

FAR = 1.0e30


@ti.data_oriented
class CubeDepthMap:
    def __init__(self, state, positions, resolution: int, splat: float, bias: float, max_texels: int, occluders=None):
        """`occluders`: (points, radii) that cast shadows without being particles (the surface
        samples of map colliders), rasterised once into the static map with the boundary particles."""
        self.state = state
        self.count = len(positions)
        self.res = int(resolution)
        self.splat, self.bias, self.max_texels = float(splat), float(bias), int(max_texels)
        self.source = ti.Vector.field(3, ti.f32, self.count)
        self.depth = ti.field(ti.f32, (self.count, 6, self.res, self.res))
        self.static = ti.field(ti.f32, (self.count, 6, self.res, self.res))
        self._static_ready = False
        for k, p in enumerate(positions):
            self.source[k] = p
        points, radii = occluders if occluders is not None else (np.zeros((0, 3)), np.zeros(0))
        self.occluder_count = len(points)
        self.occluder = ti.Vector.field(3, ti.f32, max(self.occluder_count, 1))
        self.occluder_radius = ti.field(ti.f32, max(self.occluder_count, 1))
        if self.occluder_count:
            self.occluder.from_numpy(np.asarray(points, np.float32))
            self.occluder_radius.from_numpy(np.asarray(radii, np.float32))

    @ti.func
    def _face_uv(self, v: ti.math.vec3, f: ti.i32):
        a = f // 2
        sign = 1.0 - 2.0 * (f % 2)
        z = sign * v[a]
        u = v[(a + 1) % 3]
        w = v[(a + 2) % 3]
        return z, u, w

    @ti.func
    def major_face(self, v: ti.math.vec3) -> ti.i32:
        av = ti.abs(v)
        a = 0
        if av[1] >= av[0] and av[1] >= av[2]:
            a = 1
        elif av[2] >= av[0] and av[2] >= av[1]:
            a = 2
        f = 2 * a
        if v[a] < 0.0:
            f += 1
        return f

    @ti.kernel
    def clear(self):
        ti.loop_config(serialize=loops.inline)
        for k, f, x, y in self.depth:
            self.depth[k, f, x, y] = FAR

    @ti.kernel
    def restore_static(self):
        ti.loop_config(serialize=loops.inline)
        for k, f, x, y in self.depth:
            self.depth[k, f, x, y] = self.static[k, f, x, y]

    @ti.kernel
    def keep_static(self):
        ti.loop_config(serialize=loops.inline)
        for k, f, x, y in self.depth:
            self.static[k, f, x, y] = self.depth[k, f, x, y]

    @ti.kernel
    def rasterise(self, first: ti.i32, end: ti.i32):
        s = self.state
        ti.loop_config(serialize=loops.inline)
        for i in range(first, end):
            self._splat(s.position[i], self.splat * s.radius[i])

    @ti.kernel
    def rasterise_occluders(self):
        ti.loop_config(serialize=loops.inline)
        for i in range(self.occluder_count):
            self._splat(self.occluder[i], self.splat * self.occluder_radius[i])

    @ti.func
    def _splat(self, x: ti.math.vec3, rad: ti.f32):
        """The sphere of radius `rad` at x into every source's faces (atomic min of its front)."""
        half = 0.5 * self.res
        for k in range(self.count):
            v = x - self.source[k]
            d = v.norm()
            for f in ti.static(range(6)):
                z, u, w = self._face_uv(v, f)
                if z > 1e-9:
                    uc, wc = u / z, w / z
                    rho = rad / z  # disc radius on the face plane (tan units)
                    if ti.abs(uc) <= 1.0 + rho and ti.abs(wc) <= 1.0 + rho:
                        px = (uc + 1.0) * half
                        py = (wc + 1.0) * half
                        rt = ti.min(rho * half, ti.cast(self.max_texels, ti.f32))
                        x0 = ti.max(ti.cast(ti.floor(px - rt), ti.i32), 0)
                        x1 = ti.min(ti.cast(ti.floor(px + rt), ti.i32), self.res - 1)
                        y0 = ti.max(ti.cast(ti.floor(py - rt), ti.i32), 0)
                        y1 = ti.min(ti.cast(ti.floor(py + rt), ti.i32), self.res - 1)
                        for xx in range(x0, x1 + 1):
                            for yy in range(y0, y1 + 1):
                                dx = xx + 0.5 - px
                                dy = yy + 0.5 - py
                                b2 = (dx * dx + dy * dy) / (half * half) * z * z  # ray offset², world
                                if b2 <= rad * rad or dx * dx + dy * dy <= 0.5:
                                    front = d - ti.sqrt(ti.max(rad * rad - b2, 0.0))
                                    ti.atomic_min(self.depth[k, f, xx, yy], front)

    @ti.func
    def visible(self, k: ti.i32, x: ti.math.vec3, radius: ti.f32) -> ti.i32:
        v = x - self.source[k]
        d = v.norm()
        f = self.major_face(v)
        z, u, w = 1.0, 0.0, 0.0
        for ff in ti.static(range(6)):
            if ff == f:
                z, u, w = self._face_uv(v, ff)
        half = 0.5 * self.res
        px = ti.math.clamp(ti.cast((u / z + 1.0) * half, ti.i32), 0, self.res - 1)
        py = ti.math.clamp(ti.cast((w / z + 1.0) * half, ti.i32), 0, self.res - 1)
        return ti.cast(d - self.splat * radius <= self.depth[k, f, px, py] + self.bias * 2.0 * radius, ti.i32)

    def update(self):
        s = self.state
        if not self._static_ready:
            self.clear()
            self.rasterise(0, s.n_boundary)
            if self.occluder_count:
                self.rasterise_occluders()
            self.keep_static()
            self._static_ready = True
        else:
            self.restore_static()
        self.rasterise(s.n_boundary, s.n)
