"""Validation cases (docs/validation.md): each builds its set-up as a shot file, loads it through the
normal shot path, runs the solver and measures its error against a reference no one here chose.

`registry.CASES` lists every case by name (flow.py, heat.py, stability.py hold them; common.py
what they share); `cli.run_cli` is `tallow validate`. The test suite runs the quick variants.
"""

from .common import CaseResult
from .registry import CASES, Case

__all__ = ["CASES", "Case", "CaseResult"]
