"""Browsable results: ``results/html/``, pages that open offline in any browser.

``render(results_dir)`` writes one page per executed notebook (``results/notebooks/*.ipynb``,
through nbconvert's HTMLExporter with its ``basic`` template, which loads nothing from the
network), the report (``REPORT.md`` through mistune), and ``index.html``, which links the report,
every notebook, figure and table. Figures shown in a notebook are the bytes of a PNG in
``results/figures/``, so the pages link that file instead of embedding a second copy. Every page
refers only to files under ``results/``; ``links(page)`` lists what a page refers to (the tests
check that each resolves).
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.45}
table{border-collapse:collapse;font-size:.9em}td,th{border:1px solid #ccc;padding:2px 6px}
img{max-width:100%}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}code{background:#f6f6f6}"""
REF = re.compile(r'(?:href|src)="([^"]+)"')


def _page(title: str, body: str) -> str:
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n")


def _relink(text: str, prefix: str = "../") -> str:
    """Point the relative links of a page written one folder below results/ at results/."""
    def fix(m):
        url = m.group(1)
        if re.match(r"^(?:[a-z]+:|#|/)", url):
            return m.group(0)
        return m.group(0).replace(url, prefix + url)

    return REF.sub(fix, text)


def notebook_page(nb_path: Path, figures: dict[str, str]) -> str:
    """One executed notebook as a page; embedded PNGs that are figure files become links to them."""
    import nbformat
    from nbconvert import HTMLExporter

    nb = nbformat.read(nb_path, as_version=4)
    body, _ = HTMLExporter(template_name="basic").from_notebook_node(nb)
    body = re.sub(r'src="data:image/png;base64,([^"]+)"',
                  lambda m: f'src="../figures/{figures[m.group(1)]}"' if m.group(1) in figures else m.group(0), body)
    return _page(nb_path.stem, f'<p><a href="index.html">index</a></p>\n{body}')


def report_page(report: Path) -> str:
    import mistune

    md = mistune.create_markdown(plugins=["table", "strikethrough"], escape=False)
    body = _relink(md(report.read_text()))
    body = body.replace('href="../REPORT.md', 'href="report.html')
    return _page("Replication report", f'<p><a href="index.html">index</a></p>\n{body}')


def index_page(results: Path, notebooks: list[str]) -> str:
    figs = sorted(p.name for p in (results / "figures").glob("*.png"))
    tables = sorted(p.name for p in (results / "tables").glob("*.md"))
    anims = sorted(p.name for p in (results / "episodes").glob("*.gif")) if (results / "episodes").is_dir() else []
    items = lambda names, folder: "\n".join(f'<li><a href="{folder}{n}">{html.escape(n)}</a></li>' for n in names)  # noqa: E731
    body = ["<h1>Replication of Zuo: results</h1>",
            '<p>The report: <a href="report.html">REPORT</a> (the summary first). Everything here is built by '
            "<code>make figures</code> from <code>data/</code>.</p>",
            "<h2>Notebooks</h2><ul>", items([f"{n}.html" for n in notebooks], ""), "</ul>",
            "<h2>Figures</h2><ul>", items(figs, "../figures/"), "</ul>",
            "<h2>Tables</h2><ul>", items(tables, "../tables/"), "</ul>"]
    if anims:
        body += ["<h2>Rendered episodes</h2><ul>", items(anims, "../episodes/"), "</ul>"]
    return _page("Replication of Zuo: results", "\n".join(body))


def render(results_dir: str | Path = "results") -> list[Path]:
    """Write results/html/ (see the module docstring); returns the pages written."""
    results = Path(results_dir)
    out = results / "html"
    out.mkdir(parents=True, exist_ok=True)
    figures = {base64.b64encode(p.read_bytes()).decode(): p.name for p in (results / "figures").glob("*.png")}
    pages, names = [], []
    for nb in sorted((results / "notebooks").glob("*.ipynb")):
        if nb.name.endswith(".failed.ipynb"):
            continue
        (out / f"{nb.stem}.html").write_text(notebook_page(nb, figures))
        pages.append(out / f"{nb.stem}.html")
        names.append(nb.stem)
    if (results / "REPORT.md").exists():
        (out / "report.html").write_text(report_page(results / "REPORT.md"))
        pages.append(out / "report.html")
    (out / "index.html").write_text(index_page(results, names))
    pages.append(out / "index.html")
    for stale in out.glob("*.html"):
        if stale not in pages:
            stale.unlink()
    return pages


def links(page: Path) -> list[str]:
    """The URLs a page refers to (href and src), in order."""
    return REF.findall(Path(page).read_text())
