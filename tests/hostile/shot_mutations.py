"""Bad shots made from good ones, guided by the schema (pipeline/shot/model.py).

Each shipped shot's parsed TOML is walked next to the pydantic schema; every key path found there
(and every field of the schema the shot leaves at its default) is a place to break one thing:

- ``nan`` / ``inf``: a number becomes NaN, +inf or -inf;
- ``wrong_type``: a value becomes one of another TOML type (a number a string, a string an integer,
  a table or an array a scalar, a boolean a string);
- ``out_of_range``: a number goes past a bound the schema states (``gt``, ``ge``, ``lt``, ``le``), a
  temperature in °C (keys ending ``_c``, viscosity-table rows) below absolute zero, a string leaves
  its choices, pattern or length;
- ``unknown_key``: a table gets a key its model does not have;
- ``remove_required``: a required key is deleted;
- ``wrong_length``: a fixed-length array (a vector, a frame range) loses or gains an item;
- ``profile``: an entry of a `[profiles.<name>]` table (a dotted key and its value) becomes NaN,
  ±inf or a value of another type, or, for an array, its first item NaN; `tallow check` applies
  every profile, so the profile need not be the one chosen.

Every one of these must make `tallow check` exit 2 naming the file and the key path.
"""

from __future__ import annotations

import collections
import copy
import json
import math
import shutil
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from pydantic import BaseModel

from pipeline.shot.model import Shot

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "shots").glob("*.toml"))
KINDS = ("nan", "inf", "wrong_type", "out_of_range", "unknown_key", "remove_required", "wrong_length", "profile")
ABSOLUTE_ZERO_C = -273.15

KeyPath = tuple[str | int, ...]


# ---------------------------------------------------------------- TOML out
def dump_toml(raw: dict) -> str:
    """A parsed TOML document back to TOML: one `key = inline value` line per top-level key."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in raw.items())


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(type(v))


def key_str(path: KeyPath) -> str:
    """("objects", 0, "shape", "radius") -> "objects[0].shape.radius" (the form errors use)."""
    out = ""
    for el in path:
        out += f"[{el}]" if isinstance(el, int) else ("." if out else "") + el
    return out


def related(reported: str, mutated: str) -> bool:
    """A reported key names the mutated key path, or the table or array that holds it, or a key
    inside the mutated value."""
    if not reported or reported == "<root>":
        return False
    if reported == mutated or reported.endswith(f"({mutated})"):  # a profile's entry: key (profiles.p."k")
        return True
    return any(mutated.startswith(reported + sep) or reported.startswith(mutated + sep) for sep in ".[")


# ---------------------------------------------------------------- the schema along a key path
@dataclass(frozen=True)
class Leaf:
    """What the schema says about the value at one key path."""

    tp: object  # the annotation, Annotated and Optional stripped
    meta: tuple  # annotated-types constraints (Gt, Ge, Lt, Le, MinLen, MaxLen, pattern holders)
    required: bool = False


def _strip(tp, meta: list) -> object:
    """Annotated[...] and `X | None` off, collecting the constraints on the way."""
    while True:
        if typing.get_origin(tp) is typing.Annotated:
            base, *extras = typing.get_args(tp)
            for x in extras:
                meta.extend(getattr(x, "metadata", None) or ([x] if not hasattr(x, "metadata") else []))
            tp = base
            continue
        members = _members(tp)
        real = [m for m in members if m is not type(None)]
        if len(members) > 1 and len(real) == 1:
            tp = real[0]
            continue
        return tp


def _members(tp) -> list:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return list(typing.get_args(tp))
    return [tp]


def is_model(tp) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _pick_member(tp, node) -> object:
    """A union of models (a shape): the member the raw table's `type` tag names."""
    models = [_strip(m, []) for m in _members(tp)]
    models = [m for m in models if is_model(m)]
    if isinstance(node, dict):
        for m in models:
            tag = m.model_fields.get("type")
            if tag is not None and node.get("type") in typing.get_args(_strip(tag.annotation, [])):
                return m
    return None


def leaf_at(path: KeyPath, raw: dict) -> Leaf | None:
    """The schema of the value at `path` (None where the schema has no such key)."""
    tp: object = Shot
    meta: list = []
    required = False
    node: object = raw
    for el in path:
        meta = []
        tp = _strip(tp, meta)
        if not is_model(tp) and len(_members(tp)) > 1:
            tp = _pick_member(tp, node)
            if tp is None:
                return None
        if is_model(tp):
            if not isinstance(el, str) or el not in tp.model_fields:
                return None
            f = tp.model_fields[el]
            tp, meta, required = f.annotation, list(f.metadata), f.is_required()
        elif typing.get_origin(tp) is tuple and isinstance(el, int):
            args = typing.get_args(tp)
            if len(args) == 2 and args[1] is Ellipsis:
                tp = args[0]
            elif el < len(args):
                tp = args[el]
            else:
                return None
            required = False
        else:
            return None
        node = (
            node.get(el) if isinstance(node, dict) else node[el] if isinstance(node, list) and el < len(node) else None
        )
    tp = _strip(tp, meta)
    if not is_model(tp) and len(_members(tp)) > 1:
        tp = _pick_member(tp, node) or tp
    return Leaf(tp, tuple(meta), required)


