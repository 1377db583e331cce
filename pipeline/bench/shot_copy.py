"""A shot written back with a change: the benchmarks' comparison runs (the same shot without
splitting, without flow control) and the tests' reduced variants. Asset paths (meshes, curve files) are made
absolute, as the copy lives elsewhere; the copy is refused unless it reads back as the same dict."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from pipeline.errors import BadInput


def _toml_key(key: str) -> str:
    return key if key and all(c.isalnum() or c in "_-" for c in key) else json.dumps(key)


def _toml_value(value) -> str:
    """One TOML value: a JSON string is a TOML basic string; lists and tables are written inline."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return (
            repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))
        )
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML form for {type(value).__name__}")


def dump_toml(table: dict, prefix: str = "", inline: bool = False) -> str:
    """A parsed shot (tomllib's dict) written back as TOML: plain keys first, then sub-tables, then
    arrays of tables; with `inline` (an array-of-tables entry: an object's shape, its overrides)
    sub-tables are inline, as the shipped shots write them. Comments and layout are lost;
    `tomllib.loads` gives the same dict back."""
    block = _is_tables if inline else lambda v: _is_table(v) or _is_tables(v)
    head = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items() if not block(v)]
    parts = ["\n".join(head)] if head else []
    for k, v in table.items():
        name = f"{prefix}{_toml_key(k)}"
        if _is_table(v) and not inline:
            body = dump_toml(v, name + ".").rstrip()
            parts.append(body if body.startswith("[") else f"[{name}]\n{body}".rstrip())  # no empty [terms]
        elif _is_tables(v):
            parts += [f"[[{name}]]\n{dump_toml(item, name + '.', inline=True)}".rstrip() for item in v]
    return "\n\n".join(parts) + "\n"


def _is_table(v) -> bool:
    return isinstance(v, dict)


def _is_tables(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(item, dict) for item in v)


def without_terms(shot_path: Path, folder: Path, terms: tuple[str, ...], tag: str, bench: str) -> Path:
    """A copy of the shot without its `[terms.<term>]` tables, written to `folder` as
    `<stem>_<tag>.toml`; `bench` names the command in messages."""

    def drop(raw: dict) -> None:
        for term in terms:
            raw.get("terms", {}).pop(term, None)

    return shot_variant(shot_path, folder, tag, bench, drop, "without " + ", ".join(f"[terms.{t}]" for t in terms))


def overrides_without(overrides, terms: tuple[str, ...]) -> list:
    """The `--set` changes that apply to a copy without the `[terms.<term>]` tables: a change inside
    a dropped table is left out (it would bring the table back)."""
    return [ov for ov in overrides if not (len(ov.key) >= 2 and ov.key[0] == "terms" and ov.key[1] in terms)]


def shot_variant(shot_path: Path, folder: Path, tag: str, bench: str, edit, what: str) -> Path:
    """A copy of the shot with `edit(raw)` applied to its parsed tables, written to `folder` as
    `<stem>_<tag>.toml`; `what` says what changed (in the copy's first line and in messages)."""
    raw = tomllib.loads(shot_path.read_text())
    edit(raw)
    for section in ("objects", "colliders"):
        for item in raw.get(section, []):
            shape = item.get("shape", {})
            if shape.get("type") == "mesh" and "path" in shape:
                shape["path"] = str((shot_path.parent / shape["path"]).resolve())
    for table in raw.get("terms", {}).values():  # flow-control curves drawn in files
        for curves in table.values() if isinstance(table, dict) else ():
            for curve in curves if isinstance(curves, list) else ():
                if isinstance(curve, dict) and "file" in curve:
                    curve["file"] = str((shot_path.parent / curve["file"]).resolve())
    try:
        text = dump_toml(raw)
    except TypeError as exc:  # a TOML date or time: no shot key takes one
        raise BadInput(f"{bench}: {shot_path}: {exc}") from None
    if tomllib.loads(text) != raw:  # the writer covers what shots use; never run a different shot
        raise BadInput(f"{bench}: could not write {shot_path} back as TOML {what}")
    out = folder / f"{shot_path.stem}_{tag}.toml"
    out.write_text(f"# {shot_path} {what}, written by `tallow {bench}`\n{text}")
    return out
