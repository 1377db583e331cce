"""The viscoelastic melt: a Maxwell fluid whose modulus and viscosity follow the temperature (the
seed abstract's elastic stress term in the Navier-Stokes equation, "the viscosity and elastic stress
coefficient determined by the temperature").

Each liquid particle carries an extra stress τ (symmetric, Pa), advected with it:

    Dτ/Dt = W τ − τ W + 2 G D − τ / λ     rate = "corotational" (default; Jaumann)
    Dτ/Dt = L τ + τ Lᵀ + 2 G D − τ / λ    rate = "upper_convected" (Oldroyd-B without solvent)
    L = ∇v, D = ½ (L + Lᵀ), W = ½ (L − Lᵀ), λ = μ(T) / G(T)

(Bird, Armstrong & Hassager 1987, chs. 5 and 7). It is the one constitutive law of the melt: the
viscosity term's μ(T) is the Maxwell element's viscosity, G(T) the material's
`shear_modulus_table`. Over times long against λ the melt is the viscous liquid of μ(T), over short
ones an elastic solid of modulus G. It needs no rest state, which a liquid does not have (the
corotated elasticity of elasticity.py keeps one for the solid), and reduces exactly to the Newtonian
melt as G → ∞. The corotational rate is the default because the upper-convected stress grows
without bound once an extension rate passes 1/(2λ) (its infinite extensional viscosity), as in an
impact (docs/method.md).

Time stepping, semi-implicit: over a substep with D held fixed the relaxation is exact,
τ(Δt) = a τ + 2 b D with a = e^(−Δt/λ), b = μ (1 − a) (1 − a without float32 cancellation). The
stress the particle holds (after the explicit convected rate, then times a) is a force of the
scheme's force pass, (1/ρ) ∇·τ as Σ_j m_j (τ_i/ρ_i² + τ_j/ρ_j²) ∇W_ij; the part 2 b D of the substep
itself is the viscosity term's implicit solve with μ replaced by b (backward Euler). After the solve
τ ← a τ + 2 b D(v), D deviatoric from the solved velocities. G → ∞: a → 0, b → μ, the Newtonian
melt. μ → ∞: b → G Δt, implicit elasticity.
A yield stress σ_y (material `yield_stress`): the element relaxes only the part of |τ| above σ_y
(|τ| = √(½ τ':τ'), τ' deviatoric), below it the melt is elastic (a = 1, b = G Δt).
Hand-over with the solid: τ lives on liquid particles only. A solid that melts starts its melt
stress at zero, as the solid's own (corotated) stress has faded to zero at the melting point
(elasticity.py, softening_k); a particle that sets drops τ. Split children copy τ; a merge takes the
mass-weighted mean (splitting.py). τ is restart state (cache attribute `elastic_stress`).
Solid neighbours take the viscosity term's no-slip extrapolation for ∇v and the particle's own τ
(a mirror) in ∇·τ. WCSPH only, particle walls only (the load refuses DFSPH and volume maps; why:
docs/method.md). Step limits: dt ≤ convected_cfl / max |L| and dt ≤ wave_cfl · spacing / √(a G / ρ)
(the shear waves of the stress carried explicitly).
Reads: position, velocity, mass, density, temperature, mu, phase, object. Writes: elastic_stress,
mu (the substep's b, which the implicit viscosity solves with).
"""

import math

import numpy as np
import taichi as ti

from pipeline.cache import Attribute
from pipeline.shot.terms.viscoelasticity import ViscoelasticityParams

from .. import loops
from ..parts import Phase, Role
from ..services.object_tables import ObjectTables, TemperatureTable, kelvin_rows
from ..state import LIQUID
from .base import Term

Sym = ti.types.vector(6, ti.f32)  # a symmetric tensor: xx, yy, zz, xy, xz, yz


@ti.func
def to_matrix(v: Sym) -> ti.math.mat3:
    return ti.math.mat3([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])


@ti.func
def to_sym(m: ti.math.mat3) -> Sym:
    return Sym(
        m[0, 0], m[1, 1], m[2, 2], 0.5 * (m[0, 1] + m[1, 0]), 0.5 * (m[0, 2] + m[2, 0]), 0.5 * (m[1, 2] + m[2, 1])
    )


@ti.func
def one_minus_exp(x: ti.f32) -> ti.f32:
    """1 − e^(−x) without the cancellation of 1 − exp(−x) in float32 at small x (Δt ≪ λ, where
    b = μ (1 − a) would otherwise round to zero)."""
    out = 1.0 - ti.exp(-x)
    if x < 1e-3:
        out = x * (1.0 - x * (0.5 - x / 6.0))
    return out


