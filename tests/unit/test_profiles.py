"""Shot profiles ([profiles.<name>], chosen by shot.profile / --profile): the chosen profile's
changes applied before --set, the others ignored (and out of the hash), bad entries and unknown
names refused naming the key, and the run folder named after the profile."""

import shutil
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.shot import ShotError, load_shot
from pipeline.shot.overrides import parse_override

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"

PROFILES = """
[profiles.coarse]
"objects.0.spacing" = 0.01
"terms.ghost.friction" = 0.25

[profiles.fine]
"objects[0].spacing" = 0.006
"""


def _shot(tmp_path: Path, extra: str = PROFILES, own: str | None = None) -> Path:
    text = TINY.read_text()
    if own is not None:
        text = text.replace('name = "tiny_drop"', f'name = "tiny_drop"\nprofile = "{own}"')
    path = tmp_path / "profiled.toml"
    top_level = not extra.lstrip().startswith("[")  # a bare key belongs before the first table
    path.write_text(extra + text if top_level else text + extra)
    return path


def test_no_profile_chosen_is_the_file_as_written_and_the_profiles_stay_out_of_the_hash(tmp_path):
    shot = load_shot(_shot(tmp_path))
    assert shot.spec.objects[0].spacing == 0.008 and shot.profile is None
    assert shot.hash == load_shot(TINY).hash  # the [profiles] tables are not part of the shot
    assert shot.run_name == "tiny_drop"


def test_the_chosen_profile_changes_its_keys(tmp_path):
    path = _shot(tmp_path)
    coarse = load_shot(path, [parse_override("shot.profile=coarse")])
    assert coarse.spec.objects[0].spacing == 0.01 and coarse.spec.terms.ghost.friction == 0.25
    assert coarse.profile == "coarse" and coarse.run_name == "tiny_drop-coarse"
    fine = load_shot(path, [parse_override("shot.profile=fine")])
    assert fine.spec.objects[0].spacing == 0.006 and fine.spec.terms.ghost.friction == 0.5
    assert len({coarse.hash, fine.hash, load_shot(path).hash}) == 3


def test_the_files_own_profile_applies_and_needs_no_table(tmp_path):
    assert load_shot(_shot(tmp_path, own="coarse")).spec.objects[0].spacing == 0.01
    final = load_shot(_shot(tmp_path, own="final"))  # the file's own name: its tables as written
    assert final.spec.objects[0].spacing == 0.008 and final.profile is None and final.run_name == "tiny_drop"
    back = load_shot(_shot(tmp_path, own="final"), [parse_override("shot.profile=final")])
    assert back.hash == final.hash


def test_set_wins_over_the_profile(tmp_path):
    shot = load_shot(
        _shot(tmp_path), [parse_override("shot.profile=coarse"), parse_override("objects.0.spacing=0.009")]
    )
    assert shot.spec.objects[0].spacing == 0.009 and shot.spec.terms.ghost.friction == 0.25


def test_an_unknown_profile_is_refused_naming_the_choices(tmp_path):
    with pytest.raises(ShotError) as info:
        load_shot(_shot(tmp_path), [parse_override("shot.profile=prevew")])
    [problem] = info.value.problems
    assert problem.key.startswith("shot.profile") and "coarse, fine" in problem.expected


@pytest.mark.parametrize(
    "extra, key, expected",
    [
        (
            '[profiles.coarse]\n"objects.0.spacing" = -1.0\n',
            'objects[0].spacing (profiles.coarse."objects.0.spacing")',
            "greater than 0",
        ),
        ('[profiles.coarse]\n"objects..spacing" = 1.0\n', 'profiles.coarse."objects..spacing"', "dotted shot key"),
        ('[profiles.coarse]\n"shot.profile" = "fine"\n', 'profiles.coarse."shot.profile"', "outside [profiles]"),
        (
            '[profiles.coarse]\n"objects.4.spacing" = 0.01\n',
            'objects[4].spacing (profiles.coarse."objects.4.spacing")',
            "an index below 1",
        ),
        ("profiles = 3\n", "profiles", "tables of dotted keys"),
    ],
)
def test_a_bad_profile_entry_names_it(tmp_path, extra, key, expected):
    with pytest.raises(ShotError) as info:
        load_shot(_shot(tmp_path, extra), [parse_override("shot.profile=coarse")])
    [problem] = info.value.problems
    assert problem.key == key and expected in problem.expected + str(problem.got)


