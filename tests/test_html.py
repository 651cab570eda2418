"""results/html/ opens offline: every page refers only to files under results/ (each exists), loads
no script or stylesheet, and shows the notebooks' figures from results/figures/."""

from pathlib import Path

import pytest

from replication.html_pages import links

RESULTS = Path(__file__).resolve().parents[1] / "results"
PAGES = sorted((RESULTS / "html").glob("*.html"))


def test_there_is_an_index_a_report_and_a_page_per_notebook():
    names = {p.name for p in PAGES}
    assert {"index.html", "report.html"} <= names
    assert {f"{nb.stem}.html" for nb in (RESULTS / "notebooks").glob("*.ipynb")} <= names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_link_and_image_resolves_offline(page):
    text = page.read_text()
    assert "<script" not in text and "<link" not in text, "a page must load nothing"
    for url in links(page):
        if url.startswith(("http://", "https://")):
            assert f'src="{url}"' not in text, f"{page.name} loads {url} from the network"
            continue
        if url.startswith(("#", "mailto:", "data:")):
            continue
        target = (page.parent / url.split("#")[0]).resolve()
        assert target.exists(), f"{page.name}: {url} does not resolve"
        assert RESULTS.resolve() in target.parents, f"{page.name}: {url} leaves results/"


def test_the_index_names_every_figure_and_table():
    index = (RESULTS / "html" / "index.html").read_text()
    for p in (*(RESULTS / "figures").glob("*.png"), *(RESULTS / "tables").glob("*.md")):
        assert p.name in index, p.name