def _default_json(value):
    if isinstance(value, BaseModel):
        return {}
    if isinstance(value, tuple):
        return [_default_json(v) for v in value]
    return value


# ---------------------------------------------------------------- places to break
@dataclass
class Places:
    """Every key path of one shot where each kind of mutation applies."""

    numbers: list[KeyPath] = field(default_factory=list)  # NaN / inf
    values: list[KeyPath] = field(default_factory=list)  # wrong type (leaves, arrays and tables)
    bounded: list[tuple[KeyPath, tuple]] = field(default_factory=list)  # out of range: (path, candidates)
    tables: list[KeyPath] = field(default_factory=list)  # unknown key
    required: list[KeyPath] = field(default_factory=list)  # remove
    fixed_arrays: list[tuple[KeyPath, int]] = field(default_factory=list)  # wrong length: (path, length)
    profile_entries: list[tuple[KeyPath, tuple]] = field(default_factory=list)  # (("profiles", p, key), bad values)


def out_of_range_values(path: KeyPath, leaf: Leaf) -> tuple:
    """Values past the schema's bounds for this key (empty where it states none)."""
    tp, out = leaf.tp, []
    name = next((el for el in reversed(path) if isinstance(el, str)), "")
    if tp in (int, float):
        for m in leaf.meta:
            for attr, sign, strict in (("gt", -1, True), ("ge", -1, False), ("lt", 1, True), ("le", 1, False)):
                bound = getattr(m, attr, None)
                if bound is None:
                    continue
                if tp is int:
                    out.append(int(bound) if strict else int(bound) + sign)
                else:
                    scale = max(1.0, abs(float(bound)))
                    out += [float(bound) + sign * d * scale for d in (1e-6, 0.5, 1e6)]
                    if strict:
                        out.append(float(bound))
        temperature = name.endswith("_c") or (len(path) >= 2 and path[-3:-2] == ("viscosity_table",) and path[-1] == 0)
        if tp is float and temperature:
            out += [ABSOLUTE_ZERO_C - 1e-6, -300.0, -1.0e6]
    elif typing.get_origin(tp) is Literal:
        out.append("no_such_choice")
    elif tp is str:
        for m in leaf.meta:
            if getattr(m, "min_length", None):
                out.append("")
            if getattr(m, "max_length", None):
                out.append("x" * (m.max_length + 1))
            if getattr(m, "pattern", None):
                out.append("has spaces and ! marks")
    return tuple(dict.fromkeys(out))


def places(raw: dict) -> Places:
    p = Places()
    _walk(raw, raw, (), p)
    for name, table in raw.get("profiles", {}).items():
        for key, value in table.items():
            bad = [math.nan, math.inf, -math.inf, wrong_type_value(value)]
            if isinstance(value, list) and value:
                bad.append([math.nan, *value[1:]])
            p.profile_entries.append((("profiles", name, key), tuple(bad)))
    return p


def _note_leaf(raw: dict, path: KeyPath, value, p: Places) -> None:
    leaf = leaf_at(path, raw)
    if leaf is None:
        return
    if isinstance(value, (int, float)) and not isinstance(value, bool) or (value is None and leaf.tp in (int, float)):
        p.numbers.append(path)
    bad = out_of_range_values(path, leaf)
    if bad:
        p.bounded.append((path, bad))


def _walk(raw: dict, node, path: KeyPath, p: Places) -> None:
    """Walk one value at `path` (present in the file, or None: left at the schema's default)."""
    leaf = leaf_at(path, raw) if path else Leaf(Shot, ())
    if leaf is None:
        return
    if path:
        p.values.append(path)
    tp = leaf.tp
    if is_model(tp):
        if node is None and any(f.is_required() for f in tp.model_fields.values()):
            return  # an absent optional table whose model has required keys: leave it out
        p.tables.append(path)
        for name, f in tp.model_fields.items():
            sub = path + (name,)
            present = isinstance(node, dict) and name in node
            if present and f.is_required():
                p.required.append(sub)
            if present:
                _walk(raw, node[name], sub, p)
            else:
                default = None if f.is_required() else f.get_default(call_default_factory=True)
                _walk_default(raw, sub, default, p)
        return
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        fixed = not (len(args) == 2 and args[1] is Ellipsis)
        if isinstance(node, list):
            if fixed:
                p.fixed_arrays.append((path, len(node)))
            for i, item in enumerate(node):
                _walk(raw, item, path + (i,), p)
        return
    _note_leaf(raw, path, node, p)


