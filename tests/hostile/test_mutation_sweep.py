"""Property: a shipped shot with one thing broken is refused by `tallow check`.

The bad shots come from the schema (tests/hostile/shot_mutations.py): each shipped shot's TOML is
walked beside the pydantic model, and one value at one key path (in the file, or a schema field the
file leaves at its default) becomes NaN, ±inf, a value of the wrong type, a number past a bound the
schema states or a temperature below 0 K, or a table gets an unknown key, or a required key or an
item of a fixed-length array goes, or an entry of one of its `[profiles.<name>]` tables becomes NaN,
±inf or a value of another type. For each, `tallow check` (in process) must exit 2, name the
file and the key path (or the table or array that holds it), and write nothing in its folder.

Deterministic (derandomize=True, no example database) so that CI sees the same shots every run.
"""

from __future__ import annotations

import collections
import math
import shutil
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shot_mutations import KINDS, UNKNOWN_KEYS, all_mutations, dump_toml, mutate, related, run_check, shipped

from pipeline.cli import main
from pipeline.shot import load_shot

SHOTS = shipped()
EXAMPLES = 2500  # bad shots per run of the suite (at least 1,000; about 10 s)
TRIED: list = []


@st.composite
def bad_shots(draw):
    shot = draw(st.sampled_from(SHOTS))
    p = shot.places
    kind = draw(st.sampled_from([k for k in KINDS if k != "profile" or p.profile_entries]))
    if kind == "nan":
        path, choice = draw(st.sampled_from(p.numbers)), math.nan
    elif kind == "inf":
        path, choice = draw(st.sampled_from(p.numbers)), draw(st.sampled_from([math.inf, -math.inf]))
    elif kind == "wrong_type":
        path, choice = draw(st.sampled_from(p.values)), None
    elif kind == "out_of_range":
        path, values = draw(st.sampled_from(p.bounded))
        choice = draw(st.sampled_from(values))
    elif kind == "unknown_key":
        path, choice = draw(st.sampled_from(p.tables)), draw(st.permutations(UNKNOWN_KEYS))
    elif kind == "profile":
        path, values = draw(st.sampled_from(p.profile_entries))
        choice = draw(st.sampled_from(values))
    elif kind == "remove_required":
        path, choice = draw(st.sampled_from(p.required)), None
    else:
        path, _ = draw(st.sampled_from(p.fixed_arrays))
        choice = draw(st.sampled_from(["shorter", "longer"]))
    return mutate(shot.path, shot.raw, kind, path, choice)


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(bad_shots())
def _refused(mutation):
    TRIED.append(mutation)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        outcome = run_check(mutation, folder)
        shot = folder / mutation.shot.name
    what = f"{mutation.describe()}\n{outcome.stderr}"
    assert outcome.status == 2, f"accepted: {what}"
    assert f"bad  {shot}: " in outcome.stderr, f"file not named: {what}"
    assert any(related(key, mutation.key) for key in outcome.keys), f"key {mutation.key} not named: {what}"
    assert outcome.written == (), f"wrote {outcome.written}: {what}"
    assert "Traceback" not in outcome.stderr


def test_generated_bad_shots_are_refused():
    TRIED.clear()
    _refused()
    kinds = collections.Counter(m.kind for m in TRIED)
    assert len(TRIED) >= 1000, len(TRIED)
    assert set(kinds) == set(KINDS), kinds
    assert len({m.shot for m in TRIED}) == len(SHOTS)


def test_every_bad_profile_entry_is_refused():
    """Exhaustively, every profile entry of every shipped shot, each bad value (the profile is not
    the one chosen: check applies them all)."""
    cases = [m for m in all_mutations() if m.kind == "profile"]
    assert len(cases) >= 3 * 2 * 4, len(cases)  # candle, lamp, slope: spacing and resolution each
    for mutation in cases:
        _refused.hypothesis.inner_test(mutation)


def test_unmutated_shots_survive_the_round_trip(tmp_path, monkeypatch, capsys):
    """The sweep's TOML writer loses nothing: a shipped shot written back out is the same shot, and
    check passes it (so every refusal above is the mutation's doing)."""
    monkeypatch.chdir(tmp_path)
    shutil.copytree(SHOTS[0].path.parent / "curves", tmp_path / "curves")  # the curve files shots name
    for s in SHOTS:
        path = tmp_path / s.path.name
        path.write_text(dump_toml(s.raw))
        assert load_shot(path).hash == load_shot(s.path).hash, s.path.name
        assert main(["check", str(path)]) == 0, capsys.readouterr().err
