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
    expected = committed_summary().strip()
    assert block == expected, ("README.md's summary differs from results/SUMMARY.md: "
                               "run `python -m replication.report.summary --write-readme`")


def test_the_report_opens_with_the_summary():
    from replication.report.build import summary_in_report

    report = (ROOT / "results" / "REPORT.md").read_text()
    summary = "\n".join(summary_in_report(committed_summary().splitlines())).strip()
    assert summary in report
    assert report.index(summary) < report.index("## Seed-0 detail")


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
    SU.write_readme(["new line", ""], readme)
    assert readme.read_text() == f"top\n\n{SU.BEGIN}\nnew line\n{SU.END}\n\nbottom\n"
    assert SU.readme_block(readme) == "new line"


def test_the_readme_names_every_platform_that_made_a_run_in_data():
    import json

    from replication.numerics import platform_id
    from replication.store import run_folders

    made_on = {platform_id(json.loads((d / "manifest.json").read_text())["numeric_platform"])
               for d in run_folders(ROOT / "data")[0]}
    page = (ROOT / "docs" / "reproducibility.md").read_text()
    assert made_on and not {p for p in made_on if f"`{p}`" not in page}, \
        "docs/reproducibility.md's 'What reproduces where' must name every platform that made a run in data/"


# ---------------------------------------------------------------- the first screen
README_LINES = (ROOT / "README.md").read_text().splitlines()
FIRST_SCREEN = "\n".join(README_LINES[:30])
DEFINED = {  # term -> the words that define it; no use of the term may come before them
    "Tr": "*Tr* counts", "T": "*T* counts", "Ta": "*Ta* those", "N_d": "*N_d* *deceivers*",
    "p12": "before any sweep (p12)", "p14": "search selected (p14)",
    "partly": "*partly*:", "within noise": "*within noise*:", "fragile": "*fragile*", "held-out": "*held-out seeds*:",
    "c'": "c' = 10 (the attackers' reward",
    # the headroom study's answer defines p03 on the first screen; until it exists, the studies list does
    "p03": ("at p03 (reward constants of that search", "room\n   to rise (p03 and p17)"),
}


def first_use(text: str, term: str) -> int:
    import re

    m = re.search(r"(?<![\w'])" + re.escape(term) + r"(?![\w'])", text)
    return m.start() if m else len(text)


def test_the_readme_is_at_most_150_lines():
    assert len(README_LINES) <= 150, f"README.md has {len(README_LINES)} lines; reference belongs in docs/"


def test_the_first_screen_holds_the_verdict_the_reference_and_the_headline_table():
    assert README_LINES[1].startswith("# ") and ("not as the paper reports" in README_LINES[1].lower()
                                                 or "yes" in README_LINES[1].lower())
    assert "Xuan Zuo" in FIRST_SCREEN and "unknown" in FIRST_SCREEN
    assert "**The verdict.**" in FIRST_SCREEN
    assert "| Tr, three deceivers with no reward |" in FIRST_SCREEN and "| ratio, N_d = 3 to N_d = 0 |" in FIRST_SCREEN
    assert "results/html/index.html" in FIRST_SCREEN


@pytest.mark.parametrize("term", DEFINED)
def test_no_term_is_used_before_it_is_defined(term):
    text = "\n".join(README_LINES)
    found = [i for d in (DEFINED[term] if isinstance(DEFINED[term], tuple) else (DEFINED[term],))
             if (i := text.find(d)) >= 0]
    assert found, f"README.md no longer defines {term!r} ({DEFINED[term]!r})"
    where = min(found)
    assert first_use(text, term) >= where - 1 - len(term), f"README.md uses {term!r} before it defines it"


def test_the_term_check_catches_an_early_use():
    text = "Tr is high. *Tr* counts contacts."
    assert first_use(text, "Tr") < text.find("*Tr* counts") - 1 - len("Tr")


def markdown_links(path: Path) -> list[str]:
    import re

    return re.findall(r"\]\(([^)\s]+)\)", path.read_text())


