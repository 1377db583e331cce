"""The term classes of the registry (`pipeline/shot/terms`, the one list of terms by name), in
the order their hooks run: by declared phase, then as listed there."""

from __future__ import annotations

import importlib

from pipeline.shot.terms import TERMS


def term_class(name: str) -> type:
    """The implementation of term `name`."""
    module, cls = TERMS[name].implementation.split(":")
    return getattr(importlib.import_module(f"{__package__}.{module}"), cls)


def selected_classes(names) -> list[tuple[str, type]]:
    """(name, class) of the selected terms in hook order."""
    wanted = set(names)
    listed = [n for n in TERMS if n in wanted]
    return sorted(((n, term_class(n)) for n in listed), key=lambda nc: nc[1].phase)  # stable within a phase