@ti.func
def shear_magnitude(t: ti.math.mat3) -> ti.f32:
    """√(½ τ':τ') of the deviatoric part: |τ_xy| in simple shear."""
    dev = t - (t.trace() / 3.0) * ti.Matrix.identity(ti.f32, 3)
    return ti.sqrt(0.5 * (dev * dev).sum())


@ti.data_oriented
class Viscoelasticity(Term):
    name = "viscoelasticity"
    Params = ViscoelasticityParams
    phase = Phase.VISCOSITY  # listed after the viscosity: its μ is known, its solve comes first
    roles = frozenset({Role.RESTART_STATE})
    fields = {"elastic_stress": (ti.f32, 6)}
    services = (ObjectTables,)
    attributes = (
        Attribute(
            "elastic_stress",
            "float32",
            (6,),
            "Pa",
            "the melt's Maxwell stress tau (xx, yy, zz, xy, xz, yz); zero on solid particles",
        ),
    )

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.tables = ctx.require(ObjectTables)
        self.fixed_modulus = params.shear_modulus is not None
        self.fixed_relaxation = params.relaxation_time is not None
        self.modulus_value = float(params.shear_modulus or 0.0)
        self.relaxation_value = float(params.relaxation_time or 0.0)
        self.convected_cfl = float(params.convected_cfl)
        self.upper_convected = params.rate == "upper_convected"
        tables, yields = [], []
        for k, m in enumerate(ctx.materials):
            if m is None or self.fixed_modulus or self.fixed_relaxation:
                tables.append([(293.15, 1.0)])  # never read
            elif m.shear_modulus_table is None:
                raise ValueError(
                    f"objects[{k}] material {m.name!r}: no shear_modulus_table (needed by [terms.viscoelasticity])"
                )
            else:
                tables.append(kelvin_rows(m.shear_modulus_table))
            yields.append(0.0 if m is None else float(m.yield_stress))
        self.modulus_table = TemperatureTable(tables, "shear modulus")
        self.has_yield = any(y > 0 for y in yields)
        self.yield_stress = ti.field(ti.f32, max(len(yields), 1))
        self.yield_stress.from_numpy(np.asarray(yields or [0.0], np.float32))
        e0 = np.zeros((3, 3)) if params.initial_strain is None else np.asarray(params.initial_strain, np.float64)
        self.initial_strain = ti.Matrix.field(3, 3, ti.f32, ())
        self.initial_strain.from_numpy(e0.astype(np.float32))
        self.has_initial_strain = params.initial_strain is not None
        self.max_rate = ti.field(ti.f32, ())  # max |L| of the last substep
        self.max_stiffness = ti.field(ti.f32, ())  # max G Δt² / (ρ h²) of the last substep
        self.max_modulus = ti.field(ti.f32, ())
        self.max_wave2 = ti.field(ti.f32, ())  # max a G / ρ: the squared speed of the explicit stress's waves
        self.wave_cfl = float(params.wave_cfl)
        self._dt = 0.0
        self.viscosity = None  # the viscosity term: its μ, its no-slip wall map and its solve

    # ------------------------------------------------------------ set-up
    def _link(self) -> None:
        self.viscosity = next(p for p in self.ctx.scheme.parts if p.name == "viscosity")

    def begin_run(self) -> None:
        self._link()
        if self.has_initial_strain:
            self._prestrain()

    def restore(self, meta: dict) -> None:
        self._link()

    @ti.func
    def modulus(self, i: ti.i32, mu: ti.f32) -> ti.f32:
        """G of particle i whose viscosity is μ: the term's constant, μ / λ, or the material's G(T)."""
        s = self.ctx.state
        g = ti.cast(self.modulus_value, ti.f32)
        if ti.static(self.fixed_relaxation):
            g = mu / self.relaxation_value
        elif ti.static(not self.fixed_modulus):
            g = self.modulus_table.at(s.object[i], s.temperature[i])
        return g

    @ti.kernel
    def _prestrain(self):
        """τ = 2 G ε0 on the liquid (the stress right after a step of strain ε0)."""
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                s.elastic_stress[i] = to_sym(
                    2.0
                    * self.modulus(i, self.tables.viscosity(s.object[i], s.temperature[i]))
                    * self.initial_strain[None]
                )

    # ------------------------------------------------------------ ∇v
    @ti.func
    def velocity_gradient(self, i: ti.i32) -> ti.math.mat3:
        """L_i = Σ_j V_j (v_j − v_i) ⊗ ∇W_ij, a solid neighbour at the viscosity's no-slip extrapolation
        v_i − M (v_i − v_s) with the ghost's volume m_i / ρ_i."""
        s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
        vi = s.velocity[i]
        out = ti.math.mat3(0.0)
        for p in range(g.first[i], g.end(i)):
            j = g.neighbors[p]
            rij = g.offset(s.position[i], s.position[j])
            grad = k.grad_sym(rij, rij.norm(), s.h[i], s.h[j])
            dv = s.velocity[j] - vi
            vol = s.mass[j] / s.density[j]
            if s.phase[j] != LIQUID:
                dv = -(self.viscosity.wall_map(i, j, rij) @ (vi - s.velocity[j]))
                vol = self.tables.ghost_mass(i) / s.density[i]
            out += vol * dv.outer_product(grad)
        return out

    # ------------------------------------------------------------ the substep
    def begin_substep(self, dt: float):
        self._dt = dt

    @ti.kernel
    def _relax(self, dt: ti.f32):
        """Before the force pass: τ ← a (τ + Δt (L τ + τ Lᵀ)) (above the yield stress), μ ← b."""
        s = self.ctx.state
        self.max_rate[None] = 0.0
        self.max_stiffness[None] = 0.0
        self.max_modulus[None] = 0.0
        self.max_wave2[None] = 0.0
        self.viscosity.mu_max[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                L = self.velocity_gradient(i)
                tau = to_matrix(s.elastic_stress[i])
                if ti.static(self.upper_convected):
                    tau += dt * (L @ tau + tau @ L.transpose())
                else:  # Jaumann: the stress turns with the spin W = ½ (L − Lᵀ), it is not stretched
                    W = 0.5 * (L - L.transpose())
                    tau += dt * (W @ tau - tau @ W)
                mu = s.mu[i]
                G = self.modulus(i, mu)
                x = dt * G / mu  # Δt / λ, λ = μ/G
                a = ti.exp(-x)
                b = mu * one_minus_exp(x)
                if ti.static(self.has_yield):
                    sy = self.yield_stress[s.object[i]]
                    m = shear_magnitude(tau)
                    if m <= sy:  # elastic: nothing relaxes, the substep's strain is stored
                        a = 1.0
                        b = G * dt
                    else:
                        tau *= (sy + (m - sy) * a) / m
                        a = 1.0
                if ti.static(not self.has_yield):
                    tau *= a
                s.elastic_stress[i] = to_sym(tau)
                s.mu[i] = b
                ti.atomic_max(self.viscosity.mu_max[None], b / s.density[i])
                ti.atomic_max(self.max_rate[None], ti.sqrt((L * L).sum()))
                ti.atomic_max(self.max_modulus[None], G)
                ti.atomic_max(self.max_wave2[None], a * G / s.density[i])
                h = s.h[i]
                ti.atomic_max(self.max_stiffness[None], G * dt * dt / (s.density[i] * h * h))
            else:
                s.elastic_stress[i] = Sym(0.0)

    def after_density(self):
        if self._dt > 0:  # not in the scheme's prime (no substep yet): τ and μ stay as they are
            self._relax(self._dt)

    @ti.func
    def accel_pair(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        """(1/ρ_i) ∇·τ: m_j (τ_i/ρ_i² + τ_j/ρ_j²) ∇W_ij; a solid neighbour mirrors τ_i with the ghost mass."""
        s = self.ctx.state
        rho_i = s.density[i]
        ti_ = to_matrix(s.elastic_stress[i])
        out = ti.math.vec3(0.0)
        if s.phase[j] == LIQUID:
            rho_j = s.density[j]
            out = s.mass[j] * ((ti_ / (rho_i * rho_i) + to_matrix(s.elastic_stress[j]) / (rho_j * rho_j)) @ grad)
        else:
            out = self.tables.ghost_mass(i) * 2.0 / (rho_i * rho_i) * (ti_ @ grad)
        return out

    @ti.kernel
    def _produce(self, dt: ti.f32):
        """After the implicit solve: τ += 2 b D'(v) with the solved velocities (D' deviatoric)."""
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                L = self.velocity_gradient(i)
                D = 0.5 * (L + L.transpose())
                D -= (D.trace() / 3.0) * ti.Matrix.identity(ti.f32, 3)
                s.elastic_stress[i] += to_sym(2.0 * s.mu[i] * D)

    def after_velocity(self, dt: float):
        self._produce(dt)

    def dt_limit(self) -> tuple[float, str]:
        """The explicit parts' limits: the convected rate, and the shear waves of the stress carried
        from earlier substeps (a G; the substep's own part is implicit)."""
        rate, wave2 = float(self.max_rate[None]), float(self.max_wave2[None])
        limit = float("inf")
        if rate > 0 and math.isfinite(rate):
            limit = self.convected_cfl / rate
        if wave2 > 0 and math.isfinite(wave2):
            limit = min(limit, self.wave_cfl * self.ctx.min_spacing / math.sqrt(wave2))
        return limit, self.name

    def stats(self) -> dict:
        return {
            "viscoelasticity": {
                "max_stiffness": float(self.max_stiffness[None]),  # G Δt² / (ρ h²) of the last substep
                "max_modulus": float(self.max_modulus[None]),
            }
        }
