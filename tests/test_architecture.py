"""The import contract: data flows shot -> solver -> cache -> render/export, never back."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imports_of(package: str) -> dict[str, set[str]]:
    out = {}
    for path in (ROOT / package.replace(".", "/")).rglob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module)
        out[str(path.relative_to(ROOT))] = names
    return out


def offenders(package, forbidden):
    return {
        f: sorted(
            n for n in names if n.split(".")[0] in forbidden or any(n.startswith(x + ".") or n == x for x in forbidden)
        )
        for f, names in imports_of(package).items()
        if any(n.split(".")[0] in forbidden or any(n.startswith(x + ".") or n == x for x in forbidden) for n in names)
    }


def test_render_never_imports_solver_or_taichi():
    assert offenders("render", {"solver", "taichi"}) == {}


def test_shot_and_cache_are_leaves():
    allowed = {"numpy", "pydantic", "__future__"} | set(sys.stdlib_module_names)
    for pkg in ("pipeline.shot", "pipeline.cache"):
        for f, names in imports_of(pkg).items():
            bad = {n for n in names if n.split(".")[0] not in allowed}
            assert not bad, f"{f} imports {bad}"


def test_solver_never_imports_render():
    assert offenders("solver", {"render", "moderngl", "pxr"}) == {}


def test_import_linter_contracts():
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.skip("import-linter not installed")
    proc = subprocess.run([str(exe)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_check_does_not_load_taichi():
    code = (
        "import sys; from pipeline.cli import main; main(['check', 'shots/wax_slope.toml']); "
        "assert 'taichi' not in sys.modules and 'moderngl' not in sys.modules, 'heavy import'"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
