"""Why a run stops: a non-finite value or a runaway speed, named by frame, substep, particle id
and the term whose force contribution at that particle is largest (or non-finite)."""

from __future__ import annotations

import math

import numpy as np


class SimulationDiverged(RuntimeError):
    def __init__(self, frame: int, substep: int, particle_id: int, term: str, detail: str):
        self.frame, self.substep, self.particle_id, self.term = frame, substep, particle_id, term
        super().__init__(
            f"frame {frame}, substep {substep}, particle id {particle_id}: {detail} "
            f"(largest or non-finite contribution: term '{term}')"
        )


class TimeStepTooSmall(RuntimeError):
    pass


class CapacityExceeded(RuntimeError):
    """A part would add more particles than the run reserved room for (Part.max_dynamic)."""


class ParticleLeftDomain(RuntimeError):
    """A particle left the domain of a shot whose `[domain] outside = "stop"`."""


def left_domain_failure(frame: int, substep: int, i: int, count: int, state, grid) -> ParticleLeftDomain:
    x = [float(c) for c in state.position[i]]
    lo, hi = grid.box()
    box = " .. ".join("(" + ", ".join(f"{c:.4g}" for c in corner) + ")" for corner in (lo, hi))
    return ParticleLeftDomain(
        f"frame {frame}, substep {substep}, particle id {int(state.id[i])}: left the domain at "
        f"({x[0]:.4g}, {x[1]:.4g}, {x[2]:.4g}), outside {box} (the domain and its margin); {count} "
        f'particle(s) outside in all; [domain] outside = "remove" removes and counts them instead'
    )


def fastest_particle(state) -> int:
    """Index of the fastest dynamic particle (a non-finite speed counts as the fastest)."""
    v = state.velocity.to_numpy()[: state.n]
    speed = np.linalg.norm(v, axis=1)
    speed[: state.n_boundary] = 0
    return int(np.nanargmax(np.nan_to_num(speed, nan=np.inf)))


def diagnose(
    frame: int, substep: int, i: int, vmax: float, max_speed: float, state, scheme, terms
) -> SimulationDiverged:
    """The failure at particle index `i`: its density if that is not finite, else every force
    contribution at it (the pressure and each term with a pair force) and the largest named."""
    pid = int(state.id[i])
    rho = float(state.density[i])
    if not math.isfinite(rho):
        return SimulationDiverged(frame, substep, pid, "density", f"non-finite density {rho}")
    contributions = {"pressure": scheme.term_accel_at(i, scheme.pressure_pair)}
    for t in terms:
        if t.has("accel_pair"):
            contributions[t.name] = scheme.term_accel_at(i, t.accel_pair)
    mags = {k: float(np.linalg.norm(np.asarray(v))) for k, v in contributions.items()}
    worst = max(mags, key=lambda k: (not math.isfinite(mags[k]), mags[k]))
    detail = (
        f"speed {vmax:.3g} m/s exceeds solver.max_speed = {max_speed:g}"
        if math.isfinite(vmax)
        else "non-finite velocity"
    )
    return SimulationDiverged(
        frame, substep, pid, worst, detail + "; |a| by term: " + ", ".join(f"{k} {v:.3g}" for k, v in mags.items())
    )
