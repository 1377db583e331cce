"""`--set KEY=VALUE`: parsing, applying to the raw shot before validation, and the errors (exit 2,
naming the key, nothing written)."""

from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.shot import ShotError, load_shot
from pipeline.shot.overrides import OverrideError, parse_override, split_values

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("terms.ghost.friction=0.3", ("terms", "ghost", "friction"), 0.3),
        ("objects.0.spacing=0.01", ("objects", 0, "spacing"), 0.01),
        ("objects[0].spacing=0.01", ("objects", 0, "spacing"), 0.01),
        ("shot.frames=[1001, 1003]", ("shot", "frames"), [1001, 1003]),
        ("solver.kernel=cubic", ("solver", "kernel"), "cubic"),  # a bare word is a string
        ('shot.name="a b"', ("shot", "name"), "a b"),
        ("render.enabled=true", ("render", "enabled"), True),
        ("terms.xsph={ epsilon = 0.1 }", ("terms", "xsph"), {"epsilon": 0.1}),
    ],
)
def test_parse_override_reads_dotted_keys_and_toml_values(text, key, value):
    ov = parse_override(text)
    assert ov.key == key and ov.value == value and type(ov.value) is type(value)


@pytest.mark.parametrize(
    "text, names",
    [
        ("terms.ghost.friction", "expected KEY=VALUE"),
        ("=0.3", "key ''"),
        ("terms..friction=1", "terms..friction"),
        ("0.spacing=1", "a table name first"),
        ("terms.ghost.friction=", "terms.ghost.friction: expected a value"),
        ("shot.frames=[1001,", "shot.frames: value '[1001,' is not a TOML value"),
        ("solver.kernel=true false", "solver.kernel"),
    ],
)
def test_parse_override_refuses_bad_text_naming_it(text, names):
    with pytest.raises(OverrideError, match=None) as info:
        parse_override(text)
    assert names in str(info.value)


def test_split_values_keeps_commas_inside_arrays_and_strings():
    assert split_values('0.1, [1,2],"a,b" ,{x = 1, y = 2}') == ["0.1", "[1,2]", '"a,b"', "{x = 1, y = 2}"]


def test_override_changes_the_spec_and_the_hash():
    base = load_shot(TINY)
    changed = load_shot(TINY, [parse_override("terms.ghost.friction=0.25"), parse_override("objects.0.spacing=0.01")])
    assert changed.spec.terms.ghost.friction == 0.25 and changed.spec.objects[0].spacing == 0.01
    assert changed.hash != base.hash
    # the file's own value set again: the same shot, the same hash (the hash covers the spec)
    assert load_shot(TINY, [parse_override("terms.ghost.friction=0.5")]).hash == base.hash
    assert base.spec.terms.ghost.friction == 0.5


def test_override_can_fill_a_default_and_create_a_table():
    shot = load_shot(TINY, [parse_override("render.camera.fov_deg=30.0")])  # [render.camera] is not in the file
    assert shot.spec.render.camera.fov_deg == 30.0


@pytest.mark.parametrize(
    "text, key, expected",
    [
        (
            "terms.viscosity.viscosity=-1",
            "terms.viscosity.viscosity (--set terms.viscosity.viscosity=-1)",
            "greater than 0",
        ),
        ("terms.ghost.frictin=0.3", "terms.ghost.frictin (--set terms.ghost.frictin=0.3)", "no such key"),
        ("objects.3.spacing=0.01", "objects[3].spacing (--set objects.3.spacing=0.01)", "an index below 1"),
        ("shot.name.first=1", "shot.name.first (--set shot.name.first=1)", "shot.name is the value 'tiny_drop'"),
        ("objects.name=1", "objects.name (--set objects.name=1)", "an array index after objects"),
        ("solver.kernel=quintic", "solver.kernel (--set solver.kernel=quintic)", "'mcg03' or 'cubic'"),
    ],
)
def test_bad_override_is_a_shot_error_naming_key_and_set(text, key, expected):
    with pytest.raises(ShotError) as info:
        load_shot(TINY, [parse_override(text)])
    [problem] = info.value.problems
    assert problem.key == key and expected in problem.expected + str(problem.got)
    assert problem.file == TINY


def test_check_with_a_bad_set_exits_2_naming_the_key(capsys):
    assert main(["check", str(TINY), "--set", "terms.ghost.friction=-2"]) == 2
    err = capsys.readouterr().err
    assert "terms.ghost.friction (--set terms.ghost.friction=-2)" in err and str(TINY) in err


def test_check_with_a_good_set_passes(capsys):
    assert main(["check", str(TINY), "--set", "terms.ghost.friction=0.2"]) == 0
    assert "ok" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv_set, names",
    [
        ("terms.nope.x=1", "terms.nope"),  # validation: an unknown term
        ("objects.0.spacing=-0.01", "objects[0].spacing"),
    ],
)
def test_run_with_a_bad_set_exits_2_and_writes_nothing(tmp_path, capsys, argv_set, names):
    out = tmp_path / "run"
    assert main(["run", str(TINY), "--set", argv_set, "--out", str(out)]) == 2
    assert names in capsys.readouterr().err
    assert not out.exists()


def test_unreadable_set_is_an_argument_error_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as info:
        main(["run", str(TINY), "--set", "terms.ghost.friction", "--out", str(out)])
    assert info.value.code == 2
    assert "--set" in capsys.readouterr().err and not out.exists()
