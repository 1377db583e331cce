"""The heat budget the heat terms share (seed section 3.3, eqs. 17-18), with latent heat.

Every heat source adds a power Q_i (W) into `heat_rate` in its `begin_substep`; the budget,
whose hooks run after the heat terms', then closes it: the specific enthalpy h_i (J/kg,
float64) takes Q_i Δt / m_i (eq. 18 written for enthalpy) and the temperature follows from it.
Enthalpy is measured from the solid at its melting point T_m, with L the latent heat:

    h = c (T − T_m)              T < T_m     solid (or liquid below T_m until it sets)
    0 ≤ h ≤ L                    T = T_m     melting / setting: liquid fraction h / L
    h = L + c (T − T_m)          T > T_m     liquid

so a particle at T_m absorbs L·m before it turns liquid and releases it before it sets (the
phase switch itself is the phase_change term's). L counts only when the phase_change term asks
for it (`count_latent_heat`); otherwise this is ΔT = Q Δt / (m c) exactly as eq. 18.

Reads: mass, object, phase, heat_rate. Writes: enthalpy, temperature (and clears heat_rate).
Stable step: dt ≤ solver.max_temperature_step / max |Q| / (m c) ("heating").
"""

import numpy as np
import taichi as ti

from pipeline.cache import Attribute
from pipeline.constants import ZERO_CELSIUS

from .. import loops, transfer
from ..parts import Phase, Service
from ..state import LIQUID


@ti.data_oriented
class ThermalTables:
    """Per-object thermal constants on the device (objects and colliders by `object` index)."""

    names = (
        "specific_heat",
        "conductivity",
        "melting_k",
        "latent_heat",
        "flash_k",
        "emissivity",
        "absorption",
        "rho_c",
    )

    def __init__(self, rows: list[dict]):
        for name in self.names:
            setattr(self, name, ti.field(ti.f32, len(rows)))
        transfer.fill([(getattr(self, name), [r[name] for r in rows]) for name in self.names])
        self.rows = rows


def thermal_rows(objects: tuple, shot) -> list[dict]:
    """Per-object thermal constants (SI, kelvin) from the resolved materials and the colliders;
    a collider without a `conductivity` is insulated, walls are too."""
    colliders = {c.name: c for c in shot.spec.colliders}
    rows = []
    for obj in objects:
        if obj["kind"] == "object":
            m = shot.materials[obj["name"]]
            rows.append(
                dict(
                    specific_heat=m.specific_heat,
                    conductivity=m.conductivity,
                    melting_k=m.melting_point_c + ZERO_CELSIUS,
                    latent_heat=m.latent_heat,
                    flash_k=m.flash_point_c + ZERO_CELSIUS,
                    emissivity=m.emissivity,
                    absorption=m.absorption,
                    rho_c=m.density * m.specific_heat,
                )
            )
        else:
            col = colliders.get(obj["name"])
            k = col.conductivity if col is not None and col.conductivity is not None else 0.0
            rows.append(
                dict(
                    specific_heat=1.0,
                    conductivity=k,
                    melting_k=0.0,
                    latent_heat=0.0,
                    flash_k=1e30,
                    emissivity=0.0,
                    absorption=0.0,
                    rho_c=0.0,
                )
            )
    return rows


@ti.data_oriented
class HeatBudget(Service):
    name = "heating"
    phase = Phase.HEAT
    on_heat_clock = True
    fields = {"heat_rate": (ti.f32, 0), "enthalpy": (ti.f64, 0)}
    attributes = (
        Attribute(
            "enthalpy",
            "float64",
            (),
            "J/kg",
            "specific enthalpy from the solid at its melting point (latent heat included)",
        ),
    )

    def __init__(self, ctx):
        super().__init__(ctx)
        self.tables = ThermalTables(thermal_rows(ctx.objects, ctx.shot))
        self.latent = False
        self.max_step_k = float(ctx.solver.max_temperature_step)
        self.max_rate = ti.field(ti.f32, ())  # largest |Q| / (m c) of the last substep (K/s)
        self.energy_in = ti.field(ti.f64, ())  # Σ Q Δt applied so far (J), all terms together

    def count_latent_heat(self, latent: bool) -> None:
        """The phase_change term's choice (before any kernel compiles): L in h(T) or not."""
        self.latent = bool(latent)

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
        ti.loop_config(serialize=loops.inline)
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
        t[s.n_boundary : s.n] = kelvin
        s.temperature.from_numpy(t)
        self.init_enthalpy()

    # ------------------------------------------------------------ closing the budget (eq. 18)
    @ti.kernel
    def _apply(self, dt: ti.f32):
        s = self.ctx.state
        self.max_rate[None] = 0.0
        ti.loop_config(serialize=loops.inline)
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

    def begin_substep(self, dt: float):
        self._apply(dt)

    def dt_limit(self) -> tuple[float, str]:
        rate = float(self.max_rate[None])
        if rate <= 0:
            return float("inf"), self.name
        return self.max_step_k / rate, self.name

    # ------------------------------------------------------------ restart and reporting
    def begin_run(self) -> None:
        self.init_enthalpy()

    def restore(self, meta: dict) -> None:
        self.energy_in[None] = float(meta.get("heat_energy_in_j", 0.0))

    def restart_meta(self) -> dict:
        return {"heat_energy_in_j": float(self.energy_in[None])}

    def stats(self) -> dict:
        return self.restart_meta()

    def energy(self) -> float:
        """Σ m h over the dynamic particles (J, relative to the solids at their melting points)."""
        s = self.ctx.state
        m = s.mass.to_numpy()[s.n_boundary : s.n].astype(np.float64)
        return float(np.dot(m, s.enthalpy.to_numpy()[s.n_boundary : s.n]))
