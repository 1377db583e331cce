"""Collider and wall contact, shared by the schemes' position update and the elastic solids."""

import taichi as ti

from .state import BOUNDARY, LIQUID


@ti.func
def contact(ctx: ti.template(), i: ti.i32, x: ti.math.vec3, v: ti.math.vec3, boundary_only: ti.template()):
    """Collider and wall contact: a particle's centre stays at least a particle radius
    outside its nearest solid neighbour along that solid's normal, and loses its inward normal velocity
    there. It acts only on penetration (rest distance is a full spacing). `boundary_only`: only static
    boundary particles count as solids (for moving solid particles themselves)."""
    s, g = ctx.state, ctx.grid
    best, best_r = -1, 1e30
    for p in range(g.first[i], g.end(i)):
        j = g.neighbors[p]
        solid = s.phase[j] != LIQUID
        if ti.static(boundary_only):
            solid = s.phase[j] == BOUNDARY
        if solid:
            r = g.offset(x, s.position[j]).norm()
            if r < best_r:
                best, best_r = j, r
    if best >= 0:
        nrm = s.normal[best]
        if nrm.norm_sqr() > 0.25:
            depth = g.offset(x, s.position[best]).dot(nrm)
            gap = ti.max(s.radius[best], s.radius[i])
            if depth < gap:
                x += (gap - depth) * nrm
                vn = (v - s.velocity[best]).dot(nrm)
                if vn < 0.0:
                    v -= vn * nrm
    if ti.static(ctx.has_wall_map):
        x, v = ctx.walls.push_out(x, v)
    return x, v
