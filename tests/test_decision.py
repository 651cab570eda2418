"""A recorded decision (replication.decision): read once, written once, never changed."""

import json

import pytest

from replication.decision import EXIT_REFUSED, Decision, DecisionError
from replication.studies.mechanism import design as mechanism_design
from replication.studies.sensitivity import design as sensitivity_design


def test_nothing_recorded_reads_as_empty(tmp_path):
    assert Decision("paper/d.json", "rule", tmp_path).read() == {}


def test_recorded_once_then_same_is_accepted_and_other_refused(tmp_path, capsys):
    d = Decision("paper/d.json", "paper/x.md", tmp_path)
    assert d.record({"point": "p14", "date": "2026-12-20"}) == 0
    written = d.path.read_bytes()
    assert d.record({"point": "p14", "date": "2026-12-21"}) == 0  # the date is not the decision
    assert "already records" in capsys.readouterr().out
    assert d.record({"point": "p11", "date": "2026-12-21"}) == EXIT_REFUSED
    assert "not changed (paper/x.md)" in capsys.readouterr().err
    assert d.path.read_bytes() == written and d.read()["date"] == "2026-12-20"


def test_same_names_the_keys_compared(tmp_path):
    d = Decision("d.json", "rule", tmp_path)
    d.record({"best": "p11", "note": "a"})
    assert d.record({"best": "p11", "note": "b"}, same=("best",)) == 0
    assert d.record({"best": "p12", "note": "a"}, same=("best",)) == EXIT_REFUSED


def test_read_once_while_the_file_is_unchanged(tmp_path):
    d = Decision("d.json", "rule", tmp_path)
    d.path.write_text(json.dumps({"point": "p14"}))
    assert [d.read()["point"] for _ in range(100)] == ["p14"] * 100
    assert d.reads == 1
    d.path.write_text(json.dumps({"point": "p03", "more": 1}))  # another size: read again
    assert d.read()["point"] == "p03" and d.reads == 2


@pytest.mark.parametrize("text", ["{not json", "[1, 2]"])
def test_a_damaged_decision_is_an_error_not_nothing(tmp_path, text):
    d = Decision("d.json", "rule", tmp_path)
    d.path.write_text(text)
    with pytest.raises(DecisionError, match="d.json"):
        d.read()


def test_the_studies_decisions_are_decisions():

    for d in (sensitivity_design.SELECTION, sensitivity_design.CHOSEN, mechanism_design.STEP1):
        assert d.path.exists() and d.read(), d.name
