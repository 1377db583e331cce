"""Shot files: every shipped shot validates; every malformed one names its key, exits 2, writes nothing."""

import subprocess
from pathlib import Path

import pytest
from pydantic import ValidationError

from pipeline.cli import main
from pipeline.shot import ShotError, load_shot, material_presets

ROOT = Path(__file__).resolve().parents[2]
BAD = sorted((ROOT / "tests" / "shots_bad").glob("*.toml"))
SHIPPED = sorted((ROOT / "shots").glob("*.toml"))


def expected_key(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), f"{path} lacks its '# expect: KEY' line"
    return first.removeprefix("# expect: ").strip()


def test_enough_distinct_faults():
    assert len(BAD) >= 15


@pytest.mark.parametrize("shot", SHIPPED, ids=lambda p: p.name)
def test_shipped_shots_validate(shot):
    loaded = load_shot(shot)
    assert loaded.spec.shot.name
    assert len(loaded.hash) == 64
    assert main(["check", str(shot)]) == 0


@pytest.mark.parametrize("shot", BAD, ids=lambda p: p.name)
def test_bad_shot_names_key(shot, capsys):
    with pytest.raises(ShotError) as info:
        load_shot(shot)
    key = expected_key(shot)
    text = str(info.value)
    assert str(shot) in text
    assert any((p.key or "<root>").startswith(key) for p in info.value.problems), text
    assert main(["check", str(shot)]) == 2
    err = capsys.readouterr().err
    assert key in err


@pytest.mark.parametrize("shot", BAD[:4], ids=lambda p: p.name)
def test_bad_shot_run_writes_nothing(shot, tmp_path, tallow_cmd):
    out = tmp_path / "run"
    proc = subprocess.run([*tallow_cmd, "run", str(shot), "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert expected_key(shot) in proc.stderr
    assert not out.exists()


def test_shot_is_frozen():
    shot = load_shot(SHIPPED[0])
    with pytest.raises(ValidationError):
        shot.spec.shot.fps = 1.0


def test_material_overrides_apply(tmp_path):
    shot = load_shot(ROOT / "shots" / "wax_slope.toml")
    mat = shot.materials["blob"]
    assert mat.viscosity_table == ((20.0, 10.0),)
    assert mat.density == material_presets()["paraffin"]["density"]


def test_hash_tracks_content(tmp_path):
    a = tmp_path / "a.toml"
    src = (ROOT / "shots" / "wax_slope.toml").read_text()
    a.write_text(src)
    h1 = load_shot(a).hash
    a.write_text(src + "\n# a comment changes nothing\n")
    assert load_shot(a).hash == h1
    a.write_text(src.replace("epsilon = 0.5", "epsilon = 0.4"))
    assert load_shot(a).hash != h1


def test_every_material_has_sources():
    for name, preset in material_presets().items():
        assert preset["sources"], name


def test_export_vtk_at_its_defaults_leaves_the_hash_as_before_the_stage(tmp_path):
    """The hash covers the shot less a default [export.vtk] (caches from before the vtk stage keep
    theirs); a key set there counts like any other."""
    import hashlib
    import json

    from pipeline.shot.load import hashed_document

    a = tmp_path / "a.toml"
    src = (ROOT / "shots" / "wax_slope.toml").read_text()
    a.write_text(src)
    shot = load_shot(a)
    before = shot.spec.model_dump(mode="json")
    del before["export"]["vtk"]  # the document as the shot schema had it before [export.vtk]
    del before["render"]["regression"]  # and before [render.regression] (compare's thresholds)
    assert hashed_document(shot.spec) == before
    assert hashlib.sha256(json.dumps(before, sort_keys=True).encode()).hexdigest() == shot.hash  # no assets
    a.write_text(src + "\n[export.vtk]\nboundary = true\n")  # the default, spelled out
    assert load_shot(a).hash == shot.hash
    a.write_text(src + '\n[export.vtk]\ncompression = "lz4"\n')
    assert load_shot(a).hash != shot.hash
