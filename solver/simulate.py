"""The frame loop: substeps with adaptive dt until each frame's time, then a cache frame.

dt is the smallest limit that the scheme and the parts report (CFL, force, viscous, heating...),
capped by solver.dt_max and split evenly so that every frame ends exactly on its time. A
non-finite value or a runaway speed stops the run with a diagnosis (solver/diagnosis.py). A
resumed run starts from the cache's last complete frame and continues exactly as the
uninterrupted run would: the frame holds the whole restart state (the particles, the parts'
cached attributes and restart meta, and the step controller's limits for the next substep,
which the parts measured during the last one).
"""

from __future__ import annotations

import collections
import logging
import math
import time

from pipeline import __version__
from pipeline.cache import CacheReader, CacheWriter, Manifest, WriteFailed
from pipeline.errors import RunFailure
from pipeline.shot import LoadedShot

from . import runtime
from .assembly import assemble
from .contract import cache_attributes
from .diagnosis import (
    CapacityExceeded,
    ParticleLeftDomain,
    SimulationDiverged,
    TimeStepTooSmall,
    diagnose,
    fastest_particle,
    left_domain_failure,
)
from .neighbors import NeighborOverflow

log = logging.getLogger("tallow")
__all__ = [
    "CapacityExceeded",
    "ParticleLeftDomain",
    "Simulation",
    "SimulationDiverged",
    "TimeStepTooSmall",
    "simulate_stage",
]


class SubstepClock:
    """Wall seconds of a simulation's substeps. The first compiles its kernels, so the cost of the
    run is the mean of the others times their count (what `tallow bench accuracy` plots)."""

    def __init__(self):
        self.count, self.first_s, self.rest_s = 0, 0.0, 0.0

    def add(self, seconds: float) -> None:
        if self.count == 0:
            self.first_s = seconds
        else:
            self.rest_s += seconds
        self.count += 1

    @property
    def rest_count(self) -> int:
        return max(self.count - 1, 0)

    def per_substep(self) -> float:
        return self.rest_s / self.rest_count if self.rest_count else self.first_s

    def run_s(self) -> float:
        """The run's substep seconds with the first (compiling) substep costed at the others' mean."""
        return self.per_substep() * self.count