def _walk_default(raw: dict, path: KeyPath, default, p: Places) -> None:
    """A key the shot leaves out: break it as if it were written with its default value."""
    leaf = leaf_at(path, raw)
    if leaf is None:
        return
    tp = leaf.tp
    if is_model(tp):
        _walk(raw, None, path, p)
        return
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        fixed = not (len(args) == 2 and args[1] is Ellipsis)
        if fixed and isinstance(default, tuple) and all(isinstance(v, (int, float)) for v in default):
            p.values.append(path)
            p.fixed_arrays.append((path, len(default)))
            for i in range(len(default)):
                _note_leaf(raw, path + (i,), default[i], p)
        return
    p.values.append(path)
    _note_leaf(raw, path, default, p)


# ---------------------------------------------------------------- applying one mutation
def materialize(raw: dict, path: KeyPath) -> None:
    """Create the tables and arrays on the way to `path` from the schema's defaults."""
    node = raw
    for depth, el in enumerate(path[:-1]):
        if isinstance(node, dict) and el not in node:
            leaf = leaf_at(path[: depth + 1], raw)
            if leaf is not None and typing.get_origin(leaf.tp) is tuple:
                parent = leaf_at(path[:depth], raw)
                model = parent.tp if parent and is_model(parent.tp) else None
                default = model.model_fields[el].get_default(call_default_factory=True) if model else None
                node[el] = _default_json(default) if isinstance(default, tuple) else []
            else:
                node[el] = {}
        node = node[el]


def get(raw, path: KeyPath):
    for el in path:
        raw = raw[el]
    return raw


def set_at(raw: dict, path: KeyPath, value) -> None:
    materialize(raw, path)
    get(raw, path[:-1])[path[-1]] = value


def wrong_type_value(value):
    if isinstance(value, bool):
        return "true"
    if isinstance(value, (int, float)) or value is None:
        return "1.0"
    if isinstance(value, str):
        return 7
    if isinstance(value, (dict, list)):
        return "a string"
    raise TypeError(type(value))


@dataclass(frozen=True)
class Mutation:
    shot: Path
    kind: str
    path: KeyPath
    value: object
    raw: dict = field(repr=False, compare=False)

    @property
    def key(self) -> str:
        if self.kind == "profile":  # how check names a profile's entry: profiles.preview."objects.0.spacing"
            return f'profiles.{self.path[1]}."{self.path[2]}"'
        return key_str(self.path)

    def describe(self) -> str:
        return f"{self.shot.name}: {self.kind} {self.key} = {self.value!r}"


def mutate(shot: Path, raw: dict, kind: str, path: KeyPath, choice) -> Mutation:
    """Apply one mutation to a copy of `raw`; `choice` is the value (or its selector) drawn for it."""
    out = copy.deepcopy(raw)
    if kind == "profile":
        out[path[0]][path[1]][path[2]] = choice
        value = choice
    elif kind in ("nan", "inf", "out_of_range"):
        set_at(out, path, choice)
        value = choice
    elif kind == "wrong_type":
        materialize(out, path)
        parent = get(out, path[:-1])
        current = parent[path[-1]] if (isinstance(parent, dict) and path[-1] in parent) else None
        if current is None:
            current = _default_json(_schema_default(out, path))
        value = wrong_type_value(current)
        parent[path[-1]] = value
    elif kind == "unknown_key":
        materialize(out, path + ("_",))
        table = get(out, path) if path else out
        leaf = leaf_at(path, out) if path else Leaf(Shot, ())
        taken = set(leaf.tp.model_fields) | set(table)
        name = next(n for n in choice if n not in taken)
        table[name] = 1
        path, value = path + (name,), 1
    elif kind == "remove_required":
        del get(out, path[:-1])[path[-1]]
        value = None
    elif kind == "wrong_length":
        materialize(out, path + (0,))
        parent = get(out, path[:-1])
        arr = parent.get(path[-1]) if isinstance(parent, dict) else parent[path[-1]]
        if arr is None:
            arr = _default_json(_schema_default(out, path))
            parent[path[-1]] = arr
        if choice == "shorter":
            arr.pop()
        else:
            arr.append(arr[-1] if arr else 0.0)
        value = list(arr)
    else:
        raise ValueError(kind)
    return Mutation(shot, kind, path, value, out)


