"""The heat budget the heat terms share (seed section 3.3, eqs. 17-18), with latent heat.

Every heat term adds a power Q_i (W) into `heat_rate` during `begin_substep`; the last selected
heat term closes the budget (`apply`): the specific enthalpy h_i (J/kg, float64) takes
Q_i Δt / m_i (eq. 18 written for enthalpy), and the temperature follows from it. Enthalpy is
measured from the solid at its melting point T_m, with L the latent heat:

    h = c (T − T_m)              T < T_m     solid (or liquid below T_m until it sets)
    0 ≤ h ≤ L                    T = T_m     melting / setting: liquid fraction h / L
    h = L + c (T − T_m)          T > T_m     liquid

so a particle at T_m absorbs L·m before it turns liquid and releases it before it sets (the
phase switch itself is the phase_change term's). Without the phase_change term, or with its
`latent_heat = false`, L is 0 and this is ΔT = Q Δt / (m c) exactly as eq. 18.

The colour field [MCG03] c_i = Σ_j V_j W_ij (self and boundary particles included, V = m/ρ)
marks surface particles (c_i below a threshold: a particle on a collider is not exposed) and
gives their outward normal −∇c/|∇c| and the surface area each stands for,

    A_i = V_i^(2/3) (1 − c_i) / (1 − c_flat)

with c_flat the colour of a particle on a flat lattice face (one layer, V^(2/3) each; an edge
counts about twice, an isolated particle about 4.5 V^(2/3) with the cubic kernel, a sphere of
its volume 4.84). Emission and radiation read them; one pass per substep serves both.

Reads: position, mass, density, h, object, phase, temperature. Writes: heat_rate, enthalpy,
temperature, colour, surface_normal, surface_area.
"""


import math

import numpy as np
import taichi as ti

from .state import LIQUID

HEAT_TERMS = ("radiation", "emission", "conduction", "phase_change")
SURFACE_TERMS = ("radiation", "emission")
HEAT_FIELDS = {"heat_rate": (ti.f32, 0), "enthalpy": (ti.f64, 0)}
SURFACE_FIELDS = {"colour": (ti.f32, 0), "surface_normal": (ti.f32, 3), "surface_area": (ti.f32, 0)}
CELSIUS = 273.15
STEFAN_BOLTZMANN = 5.670374419e-8  # W m^-2 K^-4 (CODATA 2018)


def flat_face_colour(kernel: str, support_factor: float) -> float:
    """Colour c of a particle on a flat face of a cubic lattice (numpy twin of the surface pass)."""
    from .seeding import kernel_w

    h = support_factor
    n = math.ceil(h) + 1
    ax = np.arange(-n, n + 1, dtype=float)
    g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    w = kernel_w(kernel, np.linalg.norm(g, axis=1), h)
    volume = 1.0 / w.sum()
    return float(volume * w[g[:, 2] <= 0].sum())


@ti.data_oriented
class ThermalTables:
    """Per-object thermal constants on the device (objects and colliders by `object` index)."""

    def __init__(self, rows: list[dict]):
        k = len(rows)
        names = ("specific_heat", "conductivity", "melting_k", "latent_heat", "flash_k", "emissivity",
                 "absorption", "rho_c")
        for name in names:
            f = ti.field(ti.f32, k)
            f.from_numpy(np.asarray([r[name] for r in rows], np.float32))
            setattr(self, name, f)
        self.rows = rows


