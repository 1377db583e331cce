"""Regenerate the render-regression references: the only way they change.

    .venv/bin/python -m tests.render.regen            # all cases
    .venv/bin/python -m tests.render.regen hot_cold_pair

Look at the new PNGs in tests/render/refs/ before committing them."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import cases  # noqa: E402
from imagecompare import REFS  # noqa: E402
from PIL import Image  # noqa: E402


def render_case(gl, name: str, arrays):
    from render.output import to_8bit
    from render.stage import render_arrays

    result = render_arrays(gl, arrays, cases.case_spec(name), melt_by_object=cases.MELT_C, collider_objects={1})
    return to_8bit(result.beauty())


def main(argv: list[str]) -> int:
    from render.context import create_context

    names = argv or list(cases.CASES)
    gl = create_context()
    REFS.mkdir(parents=True, exist_ok=True)
    for name in names:
        with tempfile.TemporaryDirectory() as d:
            arrays = cases.write_case_cache(name, Path(d)).read(1)
        path = REFS / f"{name}.png"
        Image.fromarray(render_case(gl, name, arrays)).save(path)
        print(f"wrote {path} ({gl.describe()})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