class Simulation:
    """One shot's simulation: its assembled parts and the frame loop."""

    def __init__(self, shot: LoadedShot, arch: str = "cpu", restart: tuple[dict, dict] | None = None):
        parts = assemble(shot, arch, restart)
        self.shot = shot
        self.arch = parts.arch
        self.layout, self.state, self.grid, self.ctx = parts.layout, parts.state, parts.grid, parts.ctx
        self.terms, self.parts, self.scheme = parts.terms, parts.parts, parts.scheme
        self.sound_speed = parts.sound_speed
        self.selected = list(self.ctx.selected)
        meta = {} if restart is None else restart[1]
        self.time = float(meta.get("time", 0.0))
        self.substeps = int(meta.get("substeps", 0))
        self.left_domain = int(meta.get("left_domain", 0))  # particles removed outside the domain so far
        # the first substep after a resume takes the limits the uninterrupted run would have taken
        # (measured in its last substep; a fresh prime would measure them one move later)
        self._resume_limits = [tuple(x) for x in meta["next_dt_limits"]] if "next_dt_limits" in meta else None
        self._resume_heat = [tuple(x) for x in meta["next_heat_limits"]] if "next_heat_limits" in meta else None
        self.reorder_every = shot.spec.solver.reorder_every
        self._threads = runtime.loop_threads()
        self._primed = False
        self.clock = SubstepClock()

    def term(self, name: str):
        """The selected term `name`, or None."""
        return next((t for t in self.terms if t.name == name), None)

    def service(self, service_cls):
        """The shared service of this class if a part requested it, else None."""
        return self.ctx.service(service_cls)

    # ------------------------------------------------------------ stepping
    def persistent_fields(self) -> list:
        s = self.state
        names = [
            "position",
            "velocity",
            "mass",
            "h",
            "radius",
            "density",
            "temperature",
            "phase",
            "split_level",
            "object",
            "id",
            "normal",
            "depth",
            "pressure",
            "accel",
        ] + s.extra
        return [getattr(s, n) for n in names]

    def dt_limits(self) -> list[tuple[float, str]]:
        """The next substep's limits: the scheme's and every part's, or, with the heat clock, all but
        the heat parts' (those bound the heat step: `heat_limits`)."""
        clocked = self.scheme.heat_clocked
        limits = self.scheme.dt_limits()
        limits += [p.dt_limit() for p in self.parts if not (clocked and p.on_heat_clock)]
        limits.append((self.shot.spec.solver.dt_max, "dt_max"))
        return limits

    def heat_limits(self) -> list[tuple[float, str]]:
        """The next heat step's limits ([solver] heat_step = "own")."""
        return [p.dt_limit() for p in self.parts if p.on_heat_clock] + [(self.shot.spec.solver.dt_max, "dt_max")]

    def _heat_step(self, t_end: float, frame: int) -> float:
        """Start a heat step here: its end, the next heat step's limits split evenly to the frame's end."""
        limits = self.heat_limits() if self._resume_heat is None else self._resume_heat
        self._resume_heat = None
        dt, reason = min(limits)
        if dt < self.shot.spec.solver.dt_min:
            raise TimeStepTooSmall(
                f"frame {frame}: the heat step {dt:.3g} s limited by '{reason}' is "
                f"below solver.dt_min = {self.shot.spec.solver.dt_min:g} s"
            )
        steps = _even_steps(t_end - self.time, dt)
        end = self.time + (t_end - self.time) / steps if steps > 1 else t_end
        self.scheme.heat_dt = end - self.time
        self.binding_limits[f"heat:{reason}"] += 1
        return end

    def advance_to(self, t_end: float, frame: int) -> int:
        """Substeps until `t_end`; returns how many."""
        sol = self.shot.spec.solver
        count = 0
        self.binding_limits = collections.Counter()  # this frame's substeps by the limit that set their dt
        self.state.choose_loop_order(self._threads)  # at each frame's start: the same in a resumed run
        self.grid.invalidate()  # and a fresh cell search (with a Verlet skin)
        if not self._primed:
            self.scheme.prime()
            self._primed = True
        for part in self.parts:
            if part.has("begin_frame"):
                part.begin_frame()
        clocked = self.scheme.heat_clocked
        heat_end = self.time  # with the heat clock, each frame's first substep starts a heat step
        while t_end - self.time > 1e-12:
            horizon = t_end
            if clocked:
                if heat_end - self.time <= 1e-12:
                    heat_end = self._heat_step(t_end, frame)
                else:
                    self.scheme.heat_dt = None
                horizon = heat_end
            limits = self.dt_limits() if self._resume_limits is None else self._resume_limits
            self._resume_limits = None
            dt, reason = min(limits)
            self.binding_limits[reason] += 1
            remaining = horizon - self.time
            if dt < sol.dt_min:
                raise TimeStepTooSmall(
                    f"frame {frame}: the time step {dt:.3g} s limited by '{reason}' is "
                    f"below solver.dt_min = {sol.dt_min:g} s"
                )
            steps = _even_steps(remaining, dt)
            dt = remaining / steps
            if self.reorder_every and self.substeps % self.reorder_every == 0:
                self.grid.reorder(self.persistent_fields())
                self.state.choose_loop_order(self._threads)
            started = time.perf_counter()
            try:
                self.scheme.substep(dt)
            except (CapacityExceeded, NeighborOverflow) as exc:
                raise type(exc)(f"frame {frame}, substep {self.substeps + 1}: {exc}") from None
            self.substeps += 1
            count += 1
            self.time = self.time + dt if steps > 1 else horizon
            self.scheme.measure()
            self._check(frame)
            self.clock.add(time.perf_counter() - started)
        return count

    def _check(self, frame: int) -> None:
        stats = self.scheme.last_stats
        if stats.outside and stats.bad_particle < 0:
            if self.shot.spec.domain.outside == "stop":
                raise left_domain_failure(
                    frame, self.substeps, stats.outside_particle, stats.outside, self.state, self.grid
                )
            self._remove_outside(frame)
            stats = self.scheme.measure()  # the step controller's v_max and a_max without them
        vmax = stats.max_speed
        max_speed = self.shot.spec.solver.max_speed
        if stats.bad_particle >= 0 or vmax > max_speed or not math.isfinite(vmax):
            i = stats.bad_particle if stats.bad_particle >= 0 else fastest_particle(self.state)
            raise diagnose(frame, self.substeps, i, vmax, max_speed, self.state, self.scheme, self.terms)

    def _remove_outside(self, frame: int) -> None:
        """Drop the dynamic particles outside the grid's box (they would be clamped into its edge
        cells); survivors keep their order and ids. Counted in the stats and the frame meta."""
        self.grid.mark_inside(self.state.mask)
        removed = self.state.compact(self.state.mask)
        self.left_domain += removed
        log.warning(
            "frame %d, substep %d: %d particle(s) left the domain and were removed (%d so far)",
            frame,
            self.substeps,
            removed,
            self.left_domain,
        )

    # ------------------------------------------------------------ output
    def _stateful(self) -> list:
        """Services and terms whose restart meta and stats the frames carry (the scheme's go last)."""
        return [*self.ctx.services.values(), *self.terms]

    def attributes(self):
        return cache_attributes([*self.ctx.services.values(), *self.terms, self.scheme])

    def set_temperature(self, kelvin) -> None:
        """Initial condition for the dynamic particles (K, in state order), enthalpy to match."""
        from .services.heat_budget import HeatBudget

        budget = self.service(HeatBudget)
        if budget is None:
            raise RuntimeError("set_temperature needs a heat term")
        budget.set_temperature(kelvin)

    def stats(self) -> dict:
        """What the parts report for the run so far (heat energy in, phase-change counts...)."""
        out: dict = {}
        for p in self._stateful():
            out |= p.stats()
        return out | {"left_domain": self.left_domain}

    def controls(self) -> list[dict]:
        """The flow-control curves as the run uses them (the manifest's `controls`)."""
        return [c for t in self.terms for c in t.manifest_controls()]

    def frame_arrays(self) -> dict:
        return self.state.to_numpy()

    def frame_meta(self) -> dict:
        meta = {"time": self.time, "substeps": self.substeps, "arch": self.arch, "sound_speed": self.sound_speed}
        for p in self._stateful():
            meta |= p.restart_meta()
        if self.left_domain:
            meta["left_domain"] = self.left_domain
        if self._primed:  # the limits the next substep will take (the scheme notes its own step: first)
            meta["next_dt_limits"] = [[float(d), r] for d, r in self.dt_limits() if math.isfinite(d)]
            if self.scheme.heat_clocked:
                meta["next_heat_limits"] = [[float(d), r] for d, r in self.heat_limits() if math.isfinite(d)]
        meta |= self.scheme.restart_meta()
        return meta

    def solver_settings(self) -> dict:
        spec = self.shot.spec
        return {
            "scheme": spec.solver.scheme,
            "kernel": spec.solver.kernel,
            "sound_speed": self.sound_speed,
            "support_factor": spec.solver.support_factor,
            "terms": {t: getattr(spec.terms, t).model_dump(mode="json") for t in self.selected},
            "particles": self.state.n,
            "boundary_particles": self.state.n_boundary,
            "solver": spec.solver.model_dump(mode="json"),
        }