def test_profile_flag_is_the_same_switch_and_a_bad_name_exits_2_writing_nothing(tmp_path, capsys):
    path = _shot(tmp_path)
    assert main(["check", str(path), "--profile", "coarse"]) == 0
    out = tmp_path / "run"
    assert main(["run", str(path), "--profile", "nope", "--out", str(out)]) == 2
    assert "shot.profile (--profile nope)" in capsys.readouterr().err and not out.exists()


def test_run_without_out_writes_to_the_profiles_folder(tmp_path, monkeypatch):
    path = _shot(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--profile", "coarse", "--stages", "simulate", "--frames", "1001:1002"]) == 0
    assert (tmp_path / "out" / "tiny_drop-coarse" / "cache" / "manifest.json").is_file()
    assert not (tmp_path / "out" / "tiny_drop").exists()
    shutil.rmtree(tmp_path / "out")


@pytest.mark.parametrize(
    "entry, key",
    [
        ('"objects.0.spacing" = nan', 'objects[0].spacing (profiles.coarse."objects.0.spacing")'),
        ('"objects.0.spacing" = inf', 'objects[0].spacing (profiles.coarse."objects.0.spacing")'),
        ('"objects.0.spacing" = "fine"', 'objects[0].spacing (profiles.coarse."objects.0.spacing")'),
        ('"render.resolution" = [nan, 360]', 'render.resolution[0] (profiles.coarse."render.resolution")'),
        ('"render.resolution" = "640x360"', 'render.resolution (profiles.coarse."render.resolution")'),
        ('"objects..spacing" = 0.01', 'profiles.coarse."objects..spacing"'),
    ],
)
def test_check_validates_a_profile_the_command_does_not_choose(tmp_path, capsys, entry, key):
    """`tallow check` applies every profile of the file and validates each result as it validates
    the shot: a bad value in [profiles.coarse] exits 2 naming file, profile and key, with no
    --profile given (before, it passed check and was refused only when that profile ran)."""
    path = _shot(tmp_path, f'[profiles.coarse]\n{entry}\n\n[profiles.fine]\n"objects.0.spacing" = 0.006\n')
    load_shot(path)  # the shot as written is good: only the profile is bad
    before = set(tmp_path.rglob("*"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"bad  {path}: {key}: " in err, err
    assert "Traceback" not in err and set(tmp_path.rglob("*")) == before
    assert main(["check", str(path), "--profile", "fine"]) == 2  # whichever profile is chosen
    assert main(["check", str(path), "--profile", "coarse"]) == 2


def test_check_names_the_profile_behind_a_problem_elsewhere(tmp_path, capsys):
    """A profile whose value is good but makes the shot break a set-up rule (here, an object too
    small to hold a particle at the profile's spacing) is named beside the key that breaks."""
    path = _shot(tmp_path, '[profiles.coarse]\n"objects.0.spacing" = 0.2\n')
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"bad  {path}: objects[0].shape (with profiles.coarse): " in err, err


def test_check_passes_good_profiles_and_reports_a_shot_problem_once(tmp_path, capsys):
    path = _shot(tmp_path)
    assert main(["check", str(path)]) == 0
    capsys.readouterr()
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace("friction = 0.5", "friction = nan"))
    assert main(["check", str(bad)]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("bad  ")]
    assert len(lines) == 1 and "terms.ghost.friction" in lines[0], lines  # coarse sets it; fine has it too


def test_check_with_a_profile_chosen_validates_the_tables_as_written_too(tmp_path, capsys):
    """`--profile coarse` hides a bad spacing the coarse profile replaces; check still finds it in the
    file's own tables (what a run without --profile takes)."""
    path = _shot(tmp_path)
    path.write_text(path.read_text().replace("spacing = 0.008", "spacing = nan", 1))
    assert load_shot(path, [parse_override("shot.profile=coarse")]).spec.objects[0].spacing == 0.01
    assert main(["check", str(path), "--profile", "coarse"]) == 2
    err = capsys.readouterr().err
    assert f"bad  {path}: objects[0].spacing (with the file's own profile): " in err, err
