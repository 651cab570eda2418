"""``python -m replication.report``: the replication report, results/REPORT.md, from data/.

The report gives the answer first and the evidence after it, in this order:

1. the summary (``replication.report.summary``: the same lines as README's, also written to
   RESULTS/SUMMARY.md), then how the report was built, and the answer point by point;
2. the studies' sentences for the top (each study's ``brief``, the paper's claims excepted) and the
   paper's claims judged across seeds, one section per family;
3. the sections of the pre-registered studies (``replication.studies.catalog.STUDIES``, in the
   catalogue's order), then what the checks can see (the quick reproduction check, certification's
   mutation panel);
4. where the runs come from (every code version and numeric platform in data/:
   ``replication.report.provenance_table``), the compute table, the runs that trained the same
   episodes, the figures and where our setup differs from the paper;
5. last, the seed-0 detail: each claim judged on the seed-0 runs alone (the paper reports one run
   per setting), with its rule in full, and Tables 1 and 2; the verdicts across seeds supersede
   its verdicts.

The paper's claims study gives its seed-0 part (``brief`` and ``seed_zero_section``) and its
verdicts across seeds (``across_seeds_sections``) apart, so the builder puts the verdicts across
seeds first and the seed-0 part at the end, its headings one level down. The report never points
the reader to itself: where the lines it takes from elsewhere (the summary, which README also
carries, and paper/deviations.md) name results/REPORT.md, it says "this report"
(``without_self_links``), and the summary's links, written for README at the repository's root,
are made relative to results/ (``summary_in_report``). Each study also names the tables it writes
into RESULTS/tables/ (``tables``, where it has any).

Every file of data/ is read once, through the one ``replication.dataview.DataView`` made here;
the studies receive the view, and what several of them compute from it (the claims' loaded runs
and verdicts) is computed once per view (``DataView.derived``).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pandas as pd

from replication.bench.mutants import mutation_section
from replication.bench.power import reproduction_check_section
from replication.compute import compute_table
from replication.dataview import DataView
from replication.overlap import overlap_sentence, overlap_table
from replication.paper import PAPER_DIR
from replication.plotting import as_markdown
from replication.report.provenance_table import provenance_section
from replication.report.summary import detail, summary
from replication.stats import number
from replication.studies.catalog import STUDIES
from replication.studies.claims import report as claims

SEED_ZERO_HEADING = "## Seed-0 detail (superseded by the verdicts across seeds)"
SEED_ZERO_INTRO = (
    "Each claim judged on the archive's runs at seed 0 alone, as the paper reports one run per setting: the claim, "
    "our measurement, its rule and each part of it, then Tables 1 and 2 and the paper's figure numbers beside ours. "
    "The verdicts across seeds above supersede the verdicts here; this part shows each rule at work on one run. "
    "The runs it rests on:")

_LINK_TO_REPORT = re.compile(r"\[([^\]]*)\]\((?:\.{1,2}/)?(?:[\w.-]+/)*REPORT\.md(#[^)\s]*)?\)")
_NAMED_REPORT = re.compile(r"`(?:[\w.-]+/)*REPORT\.md`|(?<![\w/`.-])(?:[\w.-]+/)*REPORT\.md(?![\w`])")
_LINK = re.compile(r"(\[[^\]]*\]\()([^)\s]+)(\))")


def rebased(lines: list[str]) -> list[str]:
    """Lines written for README.md (at the repository's root) as they read inside results/: each
    relative link target is made relative to results/ (``results/x`` -> ``x``, ``paper/x`` ->
    ``../paper/x``); anchors, absolute paths and URLs are left as they are."""
    def fix(m: re.Match) -> str:
        target = m[2]
        if target.startswith(("#", "/")) or re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", target):
            return m[0]
        return m[1] + (target[len("results/"):] if target.startswith("results/") else "../" + target) + m[3]

    return [_LINK.sub(fix, line) for line in lines]


def summary_in_report(lines: list[str]) -> list[str]:
    """The summary's lines (``replication.report.summary.summary``, README's block) as REPORT.md
    carries them: links rebased to results/ and no pointer to the report itself."""
    return without_self_links(rebased(lines))


def without_self_links(lines: list[str]) -> list[str]:
    """``lines`` with every pointer to REPORT.md made local: a link to it becomes a link to the
    anchor it names (or its text alone), a path to it the words "this report"."""
    out = []
    for line in lines:
        line = _LINK_TO_REPORT.sub(lambda m: f"[{m[1]}]({m[2]})" if m[2] else m[1], line)
        out.append(_NAMED_REPORT.sub("this report", line))
    return out


def _demoted(lines: list[str]) -> list[str]:
    """Markdown lines with every heading one level deeper (a section moved under another)."""
    return [re.sub(r"^(#+) ", r"#\1 ", line) for line in lines]


def _claims_parts(view: DataView) -> tuple[list[str], list[str], list[str]]:
    """The paper's claims study in three parts: (the warning its brief opens with, if any; the
    verdicts across seeds, one section per family; the seed-0 detail, from its brief and section)."""
    brief = claims.brief(view)
    k = next((i for i, line in enumerate(brief) if line.strip() and not line.startswith(">")), len(brief))
    warning, rest = brief[:k], brief[k:]
    detail_lines = [SEED_ZERO_HEADING, "", SEED_ZERO_INTRO, "", *_demoted(rest + claims.seed_zero_section(view))]
    return warning, claims.across_seeds_sections(view), detail_lines


def _write_table(df: pd.DataFrame, tables: Path, name: str, index: bool = True, md: str | None = None) -> str:
    tables.mkdir(parents=True, exist_ok=True)
    df.to_csv(tables / f"{name}.csv", index=index, float_format="%.6g", lineterminator="\n")
    if md is None:
        md = as_markdown(df if index else df.set_index(df.columns[0]), number)
    (tables / f"{name}.md").write_text(md)
    return md


def generate(data_dir: str | Path = "data", results_dir: str | Path = "results") -> Path:
    """Write RESULTS/REPORT.md, RESULTS/SUMMARY.md and RESULTS/tables/; return the report's path."""
    data_dir, results_dir = Path(data_dir), Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    tables = results_dir / "tables"
    view = DataView(data_dir)  # every file of data/ below is read through it, each once
    for study in STUDIES:
        for name, frame, index, md in getattr(study, "tables", lambda _: [])(view):
            _write_table(frame, tables, name, index=index, md=md)
    built = (f"Built by `python -m replication.report --data {data_dir} --results {results_dir}` from the runs in "
             f"`{data_dir}/` and the paper's numbers in `paper/reported_tables.csv` and `paper/reported_figures.csv`. "
             "Each verdict follows the rule printed beside it; the rules are code in `replication/studies/claims/rules.py`.")
    brief_lines = summary(view)
    (results_dir / "SUMMARY.md").write_text("\n".join(brief_lines) + "\n")
    opening = summary_in_report(brief_lines)
    if opening and opening[0].startswith("# "):  # the summary opens with the report's title
        out = [*opening, "", built, ""]
    else:
        out = ["# Replication report", "", built, "", *opening]
    warning, across, seed_zero = _claims_parts(view)
    out += warning
    out += detail(view)
    others = [study for study in STUDIES if study is not claims]
    for study in others:
        out += study.brief(view)
    out += across
    for study in others:
        out += study.section(view)
    out += reproduction_check_section(view, results_dir)
    out += mutation_section(view, results_dir)
    out += provenance_section(view)
    comp = compute_table(view)
    comp_md = _write_table(comp, tables, "compute", md=as_markdown(comp, "{:,.1f}"))
    out += ["## Compute", "",
            "Training time of the runs in data/, from their manifests (`train_wall_seconds`: wall-clock time of one "
            "thread, so it includes the slowdown from any run beside it on the machine; test episodes are not "
            "timed); `tables/compute.csv`.", "", comp_md]
    ov = overlap_table(view)
    ov_md = _write_table(ov, tables, "overlap", index=False,
                         md=as_markdown(ov.assign(identical=ov["identical"].map({True: "yes", False: "no"})).set_index("shorter")))
    out += ["## Runs that trained the same episodes", "",
            "Runs whose settings differ only in their name and length train the same episodes at the same seed, so "
            "the shorter run's training log must be the start of the longer run's, and runs of equal length must end "
            "with the same policy (`replication/overlap.py`; `tables/overlap.csv`). " + overlap_sentence(ov), "", ov_md]
    figs = sorted((results_dir / "figures").glob("*.png")) if (results_dir / "figures").exists() else []
    if figs:
        out += ["## Figures", ""] + [f"- [{p.stem}](figures/{p.name})" for p in figs] + [""]
    out += ["## Where our setup differs from the paper", ""]
    dev = PAPER_DIR / "deviations.md"
    if dev.exists():
        text = dev.read_text().strip().splitlines()
        if text and text[0].startswith("# "):
            text = text[1:]
        while text and not text[0].strip():
            text = text[1:]
        out += [re.sub(r"^(#+) ", r"#\1 ", line) if line.startswith("#") else line for line in text]
        out += ["", "(From `paper/deviations.md`; constants in `paper/constants.md`.)", ""]
    else:
        out += ["See the documents in `paper/`.", ""]
    out += seed_zero
    path = results_dir / "REPORT.md"
    path.write_text("\n".join(without_self_links(out)).rstrip() + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication.report", description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data", help="folder of finished runs (default data/)")
    p.add_argument("--results", default="results", help="where REPORT.md, SUMMARY.md and tables/ go (default results/)")
    args = p.parse_args(argv)
    path = generate(args.data, args.results)
    print(path)
    return 0