# ---------------------------------------------------------------- the stage
def _stopped_writing(writer: CacheWriter, frame: int, exc: WriteFailed) -> str:
    """The run stopped because frame `frame` could not be written: the manifest records where (status
    "failed", `stats.stopped`); the message says so, or that the manifest could not be written either."""
    stopped = {"frame": frame, "last_frame_written": frame - 1}
    text = f"frame {frame}: {exc}; frames up to {frame - 1} are in the cache"
    try:
        writer.finalize("failed", {"error": str(exc), "stopped": stopped})
    except WriteFailed as again:
        return f"{text}; the manifest could not be updated either ({again})"
    return f"{text} and its manifest says where the run stopped; free space, then run again with --resume"


def _even_steps(span: float, dt: float) -> int:
    """How many equal steps of at most `dt` cover `span` (so a frame or heat step ends on its time)."""
    return max(1, math.ceil(span / dt - 1e-9))


def simulate_stage(shot: LoadedShot, dirs, options) -> dict:
    spec = shot.spec
    start, end = spec.shot.frames[0], options.frames[1]
    fps = spec.shot.fps
    restart, first = None, start
    if options.resume and (dirs.cache / "manifest.json").exists():
        reader = CacheReader(dirs.cache)
        if reader.manifest.shot_hash != shot.hash:
            from pipeline.cache import CacheError

            raise CacheError(f"{dirs.cache}: --resume needs a cache of this shot version (hash differs)")
        # the last frame of the unbroken run of valid frames: a missing or damaged frame ends it,
        # and everything after it is simulated again (the frames there are dropped below)
        from pipeline.cache import DamagedFrame

        last = reader.last_complete_frame()
        after = start if last is None else last + 1
        stop = reader.check(after) if after <= spec.shot.frames[1] else None
        if not isinstance(stop, DamagedFrame):
            stop = None  # missing: an interrupted run, nothing to report
        while last is not None:
            try:  # a member failing its CRC shows only on a full read: fall back past it too
                with reader.frame(last) as f:
                    restart = (f.arrays(), f.meta)
                first = last
                break
            except DamagedFrame as exc:
                stop, last = exc, (last - 1 if last > start else None)
        if stop is not None:
            log.warning(
                "resume: %s; resuming from %s, the frames after it are simulated again",
                stop,
                f"frame {first}" if restart is not None else "the start",
            )
        elif restart is None:
            log.warning("resume: %s holds no valid frame %d; simulating from the start", dirs.cache, start)
    sim = Simulation(shot, options.arch, restart=restart)
    manifest = Manifest(
        shot_name=shot.name,
        shot_hash=shot.hash,
        code_version=__version__,
        fps=fps,
        frame_start=start,
        frame_end=spec.shot.frames[1],
        attributes=sim.attributes(),
        solver=sim.solver_settings(),
        objects=sim.layout.objects,
        controls=sim.controls(),
    )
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
                bound = ", ".join(f"{r} {c}" for r, c in sim.binding_limits.most_common())
                options.progress("simulate", k, total, f"substeps {steps} ({bound})")
    except (SimulationDiverged, TimeStepTooSmall, ParticleLeftDomain, CapacityExceeded, NeighborOverflow) as exc:
        writer.finalize("failed", {"error": str(exc)})
        raise RunFailure(str(exc)) from None
    except WriteFailed as exc:  # a full or read-only disk: the frames before it stay, --resume goes on
        raise RunFailure(_stopped_writing(writer, frame, exc)) from None
    wall = time.perf_counter() - t0
    stats = {
        "particles": sim.state.n_dynamic,
        "boundary_particles": sim.state.n_boundary,
        "substeps": sim.substeps,
        "simulated_s": sim.time,
        "loop_wall_s": round(wall, 3),
        "particle_steps_per_s": round(particle_steps / wall) if wall > 0 else None,
    } | sim.stats()
    if sim.grid.has_skin:
        log.info(
            "neighbour lists: %d cell searches for %d builds (Verlet skin %.2f h)",
            sim.grid.searches,
            sim.grid.builds,
            sim.grid.skin,
        )
    phase_change = sim.term("phase_change")
    if phase_change is not None:
        pc = phase_change.summary()
        log.info(
            "phase change: %d melted, %d set, %d evaporated (%.4g kg removed, %.4g J of enthalpy)",
            pc["melted"],
            pc["solidified"],
            pc["evaporated"],
            pc["removed_mass_kg"],
            pc["removed_enthalpy_j"],
        )
    writer.finalize("complete" if end == spec.shot.frames[1] else "partial", stats)
    return stats
