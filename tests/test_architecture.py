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


# the one heavy import a leaf may make, inside a function only: USD curve files (flow control) are
# read at check time, and only a shot naming one pays for pxr
LAZY_IN_LEAVES = {"pipeline/shot/curves.py": {"pxr"}}


def test_shot_and_cache_are_leaves():
    allowed = {"numpy", "pydantic", "__future__"} | set(sys.stdlib_module_names)
    for pkg in ("pipeline.shot", "pipeline.cache"):
        for f, names in imports_of(pkg).items():
            ok = allowed | LAZY_IN_LEAVES.get(f, set())
            bad = {n for n in names if n.split(".")[0] not in ok}
            assert not bad, f"{f} imports {bad}"


def test_lazy_leaf_imports_stay_inside_functions():
    for f, lazy in LAZY_IN_LEAVES.items():
        tree = ast.parse((ROOT / f).read_text())
        top = set()
        module_level = [n for n in tree.body if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        for node in module_level:  # TYPE_CHECKING blocks too: ruff may move those imports out
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import):
                    top |= {a.name.split(".")[0] for a in sub.names}
                elif isinstance(sub, ast.ImportFrom) and sub.module and sub.level == 0:
                    top.add(sub.module.split(".")[0])
        assert not top & lazy, f"{f} imports {top & lazy} at module level"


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
        "assert 'taichi' not in sys.modules and 'moderngl' not in sys.modules, 'heavy import'; "
        "assert 'pxr' not in sys.modules, 'pxr without a USD curve'"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


# one-off builds over large grids, which stay on the thread pool (solver/loops.py)
POOL_ONLY = {"solver/collider_map.py", "solver/wall_map.py"}
# ti.funcs whose loops are outermost where their kernels call them
OUTERMOST_FUNCS = {"_residual", "_correct", "_particle_velocities", "_place"}


def _outermost_loops(body):
    """(loop, statement before it) for each loop that Taichi runs as a kernel's outermost: not
    inside another loop, looking through `ti.static` loops and `if ti.static(...)` blocks."""
    prev = None
    for stmt in body:
        if isinstance(stmt, ast.For | ast.If):
            head = stmt.iter if isinstance(stmt, ast.For) else stmt.test
            static = isinstance(head, ast.Call) and ast.unparse(head.func) == "ti.static"
            if static:
                yield from _outermost_loops(stmt.body)
                yield from _outermost_loops(stmt.orelse)
            elif isinstance(stmt, ast.For):
                yield stmt, prev
        prev = stmt


def test_every_outermost_solver_loop_says_where_it_runs():
    """Each outermost loop of a solver kernel is preceded by its ti.loop_config (serialize=
    loops.inline, or serialize=True where it must run in order): a loop without one would pay the
    thread pool's hand-off in every small shot."""
    missing = []
    for path in sorted((ROOT / "solver").rglob("*.py")):
        rel = str(path.relative_to(ROOT))
        if rel in POOL_ONLY:
            continue
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, ast.FunctionDef):
                continue
            kernel = any(ast.unparse(d).endswith("ti.kernel") for d in fn.decorator_list)
            if not (kernel or fn.name in OUTERMOST_FUNCS):
                continue
            for loop, prev in _outermost_loops(fn.body):
                if prev is None or "ti.loop_config(serialize=" not in ast.unparse(prev):
                    missing.append(f"{rel}:{loop.lineno} ({fn.name})")
    assert missing == []