def anchors(path: Path) -> set[str]:
    """GitHub's anchors for a Markdown file's headings (repeats aside)."""
    import re

    from replication.html_pages import github_slug

    return {github_slug(m) for m in re.findall(r"^#+ (.+)$", path.read_text(), re.M)}


def link_problems(page: Path) -> list[str]:
    """The relative links of a Markdown page whose file, or heading anchor, does not exist."""
    bad = []
    for url in markdown_links(page):
        if url.startswith(("http://", "https://", "mailto:")):
            continue
        target, _, anchor = url.partition("#")
        file = (page.parent / target).resolve() if target else page
        if not file.exists():
            bad.append(url)
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            bad.append(url)
    return bad


@pytest.mark.parametrize("page", [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))], ids=lambda p: p.name)
def test_every_link_of_the_readme_and_docs_resolves(page):
    assert not link_problems(page), f"{page.name}: dead links {link_problems(page)}"


def test_the_link_check_catches_a_dead_file_and_a_dead_anchor(tmp_path):
    (tmp_path / "a.md").write_text("# Title here\n\n[ok](#title-here) [gone](b.md) [no anchor](#nowhere)\n")
    assert link_problems(tmp_path / "a.md") == ["b.md", "#nowhere"]


@pytest.mark.slow
def test_the_first_screen_carries_the_headroom_answer_once_there_is_one(monkeypatch):
    from replication.dataview import DataView
    from replication.report import headline
    from replication.studies.claims.read import families

    view = DataView(ROOT / "data")
    answer = headline.headroom_report.first_screen_answer(view)
    assert all(line in "\n".join(headline.first_screen(view, families(view))) for line in answer)
    monkeypatch.setattr(headline.headroom_report, "first_screen_answer", lambda v: [])  # no answer yet,
    monkeypatch.setattr(headline.headroom_report, "headline_column", lambda v: None)  # nor its column
    before = "\n".join(headline.first_screen(view, families(view)))
    assert "runs in)" in before
    monkeypatch.setattr(headline.headroom_report, "first_screen_answer", lambda v: ["at p03 the full arm is above both controls."])
    after = "\n".join(headline.first_screen(view, families(view)))
    assert "at p03 the full arm is above both controls." in after and "runs in)" not in after
    assert "where Tr has room" not in after and "still deceivers (bodies" not in after
    column = {"tr0": 2_000.0, "tr3": 16_000.0, "first": 0.7, "none": 17_000.0, "still": 12_000.0,
              "seeds": [0, 1, 2, 3, 4], "first_seeds": [0, 1, 2, 3, 4], "none_seeds": [0, 1, 2, 3, 4],
              "still_seeds": [0, 1, 2, 3, 4]}
    monkeypatch.setattr(headline.headroom_report, "headline_column", lambda v: column)
    lines = headline.first_screen(view, families(view))
    header = next(x for x in lines if x.startswith("| test episodes, Tr per 1,000 |"))
    assert header.endswith("| p03, where Tr has room (headroom study) |")
    assert "| ratio, N_d = 3 to N_d = 0 |" in "\n".join(lines) and any(x.endswith("| 8.0 (seeds 0-4) |") for x in lines)
    still = next(x for x in lines if x.startswith("| Tr, three still deceivers"))
    assert still.endswith("| – | – | – | 12,000 (seeds 0-4) |")
    assert "| p14, selected by the sensitivity study |" in header  # the headroom point does not displace the chosen one
    assert "(p14), Tr rises" in "\n".join(lines)


def test_the_verdicts_words_follow_the_numbers():
    from replication.report import headline as H

    assert [H._change(r) for r in (0.5, 0.95, 1.2, 2.0)] == ["falls", "stays flat", "stays flat", "rises only 2.0-fold"]
    assert [H._as_much(r) for r in (0.7, 0.99, 1.3)] == ["more", "as much", "less"]
    assert H._seeds([0, 1, 2]) == "seeds 0-2" and H._seeds([0]) == "seed 0"
    assert H.verdict_counts({"a": {"verdict": "reproduced"}, "b": {"verdict": "partly"}, "c": {"verdict": "reproduced"}}) \
        == "2 reproduced, 1 partly"
