"""The paper's reported numbers, looked up from paper/reported_figures.csv and
paper/reported_tables.csv (the only place they are written), and its claims as restated in
paper/claims.md. Every reader of the paper's Tables 1-2 reads them here.

It also holds the length of each of the paper's experiments (``PAPER_EPISODES``), which the
registry's paper family trains (replication.experiments).

``value("M2", "T early maximum per 1000 episodes")`` -> 14724.0;
``episodes("M2", "T lower end of range per 1000 episodes")`` -> (30000.0, 81000.0), the window the
paper's statement is about; ``table("train", 3, "Tr")`` -> 16040.0 (Table 1, N_d = 3).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import pandas as pd

PAPER_DIR = Path(__file__).resolve().parent.parent / "paper"
SPLITS = {"train": "train_last_1000", "test": "test_1000"}
PAPER_EPISODES = {"main": 81_000, "control": 81_000, "long": 121_000, **{f"sweep-nd{k}": 81_000 for k in range(5)}}
"""Training episodes of each of the paper's experiments (sections 5.1-5.4; the main run's length is
also the S4 row of paper/reported_figures.csv, tests/test_paper_numbers.py)."""


@lru_cache(maxsize=None)
def figures() -> pd.DataFrame:
    return pd.read_csv(PAPER_DIR / "reported_figures.csv", dtype={"episodes": str})


@lru_cache(maxsize=None)
def tables() -> pd.DataFrame:
    return pd.read_csv(PAPER_DIR / "reported_tables.csv")


def _row(claim: str, quantity: str) -> pd.Series:
    f = figures()
    rows = f[(f["claim_id"] == claim) & (f["quantity"] == quantity)]
    if len(rows) != 1:
        known = "; ".join(f[f["claim_id"] == claim]["quantity"])
        raise KeyError(f"paper/reported_figures.csv has no single row {claim!r} / {quantity!r} (rows of {claim}: {known})")
    return rows.iloc[0]


def value(claim: str, quantity: str) -> float:
    """The paper's number for ``quantity`` of claim ``claim``."""
    return float(_row(claim, quantity)["value"])


def episodes(claim: str, quantity: str) -> tuple[float, float]:
    """The episode window (lo, hi] of a reported number ("30001-81000" -> (30000, 81000))."""
    text = str(_row(claim, quantity)["episodes"])
    m = re.fullmatch(r"(\d+)-(\d+)", text)
    if not m:
        raise ValueError(f"{claim} / {quantity}: episodes {text!r} is not a window")
    lo, hi = int(m.group(1)), int(m.group(2))
    return float(lo - 1 if lo % 1000 == 1 else lo), float(hi)


def near(claim: str, quantity: str) -> float:
    """The episode of a number reported "near" an episode ("near 70000" -> 70000)."""
    text = str(_row(claim, quantity)["episodes"])
    m = re.fullmatch(r"near (\d+)", text)
    if not m:
        raise ValueError(f"{claim} / {quantity}: episodes {text!r} is not 'near N'")
    return float(m.group(1))


def table(split: str, n_deceivers: int, column: str) -> float:
    """A cell of Table 1 (``split="train"``: last 1,000 training episodes) or Table 2 ("test")."""
    t = tables()
    row = t[(t["split"] == SPLITS[split]) & (t["n_deceivers"] == n_deceivers)]
    return float(row.iloc[0][column])


def table_frame(split: str) -> pd.DataFrame:
    """Table 1 (``split="train"``: last 1,000 training episodes) or Table 2 ("test"), one row per
    N_d (index ``n_deceivers``; columns T, Ta, Ta_over_T_percent, Tr)."""
    t = tables()
    return t[t["split"] == SPLITS[split]].set_index("n_deceivers")


def reference_counts(nds: tuple[int, ...] = (0, 3)) -> dict[tuple[str, int], dict[str, float]]:
    """T, Ta and Tr of Tables 1-2 at the N_d of ``nds``, keyed by (split, N_d): split "train" is
    Table 1, "test" Table 2 (the sensitivity study's reference)."""
    out = {}
    for split in SPLITS:
        t = table_frame(split)
        for nd in nds:
            out[(split, nd)] = {q: float(t.loc[nd, q]) for q in ("T", "Ta", "Tr")}
    return out


def table_tr() -> dict[str, dict[int, float]]:
    """Tr by N_d in Table 1 ("train") and Table 2 ("test")."""
    return {split: {int(nd): float(tr) for nd, tr in table_frame(split)["Tr"].items()} for split in SPLITS}


def statements(path: Path = PAPER_DIR / "claims.md") -> dict[str, str]:
    """Claim ID -> the claim as restated in paper/claims.md (its table rows)."""
    out = {}
    for line in path.read_text().splitlines():
        m = re.match(r"\|\s*([MCLS]\d)\s*\|\s*(.+?)\s*\|\s*$", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def numbers() -> set[float]:
    """Every number the paper reports (figure values and table cells): none may be a literal in
    report.py or the notebooks (tests/test_paper_numbers.py)."""
    out = set(figures()["value"].astype(float))
    for col in ("T", "Ta", "Ta_over_T_percent", "Tr"):
        out |= set(tables()[col].astype(float))
    return out


def fmt(v: float) -> str:
    """A paper number as printed in labels: 14,724; 62.5; 0.1."""
    return f"{v:,.0f}" if float(v).is_integer() else f"{v:g}"
