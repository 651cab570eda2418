"""``python -m replication.report``: the replication report, results/REPORT.md, from data/.

The report is the summary (``replication.report.summary``), then each study of ``replication.studies``
in the catalogue's order (``STUDIES``: the paper's claims first, then the pre-registered studies):
first every study's ``brief``, then every study's ``section``; then the reproduction check, the
mutation panel, the compute table, the runs that trained the same episodes, the figures and where
our setup differs from the paper. Each study also names the tables it writes into RESULTS/tables/
(``tables``, where it has any).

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
from replication.report.summary import summary
from replication.stats import number
from replication.studies.catalog import STUDIES


def _write_table(df: pd.DataFrame, tables: Path, name: str, index: bool = True, md: str | None = None) -> str:
    tables.mkdir(parents=True, exist_ok=True)
    df.to_csv(tables / f"{name}.csv", index=index, float_format="%.6g", lineterminator="\n")
    if md is None:
        md = as_markdown(df if index else df.set_index(df.columns[0]), number)
    (tables / f"{name}.md").write_text(md)
    return md


def _relative(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def generate(data_dir: str | Path = "data", results_dir: str | Path = "results") -> Path:
    """Write RESULTS/REPORT.md and RESULTS/tables/; return the report's path."""
    data_dir, results_dir = Path(data_dir), Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    tables = results_dir / "tables"
    view = DataView(data_dir)  # every file of data/ below is read through it, each once
    for study in STUDIES:
        for name, frame, index, md in getattr(study, "tables", lambda _: [])(view):
            _write_table(frame, tables, name, index=index, md=md)
    out = ["# Replication report", ""]
    out += [f"Built by `python -m replication.report --data {data_dir} --results {results_dir}` from the runs in "
            f"`{data_dir}/` and the paper's numbers in `paper/reported_tables.csv` and `paper/reported_figures.csv`. "
            "Each verdict follows the rule printed beside it; the rules are code in `replication/studies/claims/rules.py`.", ""]
    brief_lines = summary(view)
    (results_dir / "SUMMARY.md").write_text("\n".join(brief_lines) + "\n")
    out += brief_lines
    for study in STUDIES:
        out += study.brief(view)
    for study in STUDIES:
        out += study.section(view)
    out += reproduction_check_section(view, results_dir)
    out += mutation_section(view, results_dir)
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
    path = results_dir / "REPORT.md"
    path.write_text("\n".join(out).rstrip() + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication.report", description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data", help="folder of finished runs (default data/)")
    p.add_argument("--results", default="results", help="where REPORT.md and tables/ go (default results/)")
    args = p.parse_args(argv)
    path = generate(args.data, args.results)
    print(path)
    return 0

