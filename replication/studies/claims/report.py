"""The paper's claims in REPORT.md: near the top, the verdicts at seed 0 with the runs they rest on
(``brief``); then each claim's statement, measurement, rule and verdict, Tables 1 and 2 beside the
paper's, the paper's figure numbers beside ours, and the verdicts across seeds of each family
(``section``); and the tables they write into results/tables/ (``tables``).

Every verdict follows a rule fixed before any full-length result existed (``rules.RULES``); the
rule's text is printed beside it. A rule is a list of parts, each true or false on the data:

    reproduced       every part holds
    partly           some parts hold
    not reproduced   no part holds
    not testable     a run the rule needs is missing (or, for the protocol claim S4, differs)

Times in the rules are the paper's episode numbers. On a reduced-length run they are mapped to the
same fraction of our run, counts per 1,000 episodes to counts per our block
(``replication.plotting.PaperScale``), and the verdict is marked as made on reduced-length data: it
exercises the pipeline and says nothing about the paper. Intervals at one seed are percentile
bootstrap intervals over the episodes of one run (``replication.stats.bootstrap_ci``): episode-to-
episode variation only.
"""

from __future__ import annotations

import pandas as pd

from replication.dataview import DataView
from replication.paper import statements as paper_statements
from replication.plotting import as_markdown
from replication.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, number
from replication.studies.claims.design import FAMILIES, SHORT, SWEEP, selection_seeds
from replication.studies.claims.read import SeedRuns, families, seed_zero_runs
from replication.studies.claims.rules import RULES, VERDICTS, Outcome, judge_claims
from replication.studies.claims.seeds import across_seeds_section, family_verdicts
from replication.studies.claims.tables import sweep_markdown, sweep_table
from replication.studies.sensitivity import design as sensitivity_design

NAME = "claims"


def outcomes(view: DataView) -> dict[str, Outcome]:
    """Each claim's verdict at seed 0 on the archive's constants (``judge_claims``), once per view."""
    return view.derived("claims: outcomes", lambda: judge_claims(seed_zero_runs(view)))


def _claims_frame(view: DataView) -> pd.DataFrame:
    return pd.DataFrame([
        {"claim_id": cid, "verdict": o.verdict, "data": o.data if o.runs else "missing",
         "parts_holding": f"{sum(bool(p) for _, p in o.parts)}/{len(o.parts)}", "measured": o.measured, "rule": RULES[cid].text}
        for cid, o in outcomes(view).items()
    ])


def _readings(view: DataView) -> pd.DataFrame:
    readings = pd.DataFrame([{"claim_id": cid, "quantity": q, "paper": p, "ours": v}
                             for cid, o in outcomes(view).items() for q, p, v in o.readings])
    return pd.DataFrame(columns=["claim_id", "quantity", "paper", "ours"]) if readings.empty else readings


def _sweep(view: DataView, split: str) -> pd.DataFrame:
    return view.derived(f"claims: sweep table {split}", lambda: sweep_table(view, split, seed_zero_runs(view)))


def tables(view: DataView) -> list[tuple[str, pd.DataFrame, bool, str | None]]:
    """The tables for results/tables/: (name, frame, whether its index is written, its Markdown or
    None for the default) for the seed-0 verdicts, the figure readings and Tables 1-2."""
    t1, t2 = _sweep(view, "train"), _sweep(view, "test")
    return [("claims", _claims_frame(view), False, None), ("readings", _readings(view), False, None),
            ("table1_train_last_block", t1, True, sweep_markdown(t1)), ("table2_test", t2, True, sweep_markdown(t2))]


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


def brief(view: DataView) -> list[str]:
    """A note where runs are of reduced length, the seed-0 runs' provenance, and the table of the
    verdicts at seed 0 with their totals."""
    out = []
    if any(o.data == "reduced length" for o in outcomes(view).values() if o.runs):
        out += ["> **Reduced-length data.** Some runs are shorter than the paper's. Their rules are applied on a "
                "rescaled time axis and their verdicts check the pipeline only; they are no evidence for or "
                "against the paper.", ""]
    claims = _claims_frame(view)
    out += ["| run | episodes | seed | code version |", "|---|---|---|---|", *_provenance(view), ""]
    out += ["## Verdicts at seed 0, the archive's constants", "",
            "One run per setting, as the paper reports; the verdicts across seeds supersede these.", "",
            "| claim | verdict | data | parts holding |", "|---|---|---|---|"]
    out += [f"| [{r.claim_id}](#{r.claim_id.lower()}) | {r.verdict} | {r.data} | {r.parts_holding} |"
            for r in claims.itertuples()]
    counts = claims["verdict"].value_counts()
    return out + ["", "Totals: " + ", ".join(f"{v} {counts.get(v, 0)}" for v in VERDICTS) + ".", ""]