@ti.data_oriented
class HeatBudget:
    def __init__(self, ctx, tables: ThermalTables, *, latent: bool, sources: tuple, surface: bool,
                 area_model: str = "particle", surface_threshold: float = 0.95, max_step_k: float = 1.0):
        self.ctx = ctx
        self.tables = tables
        self.latent = bool(latent)
        self.sources = tuple(sources)
        self.has_surface = bool(surface)
        self.seed_area = area_model == "seed"
        self.surface_threshold = float(surface_threshold)
        self.c_flat = flat_face_colour(ctx.kernels.family, ctx.solver.support_factor)
        self.max_step_k = float(max_step_k)
        self.max_rate = ti.field(ti.f32, ())  # largest |Q| / (m c) of the last substep (K/s)
        self.energy_in = ti.field(ti.f64, ())  # Σ Q Δt applied so far (J), all terms together
        self._surface_substep = -1
        self.substep = 0

    # ------------------------------------------------------------ enthalpy <-> temperature
    @ti.func
    def latent_of(self, obj: ti.i32) -> ti.f64:
        out = ti.f64(0.0)
        if ti.static(self.latent):
            out = ti.cast(self.tables.latent_heat[obj], ti.f64)
        return out

    @ti.func
    def temperature_of(self, obj: ti.i32, h: ti.f64) -> ti.f64:
        c = ti.cast(self.tables.specific_heat[obj], ti.f64)
        tm = ti.cast(self.tables.melting_k[obj], ti.f64)
        lat = self.latent_of(obj)
        t = tm
        if h < 0.0:
            t = tm + h / c
        elif h > lat:
            t = tm + (h - lat) / c
        return t

    @ti.kernel
    def init_enthalpy(self):
        """h from T and phase: a liquid at T holds L + c (T − T_m), a solid c (T − T_m) (a solid
        forced above T_m counts that heat toward melting). T is then re-derived from h."""
        s = self.ctx.state
        for i in range(s.n_boundary, s.n):
            o = s.object[i]
            c = ti.cast(self.tables.specific_heat[o], ti.f64)
            dt = ti.cast(s.temperature[i], ti.f64) - ti.cast(self.tables.melting_k[o], ti.f64)
            h = c * dt
            if s.phase[i] == LIQUID:
                h += self.latent_of(o)
            s.enthalpy[i] = h
            s.temperature[i] = ti.cast(self.temperature_of(o, h), ti.f32)
            s.heat_rate[i] = 0.0

    def set_temperature(self, kelvin: np.ndarray) -> None:
        """Initial condition: dynamic particles' temperatures (K), enthalpy to match."""
        s = self.ctx.state
        t = s.temperature.to_numpy()
        t[s.n_boundary: s.n] = kelvin
        s.temperature.from_numpy(t)
        self.init_enthalpy()

    # ------------------------------------------------------------ closing the budget (eq. 18)
    @ti.kernel
    def _apply(self, dt: ti.f32):
        s = self.ctx.state
        self.max_rate[None] = 0.0
        for i in range(s.n_boundary, s.n):
            o = s.object[i]
            rate = s.heat_rate[i]
            q = ti.cast(rate, ti.f64)
            h = s.enthalpy[i] + q * ti.cast(dt, ti.f64) / ti.cast(s.mass[i], ti.f64)
            s.enthalpy[i] = h
            s.temperature[i] = ti.cast(self.temperature_of(o, h), ti.f32)
            s.heat_rate[i] = 0.0
            ti.atomic_max(self.max_rate[None], ti.abs(rate) / (s.mass[i] * self.tables.specific_heat[o]))
            if rate != 0.0:
                ti.atomic_add(self.energy_in[None], q * ti.cast(dt, ti.f64))

    def apply(self, dt: float) -> None:
        self._apply(dt)
        self.substep += 1

    def dt_limit(self) -> tuple[float, str]:
        rate = float(self.max_rate[None])
        if rate <= 0:
            return float("inf"), "heating"
        return self.max_step_k / rate, "heating"

    # ------------------------------------------------------------ surface particles (colour field)
    @ti.kernel
    def _surface(self):
        s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            hi = s.h[i]
            vi = s.mass[i] / s.density[i]
            c = vi * k.w(0.0, hi)
            grad = ti.math.vec3(0.0)
            for p in range(g.first[i], g.end(i)):
                j = g.neighbors[p]
                rij = g.offset(s.position[i], s.position[j])
                r = rij.norm()
                vj = s.mass[j] / s.density[j]
                c += vj * k.w(r, hi)
                grad += vj * k.grad(rij, r, hi)
            s.colour[i] = c
            area = 0.0
            if c < self.surface_threshold:
                if ti.static(self.seed_area):
                    area = 4.0 * math.pi * hi * hi
                else:
                    area = ti.pow(vi, 2.0 / 3.0) * ti.max(1.0 - c, 0.0) / (1.0 - self.c_flat)
            s.surface_area[i] = area
            gn = grad.norm()
            nrm = ti.math.vec3(0.0)
            if gn * hi > 1e-3:  # an isolated particle has no direction (faces every way)
                nrm = -grad / gn
            s.surface_normal[i] = nrm

    def ensure_surface(self) -> None:
        """The colour-field pass, once per substep whichever term asks first."""
        if self._surface_substep != self.substep:
            self._surface()
            self._surface_substep = self.substep

    # ------------------------------------------------------------ reporting
    def energy(self) -> float:
        """Σ m h over the dynamic particles (J, relative to the solids at their melting points)."""
        s = self.ctx.state
        m = s.mass.to_numpy()[s.n_boundary: s.n].astype(np.float64)
        return float(np.dot(m, s.enthalpy.to_numpy()[s.n_boundary: s.n]))


def thermal_rows(layout, shot) -> list[dict]:
    """Per-object thermal constants (SI, kelvin) from the resolved materials and the colliders."""
    spec = shot.spec
    rows = []
    by_name = {o.name: o for o in spec.objects}
    colliders = {c.name: c for c in spec.colliders}
    for obj in layout.objects:
        if obj["kind"] == "object":
            m = shot.materials[obj["name"]]
            rows.append(dict(specific_heat=m.specific_heat, conductivity=m.conductivity,
                             melting_k=m.melting_point_c + CELSIUS, latent_heat=m.latent_heat,
                             flash_k=m.flash_point_c + CELSIUS, emissivity=m.emissivity,
                             absorption=m.absorption, rho_c=m.density * m.specific_heat))
            assert obj["name"] in by_name
        else:
            col = colliders.get(obj["name"])
            k = col.conductivity if col is not None and col.conductivity is not None else 0.0
            rows.append(dict(specific_heat=1.0, conductivity=k, melting_k=0.0, latent_heat=0.0, flash_k=1e30,
                             emissivity=0.0, absorption=0.0, rho_c=0.0))
    return rows
