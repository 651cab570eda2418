"""The mutation panel of certification (replication.bench.mutants): every mutant applies, the
published panel is whole and explains each mutant no recipe catches, and (slow tier) a sample of
mutants is caught by the recipes made for them."""

import json
import tempfile
from pathlib import Path

import pytest

from replication.bench import mutants as MU
from replication.provenance import REPO_DIR

PANEL = REPO_DIR / MU.PANEL_PATH


def test_the_panel_has_at_least_40_mutants_over_the_result_modules():
    from replication.provenance import result_modules

    assert len(MU.MUTANTS) >= 40
    modules = {m for m, *_ in MU.MUTANTS.values()}
    assert modules <= set(result_modules())
    assert {"buffer.py", "maddpg.py", "env/rewards.py", "env/world.py", "learner.py", "metrics.py", "rollout.py"} <= modules


def test_every_mutant_changes_its_module_in_exactly_one_place(tmp_path):
    MU._copy(tmp_path)
    for m, (module, old, new, _) in MU.MUTANTS.items():
        text = (tmp_path / "replication" / module).read_text()
        assert text.count(old) == 1, m
        assert old != new, m


def test_a_mutant_whose_text_is_gone_is_refused(tmp_path):
    MU._copy(tmp_path)
    path = tmp_path / "replication" / "buffer.py"
    path.write_text(path.read_text().replace("self.n_rows - e)", "self.n_rows - e )"))
    with pytest.raises(ValueError, match="occurs 0 times"):
        MU.apply(tmp_path, "buffer-capacity")


def test_the_verdict_reads_a_change_a_failure_and_a_broken_resume():
    base = {"main": "a", "main-resumed": "a", "buffer-at-capacity": "b", "control": "c"}
    assert MU.verdict_of(base, dict(base)) == {"changed": [], "resume_differs": False, "caught_before": False, "caught_after": False}
    only_new = MU.verdict_of(base, {**base, "buffer-at-capacity": "x"})
    assert (only_new["caught_before"], only_new["caught_after"]) == (False, True)
    old = MU.verdict_of(base, {**base, "control": "x"})
    assert old["caught_before"] and old["caught_after"]
    resume = MU.verdict_of(base, {**base, "main-resumed": "z"})
    assert resume["caught_after"] and resume["resume_differs"]
    assert MU.verdict_of(base, "Traceback ... ValueError")["caught_after"]


@pytest.mark.skipif(not PANEL.exists(), reason="data/mutants.json not made yet")
def test_the_published_panel_is_whole_and_explains_every_survivor():
    panel = MU.read_panel(PANEL)
    assert set(panel["mutants"]) == set(MU.MUTANTS)  # every mutant of the panel was run
    survivors = {m for m, r in panel["mutants"].items() if not r["caught_after"]}
    assert survivors <= set(MU.EQUIVALENT), f"unexplained survivors: {sorted(survivors - set(MU.EQUIVALENT))}"
    assert set(MU.EQUIVALENT) <= survivors | {m for m in MU.EQUIVALENT if m not in panel["mutants"]}, \
        "a mutant called equivalent is caught: it is not equivalent"
    table = MU.panel_table(panel)
    assert "NOT EXPLAINED" not in table and f"of {len(MU.MUTANTS)}" in table


def test_an_edited_panel_is_refused(tmp_path):
    panel = {"platform": "p", "code_version": "c", "recipes": [], "recipe_set": "r", "old_families": [], "date": "d",
             "command": "x", "mutants": {"buffer-capacity": {"changed": ["buffer-at-capacity"], "caught_before": False,
                                                             "caught_after": True}}}
    path = tmp_path / "mutants.json"
    MU.write_panel(path, panel)
    assert MU.read_panel(path)["mutants"]["buffer-capacity"]["caught_after"]
    edited = json.loads(path.read_text())
    edited["mutants"]["buffer-capacity"]["caught_after"] = False
    path.write_text(json.dumps(edited))
    with pytest.raises(ValueError, match="sha256 does not match"):
        MU.read_panel(path)


@pytest.mark.slow
@pytest.mark.parametrize("mutant,by", [("buffer-capacity", "buffer-at-capacity"),
                                       ("test-trajectory-seed", "main-test-extras"),
                                       ("resume-replay-rng", None)])
def test_a_sample_of_mutants_is_caught(mutant, by):
    """FP04 (the buffer at capacity), FP05 (the recorded episode's stream) and a resume fault."""
    with tempfile.TemporaryDirectory() as tmp:
        base_root, root = Path(tmp) / "base", Path(tmp) / mutant
        MU._copy(base_root)
        MU._copy(root)
        MU.apply(root, mutant)
        verdict = MU.verdict_of(MU.fingerprints_of(base_root), MU.fingerprints_of(root))
    assert verdict["caught_after"]
    if by:
        assert by in verdict["changed"]
    else:
        assert verdict["resume_differs"]


def test_verify_checks_the_panels_own_digest(tmp_path, capsys):
    import shutil

    from replication.store import verify

    if not PANEL.exists():
        pytest.skip("data/mutants.json not made yet")
    run = "sensitivity/full-p03-nd0-s0"
    data = tmp_path / "data"
    shutil.copytree(REPO_DIR / "data" / run, data / run)
    shutil.copy(REPO_DIR / "data" / "index.json", data / "index.json")
    shutil.copy(PANEL, data / PANEL.name)
    verify(data)
    assert "mutants.json" not in capsys.readouterr().out
    (data / PANEL.name).write_text(PANEL.read_text().replace('"caught_after": true', '"caught_after": false', 1))
    verify(data)
    assert f"MISMATCH {data / PANEL.name}: its sha256 does not match" in capsys.readouterr().out
