"""``python -m replication.report``: the replication report, results/REPORT.md, from data/.

For every claim of ``paper/claims.md`` the report gives the paper's statement (as restated there),
what our runs measure, and a verdict. Each verdict follows a rule fixed before any full-length
result existed (``RULES``, in ``replication.analysis.claims``); the rule's text is printed next to
the verdict. A rule is a list of parts, each true or false on the data:

    reproduced       every part holds
    partly           some parts hold
    not reproduced   no part holds
    not testable     a run the rule needs is missing (or, for the protocol claim S4, differs)

Times in the rules are the paper's episode numbers. On a reduced-length run they are mapped to
the same fraction of our run, counts per 1,000 episodes to counts per our block
(``replication.plotting.PaperScale``), and the verdict is marked as made on reduced-length data:
it exercises the pipeline and says nothing about the paper.

Uncertainty (in the spirit of rliable, with a fixed random state): percentile bootstrap intervals
over the episodes of one run (``bootstrap_ci``). They show episode-to-episode variation only; the
paper and we have one training run per setting, so seed-to-seed variation is not in them.

Outputs: ``RESULTS/REPORT.md``; ``RESULTS/tables/`` with ``claims``, ``readings`` (the paper's
figure numbers beside ours), ``table1_train_last_block`` and ``table2_test`` as CSV and Markdown.

What the report computes lives in ``replication.analysis`` (statistics, the loaded runs, the claim
rules, the tables, the sections across seeds) and in the studies (``replication.studies``); this
module writes REPORT.md and tables/ from them. Every file of data/ is read once, through the one
``replication.dataview.DataView`` made here, and the rules, tables and sections are functions of
what was read.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import pandas as pd

from replication.analysis.claims import (
    RULES,
    VERDICTS,
    judge_claims,
)
from replication.analysis.runs import (
    FAMILIES,
    SWEEP,
    load_families,
    seed_zero,
)
from replication.analysis.sections import across_seeds_section
from replication.analysis.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    number,
)
from replication.analysis.tables import (
    compute_table,
    sweep_markdown,
    sweep_table,
)
from replication.bench.mutants import mutation_section
from replication.bench.power import reproduction_check_section
from replication.dataview import DataView
from replication.overlap import overlap_sentence, overlap_table
from replication.paper import PAPER_DIR
from replication.paper import statements as paper_statements
from replication.plotting import as_markdown
from replication.studies.catalog import STUDIES
from replication.summary import summary


def _write_table(df: pd.DataFrame, tables: Path, name: str, index: bool = True, md: str | None = None) -> str:
    tables.mkdir(parents=True, exist_ok=True)
    df.to_csv(tables / f"{name}.csv", index=index, float_format="%.6g", lineterminator="\n")
    if md is None:
        md = as_markdown(df if index else df.set_index(df.columns[0]), number)
    (tables / f"{name}.md").write_text(md)
    return md


def _provenance(view: DataView) -> list[str]:
    lines = []
    for exp in ("main", "control", "long", *[SWEEP[k] for k in (0, 1, 2, 4)]):
        man = view.manifest(exp)
        if man is not None:
            cfg = man.get("config", {})
            lines.append(f"| {exp} | {cfg.get('episodes', 'n/a'):,} | {cfg.get('seed', 'n/a')} | "
                         f"`{str(man.get('code_version', 'n/a'))[:12]}` |")
        else:
            lines.append(f"| {exp} | missing | | |")
    return lines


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
    statements = paper_statements()
    view = DataView(data_dir)  # every file of data/ below is read through it, each once
    loaded = load_families(view)
    seed0 = seed_zero(loaded, view)
    outcomes = judge_claims(seed0)

    claims = pd.DataFrame([
        {"claim_id": cid, "verdict": o.verdict, "data": o.data if o.runs else "missing",
         "parts_holding": f"{sum(bool(p) for _, p in o.parts)}/{len(o.parts)}", "measured": o.measured, "rule": RULES[cid].text}
        for cid, o in outcomes.items()
    ])
    _write_table(claims, tables, "claims", index=False)
    readings = pd.DataFrame([{"claim_id": cid, "quantity": q, "paper": p, "ours": v}
                             for cid, o in outcomes.items() for q, p, v in o.readings])
    if readings.empty:
        readings = pd.DataFrame(columns=["claim_id", "quantity", "paper", "ours"])
    _write_table(readings, tables, "readings", index=False)
    t1, t2 = (sweep_table(view, split, seed0) for split in ("train", "test"))
    t1 = _write_table(t1, tables, "table1_train_last_block", md=sweep_markdown(t1))
    t2 = _write_table(t2, tables, "table2_test", md=sweep_markdown(t2))

    reduced = any(o.data == "reduced length" for o in outcomes.values() if o.runs)
    out = ["# Replication report", ""]
    out += [f"Built by `python -m replication.report --data {data_dir} --results {results_dir}` from the runs in "
            f"`{data_dir}/` and the paper's numbers in `paper/reported_tables.csv` and `paper/reported_figures.csv`. "
            "Each verdict follows the rule printed beside it; the rules are code in `replication/analysis/claims.py`.", ""]
    brief_lines = summary(view, loaded)
    (results_dir / "SUMMARY.md").write_text("\n".join(brief_lines) + "\n")
    out += brief_lines
    if reduced:
        out += ["> **Reduced-length data.** Some runs are shorter than the paper's. Their rules are applied on a "
                "rescaled time axis and their verdicts check the pipeline only; they are no evidence for or "
                "against the paper.", ""]
    out += ["| run | episodes | seed | code version |", "|---|---|---|---|", *_provenance(view), ""]
    out += ["## Verdicts at seed 0, the archive's constants", "",
            "One run per setting, as the paper reports; the verdicts across seeds below supersede these.", "",
            "| claim | verdict | data | parts holding |", "|---|---|---|---|"]
    out += [f"| [{r.claim_id}](#{r.claim_id.lower()}) | {r.verdict} | {r.data} | {r.parts_holding} |"
            for r in claims.itertuples()]
    counts = claims["verdict"].value_counts()
    out += ["", "Totals: " + ", ".join(f"{v} {counts.get(v, 0)}" for v in VERDICTS) + ".", ""]
    for study in STUDIES:
        out += study.brief(view)
    out += ["## Claims", ""]
    for cid, o in outcomes.items():
        out += [f"### {cid}", "", f"**Paper.** {statements.get(cid, '(not in paper/claims.md)')}", "",
                f"**Ours.** {o.measured}", "", f"**Rule.** {RULES[cid].text}", ""]
        out += [f"- {'holds' if p else ('missing' if p is None else 'fails')}: {text}" for text, p in o.parts]
        out += ["", f"**Verdict: {o.verdict}**" + (f" ({o.data} data)" if o.runs else ""), ""]
    out += ["## Tables 1 and 2, ours beside the paper", "",
            "Counts per 1,000 episodes; CI: 95% episode-bootstrap interval "
            f"({BOOTSTRAP_RESAMPLES} resamples, random state {BOOTSTRAP_SEED}); it covers episode-to-episode "
            "variation within one run, not variation between training seeds.", "",
            "**Table 1: last training block**", "", t1, "**Table 2: test episodes**", "", t2]
    if not readings.empty:
        out += ["## The paper's figure numbers beside ours", "", as_markdown(readings.set_index("claim_id"), number)]
    for family in FAMILIES:
        out += across_seeds_section(view, family, loaded[family], outcomes)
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


if __name__ == "__main__":
    sys.exit(main())
