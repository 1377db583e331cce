"""What the validation cases share: the result row, the shot path a case's set-up goes through,
the liquid's arrays, physical constants."""

from __future__ import annotations

import tempfile
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pipeline.shot import load_shot

ROOT = Path(__file__).resolve().parents[2]  # the repository: shots/ lives here
WAX_SLOPE_CASE = Path(__file__).resolve().parent / "cases" / "wax_slope.toml"  # figs. 27-29, 4 mm
G = 9.81


@dataclass
class CaseResult:
    case: str
    metric: str
    error: float
    tolerance: float
    passed: bool
    particles: int
    wall_s: float
    details: dict = field(default_factory=dict)

    def public(self) -> dict:
        d = asdict(self)
        return {k: d[k] for k in ("case", "metric", "error", "tolerance", "passed", "particles", "wall_s")} | {
            "details": self.details
        }


def _shot(text: str, assets: dict | None = None):
    """The case's shot in a folder of its own; `assets`: file name -> a function that writes that
    file there (a mesh the shot names)."""
    folder = Path(tempfile.mkdtemp(prefix="tallow-validate-"))
    for name, write in (assets or {}).items():
        write(folder / name)
    path = folder / "case.toml"
    path.write_text(text)
    return load_shot(path)


_RECORDING: list[list] = []  # open `recording()` blocks: every simulation a case builds joins each


@contextmanager
def recording():
    """Collects the simulations the cases build inside the block (`tallow bench accuracy` reads
    their particle counts, substeps and substep clocks)."""
    sims: list = []
    _RECORDING.append(sims)
    try:
        yield sims
    finally:
        _RECORDING.remove(sims)


def _simulation(text: str, arch: str, assets: dict | None = None):
    from solver.simulate import Simulation

    sim = Simulation(_shot(text, assets), arch)
    for sims in _RECORDING:
        sims.append(sim)
    return sim


def _liquid(sim):
    s = sim.state
    phase = s.phase.to_numpy()[: s.n]
    mask = phase == 1
    return {
        "position": s.position.to_numpy()[: s.n][mask],
        "velocity": s.velocity.to_numpy()[: s.n][mask],
        "density": s.density.to_numpy()[: s.n][mask],
    }
