"""`--set KEY=VALUE`: a change made to a shot's raw TOML document before it is validated.

KEY is a dotted path through the shot file's tables and arrays of tables: `terms.ghost.friction`,
`objects.0.temperature_c` (also written `objects[0].temperature_c`). VALUE is a TOML value, read
by tomllib as the right-hand side of `key = VALUE`: `0.3`, `true`, `[1001, 1012]`, `"cubic"`,
`{ friction = 0.3 }`; a bare word (`cubic`) is taken as a string. The changed document then goes
through the same pydantic models as the file, so a value the file could not hold is refused the
same way, and the shot hash (computed from the validated spec) covers the change.

A missing table on the way is created (under `terms` that switches the term on, as writing its
table in the file would); an array index must exist.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .errors import ShotError, ShotProblem

_PART = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*|\d+")
_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")
_NOT_STRINGS = {"true", "false", "inf", "nan"}


class OverrideError(ValueError):
    """A `--set` or `--wedge` argument that is not KEY=VALUE with a readable key and value."""


@dataclass(frozen=True)
class Override:
    """One `--set`: the key path (str table keys, int array indices), the parsed value, the text."""

    key: tuple[str | int, ...]
    value: object
    text: str
    origin: str = "--set"  # where it came from, for errors ("" when the text says it: a profile entry)

    @property
    def described(self) -> str:
        return f"{self.origin} {self.text}" if self.origin else self.text

    @property
    def key_text(self) -> str:
        """The key as shot errors write it: `objects[0].temperature_c`."""
        return format_key(self.key)


def format_key(key: Sequence[str | int]) -> str:
    out = ""
    for part in key:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + part
    return out


def parse_key(text: str) -> tuple[str | int, ...]:
    """`objects.0.temperature_c` or `objects[0].temperature_c` -> ("objects", 0, "temperature_c")."""
    dotted = re.sub(r"\[(\d+)\]", r".\1", text.strip())
    parts = dotted.split(".")
    if not text.strip() or any(not _PART.fullmatch(p) for p in parts):
        raise OverrideError(
            f"key {text!r}: expected a dotted shot key such as terms.ghost.friction or objects.0.temperature_c"
        )
    if parts[0].isdigit():
        raise OverrideError(f"key {text!r}: expected a table name first (shot, domain, objects, terms, ...)")
    return tuple(int(p) if p.isdigit() else p for p in parts)


def parse_value(key: str, text: str) -> object:
    """A TOML value (what may stand right of `=` in a TOML file); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        word = text.strip()
        if _BARE_WORD.fullmatch(word) and word.lower() not in _NOT_STRINGS:
            return word
        raise OverrideError(
            f'{key}: value {text!r} is not a TOML value ({exc}); expected e.g. 0.3, true, [1001, 1012] or "a string"'
        ) from None


def parse_override(text: str) -> Override:
    """`KEY=VALUE` -> Override; OverrideError naming the key (or the whole argument) otherwise."""
    key_text, sep, value_text = text.partition("=")
    if not sep:
        raise OverrideError(f"{text!r}: expected KEY=VALUE (e.g. terms.ghost.friction=0.3)")
    key = parse_key(key_text)
    if not value_text.strip():
        raise OverrideError(f"{format_key(key)}: expected a value after '=', got nothing")
    return Override(key, parse_value(format_key(key), value_text), text)


def split_values(text: str) -> list[str]:
    """`0.1,0.2,[1,2]` -> ["0.1", "0.2", "[1,2]"]: commas inside brackets, braces or quotes stay."""
    values, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            values.append(text[start:i])
            start = i + 1
    values.append(text[start:])
    return [v.strip() for v in values]


def apply_overrides(raw: dict, overrides: Sequence[Override], path: Path) -> dict:
    """A copy of the raw document with every override set, in order; ShotError naming the key when
    a step of its path is not a table or an existing array item."""
    doc = copy.deepcopy(raw)
    problems = []
    for ov in overrides:
        problem = _set(doc, ov)
        if problem is not None:
            problems.append(ShotProblem(path, f"{ov.key_text} ({ov.described})", problem))
    if problems:
        raise ShotError(problems)
    return doc


def _set(doc: dict, ov: Override) -> str | None:
    node: object = doc
    for depth, part in enumerate(ov.key[:-1]):  # every step but the last
        child = _child(node, part, format_key(ov.key[:depth]) or "the shot", format_key(ov.key[: depth + 1]))
        if isinstance(child, str):
            return child
        if child is None:  # a table the file leaves out
            child = {}
            node[part] = child
        node = child
    last = ov.key[-1]
    where = format_key(ov.key[:-1]) or "the shot"
    if isinstance(node, dict) and isinstance(last, str):
        node[last] = ov.value
    elif isinstance(node, list) and isinstance(last, int):
        if last >= len(node):
            return f"an index below {len(node)} ({where} has {len(node)} item(s))"
        node[last] = ov.value
    elif isinstance(node, list):
        return f"an array index after {where}, such as {where}.0 ({where} is {_kind(node)})"
    else:
        return f"a key name after {where}, not an index ({where} is a table)"
    return None


def _child(node: object, part: str | int, parent: str, here: str) -> object:
    """The next step down, None for a missing table, or a string saying what is wrong."""
    if isinstance(node, dict):
        if isinstance(part, int):
            return f"a key name after {parent}, not an index ({parent} is a table)"
        child = node.get(part)
    elif isinstance(node, list):
        if not isinstance(part, int):
            return f"an array index after {parent}, such as {parent}.0 ({parent} is {_kind(node)})"
        if part >= len(node):
            return f"an index below {len(node)} ({parent} has {len(node)} item(s))"
        child = node[part]
    else:
        return f"a path through tables and arrays ({parent} is {_kind(node)})"
    if child is not None and not isinstance(child, dict | list):
        return f"a path through tables and arrays ({here} is {_kind(child)})"
    return child


def _kind(value: object) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"an array of {len(value)} item(s)"
    return f"the value {value!r}"


def mark_overridden(error: ShotError, overrides: Sequence[Override]) -> ShotError:
    """The same problems, those at or under an overridden key saying where the value came from."""
    if not overrides:
        return error
    marked = []
    for p in error.problems:
        for ov in overrides:
            k = ov.key_text
            if p.key == k or p.key.startswith((k + ".", k + "[")):
                p = ShotProblem(p.file, f"{p.key} ({ov.described})", p.expected, p.got)
                break
        marked.append(p)
    return ShotError(marked)
