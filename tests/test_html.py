"""results/html/ opens offline: every page refers only to files under results/ (each exists), loads
no script or stylesheet, every in-page anchor has its target, every image has a real alt text, the
notebooks' figures come from results/figures/, and the index lists the report, then the notebooks
in the paper's order with a title for every figure."""

import re
import shutil
from html import escape
from pathlib import Path

import pytest

from replication.html_pages import DEFAULT_ALT, ORDER, catalogue, github_slug, links, page_problems

RESULTS = Path(__file__).resolve().parents[1] / "results"
PAGES = sorted((RESULTS / "html").glob("*.html"))


def test_there_is_an_index_a_report_and_a_page_per_notebook():
    names = {p.name for p in PAGES}
    assert {"index.html", "report.html"} <= names
    assert {f"{nb.stem}.html" for nb in (RESULTS / "notebooks").glob("*.ipynb")} <= names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_link_anchor_and_image_resolves_offline(page):
    assert page_problems(page) == []


def copy_site(tmp_path: Path) -> Path:
    """results/html/ and the folders it refers to, copied below tmp_path; returns the copy's html/."""
    for folder in ("html", "figures", "tables", "episodes"):
        if (RESULTS / folder).is_dir():
            shutil.copytree(RESULTS / folder, tmp_path / "results" / folder)
    return tmp_path / "results" / "html"


def test_the_check_finds_dead_anchors_a_missing_image_and_a_default_alt_text(tmp_path):
    html = copy_site(tmp_path)
    assert [p for page in html.glob("*.html") for p in page_problems(page)] == []
    report, index = html / "report.html", html / "index.html"
    report.write_text(report.read_text().replace('id="m1"', 'id="m-one"', 1).replace(
        "</body>", f'<img src="../figures/gone.png" alt="x"><img src="../figures/fig03_main_rewards.png" alt="{DEFAULT_ALT}">'
        '<img src="../figures/fig04_main_T.png"></body>'))
    index.write_text(index.read_text().replace("</body>", '<a href="report.html#nowhere">x</a></body>'))
    problems = page_problems(report)
    assert any("#m1: no element with id or name 'm1'" in p for p in problems), problems
    assert any("gone.png does not resolve" in p for p in problems), problems
    assert any(DEFAULT_ALT in p for p in problems), problems
    assert any("fig04_main_T.png has alt text None" in p for p in problems), problems
    assert any("report.html#nowhere: no element" in p for p in page_problems(index))


def test_the_index_names_every_figure_and_table():
    index = (RESULTS / "html" / "index.html").read_text()
    for p in (*(RESULTS / "figures").glob("*.png"), *(RESULTS / "tables").glob("*.md")):
        assert p.name in index, p.name


@pytest.fixture(scope="module")
def shown():
    """The notebooks with the figures they show, and the figures no notebook gives a title."""
    return catalogue(RESULTS)


def test_every_figure_has_a_title_from_the_notebook_that_shows_it(shown):
    notebooks, uncaptioned = shown
    assert uncaptioned == [], f"no notebook's markdown introduces {uncaptioned}: give each a heading or caption"
    titles = [f.title for nb in notebooks for f in nb.figures]
    assert len(set(titles)) == len(titles), "two figures share a title"
    for nb in notebooks:
        assert nb.title, f"{nb.stem} has no heading"
        for f in nb.figures:
            assert Path(f.name).stem not in f.title and f.alt.startswith(f.title), f


def test_the_index_lists_the_report_then_the_notebooks_in_the_papers_order_with_figure_titles(shown):
    assert {p.stem for p in (RESULTS / "notebooks").glob("*.ipynb")} <= set(ORDER), "place every notebook in ORDER"
    index = (RESULTS / "html" / "index.html").read_text()
    hrefs = re.findall(r'href="([^"#]+\.html)', index)
    assert hrefs[0] == "report.html"
    pages = [h[:-5] for h in dict.fromkeys(hrefs) if h != "report.html"]
    assert pages == [s for s in ORDER if s in pages]
    notebooks, _ = shown
    at = [index.index(f'href="../figures/{f.name}"') for nb in notebooks for f in nb.figures]
    assert at == sorted(at), "figures out of the notebooks' order"
    for nb in notebooks:
        assert escape(nb.title) in index
        for f in nb.figures:
            assert escape(f.title) in index, f.title


def test_images_have_alt_texts_from_their_captions():
    main = (RESULTS / "html" / "main_run.html").read_text()
    assert DEFAULT_ALT not in main
    assert re.search(r'<img[^>]*alt="Fig 3: reward per role \(claim M1\)', main)
    long_run = (RESULTS / "html" / "long_run.html").read_text()
    assert re.search(r'alt="Figs 13 and 14: T and Ta \(claim L1\) — Fig 14, long run[^"]*: Ta"', long_run)


def test_the_report_shows_every_figure_it_links_inline():
    report_md = (RESULTS / "REPORT.md").read_text()
    linked = set(re.findall(r"\]\(figures/([^)]+\.png)\)", report_md))
    assert linked
    report = (RESULTS / "html" / "report.html").read_text()
    shown = set(re.findall(r'<img src="\.\./figures/([^"]+\.png)" alt="[^"]+"', report))
    assert linked <= shown, sorted(linked - shown)


def test_every_anchor_of_report_md_is_an_id_of_report_html():
    report = (RESULTS / "html" / "report.html").read_text()
    for anchor in set(re.findall(r"\]\(#([^)]+)\)", (RESULTS / "REPORT.md").read_text())):
        assert f'id="{anchor}"' in report, anchor


@pytest.mark.parametrize("heading, slug", [
    ("M1", "m1"),
    ("Which constants decide the headline claims", "which-constants-decide-the-headline-claims"),
    ("Step 1: does c' + c'' <= 0 predict the pattern?", "step-1-does-c--c--0-predict-the-pattern"),
    ("Part 1: the sweep where Tr has room (shape criterion of paper/mechanism.md, step 3)",
     "part-1-the-sweep-where-tr-has-room-shape-criterion-of-papermechanismmd-step-3"),
    ("Tables 1 and 2, ours beside the paper", "tables-1-and-2-ours-beside-the-paper"),
])
def test_headings_get_githubs_ids(heading, slug):
    assert github_slug(heading) == slug


def test_repeated_headings_are_numbered_as_on_github(tmp_path):
    from replication.html_pages import report_page

    md = tmp_path / "REPORT.md"
    md.write_text("# A\n\n## Notes\n\n## Notes\n\n## Notes\n\n[x](#notes-2)\n")
    ids = re.findall(r'id="([^"]+)"', report_page(md))
    assert ids == ["a", "notes", "notes-1", "notes-2"]


def test_links_lists_hrefs_and_srcs():
    assert links(RESULTS / "html" / "index.html")[0] == "report.html"
