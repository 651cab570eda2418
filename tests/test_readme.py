"""The README's summary is the report's: the block between its markers equals results/SUMMARY.md,
which replication.report.summary computes from data/ (the same function writes REPORT.md's opening)."""

from pathlib import Path

import pytest

from replication.report import summary as SU

ROOT = Path(__file__).resolve().parents[1]


def committed_summary() -> str:
    return (ROOT / "results" / "SUMMARY.md").read_text()


def test_the_readme_carries_the_reports_summary():
    block = SU.readme_block(ROOT / "README.md")
    assert block is not None, "README.md lacks the summary markers"
    expected = committed_summary().replace("## Summary\n\n", "", 1).strip()
    assert block == expected, ("README.md's summary differs from results/SUMMARY.md: "
                               "run `python -m replication.report.summary --write-readme`")


def test_the_report_opens_with_the_summary():
    report = (ROOT / "results" / "REPORT.md").read_text()
    assert committed_summary().strip() in report
    assert report.index("## Summary") < report.index("## Verdicts at seed 0")


@pytest.mark.slow
def test_the_committed_summary_is_what_data_gives():
    assert "\n".join(SU.summary(ROOT / "data")) + "\n" == committed_summary()


def test_every_claim_has_a_short_label():
    from replication.studies.claims.design import SHORT
    from replication.studies.claims.rules import RULES

    assert set(SHORT) == set(RULES)


def test_write_readme_replaces_only_the_block(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"top\n\n{SU.BEGIN}\nold\n{SU.END}\n\nbottom\n")
    SU.write_readme(["## Summary", "", "new line", ""], readme)
    assert readme.read_text() == f"top\n\n{SU.BEGIN}\nnew line\n{SU.END}\n\nbottom\n"
    assert SU.readme_block(readme) == "new line"


def test_the_readme_names_every_platform_that_made_a_run_in_data():
    import json

    from replication.numerics import platform_id
    from replication.store import run_folders

    made_on = {platform_id(json.loads((d / "manifest.json").read_text())["numeric_platform"])
               for d in run_folders(ROOT / "data")[0]}
    readme = (ROOT / "README.md").read_text()
    assert made_on and not {p for p in made_on if f"`{p}`" not in readme}, \
        "README.md's 'What reproduces where' must name every platform that made a run in data/"
