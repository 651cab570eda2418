"""The first screen of README.md and REPORT.md: the verdict in plain words, the paper's reference,
a table of the headline numbers and where to go next, all computed from data/ (at most 30 lines).

Every term is defined before it is used: the roles, Tr, T, Ta and N_d in the first sentences, p12
and p14 where they first appear. ``first_screen(view, loaded)`` gives the Markdown lines;
``headline_rows`` the table's numbers, for tests.
"""

from __future__ import annotations

import numpy as np

from replication import paper as PP
from replication.dataview import DataView
from replication.studies.claims.read import SeedRuns, seed_zero
from replication.studies.claims.report import claim_columns
from replication.studies.claims.rules import RULES
from replication.studies.headroom import design as headroom_design
from replication.studies.headroom import report as headroom_report
from replication.studies.headroom.read import highest_test_tr, progress, study_runs
from replication.studies.mechanism import read as mechanism_read
from replication.studies.mechanism import rules as mechanism_rules
from replication.studies.sensitivity import design as sensitivity_design

REFERENCE = ("Xuan Zuo, *A Deep Reinforcement Learning Method based on Deterministic Policy Gradient for "
             "Multi-Agent Cooperative Competition*, Control Engineering and Applied Informatics; its year, volume, "
             "pages and DOI are unknown to this archive (the text it works from names none).")
VERDICT_ORDER = ("reproduced", "partly", "not reproduced", "not testable")
DASH = "–"


def _mean(values) -> float:
    values = list(values)
    return float(np.mean(values)) if values else float("nan")


def _fmt(x: float, kind: str = "count") -> str:
    if isinstance(x, str):
        return x
    if x is None or not np.isfinite(x):
        return DASH
    return {"count": f"{x:,.0f}", "ratio": f"{x:.1f}", "share": f"{x:.0%}"}[kind]


def _no_reward_tr(view: DataView, pid: str, seeds) -> tuple[float, list[int]]:
    """Mean test Tr of the deceivers-without-reward arm at ``pid`` over the seeds data/ holds."""
    got = {s: view.counts(sensitivity_design.ablation_name(pid, "none"), s, sensitivity_design.FULL_WINDOW)
           for s in seeds}
    got = {s: c[1].Tr for s, c in got.items() if c is not None}
    return _mean(got.values()), sorted(got)


def _first_share(sweep: dict | None) -> float | str:
    """The first deceiver's share of the test rise from N_d = 0 to 3; "no rise" where Tr3 <= Tr0."""
    if not sweep:
        return float("nan")
    share = mechanism_rules.rise_shares(sweep["test"])[1]
    return "no rise" if not np.isfinite(share) else share


def headline_rows(view: DataView, loaded: dict[str, dict[int, SeedRuns]]) -> dict:
    """The headline numbers by column ("paper", "p12", the selected point, and the headroom study's
    point once its controls are in): Tr at N_d = 0 and 3 in test, their ratio, the first deceiver's
    share of the rise to N_d = 3, Tr with deceivers that have no reward (and, at the headroom point,
    with still deceivers), and the seeds each rests on."""
    paper = PP.table_tr()["test"]
    cols = {"paper": {"tr0": paper[0], "tr3": paper[3], "first": mechanism_rules.shape(paper)["first_share"],
                      "none": float("nan"), "seeds": "one run each"}}
    archive = sensitivity_design.ARCHIVE_POINT
    seeds = sorted(loaded["paper"]) or [0]
    tr0 = [c[1].Tr for s in seeds if (c := view.counts("sweep-nd0", s, sensitivity_design.FULL_WINDOW))]
    tr3 = [c[1].Tr for s in seeds if (c := view.counts("main", s, sensitivity_design.FULL_WINDOW))]
    sweep0 = mechanism_read.sweep_tr(view, None)
    none, none_seeds = _no_reward_tr(view, archive, seeds)
    cols[archive] = {"tr0": _mean(tr0), "tr3": _mean(tr3), "none": none, "none_seeds": none_seeds,
                     "first": _first_share(sweep0),
                     "first_seeds": [0], "seeds": seeds[:max(len(tr0), 1)]}
    chosen = sensitivity_design.read_chosen().get("point")
    sweep = mechanism_read.sweep_tr(view, chosen) if chosen else None
    if sweep:
        ab = mechanism_read.ablation_counts(view)
        cols[chosen] = {"tr0": sweep["test"][0], "tr3": sweep["test"][3],
                        "first": _first_share(sweep),
                        "none": _mean(c.Tr for c in ab["none"].values()), "none_seeds": sorted(ab["none"]),
                        "seeds": list(mechanism_read.sweep_seeds(chosen)), "first_seeds": list(mechanism_read.sweep_seeds(chosen))}
    headroom = headroom_report.headline_column(view)
    if headroom:
        cols[headroom_design.CONTROL_POINT] = headroom
    for c in cols.values():
        c["ratio"] = c["tr3"] / max(c["tr0"], 1.0)
    return cols


