"""The frame loop: shot -> particles -> substeps with adaptive dt -> cache frames.

dt is the smallest limit that the scheme and the enabled terms report (CFL, force, viscous...),
capped by solver.dt_max and split evenly so that every frame ends exactly on its time. A
non-finite value or a runaway speed stops the run with a diagnosis: frame, substep, particle id
and the term that produced it. A resumed run starts from the cache's last complete frame and
continues exactly as the uninterrupted run would (the frame holds the whole restart state: the
particles, the terms' and the scheme's cached attributes, their counters, and the step
controller's limits for the next substep, which the terms measured during the last one).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from pipeline import __version__
from pipeline.cache import CORE_ATTRIBUTES, Attribute, CacheReader, CacheWriter, Manifest
from pipeline.shot import LoadedShot, ShotError, ShotProblem

from . import runtime

log = logging.getLogger("tallow")
CELSIUS = 273.15

# attributes the solver adds to the core contract (restart state)
SOLVER_ATTRIBUTES = (
    Attribute("normal", "float32", (3,), "1", "outward colour-field normal of solid particles (0 for liquid)"),
    Attribute("depth", "float32", (), "m", "distance of a solid particle below its surface (0 for liquid)"),
)
# attributes that terms add to the cache (restart state a term owns)
TERM_ATTRIBUTES: dict[str, tuple[Attribute, ...]] = {}
# what the heat terms add (any of them): the enthalpy is the restart state behind temperature
HEAT_ATTRIBUTES = (
    Attribute("enthalpy", "float64", (), "J/kg",
              "specific enthalpy from the solid at its melting point (latent heat included)"),
)


class SimulationDiverged(RuntimeError):
    def __init__(self, frame: int, substep: int, particle_id: int, term: str, detail: str):
        self.frame, self.substep, self.particle_id, self.term = frame, substep, particle_id, term
        super().__init__(f"frame {frame}, substep {substep}, particle id {particle_id}: {detail} "
                         f"(largest or non-finite contribution: term '{term}')")


class TimeStepTooSmall(RuntimeError):
    pass


@dataclass
class Layout:
    arrays: dict  # cache attribute -> numpy array, boundary particles first
    n_boundary: int
    objects: list  # manifest objects: [{"name", "kind", "material"}]
    rest_density: list  # per object index
    friction: list
    viscosity_tables: list  # per object index, [(T_K, mu), ...]
    min_spacing: float
    max_h: float


# ---------------------------------------------------------------- particles from the shot
def build_layout(shot: LoadedShot) -> Layout:
    from . import seeding

    spec = shot.spec
    sol = spec.solver
    ghost_friction = spec.terms.ghost.friction if spec.terms.ghost is not None else 0.0
    objects, rest, friction, tables = [], [], [], []
    dyn: list[dict] = []
    min_spacing = min(o.spacing for o in spec.objects)
    max_h = sol.support_factor * max(o.spacing for o in spec.objects)
    meshes = {}
    for section, items in (("objects", spec.objects), ("colliders", spec.colliders)):
        for i, item in enumerate(items):
            if item.shape.type == "mesh":
                meshes[(section, i)] = seeding.load_mesh(item.shape, shot.asset(f"{section}[{i}].shape.path"))

    for i, obj in enumerate(spec.objects):
        mat = shot.materials[obj.name]
        s = obj.spacing
        pts = seeding.sample_solid(obj.shape, s, meshes.get(("objects", i)), anchor=spec.domain.min)
        for c, col in enumerate(spec.colliders):  # no object particle inside a collider
            if len(pts):
                pts = pts[seeding.signed_distance(col.shape, pts, meshes.get(("colliders", c))) > s / 2]
        if len(pts) == 0:
            raise ShotError([ShotProblem(shot.path, f"objects[{i}].shape",
                                         f"a shape that holds at least one particle at spacing {s}")])
        h = sol.support_factor * s
        mass = mat.density / seeding.lattice_density_sum(sol.kernel, s, h)
        liquid = obj.phase == "liquid" or (obj.phase == "auto" and obj.temperature_c >= mat.melting_point_c)
        depth = np.maximum(-seeding.signed_distance(obj.shape, pts, meshes.get(("objects", i))), 0.0)
        dyn.append(dict(position=pts, velocity=np.broadcast_to(obj.velocity, pts.shape), mass=mass, h=h,
                        radius=s / 2, temperature=obj.temperature_c + CELSIUS, phase=1 if liquid else 0,
                        object=len(objects), depth=0.0 if liquid else depth))
        objects.append({"name": obj.name, "kind": "object", "material": mat.name})
        rest.append(mat.density)
        friction.append(ghost_friction)
        tables.append([(t + CELSIUS, mu) for t, mu in mat.viscosity_table])

    ref = spec.objects[0]
    ref_density = shot.materials[ref.name].density
    bnd: list[dict] = []
    for c, col in enumerate(spec.colliders):
        s = col.spacing or min_spacing
        thickness = (col.layers * s) if col.layers else max_h
        pts = seeding.sample_shell(col.shape, s, thickness, meshes.get(("colliders", c)))
        depth = np.maximum(-seeding.signed_distance(col.shape, pts, meshes.get(("colliders", c))), 0.0)
        bnd.append(dict(position=pts, depth=depth, h=sol.support_factor * s, radius=s / 2,
                        temperature=col.temperature_c + CELSIUS, object=len(objects), spacing=s))
        objects.append({"name": col.name, "kind": "collider", "material": ""})
        rest.append(ref_density)
        friction.append(col.friction if col.friction is not None else ghost_friction)
        tables.append([(293.15, 1.0)])
    if spec.domain.walls == "particles":
        pts = seeding.sample_walls(spec.domain.min, spec.domain.max, min_spacing, max_h,
                                   spec.domain.open_top, spec.domain.periodic)
        bnd.append(dict(position=pts, depth=seeding.outside_distance(spec.domain.min, spec.domain.max, pts,
                                                                      spec.domain.periodic),
                        h=sol.support_factor * min_spacing, radius=min_spacing / 2,
                        temperature=293.15, object=len(objects), spacing=min_spacing))
        objects.append({"name": "domain_walls", "kind": "collider", "material": ""})
        rest.append(ref_density)
        friction.append(ghost_friction)
        tables.append([(293.15, 1.0)])

    def stack(groups, phase_of, mass_of):
        n = sum(len(g["position"]) for g in groups)
        out = {a.name: np.zeros((n, *a.shape), a.dtype) for a in CORE_ATTRIBUTES + SOLVER_ATTRIBUTES}
        k = 0
        for g in groups:
            m = len(g["position"])
            sl = slice(k, k + m)
            out["position"][sl] = g["position"]
            out["velocity"][sl] = g.get("velocity", 0.0)
            out["mass"][sl] = mass_of(g)
            out["h"][sl] = g["h"]
            out["radius"][sl] = g["radius"]
            out["density"][sl] = rest[g["object"]]
            out["temperature"][sl] = g["temperature"]
            out["phase"][sl] = phase_of(g)
            out["object"][sl] = g["object"]
            out["depth"][sl] = g.get("depth", 0.0)
            k += m
        return out

    d = stack(dyn, lambda g: g["phase"], lambda g: g["mass"])
    b = stack(bnd, lambda g: 2, lambda g: ref_density * g["spacing"] ** 3)
    b = _sort_by_cell(b, max_h)
    arrays = {k: np.concatenate([b[k], d[k]]) for k in d}
    nb = len(b["id"])
    arrays["id"] = np.concatenate([np.arange(len(d["id"]), len(d["id"]) + nb), np.arange(len(d["id"]))]).astype(np.int64)
    return Layout(arrays=arrays, n_boundary=nb, objects=objects, rest_density=rest, friction=friction,
                  viscosity_tables=tables, min_spacing=min_spacing, max_h=max_h)


def _sort_by_cell(arrays: dict, cell: float) -> dict:
    if len(arrays["id"]) == 0:
        return arrays
    c = np.floor((arrays["position"] - arrays["position"].min(0)) / cell).astype(np.int64)
    order = np.lexsort((c[:, 2], c[:, 1], c[:, 0]))
    return {k: v[order] for k, v in arrays.items()}


def solid_normals(arrays: dict, support: float, period=None) -> np.ndarray:
    """Colour-field normals of every non-liquid particle, per object (each solid on its own)."""
    from .seeding import colour_field_normals

    normals = np.zeros_like(arrays["position"])
    solid = arrays["phase"] != 1
    for obj in np.unique(arrays["object"][solid]):
        idx = np.nonzero(solid & (arrays["object"] == obj))[0]
        normals[idx] = colour_field_normals(arrays["position"][idx].astype(np.float64), support, period)
    return normals.astype(np.float32)


# ---------------------------------------------------------------- the simulation
class Simulation:
    """Owns the Taichi state, grid, terms and scheme of one shot."""

    def __init__(self, shot: LoadedShot, arch: str = "cpu", restart: tuple[dict, dict] | None = None):
        from .context import Context, ObjectTables
        from .kernels import KernelSet
        from .neighbors import NeighborGrid
        from .schemes.registry import SCHEMES
        from .state import ParticleState
        from .terms.registry import ORDER, TERMS, declared_fields
        from .thermal import HEAT_TERMS, SURFACE_TERMS, HeatBudget, ThermalTables, thermal_rows

        self.arch = runtime.init(arch)
        self.shot = shot
        spec = shot.spec
        sol = spec.solver
        self.layout = build_layout(shot)
        arrays, meta = (self.layout.arrays, {}) if restart is None else restart
        n_boundary = int(np.count_nonzero(arrays["phase"] == 2))
        self.selected = [t for t in ORDER if getattr(spec.terms, t) is not None]
        self.thermal = any(t in HEAT_TERMS for t in self.selected)
        scheme_cls = SCHEMES[sol.scheme]
        cached = {a.name: a.dtype for a in HEAT_ATTRIBUTES} if self.thermal else {}
        cached |= {a.name: a.dtype for a in getattr(scheme_cls, "restart_attributes", ())}
        self.state = ParticleState(len(arrays["id"]), {**declared_fields(self.selected),
                                                       **getattr(scheme_cls, "fields", {})}, cached)
        if not arrays["normal"].any():
            period = [float(b - a) if p else 0.0 for a, b, p in zip(spec.domain.min, spec.domain.max, spec.domain.periodic)]
            arrays = dict(arrays, normal=solid_normals(arrays, self.layout.max_h, period))
        self.state.load(arrays, n_boundary)

        dmin, dmax = np.asarray(spec.domain.min), np.asarray(spec.domain.max)
        periodic = np.asarray(spec.domain.periodic)
        short = [a for a in range(3) if periodic[a] and dmax[a] - dmin[a] < 2.5 * self.layout.max_h]
        if short:  # the cell stencil would visit one cell twice
            raise ShotError([ShotProblem(shot.path, "domain.periodic",
                                         f"periodic axes at least 2.5 kernel supports long ({2.5 * self.layout.max_h:g} m)",
                                         f"axis {'xyz'[short[0]]} is {dmax[short[0]] - dmin[short[0]]:g} m")])
        pad = np.where(periodic, 0.0, 2 * self.layout.max_h + self.layout.min_spacing)
        h = arrays["h"]
        changes_h = any(getattr(TERMS[t], "changes_h", False) for t in self.selected)
        self.grid = NeighborGrid(self.state, dmin - pad, (dmax - dmin) + 2 * pad, self.layout.max_h,
                                 periodic=tuple(periodic), max_neighbors=sol.max_neighbors,
                                 uniform_h=bool(np.all(h == np.float32(self.layout.max_h))) and not changes_h,
                                 kernel_values=any(getattr(TERMS[t], "reads_kernel_values", False) for t in self.selected))
        tables = ObjectTables(self.layout.rest_density, self.layout.friction, self.layout.viscosity_tables)
        self.ctx = Context(state=self.state, grid=self.grid, kernels=KernelSet(sol.kernel), tables=tables,
                           solver=sol, selected=tuple(self.selected), min_spacing=self.layout.min_spacing,
                           max_h=self.layout.max_h, objects=tuple(self.layout.objects),
                           materials=tuple(shot.materials.get(o["name"]) if o["kind"] == "object" else None
                                           for o in self.layout.objects),
                           rest=self.layout.arrays)
        if self.thermal:
            em = spec.terms.emission
            self.ctx.thermal = HeatBudget(
                self.ctx, ThermalTables(thermal_rows(self.layout, shot)),
                latent=spec.terms.phase_change is not None and spec.terms.phase_change.latent_heat,
                sources=spec.heat_sources, surface=any(t in SURFACE_TERMS for t in self.selected),
                area_model=em.area if em is not None else "particle",
                surface_threshold=em.surface_threshold if em is not None else 0.95,
                max_step_k=sol.max_temperature_step)
            if restart is None or "enthalpy" not in arrays:
                self.ctx.thermal.init_enthalpy()
            self.ctx.thermal.energy_in[None] = float(meta.get("heat_energy_in_j", 0.0))
        self.terms = [TERMS[name](getattr(spec.terms, name), self.ctx) for name in self.selected]
        self.phase_change = next((t for t in self.terms if t.name == "phase_change"), None)
        if self.phase_change is not None:
            self.phase_change.restore(meta)
        self.sound_speed = self._sound_speed()
        self.scheme = scheme_cls(getattr(sol, sol.scheme), self.ctx, self.terms, sound_speed=self.sound_speed,
                                 cfl=sol.cfl, force_factor=sol.force_factor)
        if hasattr(self.scheme, "restore"):
            self.scheme.restore(meta)
        self.time = float(meta.get("time", 0.0))
        self.substeps = int(meta.get("substeps", 0))
        # the first substep after a resume takes the limits the uninterrupted run would have taken
        # (measured in its last substep; a fresh prime would measure them one move later)
        self._resume_limits = [tuple(x) for x in meta["next_dt_limits"]] if "next_dt_limits" in meta else None
        self.reorder_every = sol.reorder_every
        self._threads = runtime.loop_threads()
        self._primed = False

    def _sound_speed(self) -> float:
        spec = self.shot.spec
        if spec.solver.scheme != "wcsph":  # incompressible schemes need none
            return 0.0
        if spec.solver.wcsph.sound_speed is not None:
            return spec.solver.wcsph.sound_speed
        g = float(np.linalg.norm(spec.solver.gravity))
        liquid = self.layout.arrays["phase"] == 1
        if spec.terms.phase_change is not None:  # any object particle may melt and fall
            liquid = self.layout.arrays["phase"] != 2
        pos = self.layout.arrays["position"]
        height = float(pos[liquid, 1].max() - spec.domain.min[1]) if liquid.any() else 0.0
        speed = max(math.sqrt(2 * g * max(height, 0.0)),
                    float(np.linalg.norm(self.layout.arrays["velocity"], axis=1).max(initial=0.0)))
        if speed <= 0:
            raise ShotError([ShotProblem(self.shot.path, "solver.wcsph.sound_speed",
                                         "a sound speed in m/s (no gravity or initial speed to derive it from)")])
        return 10.0 * speed

    # ------------------------------------------------------------ stepping
    def persistent_fields(self) -> list:
        s = self.state
        names = ["position", "velocity", "mass", "h", "radius", "density", "temperature", "phase",
                 "split_level", "object", "id", "normal", "depth", "pressure", "accel"] + s.extra
        return [getattr(s, n) for n in names]

    def dt_limits(self) -> list[tuple[float, str]]:
        limits = self.scheme.dt_limits()
        for t in self.terms:
            limits.append(t.dt_limit())
        limits.append((self.shot.spec.solver.dt_max, "dt_max"))
        return limits

    def advance_to(self, t_end: float, frame: int) -> int:
        """Substeps until `t_end`; returns how many."""
        sol = self.shot.spec.solver
        count = 0
        self.state.choose_loop_order(self._threads)  # at each frame's start: the same in a resumed run
        if not self._primed:
            self.scheme.prime()
            self._primed = True
        while t_end - self.time > 1e-12:
            limits = self.dt_limits() if self._resume_limits is None else self._resume_limits
            self._resume_limits = None
            dt, reason = min(limits)
            remaining = t_end - self.time
            if dt < sol.dt_min:
                raise TimeStepTooSmall(f"frame {frame}: the time step {dt:.3g} s limited by '{reason}' is "
                                       f"below solver.dt_min = {sol.dt_min:g} s")
            steps = max(1, math.ceil(remaining / dt - 1e-9))
            dt = remaining / steps
            if self.reorder_every and self.substeps % self.reorder_every == 0:
                self.grid.reorder(self.persistent_fields())
                self.state.choose_loop_order(self._threads)
            self.scheme.substep(dt)
            self.substeps += 1
            count += 1
            self.time = self.time + dt if steps > 1 else t_end
            self.scheme.measure()
            self._check(frame)
        return count

    def _check(self, frame: int) -> None:
        stats = self.scheme.last_stats
        vmax = stats.max_speed
        if stats.bad_particle >= 0 or vmax > self.shot.spec.solver.max_speed or not math.isfinite(vmax):
            i = stats.bad_particle if stats.bad_particle >= 0 else self._fastest()
            raise self._diagnose(frame, i, vmax)

    def _fastest(self) -> int:
        v = self.state.velocity.to_numpy()[: self.state.n]
        speed = np.linalg.norm(v, axis=1)
        speed[: self.state.n_boundary] = 0
        return int(np.nanargmax(np.nan_to_num(speed, nan=np.inf)))

    def _diagnose(self, frame: int, i: int, vmax: float) -> SimulationDiverged:
        pid = int(self.state.id[i])
        rho = float(self.state.density[i])
        if not math.isfinite(rho):
            return SimulationDiverged(frame, self.substeps, pid, "density", f"non-finite density {rho}")
        contributions = {"pressure": self.scheme.term_accel_at(i, self.scheme.pressure_pair)}
        for t in self.terms:
            if t.has("accel_pair"):
                contributions[t.name] = self.scheme.term_accel_at(i, t.accel_pair)
        mags = {k: float(np.linalg.norm(np.asarray(v))) for k, v in contributions.items()}
        worst = max(mags, key=lambda k: (not math.isfinite(mags[k]), mags[k]))
        detail = (f"speed {vmax:.3g} m/s exceeds solver.max_speed = {self.shot.spec.solver.max_speed:g}"
                  if math.isfinite(vmax) else "non-finite velocity")
        return SimulationDiverged(frame, self.substeps, pid, worst,
                                  detail + "; |a| by term: " + ", ".join(f"{k} {v:.3g}" for k, v in mags.items()))

    # ------------------------------------------------------------ output
    def attributes(self) -> tuple[Attribute, ...]:
        extra = tuple(a for t in self.selected for a in TERM_ATTRIBUTES.get(t, ()))
        if self.thermal:
            extra += HEAT_ATTRIBUTES
        extra += tuple(getattr(self.scheme, "restart_attributes", ()))
        return CORE_ATTRIBUTES + SOLVER_ATTRIBUTES + extra

    def set_temperature(self, kelvin) -> None:
        """Initial condition for the dynamic particles (K, in state order), enthalpy to match."""
        if not self.thermal:
            raise RuntimeError("set_temperature needs a heat term")
        self.ctx.thermal.set_temperature(np.asarray(kelvin, np.float32))

    def heat_stats(self) -> dict:
        out = {}
        if self.thermal:
            out["heat_energy_in_j"] = float(self.ctx.thermal.energy_in[None])
        if self.phase_change is not None:
            out["phase_change"] = self.phase_change.stats()
        return out

    def frame_arrays(self) -> dict:
        return self.state.to_numpy()

    def frame_meta(self) -> dict:
        meta = {"time": self.time, "substeps": self.substeps, "arch": self.arch,
                "sound_speed": self.sound_speed} | self.heat_stats()
        if self._primed:  # the limits the next substep will take (the scheme notes its own step: first)
            meta["next_dt_limits"] = [[float(d), r] for d, r in self.dt_limits() if math.isfinite(d)]
        if hasattr(self.scheme, "restart_meta"):
            meta |= self.scheme.restart_meta()
        return meta

    def solver_settings(self) -> dict:
        spec = self.shot.spec
        return {"scheme": spec.solver.scheme, "kernel": spec.solver.kernel, "sound_speed": self.sound_speed,
                "support_factor": spec.solver.support_factor, "terms": {
                    t: getattr(spec.terms, t).model_dump(mode="json") for t in self.selected},
                "particles": self.state.n, "boundary_particles": self.state.n_boundary,
                "solver": spec.solver.model_dump(mode="json")}


# ---------------------------------------------------------------- the stage
def simulate_stage(shot: LoadedShot, dirs, options) -> dict:
    from pipeline.stages import RunFailure

    spec = shot.spec
    start, end = spec.shot.frames[0], options.frames[1]
    fps = spec.shot.fps
    restart, first = None, start
    if options.resume and (dirs.cache / "manifest.json").exists():
        reader = CacheReader(dirs.cache)
        if reader.manifest.shot_hash != shot.hash:
            from pipeline.cache import CacheError

            raise CacheError(f"{dirs.cache}: --resume needs a cache of this shot version (hash differs)")
        last = reader.last_complete_frame()
        if last is not None:
            with reader.frame(last) as f:
                restart = (f.arrays(), f.meta)
            first = last
    sim = Simulation(shot, options.arch, restart=restart)
    manifest = Manifest(shot_name=shot.name, shot_hash=shot.hash, code_version=__version__, fps=fps,
                        frame_start=start, frame_end=spec.shot.frames[1], attributes=sim.attributes(),
                        solver=sim.solver_settings(), objects=sim.layout.objects)
    writer = CacheWriter(dirs.cache, manifest, overwrite=options.overwrite, resume=restart is not None)
    if restart is None:
        writer.write_frame(start, sim.frame_arrays(), sim.frame_meta())
    else:
        writer.drop_frames_after(first)
        log.info("resuming from frame %d (t = %.4f s, substep %d)", first, sim.time, sim.substeps)
    total = end - first
    t0 = time.perf_counter()
    particle_steps = 0
    try:
        for k, frame in enumerate(range(first + 1, end + 1), start=1):
            steps = sim.advance_to((frame - start) / fps, frame)
            particle_steps += steps * sim.state.n_dynamic
            writer.write_frame(frame, sim.frame_arrays(), sim.frame_meta())
            if options.progress:
                options.progress("simulate", k, total, f"substeps {steps}")
    except (SimulationDiverged, TimeStepTooSmall) as exc:
        writer.finalize("failed", {"error": str(exc)})
        raise RunFailure(str(exc)) from None
    wall = time.perf_counter() - t0
    stats = {"particles": sim.state.n_dynamic, "boundary_particles": sim.state.n_boundary,
             "substeps": sim.substeps, "simulated_s": sim.time, "loop_wall_s": round(wall, 3),
             "particle_steps_per_s": round(particle_steps / wall) if wall > 0 else None} | sim.heat_stats()
    if sim.phase_change is not None:
        pc = sim.phase_change.stats()
        log.info("phase change: %d melted, %d set, %d evaporated (%.4g kg removed, %.4g J of enthalpy)",
                 pc["melted"], pc["solidified"], pc["evaporated"], pc["removed_mass_kg"], pc["removed_enthalpy_j"])
    writer.finalize("complete" if end == spec.shot.frames[1] else "partial", stats)
    return stats