def section(view: DataView) -> list[str]:
    """Each claim at seed 0 in full, Tables 1 and 2, the figure readings, and the verdicts across
    seeds of each family."""
    return seed_zero_section(view) + across_seeds_sections(view)


def seed_zero_section(view: DataView) -> list[str]:
    """Each claim at seed 0 in full, Tables 1 and 2, and the figure readings."""
    statements, seed0 = paper_statements(), outcomes(view)
    out = ["## Claims", ""]
    for cid, o in seed0.items():
        out += [f"### {cid}", "", f"**Paper.** {statements.get(cid, '(not in paper/claims.md)')}", "",
                f"**Ours.** {o.measured}", "", f"**Rule.** {RULES[cid].text}", ""]
        out += [f"- {'holds' if p else ('missing' if p is None else 'fails')}: {text}" for text, p in o.parts]
        out += ["", f"**Verdict: {o.verdict}**" + (f" ({o.data} data)" if o.runs else ""), ""]
    out += ["## Tables 1 and 2, ours beside the paper", "",
            "Counts per 1,000 episodes; CI: 95% episode-bootstrap interval "
            f"({BOOTSTRAP_RESAMPLES} resamples, random state {BOOTSTRAP_SEED}); it covers episode-to-episode "
            "variation within one run, not variation between training seeds.", "",
            "**Table 1: last training block**", "", sweep_markdown(_sweep(view, "train")),
            "**Table 2: test episodes**", "", sweep_markdown(_sweep(view, "test"))]
    readings = _readings(view)
    if not readings.empty:
        out += ["## The paper's figure numbers beside ours", "", as_markdown(readings.set_index("claim_id"), number)]
    return out


def across_seeds_sections(view: DataView) -> list[str]:
    """The verdicts across seeds, one section per family, each beside the seed-0 verdicts."""
    seed0, loaded = outcomes(view), families(view)
    return [line for family in FAMILIES for line in across_seeds_section(view, family, loaded[family], seed0)]


def _cell(r: dict) -> str:
    if r["verdict"] == "not testable":
        return "not testable"
    return r["verdict"] + (" (within noise)" if r["within_noise"] else "") + (" *" if r.get("fragile") else "")


def claim_columns(loaded: dict[str, dict[int, SeedRuns]]) -> list[tuple[str, dict]]:
    """The readings the claim table shows, (column label, ``across_seeds`` results): the archive's
    constants, the selected point, its held-out seeds; only those with runs at two seeds or more."""
    cols = []
    paper_seeds = list(loaded["paper"])
    if len(paper_seeds) >= 2:
        cols.append((f"archive's constants (p12), seeds {'-'.join(map(str, (paper_seeds[0], paper_seeds[-1])))}",
                     family_verdicts(loaded["paper"], "paper")))
    data = loaded["recon"]
    recon = list(data)
    chosen = sensitivity_design.read_chosen().get("point") or "selected"
    if len(recon) >= 2:
        cols.append((f"{chosen}, seeds {recon[0]}-{recon[-1]}", family_verdicts(data, "recon")))
        held = [s for s in recon if s not in selection_seeds()]
        if len(held) >= 2:
            cols.append((f"{chosen}, held-out seeds {held[0]}-{held[-1]}", family_verdicts({s: data[s] for s in held}, "recon")))
    return cols


def claim_table(loaded: dict[str, dict[int, SeedRuns]], cols: list[tuple[str, dict]] | None = None) -> list[str]:
    """Every claim's verdict in the three readings (Markdown table lines); ``cols``: ``claim_columns``
    of ``loaded``, if already computed."""
    cols = claim_columns(loaded) if cols is None else cols
    if not cols:
        return ["No family has runs at two seeds or more in data/ yet, so no claim is judged across seeds."]
    out = ["| claim | the paper says | " + " | ".join(c for c, _ in cols) + " |", "|---|---|" + "---|" * len(cols)]
    for cid in RULES:
        out.append(f"| {cid} | {SHORT[cid]} | " + " | ".join(_cell(res[cid]) for _, res in cols) + " |")
    return out
