"""Per-object material constants on the device, looked up by a particle's `object` index: rest
density (every scheme), the viscosity table μ(T) (the viscosity term, seed fig. 11) and the mass
of an unsplit particle (the ghost mass of a solid neighbour once particles are split)."""

import numpy as np
import taichi as ti

from pipeline.constants import ZERO_CELSIUS

from ..parts import Service

MAX_TABLE_ROWS = 16
NO_VISCOSITY = ((293.15, 1.0),)  # colliders and walls (20 °C, 1 Pa s): never read, no liquid there


@ti.data_oriented
class TemperatureTable:
    """One [temperature, value] table per object on the device, interpolated linearly in log(value)
    between its rows and clamped at its ends (seed fig. 11's μ(T); the melt's G(T)). `tables`: one
    row list per object, temperatures in K, strictly increasing."""

    def __init__(self, tables: list, what: str):
        k = max(len(tables), 1)
        rows = np.zeros(k, np.int32)
        t = np.zeros((k, MAX_TABLE_ROWS), np.float32)
        lv = np.zeros((k, MAX_TABLE_ROWS), np.float32)
        for o, table in enumerate(tables):
            if len(table) > MAX_TABLE_ROWS:
                raise ValueError(f"{what} tables have at most {MAX_TABLE_ROWS} rows")
            rows[o] = len(table)
            for r, (temp_k, value) in enumerate(table):
                t[o, r], lv[o, r] = temp_k, np.log(value)
        self.rows = ti.field(ti.i32, k)
        self.t = ti.field(ti.f32, (k, MAX_TABLE_ROWS))
        self.log_value = ti.field(ti.f32, (k, MAX_TABLE_ROWS))
        self.rows.from_numpy(rows)
        self.t.from_numpy(t)
        self.log_value.from_numpy(lv)

    @ti.func
    def at(self, obj: ti.i32, temperature: ti.f32) -> ti.f32:
        rows = self.rows[obj]
        out = self.log_value[obj, 0]
        if rows > 1:
            if temperature >= self.t[obj, rows - 1]:
                out = self.log_value[obj, rows - 1]
            elif temperature > self.t[obj, 0]:
                for r in range(rows - 1):
                    t0, t1 = self.t[obj, r], self.t[obj, r + 1]
                    if t0 <= temperature < t1:
                        s = (temperature - t0) / (t1 - t0)
                        out = (1.0 - s) * self.log_value[obj, r] + s * self.log_value[obj, r + 1]
        return ti.exp(out)


def kelvin_rows(table) -> list:
    """A material table's [°C, value] rows with the temperatures in K."""
    return [(t + ZERO_CELSIUS, v) for t, v in table]


@ti.data_oriented
class ObjectTables(Service):
    name = "object_tables"

    def __init__(self, ctx):
        super().__init__(ctx)
        rest_density = ctx.layout.rest_density
        viscosity_tables = [kelvin_rows(m.viscosity_table) if m is not None else NO_VISCOSITY for m in ctx.materials]
        k = len(rest_density)
        self.count = k
        self.rest_density = ti.field(ti.f32, k)
        self.viscosity_table = TemperatureTable(viscosity_tables, "viscosity")
        self.rest_density.from_numpy(np.asarray(rest_density, np.float32))
        self.mixed = bool(ctx.mixed_sizes)
        self.base_mass = ti.field(ti.f32, k if self.mixed else 1)
        if self.mixed:
            self.base_mass.from_numpy(np.asarray([m for m, _, _ in ctx.layout.base_size], np.float32))

    @ti.func
    def ghost_mass(self, i: ti.i32) -> ti.f32:
        """The mass a solid neighbour carries in liquid particle i's sums (Schechter & Bridson 2012:
        the ghost takes the liquid's mass). A split particle's ghost stays the unsplit particle's
        mass: the solid's sample spacing, hence the volume each solid particle stands for, does not
        shrink with the liquid particle (m_i would make a wall 3^l times too light at level l)."""
        m = self.ctx.state.mass[i]
        if ti.static(self.mixed):
            m = self.base_mass[self.ctx.state.object[i]]
        return m

    @ti.func
    def viscosity(self, obj: ti.i32, temperature: ti.f32) -> ti.f32:
        """μ(T): log-linear interpolation of the object's table, clamped at its ends (seed fig. 11)."""
        return self.viscosity_table.at(obj, temperature)
