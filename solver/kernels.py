"""SPH smoothing kernels as @ti.func, with analytic derivatives. `h` is the support radius.

Müller, Charypar & Gross 2003 [MCG03] (the seed's kernels):
    poly6      W(r)      = 315 / (64 π h⁹) (h² − r²)³                       density, XSPH, colour field
    spiky      ∇W(r)     = −45 / (π h⁶) (h − r)² r̂                         pressure gradient
    viscosity  ∇²W(r)    =  45 / (π h⁶) (h − r)                             viscosity Laplacian
Cubic spline (Monaghan 1992), q = r / h, σ = 8 / (π h³):
    W = σ (6 (q³ − q²) + 1) for q ≤ ½,  σ 2 (1 − q)³ for ½ < q ≤ 1,
    ∇W = W'(r) r̂,  ∇²W = W''(r) + 2 W'(r) / r.

A `KernelSet` picks one family at compile time (ti.static), so the other compiles nothing. With
`mixed` sizes (splitting: particles of several kernel sizes, seed eqs. 26-29) the density and
colour-field sums take W and ∇W symmetrised over the pair's two sizes, as eqs. 28-29 take ∇W and
∇²W (Adams et al. 2007); without, they take particle i's size and compile no second evaluation.
"""

import math

import taichi as ti

PI = math.pi


@ti.func
def poly6(r: ti.f32, h: ti.f32) -> ti.f32:
    w = 0.0
    if r < h:
        x = h * h - r * r
        w = 315.0 / (64.0 * PI * h**9) * x * x * x
    return w


@ti.func
def spiky_grad(rij: ti.math.vec3, r: ti.f32, h: ti.f32) -> ti.math.vec3:
    g = ti.math.vec3(0.0)
    if 0.0 < r < h:
        g = -45.0 / (PI * h**6) * (h - r) ** 2 * rij / r
    return g


@ti.func
def viscosity_laplacian(r: ti.f32, h: ti.f32) -> ti.f32:
    lap = 0.0
    if r < h:
        lap = 45.0 / (PI * h**6) * (h - r)
    return lap


# The cubic spline's pieces are selected, not branched to: which piece a neighbour falls in is
# unpredictable once the flow is disordered, and a mispredicted branch per pair cost more than
# evaluating both polynomials.
@ti.func
def cubic(r: ti.f32, h: ti.f32) -> ti.f32:
    q = r / h
    sigma = 8.0 / (PI * h**3)
    t = ti.max(1.0 - q, 0.0)  # zero outside the support
    return sigma * ti.select(q <= 0.5, 6.0 * (q * q * q - q * q) + 1.0, 2.0 * t * t * t)


@ti.func
def cubic_derivative(r: ti.f32, h: ti.f32) -> ti.f32:
    q = r / h
    sigma = 8.0 / (PI * h**3)
    t = ti.max(1.0 - q, 0.0)
    return sigma * 6.0 / h * ti.select(q <= 0.5, 3.0 * q * q - 2.0 * q, -t * t)


@ti.func
def cubic_grad(rij: ti.math.vec3, r: ti.f32, h: ti.f32) -> ti.math.vec3:
    # W'(0) = 0, so r = 0 gives a zero gradient without a branch (and r >= h gives W' = 0)
    return cubic_derivative(r, h) / ti.max(r, 1e-30) * rij


@ti.func
def cubic_laplacian(r: ti.f32, h: ti.f32) -> ti.f32:
    q = r / h
    sigma = 8.0 / (PI * h**3)
    second = sigma * 6.0 / (h * h) * ti.select(q <= 0.5, 6.0 * q - 2.0, 2.0 * (1.0 - q))
    # W'(r) / r, with its limit −12 σ / h² at r → 0
    first_over_r = ti.select(r > 0.0, cubic_derivative(r, h) / ti.max(r, 1e-30), sigma * 6.0 * (-2.0) / (h * h))
    return ti.select(r < h, second + 2.0 * first_over_r, 0.0)


@ti.data_oriented
class KernelSet:
    """The kernels a scheme uses: `w` (density), `grad` (pressure), `laplacian` (viscosity)."""

    def __init__(self, family: str, mixed: bool = False):
        if family not in ("mcg03", "cubic"):
            raise ValueError(f"unknown kernel family {family!r}")
        self.family = family
        self.mixed = bool(mixed)

    @ti.func
    def w(self, r: ti.f32, h: ti.f32) -> ti.f32:
        out = 0.0
        if ti.static(self.family == "mcg03"):
            out = poly6(r, h)
        else:
            out = cubic(r, h)
        return out

    @ti.func
    def grad(self, rij: ti.math.vec3, r: ti.f32, h: ti.f32) -> ti.math.vec3:
        out = ti.math.vec3(0.0)
        if ti.static(self.family == "mcg03"):
            out = spiky_grad(rij, r, h)
        else:
            out = cubic_grad(rij, r, h)
        return out

    @ti.func
    def laplacian(self, r: ti.f32, h: ti.f32) -> ti.f32:
        out = 0.0
        if ti.static(self.family == "mcg03"):
            out = viscosity_laplacian(r, h)
        else:
            out = cubic_laplacian(r, h)
        return out

    # symmetrised forms of eqs. 28-29: ½ (f(h_i) + f(h_j)), one evaluation when h_i == h_j
    @ti.func
    def grad_sym(self, rij: ti.math.vec3, r: ti.f32, hi: ti.f32, hj: ti.f32) -> ti.math.vec3:
        g = self.grad(rij, r, hi)
        if hj != hi:
            g = 0.5 * (g + self.grad(rij, r, hj))
        return g

    # the pair kernels of the density and colour-field sums: W(h_i), or with mixed sizes ½ (W(h_i) + W(h_j))
    @ti.func
    def w_pair(self, r: ti.f32, hi: ti.f32, hj: ti.f32) -> ti.f32:
        w = self.w(r, hi)
        if ti.static(self.mixed):
            if hj != hi:
                w = 0.5 * (w + self.w(r, hj))
        return w

    @ti.func
    def grad_pair(self, rij: ti.math.vec3, r: ti.f32, hi: ti.f32, hj: ti.f32) -> ti.math.vec3:
        g = ti.math.vec3(0.0)
        if ti.static(self.mixed):
            g = self.grad_sym(rij, r, hi, hj)
        else:
            g = self.grad(rij, r, hi)
        return g

    @ti.func
    def laplacian_sym(self, r: ti.f32, hi: ti.f32, hj: ti.f32) -> ti.f32:
        lap = self.laplacian(r, hi)
        if hj != hi:
            lap = 0.5 * (lap + self.laplacian(r, hj))
        return lap
