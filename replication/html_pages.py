"""Browsable results: ``results/html/``, pages that open offline in any browser.

``render(results_dir)`` writes one page per executed notebook (``results/notebooks/*.ipynb``,
through nbconvert's HTMLExporter with its ``basic`` template, which loads nothing from the
network), the report (``REPORT.md`` through mistune), and ``index.html``, which links the report
and its sections, then each notebook in the paper's order (``ORDER``) with its figures under their
titles, then the tables and rendered episodes. Figures shown in a notebook are the bytes of a PNG
in ``results/figures/``, so the pages link that file instead of embedding a second copy; the
report shows each figure it links, inline.

A figure's title and alt text come from the notebook that shows it (``catalogue``): the heading
and text of the nearest markdown cell before it; where one heading introduces several figures,
the title drawn on each figure (read from its SVG) tells them apart. A figure no notebook
introduces that way has no title: the index lists it apart, under its file name, and the tests
fail on it. The report's headings get the ids GitHub gives them (``github_slug``), so that
in-page links written for GitHub's rendering of REPORT.md also work here.

Every page refers only to files under ``results/``; ``links(page)`` lists what a page refers to
and ``page_problems(page)`` what does not resolve (a missing file, an anchor with no element of
that id, an image without a real alt text).
"""

from __future__ import annotations

