"""Shot profiles: named sets of changes in the shot file, one of which a run takes.

A shot that ships at two resolutions (a quick preview and the final) writes the final in its tables
and each other profile as a table of dotted keys, the `--set` syntax (pipeline/shot/overrides.py):

    [shot]
    profile = "final"          # the profile a run takes; the key is optional

    [profiles.preview]
    "objects.0.spacing" = 0.0025
    "render.output.resolution" = [640, 360]

`--set shot.profile=preview` (or `--profile preview`) switches, in any command and in a batch
wedge. The file's own `shot.profile` needs no table (`final` above: it changes nothing); any other
name must have one. The
profile's changes are applied before the command line's `--set`s, so those win; the `profiles`
tables themselves are dropped before validation, so a change to one profile leaves the others'
shot hash (and caches) alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .errors import ShotError, ShotProblem
from .overrides import Override, OverrideError, apply_overrides, parse_key


def other_profiles(raw: dict, overrides: Sequence[Override]) -> list[str]:
    """The names of the file's `[profiles.<name>]` tables other than the one a load with `overrides`
    takes (the last `--set shot.profile`, else the file's `shot.profile`): what `tallow check`
    validates besides it. Empty when `profiles` is not a table of tables (the load refuses that)."""
    profiles = raw.get("profiles", {})
    if not isinstance(profiles, dict) or any(not isinstance(v, dict) for v in profiles.values()):
        return []
    own = raw["shot"].get("profile") if isinstance(raw.get("shot"), dict) else None
    asked = next((ov for ov in reversed(overrides) if ov.key == ("shot", "profile")), None)
    chosen = asked.value if asked is not None else own
    return sorted(name for name in profiles if name != chosen)


def apply_profile(raw: dict, overrides: Sequence[Override], path: Path) -> tuple[dict, tuple[Override, ...]]:
    """The raw document without its `profiles` tables, the chosen profile's changes set; and those
    changes as overrides (for errors to name). The choice is the last `--set shot.profile`, else
    the file's `shot.profile`."""
    profiles = raw.get("profiles", {})
    if not isinstance(profiles, dict) or any(not isinstance(v, dict) for v in profiles.values()):
        raise ShotError([ShotProblem(path, "profiles", "tables of dotted keys ([profiles.preview])")])
    doc = {k: v for k, v in raw.items() if k != "profiles"}
    own = doc["shot"].get("profile") if isinstance(doc.get("shot"), dict) else None
    asked = next((ov for ov in reversed(overrides) if ov.key == ("shot", "profile")), None)
    chosen = asked.value if asked is not None else own
    names = sorted(set(profiles) | ({own} if isinstance(own, str) else set()))
    if asked is not None and chosen not in names:
        expected = f"one of {', '.join(names)}" if names else "a shot with [profiles.<name>] tables"
        raise ShotError([ShotProblem(path, f"shot.profile ({asked.described})", expected, repr(chosen))])
    if chosen not in profiles:
        return doc, ()
    changes, problems = [], []
    for key_text, value in profiles[chosen].items():
        try:
            key = parse_key(key_text)
        except OverrideError as exc:
            problems.append(ShotProblem(path, f'profiles.{chosen}."{key_text}"', str(exc)))
            continue
        if key[0] in ("profiles",) or key == ("shot", "profile"):
            problems.append(ShotProblem(path, f'profiles.{chosen}."{key_text}"', "a shot key outside [profiles]"))
            continue
        changes.append(Override(key, value, f'profiles.{chosen}."{key_text}"', origin=""))
    if problems:
        raise ShotError(problems)
    return apply_overrides(doc, changes, path), tuple(changes)