def _schema_default(raw: dict, path: KeyPath):
    parent = leaf_at(path[:-1], raw) if len(path) > 1 else Leaf(Shot, ())
    if parent is None or not is_model(parent.tp):
        return None
    f = parent.tp.model_fields.get(path[-1])
    return None if f is None or f.is_required() else f.get_default(call_default_factory=True)


@dataclass(frozen=True)
class ShippedShot:
    path: Path
    raw: dict
    places: Places


def shipped() -> list[ShippedShot]:
    out = []
    for path in SHIPPED:
        with path.open("rb") as f:
            raw = tomllib.load(f)
        out.append(ShippedShot(path, raw, places(raw)))
    return out


# ---------------------------------------------------------------- running `tallow check` on one
@dataclass(frozen=True)
class Outcome:
    status: int
    stderr: str
    keys: tuple[str, ...]  # the key of each `bad` line
    written: tuple[str, ...]  # what appeared in the working folder besides the shot file


def run_check(mutation: Mutation, folder: Path) -> Outcome:
    """Write the mutated shot into the empty `folder`, run `tallow check` on it there (in process),
    and see what it says and what it leaves behind."""
    import contextlib
    import io

    from pipeline.cli import main

    shot = folder / mutation.shot.name
    shot.write_text(dump_toml(mutation.raw))
    curves = mutation.shot.parent / "curves"  # the curve files shots name: a mutation elsewhere in a
    if curves.is_dir():  # contour table must not be hidden behind a missing file
        shutil.copytree(curves, folder / "curves")
    before = set(folder.rglob("*"))
    err, out = io.StringIO(), io.StringIO()
    with contextlib.chdir(folder), contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            status = main(["check", str(shot)])
        except SystemExit as exc:  # argparse
            status = exc.code
    prefix = f"bad  {shot}: "
    keys = tuple(
        line[len(prefix) :].split(": ", 1)[0] for line in err.getvalue().splitlines() if line.startswith(prefix)
    )
    written = tuple(sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p not in before))
    return Outcome(status, err.getvalue(), keys, written)


def all_mutations(shots: list[ShippedShot] | None = None):
    """Every mutation the places allow (the exhaustive sweep; the property test draws from these)."""
    for s in shots or shipped():
        p = s.places
        for path in p.numbers:
            yield mutate(s.path, s.raw, "nan", path, math.nan)
            for v in (math.inf, -math.inf):
                yield mutate(s.path, s.raw, "inf", path, v)
        for path in p.values:
            yield mutate(s.path, s.raw, "wrong_type", path, None)
        for path, bad in p.bounded:
            for v in bad:
                yield mutate(s.path, s.raw, "out_of_range", path, v)
        for path in p.tables:
            yield mutate(s.path, s.raw, "unknown_key", path, UNKNOWN_KEYS)
        for path in p.required:
            yield mutate(s.path, s.raw, "remove_required", path, None)
        for path, _ in p.fixed_arrays:
            for v in ("shorter", "longer"):
                yield mutate(s.path, s.raw, "wrong_length", path, v)
        for path, bad in p.profile_entries:
            for v in bad:
                yield mutate(s.path, s.raw, "profile", path, v)


UNKNOWN_KEYS = ("bogus", "radius", "temperature", "spacing_m", "Name", "colour")


def sweep(kinds: typing.Sequence[str] = KINDS) -> tuple[collections.Counter, collections.Counter, list[str]]:
    """Every mutation of the kinds through `tallow check`, judged as the property test judges one:
    (refused per kind, tried per kind, a description of each one not refused properly)."""
    import tempfile

    refused, tried, bad = collections.Counter(), collections.Counter(), []
    for m in all_mutations():
        if m.kind not in kinds:
            continue
        tried[m.kind] += 1
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            outcome = run_check(m, folder)
            named = f"bad  {folder / m.shot.name}: " in outcome.stderr
        ok = (
            outcome.status == 2
            and named
            and any(related(k, m.key) for k in outcome.keys)
            and outcome.written == ()
            and "Traceback" not in outcome.stderr
        )
        if ok:
            refused[m.kind] += 1
        else:
            bad.append(f"{m.describe()}: status {outcome.status}")
    return refused, tried, bad


if __name__ == "__main__":  # the exhaustive sweep: .venv/bin/python tests/hostile/shot_mutations.py [KIND...]
    import logging
    import sys

    logging.disable(logging.WARNING)
    chosen = tuple(sys.argv[1:]) or KINDS
    refused, tried, bad = sweep(chosen)
    for kind in chosen:
        print(f"{kind:>16}: {refused[kind]:>6} of {tried[kind]:>6} refused")
    print(f"{'all':>16}: {sum(refused.values()):>6} of {sum(tried.values()):>6} refused")
    for line in bad:
        print("not refused:", line)
    sys.exit(1 if bad else 0)