import base64
import copy
import html
import re
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.45}
table{border-collapse:collapse;font-size:.9em}td,th{border:1px solid #ccc;padding:2px 6px}
img{max-width:100%}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}code{background:#f6f6f6}
figure{margin:1em 0}figcaption{font-size:.9em;color:#444}.file{color:#666;font-size:.85em}"""
REF = re.compile(r'(?:href|src)="([^"]+)"')
ORDER = ("main_run", "control_run", "long_run", "deceiver_sweep", "episodes", "seeds", "sensitivity", "mechanism", "headroom")
"""The notebooks in the paper's order: its main, control and long runs (Figs 3-15), the deceiver
sweep (Tables 1-2), the rendered episodes (Figs 2 and 7), then the studies beyond the paper."""
DEFAULT_ALT = "No description has been provided for this image"
"""nbconvert's alt text for an image whose output carries none."""
TITLE_PX = 11.0
"""The smallest font size of a title drawn on a figure: ``plotting.style`` sets axes titles to 11
pt and suptitles are larger, while labels, ticks and legends are at most 10."""
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$")
SVG_TEXT = re.compile(r'<text style="font-size: ([\d.]+)px[^"]*"[^>]*>([^<]*)</text>')
FIGURE_LINK = re.compile(r'href="figures/([^"/]+\.png)"')


@dataclass(frozen=True)
class Figure:
    """A figure file as a notebook shows it: ``title`` for the index and captions, ``alt`` for images."""
    name: str
    notebook: str
    title: str
    alt: str


@dataclass(frozen=True)
class Notebook:
    stem: str
    title: str
    figures: tuple[Figure, ...]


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


def _plain(markdown: str) -> str:
    """Markdown as one line of plain text (markup dropped, entities resolved)."""
    import mistune

    text = re.sub(r"<[^>]+>", "", mistune.html(markdown))
    return " ".join(html.unescape(text).split())


def _sentence(*parts: str) -> str:
    """Parts joined as sentences: a full stop after each part that does not end in one."""
    parts = [p for p in parts if p]
    return " ".join(p if p[-1] in ".?!:" or i == len(parts) - 1 else p + "." for i, p in enumerate(parts))


def drawn_title(svg: Path) -> str | None:
    """The first line of the largest title drawn on a figure (its SVG keeps text as text), or None
    where nothing on it is title-sized."""
    if not svg.exists():
        return None
    texts = [(float(size), html.unescape(t).strip()) for size, t in SVG_TEXT.findall(svg.read_text())]
    texts = [(size, t) for size, t in texts if t]
    if not texts or max(size for size, _ in texts) < TITLE_PX:
        return None
    top = max(size for size, _ in texts)
    return next(t for size, t in texts if size == top)


def _png_outputs(nb):
    """(output, base64 PNG) for every PNG a notebook's code cells display, with the markdown
    context before it: (heading cell index, heading, prose of the nearest markdown cell)."""
    heading, where, prose = None, None, ""
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "markdown":
            lines = cell.source.splitlines()
            first = next((k for k, line in enumerate(lines) if HEADING.match(line)), None)
            if first is None:
                prose = _plain(cell.source)
            else:
                heading, where = _plain(HEADING.match(lines[first]).group(1)), i
                prose = _plain("\n".join(lines[first + 1:]))
            continue
        for out in cell.get("outputs", []):
            png = out.get("data", {}).get("image/png")
            if png:
                yield out, re.sub(r"\s", "", png), (where, heading, prose)


def notebook_title(nb) -> str | None:
    """The first heading of a notebook's markdown."""
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if HEADING.match(line):
                    return _plain(HEADING.match(line).group(1))
    return None


def notebook_figures(nb, stem: str, figures: dict[str, str], figures_dir: Path) -> list[tuple[object, Figure | None]]:
    """Each PNG output of a notebook with its Figure (None where no markdown introduces it); an
    output that is not a figure file gets a Figure with an empty name."""
    outputs = list(_png_outputs(nb))
    shared: dict[object, int] = {}
    for _, _, (where, _, _) in outputs:
        shared[where] = shared.get(where, 0) + 1
    found = []
    for out, png, (where, heading, prose) in outputs:
        name = figures.get(png, "")
        title = heading
        if heading and shared[where] > 1:
            drawn = drawn_title(figures_dir / Path(name).with_suffix(".svg")) if name else None
            title = f"{heading} — {drawn}" if drawn else None
        found.append((out, Figure(name, stem, title, _sentence(title, prose)) if title else None))
    return found


def _figure_index(results: Path) -> dict[str, str]:
    return {base64.b64encode(p.read_bytes()).decode(): p.name for p in sorted((results / "figures").glob("*.png"))}


def _notebook_paths(results: Path) -> list[Path]:
    """The executed notebooks, in ``ORDER`` (any other after them, by name)."""
    paths = [p for p in (results / "notebooks").glob("*.ipynb") if not p.name.endswith(".failed.ipynb")]
    rank = {stem: i for i, stem in enumerate(ORDER)}
    return sorted(paths, key=lambda p: (rank.get(p.stem, len(ORDER)), p.stem))


def _read_notebooks(results: Path) -> list[tuple[Path, object]]:
    import nbformat

    return [(path, nbformat.read(path, as_version=4)) for path in _notebook_paths(results)]


def catalogue(results_dir: str | Path = "results",
              notebooks: list[tuple[Path, object]] | None = None) -> tuple[list[Notebook], list[str]]:
    """The notebooks in the paper's order, each with its title and the figures it shows (first
    showing only), and the figure files of results/figures/ that got no title. ``notebooks``:
    the (path, notebook) pairs already read, if any."""
    results = Path(results_dir)
    figures = _figure_index(results)
    found, titled = [], set()
    for path, nb in notebooks if notebooks is not None else _read_notebooks(results):
        shown = []
        for _, fig in notebook_figures(nb, path.stem, figures, results / "figures"):
            if fig and fig.name and fig.name not in titled:
                titled.add(fig.name)
                shown.append(fig)
        found.append(Notebook(path.stem, notebook_title(nb) or "", tuple(shown)))
    return found, sorted(set(figures.values()) - titled)


def notebook_page(nb_path: Path, figures: dict[str, str], nb=None) -> str:
    """One executed notebook as a page (``nb``: the notebook at ``nb_path``, if already read): each
    image's alt text from the markdown that introduces it; embedded PNGs that are figure files
    become links to them."""
    import nbformat
    from nbconvert import HTMLExporter

    nb = copy.deepcopy(nb if nb is not None else nbformat.read(nb_path, as_version=4))
    for out, fig in notebook_figures(nb, nb_path.stem, figures, nb_path.parents[1] / "figures"):
        if fig:
            out.setdefault("metadata", {}).setdefault("image/png", {})["alt"] = fig.alt
    body, _ = HTMLExporter(template_name="basic").from_notebook_node(nb)
    body = re.sub(r'src="data:image/png;base64,([^"]+)"',
                  lambda m: f'src="../figures/{figures[m.group(1)]}"' if m.group(1) in figures else m.group(0), body)
    return _page(notebook_title(nb) or nb_path.stem, f'<p><a href="index.html">index</a></p>\n{body}')


def github_slug(text: str) -> str:
    """The id GitHub gives a heading of this text: lower case, punctuation dropped (letters,
    digits, ``_``, ``-`` and spaces kept), each space a hyphen."""
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def _report_renderer(figures: dict[str, Figure], sections: list[tuple[str, str]]):
    """A mistune renderer that gives headings GitHub's ids (repeated ones numbered as GitHub does),
    collects the level-2 headings into ``sections`` and shows each linked figure below the
    paragraph or list item that links it."""
    import mistune

    class Renderer(mistune.HTMLRenderer):
        def __init__(self):
            super().__init__(escape=False)
            self.seen: dict[str, int] = {}

        def slug(self, text: str) -> str:
            base = slug = github_slug(html.unescape(re.sub(r"<[^>]+>", "", text)))
            while slug in self.seen:
                self.seen[base] += 1
                slug = f"{base}-{self.seen[base]}"
            self.seen[slug] = 0
            return slug

        def heading(self, text, level, **attrs):
            slug = self.slug(text)
            if level == 2:
                sections.append((slug, html.unescape(re.sub(r"<[^>]+>", "", text))))
            return f'<h{level} id="{slug}">{text}</h{level}>\n'

        def shown(self, text: str) -> str:
            out = []
            for name in dict.fromkeys(FIGURE_LINK.findall(text)):
                fig = figures.get(name)
                title = fig.title if fig else Path(name).stem
                alt = fig.alt if fig else title
                out.append(f'<figure><img src="figures/{html.escape(name)}" alt="{html.escape(alt)}">'
                           f"<figcaption>{html.escape(title)}</figcaption></figure>")
            return "\n".join(out)

        def paragraph(self, text):
            return f"<p>{text}</p>\n{self.shown(text)}"

        def list_item(self, text):
            return f"<li>{text}{'' if '<figure' in text else self.shown(text)}</li>\n"

    return Renderer()


def report_page(report: Path, figures: dict[str, Figure] | None = None,
                sections: list[tuple[str, str]] | None = None) -> str:
    """REPORT.md as a page: headings with GitHub's ids, linked figures shown inline with their
    titles; ``sections`` receives (id, heading) of each level-2 heading."""
    import mistune

    renderer = _report_renderer(figures or {}, sections if sections is not None else [])
    md = mistune.create_markdown(renderer=renderer, plugins=["table", "strikethrough"])
    body = _relink(md(report.read_text()))
    body = body.replace('href="../REPORT.md', 'href="report.html')
    return _page("Replication report", f'<p><a href="index.html">index</a></p>\n{body}')


def _table_title(path: Path) -> str:
    for line in path.read_text().splitlines()[:3]:
        if HEADING.match(line):
            return _plain(HEADING.match(line).group(1))
    return ""


def index_page(results: Path, notebooks: list[Notebook], uncaptioned: list[str],
               sections: list[tuple[str, str]]) -> str:
    def item(href: str, title: str, name: str, extra: str = "") -> str:
        shown = (f'{html.escape(title)} <span class="file">{html.escape(name)}</span>' if title
                 else html.escape(name))
        return f'<li><a href="{href}">{shown}</a>{extra}</li>'

    def figure(name: str, title: str) -> str:
        svg = Path(name).with_suffix(".svg").name
        extra = f' (<a href="../figures/{svg}">SVG</a>)' if (results / "figures" / svg).exists() else ""
        return item(f"../figures/{name}", title, name, extra)

    body = ["<h1>Replication of Zuo: results</h1>",
            "<p>Everything here is built by <code>make figures</code> from <code>data/</code>.</p>"]
    if (results / "REPORT.md").exists():
        body += ['<h2>Report</h2><p><a href="report.html">The replication report</a>: the summary first, then '
                 "each claim's verdict and the studies behind them.</p>"]
        if sections:
            body += ["<ul>", *(f'<li><a href="report.html#{html.escape(s)}">{html.escape(t)}</a></li>' for s, t in sections),
                     "</ul>"]
    body.append("<h2>Notebooks and their figures</h2>")
    for nb in notebooks:
        body.append(f'<h3><a href="{nb.stem}.html">{html.escape(nb.title or nb.stem)}</a></h3>')
        if nb.figures:
            body += ["<ul>", *(figure(f.name, f.title) for f in nb.figures), "</ul>"]
    if uncaptioned:
        body += ["<h3>Figures no notebook introduces</h3><ul>", *(figure(n, "") for n in uncaptioned), "</ul>"]
    tables = sorted((results / "tables").glob("*.md"))
    body += ["<h2>Tables</h2><ul>", *(item(f"../tables/{p.name}", _table_title(p), p.name) for p in tables), "</ul>"]
    anims = sorted((results / "episodes").glob("*.gif")) if (results / "episodes").is_dir() else []
    if anims:
        body += ["<h2>Rendered episodes</h2><ul>", *(item(f"../episodes/{p.name}", "", p.name) for p in anims), "</ul>"]
    return _page("Replication of Zuo: results", "\n".join(body))


def render(results_dir: str | Path = "results") -> list[Path]:
    """Write results/html/ (see the module docstring); returns the pages written."""
    results = Path(results_dir)
    out = results / "html"
    out.mkdir(parents=True, exist_ok=True)
    figures = _figure_index(results)
    read = _read_notebooks(results)
    notebooks, uncaptioned = catalogue(results, read)
    pages = []
    for path, nb in read:
        (out / f"{path.stem}.html").write_text(notebook_page(path, figures, nb))
        pages.append(out / f"{path.stem}.html")
    sections: list[tuple[str, str]] = []
    if (results / "REPORT.md").exists():
        titled = {f.name: f for nb in notebooks for f in nb.figures}
        (out / "report.html").write_text(report_page(results / "REPORT.md", titled, sections))
        pages.append(out / "report.html")
    (out / "index.html").write_text(index_page(results, notebooks, uncaptioned, sections))
    pages.append(out / "index.html")
    for stale in out.glob("*.html"):
        if stale not in pages:
            stale.unlink()
    return pages


def links(page: Path) -> list[str]:
    """The URLs a page refers to (href and src), in order."""
    return REF.findall(Path(page).read_text())


class _Parsed(HTMLParser):
    """A page's element ids (and anchor names), its references and its images."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.refs: list[tuple[str, str]] = []
        self.images: list[tuple[str, str | None]] = []
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.ids.update(v for k, v in a.items() if k in ("id", "name") and v)
        for k in ("href", "src"):
            if a.get(k) is not None:
                self.refs.append((tag, a[k]))
        if tag == "img":
            self.images.append((a.get("src") or "", a.get("alt")))


def page_problems(page: Path, root: Path | None = None) -> list[str]:
    """What on a page would not work offline: a script or stylesheet, an image from the network,
    a file reference that does not resolve or leaves ``root`` (default: the folder above the
    page's, results/), an anchor (``#x`` or ``other.html#x``) with no element of id or name x on
    its page, an image whose alt text is missing, empty or nbconvert's default."""
    page = Path(page)
    root = Path(root or page.parent.parent).resolve()
    text = page.read_text()
    found = []
    if "<script" in text or "<link" in text:
        found.append("loads a script or stylesheet")
    parsed, others = _Parsed(text), {}
    for tag, url in parsed.refs:
        parts = urlsplit(url)
        if parts.scheme in ("http", "https"):
            if tag != "a":
                found.append(f"loads {url} from the network")
            continue
        if parts.scheme in ("mailto", "data"):
            continue
        target = (page.parent / unquote(parts.path)).resolve() if parts.path else page.resolve()
        if not target.exists():
            found.append(f"{url} does not resolve")
            continue
        if root not in target.parents:
            found.append(f"{url} leaves {root.name}/")
        if parts.fragment:
            if target not in others:
                others[target] = parsed.ids if target == page.resolve() else _Parsed(target.read_text()).ids
            # as a browser does: the fragment as written, then percent-decoded
            if not {parts.fragment, unquote(parts.fragment)} & others[target]:
                found.append(f"{url}: no element with id or name {unquote(parts.fragment)!r}")
    for src, alt in parsed.images:
        if not alt or not alt.strip() or alt.strip() == DEFAULT_ALT:
            found.append(f"image {src[:80]} has alt text {alt!r}")
    return found