def _change(ratio: float) -> str:
    """How Tr moves from N_d = 0 to 3, in words, from the ratio of the two."""
    if ratio < 0.8:
        return "falls"
    return "stays flat" if ratio < 1.25 else f"rises only {ratio:.1f}-fold"


def _as_much(ratio: float) -> str:
    """Deceivers without reward against those with it, in words, from Tr(with) / Tr(without)."""
    if ratio >= 1.25:
        return "less"
    return "as much" if ratio > 0.8 else "more"


def _seeds(seeds) -> str:
    if isinstance(seeds, str):
        return seeds
    seeds = list(seeds)
    if not seeds:
        return "no run"
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"


def verdict_counts(results: dict) -> str:
    """'6 reproduced, 3 partly, ...' over one column of claim verdicts (claims.rules.across_seeds)."""
    n = {v: sum(r["verdict"] == v for r in results.values()) for v in VERDICT_ORDER}
    return ", ".join(f"{k} {v}" for v, k in n.items() if k)


def first_screen(view: DataView, loaded: dict[str, dict[int, SeedRuns]], cols: list | None = None) -> list[str]:
    """README's and REPORT's opening lines (Markdown), from the title to the line on checking it;
    ``cols``: ``claims.report.claim_columns(loaded)``, if already computed."""
    rows = headline_rows(view, loaded)
    archive = sensitivity_design.ARCHIVE_POINT
    chosen = next((k for k in rows if k not in ("paper", archive, headroom_design.CONTROL_POINT)), None)
    a, p = rows[archive], rows["paper"]
    claims = dict(claim_columns(loaded) if cols is None else cols)
    s3 = next((r["S3"]["verdict"] for label, r in claims.items() if label.startswith("archive's")), "not testable")
    judged = ""
    if s3 == "not testable":
        s3 = RULES["S3"].check(seed_zero(loaded, view)).verdict
        judged = " (its rule judged at seed 0, the only seed with runs at every N_d)"
    rises = a["ratio"] >= 2.0
    title = ("# More deceivers, more targets reached? " +
             ("Not as the paper reports: a replication of Zuo's MADDPG deception experiments" if not rises else
              "At the archive's constants, yes: a replication of Zuo's MADDPG deception experiments"))
    out = [title, "", f"Replicates {REFERENCE}", "",
           "**The game.** Two *attackers* try to touch two targets; three *defenders* (a commander and two guardians) "
           "try to touch them first; *N_d* *deceivers* join the attackers' team and are rewarded for drawing defenders "
           "close. *Tr* counts attacker-target contacts per 1,000 test episodes (one per step and touching pair); "
           "*T* counts defender contacts with attackers or deceivers, *Ta* those with attackers alone.", "",
           f"**The verdict.** The paper reports Tr rising with each added deceiver, from {_fmt(p['tr0'])} at N_d = 0 to "
           f"{_fmt(p['tr3'])} at N_d = 3; retrained from seeded code at constants the paper leaves unstated, which this "
           f"archive fixed before any sweep ({archive}), Tr {_change(a['ratio'])} ({_fmt(a['tr0'])} and {_fmt(a['tr3'])}, "
           f"means over {_seeds(a['seeds'])}), so the claim is **{s3}**{judged}."]
    if chosen:
        c = rows[chosen]
        ab = mechanism_rules.ablation_verdict(mechanism_read.ablation_counts(view))[0]
        ratio = c["tr3"] / c["none"]
        out[-1] += (f" At reward constants that a pre-registered search selected ({chosen}), Tr rises "
                    f"{_fmt(c['ratio'], 'ratio')}-fold, but {_fmt(c['first'], 'share')} of the rise comes with the "
                    f"first deceiver (the paper: {_fmt(p['first'], 'share')}), and deceivers with no reward raise it "
                    f"{_as_much(ratio)} (ratio {ratio:.2f})" + (f": *{ab}* by the pre-registered rule." if ab else "."))
        high, _ = highest_test_tr(view)
        need = mechanism_rules.ABLATION_TR_FACTOR * c["none"]
        have, planned = progress(study_runs(view))
        answer = headroom_report.first_screen_answer(view)
        out[-1] += (f" That test {'could' if need <= high else 'could not'} have gone the other way there (deception "
                    f"needed Tr of {_fmt(need)}; the highest of any run here is {_fmt(high)}); "
                    + (" ".join(answer) if answer else "a third pre-registered study repeats it where Tr has room to rise "
                       f"(`paper/headroom.md`, {have} of {planned} runs in)."))
    cols = list(rows)
    head = {"paper": "the paper", archive: f"{archive}, the archive's constants"}
    if chosen:
        head[chosen] = f"{chosen}, selected by the sensitivity study"
    if headroom_design.CONTROL_POINT in rows:
        head[headroom_design.CONTROL_POINT] = f"{headroom_design.CONTROL_POINT}, where Tr has room (headroom study)"
    out += ["", "| test episodes, Tr per 1,000 | " + " | ".join(head[k] for k in cols) + " |",
            "|---|" + "---:|" * len(cols)]
    table = [("Tr, no deceivers (N_d = 0)", "tr0", "count", "seeds"),
             ("Tr, three deceivers (N_d = 3)", "tr3", "count", "seeds"),
             ("ratio, N_d = 3 to N_d = 0", "ratio", "ratio", "seeds"),
             ("first deceiver's share of the rise to N_d = 3", "first", "share", "first_seeds"),
             ("Tr, three deceivers with no reward", "none", "count", "none_seeds")]
    if headroom_design.CONTROL_POINT in rows:
        table.append(("Tr, three still deceivers (bodies that do not move)", "still", "count", "still_seeds"))
    for label, key, kind, seeds_key in table:
        cells = []
        for k in cols:
            cell = _fmt(rows[k].get(key, float("nan")), kind)
            if cell != DASH and k != "paper":
                cell += f" ({_seeds(rows[k].get(seeds_key, rows[k]['seeds']))})"
            cells.append(cell)
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    verdict_cells = {"paper": DASH}
    for label, res in claims.items():
        key = archive if label.startswith("archive") else chosen if label.startswith(f"{chosen}, seeds") else None
        if key:
            verdict_cells[key] = verdict_counts(res)
    out.append("| the paper's 19 claims by verdict across seeds (*partly*: the claim's rule for a partial match holds) | "
               + " | ".join(verdict_cells.get(k, DASH) for k in cols) + " |")
    out += ["", "Check it: `make verify` (every file of data/ against its manifest), `make replicate` (retrains what "
            "is missing, rebuilds results/), or the container (`docker build -t zuo-replication . && docker run --rm "
            "zuo-replication`). Browse it: [results/html/index.html](results/html/index.html) (offline pages) or "
            "[results/REPORT.md](results/REPORT.md). "
            "Cite it: `CITATION.cff`."]
    return out
