"""Hostile shot files: each fault the bad-input sweep found, one focused test each.

Every bad shot must make `tallow check` (and `tallow run`) exit 2 with a message naming the file,
the key and what was expected, and leave nothing behind: not a cache, not a log folder.
"""

from __future__ import annotations

import copy
import math

import pytest
from shot_mutations import dump_toml

from pipeline.cli import main

NAN, INF = math.nan, math.inf


def base_shot() -> dict:
    """A small valid shot with a collider, a heat source and heat terms: the thing each test breaks."""
    return {
        "shot": {"name": "hostile", "frames": [1, 2]},
        "domain": {"min": [0.0, 0.0, 0.0], "max": [0.1, 0.1, 0.1], "walls": "none"},
        "objects": [
            {
                "name": "blob",
                "material": "paraffin",
                "shape": {"type": "sphere", "center": [0.05, 0.05, 0.05], "radius": 0.02},
                "spacing": 0.005,
                "temperature_c": 40.0,
                "material_overrides": {"conductivity": 0.3},
            }
        ],
        "colliders": [
            {
                "name": "plate",
                "shape": {"type": "box", "min": [0.0, 0.0, 0.0], "max": [0.1, 0.01, 0.1]},
                "temperature_c": 20.0,
                "conductivity": 1.0,
            }
        ],
        "heat_sources": [{"name": "flame", "position": [0.05, 0.09, 0.05], "power_w": 10.0, "radius": 0.004}],
        "solver": {"dt_max": 1.0e-3, "wcsph": {"sound_speed": 3.0}},
        "terms": {"conduction": {}, "radiation": {}, "emission": {"ambient_c": 20.0}, "viscosity": {}},
        "render": {"camera": {"position": [0.0, 0.07, 0.2], "look_at": [0.0, 0.04, 0.0]}},
    }


def set_key(raw: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(raw)
    node = out
    for el in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(el, {})
        else:
            node = node[el]
    node[path[-1]] = value
    return out


def key_of(path: tuple) -> str:
    out = ""
    for el in path:
        out += f"[{el}]" if isinstance(el, int) else ("." if out else "") + el
    return out


@pytest.fixture
def check(tmp_path, monkeypatch, capsys):
    """Write `raw` as a shot in an empty folder, run `tallow check` there; return (status, stderr)
    after asserting that nothing but the shot file is left in the folder."""
    monkeypatch.chdir(tmp_path)

    def run(raw: dict | str, name: str = "shot.toml", extra: tuple = ()) -> tuple[int, str, str]:
        path = tmp_path / name
        path.write_text(raw if isinstance(raw, str) else dump_toml(raw))
        before = {path, *(tmp_path / e for e in extra)}
        status = main(["check", str(path)])
        out = capsys.readouterr()
        left = sorted(str(p) for p in tmp_path.rglob("*") if p not in before)
        assert left == [], f"check wrote {left}"
        return status, out.err, str(path)

    return run


def assert_refused(result, key: str, *words: str) -> str:
    status, err, path = result
    assert status == 2, err
    lines = [line for line in err.splitlines() if line.startswith(f"bad  {path}: {key}")]
    assert lines, f"no problem names {key!r}:\n{err}"
    for w in words:
        assert any(w in line for line in lines), f"{w!r} not in {lines}"
    return "\n".join(lines)


def test_base_shot_is_good(check):
    status, err, _ = check(base_shot())
    assert status == 0, err


# ---------------------------------------------------------------- finite numbers
NON_FINITE = [
    ("domain", "min", 0),
    ("domain", "max", 2),
    ("objects", 0, "shape", "center", 1),
    ("objects", 0, "shape", "radius"),
    ("objects", 0, "temperature_c"),
    ("objects", 0, "velocity", 0),
    ("objects", 0, "material_overrides", "conductivity"),
    ("objects", 0, "material_overrides", "specific_heat"),
    ("objects", 0, "material_overrides", "viscosity_table", 0, 1),
    ("objects", 0, "material_overrides", "viscosity_table", 0, 0),
    ("colliders", 0, "shape", "min", 0),
    ("colliders", 0, "shape", "rotate_deg", 2),
    ("colliders", 0, "temperature_c"),
    ("colliders", 0, "conductivity"),
    ("heat_sources", 0, "position", 1),
    ("heat_sources", 0, "power_w"),
    ("solver", "dt_max"),
    ("solver", "gravity", 1),
    ("solver", "wcsph", "sound_speed"),
    ("render", "camera", "position", 2),
    ("render", "camera", "look_at", 0),
    ("render", "camera", "fov_deg"),
    ("render", "shading", "exposure"),
    ("export", "usd", "single_max_mb"),
    ("export", "vdb", "voxel_size"),
]


def _with_value(path: tuple, value) -> dict:
    raw = base_shot()
    if path[-2:] == ("viscosity_table", 0) or path[-3:-1] == ("viscosity_table", 0):
        raw = set_key(raw, path[:-2], [[20.0, 1.0], [60.0, 0.1]])
    elif isinstance(path[-1], int):  # a vector item: the rest of the vector stays valid
        raw = set_key(raw, path[:-1], [0.01, 0.02, 0.03])
    return set_key(raw, path, value)


@pytest.mark.parametrize("value", [NAN, INF, -INF], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("path", NON_FINITE, ids=key_of)
def test_non_finite_numbers_are_refused(check, path, value):
    assert_refused(check(_with_value(path, value)), key_of(path), "finite number")


# ---------------------------------------------------------------- temperatures >= 0 K
BELOW_ABSOLUTE_ZERO = [
    ("objects", 0, "temperature_c"),
    ("colliders", 0, "temperature_c"),
    ("objects", 0, "material_overrides", "melting_point_c"),
    ("objects", 0, "material_overrides", "flash_point_c"),
    ("objects", 0, "material_overrides", "viscosity_table", 0, 0),
    ("terms", "emission", "ambient_c"),
    ("render", "shading", "melting_point_c"),
]


@pytest.mark.parametrize("path", BELOW_ABSOLUTE_ZERO, ids=key_of)
def test_temperatures_below_absolute_zero_are_refused(check, path):
    assert_refused(check(_with_value(path, -300.0)), key_of(path), "-273.15", "-300")


def test_absolute_zero_itself_is_a_temperature(check):
    status, err, _ = check(_with_value(("colliders", 0, "temperature_c"), -273.15))
    assert status == 0, err


def test_material_points_name_both_values(check):
    raw = _with_value(("objects", 0, "material_overrides", "flash_point_c"), 10.0)
    assert_refused(check(raw), "objects[0].material_overrides", "flash_point_c above melting_point_c", "10 <= 55")


def test_every_preset_is_physical():
    from pipeline.shot import material_presets, resolve_material
    from pipeline.shot.model import MaterialOverrides

    for name in material_presets():
        mat = resolve_material(name, MaterialOverrides())
        assert mat.melting_point_c >= -273.15 and all(t >= -273.15 for t, _ in mat.viscosity_table), name
