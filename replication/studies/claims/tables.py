"""The claims' tables: Tables 1 and 2 ours beside the paper's, at one seed (``sweep_table``, with
episode-bootstrap intervals) and across seeds (``seeds_table``, with intervals over seeds)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from replication import paper as PP
from replication.aggregate import interval
from replication.plotting import PAPER_BLOCK, as_markdown, episode_count
from replication.stats import bootstrap_ci, per_1000, ratio, ratio_stat, stat_of
from replication.studies.claims.design import SWEEP
from replication.studies.claims.read import LoadedRun, SeedRuns, load_seed, seed_data, seeds_present


def sweep_table(data_dir: str | Path, split: str, runs: SeedRuns | None = None) -> pd.DataFrame:
    """Table 1 (``split="train"``: last training block) or Table 2 (``"test"``), ours beside the
    paper's, from the archive's constants at seed 0 (``runs``, if the caller has read them:
    ``load_seed(data_dir)``).

    Counts are per 1,000 episodes (our sums scaled by 1,000 / episodes where a block or the test is
    shorter); the intervals are episode-bootstrap 95% intervals (``bootstrap_ci``)."""
    d = load_seed(data_dir, experiments=tuple(SWEEP.values())) if runs is None else runs
    paper = PP.table_frame(split)
    rows = []
    for k, exp in SWEEP.items():
        r = d[exp]
        row = {"N_d": k, "experiment": exp}
        if r is not None:
            log = r.last_block_log() if split == "train" else r.test_log
            if split == "train":
                lo = int(log["episode"].min()) + 1
                row["episodes"] = f"{lo:,}-{lo + episode_count(log) - 1:,}"
            else:
                row["episodes"] = f"{len(log):,} test"
            for col in ("T", "Ta"):
                row[col] = stat_of(log, per_1000(col))
            row["Ta lo"], row["Ta hi"] = bootstrap_ci(log, per_1000("Ta"))
            row["Ta/T %"] = 100 * ratio(log)
            ci = bootstrap_ci(log, ratio_stat)
            row["Ta/T % lo"], row["Ta/T % hi"] = 100 * ci[0], 100 * ci[1]
            row["Tr"] = stat_of(log, per_1000("Tr"))
            row["Tr lo"], row["Tr hi"] = bootstrap_ci(log, per_1000("Tr"))
        p = paper.loc[k]
        row.update({"paper T": int(p["T"]), "paper Ta": int(p["Ta"]), "paper Ta/T %": float(p["Ta_over_T_percent"]),
                    "paper Tr": int(p["Tr"])})
        rows.append(row)
    df = pd.DataFrame(rows).set_index("N_d")
    for col in ("T", "Ta", "Ta lo", "Ta hi", "Tr", "Tr lo", "Tr hi"):
        if col in df:
            df[col] = df[col].round().astype("Int64")
    return df


def sweep_markdown(df: pd.DataFrame) -> str:
    """A ``sweep_table`` as Markdown, each interval in one cell ("lo-hi")."""
    show = df.copy()
    if "Ta/T % lo" in show:
        show["Ta/T % CI"] = [f"{a:.1f}-{b:.1f}" if pd.notna(a) else "" for a, b in zip(show.pop("Ta/T % lo"), show.pop("Ta/T % hi"))]
        for col in ("Ta", "Tr"):
            show[f"{col} CI"] = [f"{a:,}-{b:,}" if pd.notna(a) else "" for a, b in zip(show.pop(f"{col} lo"), show.pop(f"{col} hi"))]
        order = ["experiment", "episodes", "T", "Ta", "Ta CI", "Ta/T %", "Ta/T % CI", "Tr", "Tr CI",
                 "paper T", "paper Ta", "paper Ta/T %", "paper Tr"]
        show = show[[c for c in order if c in show]]
    return as_markdown(show)


SEED_COLUMNS = ("T", "Ta", "Ta/T %", "Tr")


def sweep_values(r: LoadedRun, split: str) -> dict[str, float]:
    """T, Ta, Ta/T % and Tr per 1,000 episodes of one run: its last training block or its test."""
    if split == "train":
        log = r.last_block_log()
        out = {c: stat_of(log, per_1000(c)) for c in ("T", "Ta", "Tr")}
        return {**out, "Ta/T %": 100 * ratio(log)}
    out = {c: r.test[c] * PAPER_BLOCK / r.test["episodes"] for c in ("T", "Ta", "Tr")}
    return {**out, "Ta/T %": 100 * r.test["Ta"] / r.test["T"] if r.test["T"] else np.nan}


def seeds_table(data_dir: str | Path, split: str, family: str = "paper", seeds: list[int] | None = None,
                data: dict[int, SeedRuns] | None = None) -> pd.DataFrame:
    """Table 1 (``split="train"``) or 2 (``"test"``) across seeds (default: those data/ holds the
    family's main run at; ``data``: their runs, if the caller has read them, ``seed_data``): per
    N_d, the number of seeds, the mean of each quantity over them with its 95% bootstrap interval
    over seeds (``replication.aggregate.interval``), and the paper's value. Index N_d; columns
    <q>, <q> lo, <q> hi for q in SEED_COLUMNS, seeds, paper <q>."""

    if data is None:
        seeds = seeds_present(data_dir, family) if seeds is None else seeds
        data = seed_data(data_dir, seeds, family)
    elif seeds is None:
        seeds = list(data)
    paper = PP.table_frame(split)
    pcol = {"T": "T", "Ta": "Ta", "Ta/T %": "Ta_over_T_percent", "Tr": "Tr"}
    rows = []
    for k, exp in SWEEP.items():
        vals = [sweep_values(r, split) for r in (data[s][exp] for s in seeds) if r is not None]
        row = {"N_d": k, "seeds": len(vals)}
        for q in SEED_COLUMNS:
            x = [v[q] for v in vals if not np.isnan(v[q])]
            row[q] = float(np.mean(x)) if x else np.nan
            row[f"{q} lo"], row[f"{q} hi"] = interval(x) if x else (np.nan, np.nan)
        row.update({f"paper {q}": float(paper.loc[k, c]) for q, c in pcol.items()})
        rows.append(row)
    return pd.DataFrame(rows).set_index("N_d")


def seeds_table_markdown(df: pd.DataFrame) -> str:
    """A ``seeds_table`` as Markdown: "mean [lo, hi]" per quantity, beside the paper's value."""
    def cell(r, q):
        if np.isnan(r[q]):
            return ""
        f = (lambda v: f"{v:.1f}") if q == "Ta/T %" else (lambda v: f"{v:,.0f}")
        return f"{f(r[q])} [{f(r[q + ' lo'])}, {f(r[q + ' hi'])}]" if r["seeds"] > 1 else f(r[q])
    lines = ["| N_d | seeds | " + " | ".join(f"{q} | paper {q}" for q in SEED_COLUMNS) + " |",
             "|---|---|" + "---|---|" * len(SEED_COLUMNS)]
    for k, r in df.iterrows():
        lines.append(f"| {k} | {int(r['seeds'])} | " + " | ".join(
            f"{cell(r, q)} | {r['paper ' + q]:,.1f}" if q == "Ta/T %" else f"{cell(r, q)} | {r['paper ' + q]:,.0f}"
            for q in SEED_COLUMNS) + " |")
    return "\n".join(lines) + "\n"
