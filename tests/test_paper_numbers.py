"""The paper's numbers are written once, in paper/*.csv: the report, the claims' study, the
statistics and the notebooks look them up (replication.paper) and carry none of them as a literal."""

import ast
from pathlib import Path

import pytest

from replication import paper as PP

REPO = Path(__file__).resolve().parents[1]
SOURCES = [*sorted((REPO / "replication" / "report").glob("*.py")), *sorted((REPO / "replication" / "studies" / "claims").glob("*.py")),
           REPO / "replication" / "stats.py", *sorted((REPO / "notebooks").glob("*.py"))]
# 1,000 is the unit of every count (per 1,000 episodes, plotting.PAPER_BLOCK) and 100 the percent
# scale; both are also table cells (N_d = 0: Ta/T = 100%) and cannot be told apart from them.
UNITS = {1000.0, 100.0}


MARK = "not a paper number"
"""A comment that declares a literal which equals a paper number by coincidence (our own choice)."""


def literals(path: Path):
    lines = path.read_text().splitlines()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            if MARK not in lines[node.lineno - 1]:
                yield node.lineno, float(node.value)


def test_the_sources_checked_are_where_the_report_and_the_claims_live():
    names = {p.relative_to(REPO).as_posix() for p in SOURCES if p.exists()}
    assert {"replication/report/build.py", "replication/report/summary.py", "replication/studies/claims/rules.py",
            "replication/studies/claims/report.py", "replication/stats.py"} <= names, sorted(names)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_no_paper_number_is_a_literal(path):
    forbidden = PP.numbers() - UNITS
    found = [(line, v) for line, v in literals(path) if v in forbidden]
    assert not found, f"{path.name} carries paper numbers as literals (line, value): {found}; use replication.paper"


def test_lookups_read_the_csv():
    assert PP.value("M2", "T early maximum per 1000 episodes") == 14724
    assert PP.episodes("M2", "T lower end of range per 1000 episodes") == (30000, 81000)
    assert PP.near("C2", "Ta per 1000 episodes exceeds") == 70000
    assert PP.table("train", 3, "Tr") == 16040 and PP.table("test", 0, "Tr") == 1287
    with pytest.raises(KeyError, match="rows of M2"):
        PP.value("M2", "no such quantity")


def test_the_paper_family_trains_the_papers_lengths():
    from replication.experiments import EXPERIMENTS

    assert PP.PAPER_EPISODES["main"] == PP.value("S4", "training episodes before the test")
    assert PP.PAPER_EPISODES == {e.name: e.episodes for e in EXPERIMENTS.values() if e.family == "paper"}


def test_the_check_finds_a_literal(tmp_path):
    src = tmp_path / "nb.py"
    src.write_text("x = 16_040\ny = 2\n")
    assert [(1, 16040.0)] == [(line, v) for line, v in literals(src) if v in PP.numbers()]
