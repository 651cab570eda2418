"""REPORT.md's sections on the verdicts across seeds (one per family), with the held-out seeds'
reading of the recon family (Markdown lines). The studies' sections are the studies' own
(``replication.studies.catalog``); ``replication.report.generate`` puts them together.
"""

from __future__ import annotations

from pathlib import Path

from replication.experiments import EXPERIMENTS
from replication.experiments import Run as RegistryRun
from replication.stats import fmt, margin_cell, stat_digits
from replication.studies.claims.design import FAMILIES, selection_seeds
from replication.studies.claims.read import SeedRuns
from replication.studies.claims.rules import RULES, Outcome, across_seeds
from replication.studies.claims.tables import seeds_table, seeds_table_markdown
from replication.studies.sensitivity import design as sensitivity_design
from replication.studies.sensitivity import read as sensitivity_read
from replication.studies.sensitivity import rules as sensitivity_rules

_VERDICTS: dict = {}
_VERDICTS_KEPT = 8


def family_verdicts(data: dict[int, SeedRuns], family: str) -> dict:
    """``across_seeds(data, family)``, computed once for the same runs: the report's sections, its
    summary and its headline judge the very objects of one view's ``families``, and a family's
    verdicts take seconds (bootstraps). The key is the family, the seeds and the identity of each
    seed's runs; the cache holds those runs, so no other object can take their identity while the
    entry lives, and keeps the last few entries only."""
    key = (family, tuple((s, id(r)) for s, r in data.items()))
    if key not in _VERDICTS:
        if len(_VERDICTS) >= _VERDICTS_KEPT:
            _VERDICTS.pop(next(iter(_VERDICTS)))
        _VERDICTS[key] = (across_seeds(data, family), list(data.values()))
    return _VERDICTS[key][0]

def _untestable_reason(r: dict) -> str:
    """Why a claim is not testable across seeds (``across_seeds``), for its table row."""
    if r["missing"]:
        return f"runs missing at seed {', '.join(map(str, r['missing']))}"
    if not r["seeds"]:
        return "its runs are planned at none of these seeds"
    return f"its runs are planned at seed {r['seeds'][0]} only of these"


def _seeds_holding(a, r: dict, seeds: list[int]) -> str:
    """A part's "seeds holding" cell; names the claim's seeds where they are not all of ``seeds``."""
    return f"{a.n_hold}/{a.n}" + ("" if r["seeds"] == seeds else f" (seeds {', '.join(map(str, r['seeds']))})")


def _shared_note() -> str:
    """The recon family's runs published under another experiment's name (Experiment.shared), as
    a clause for the section's opening line."""
    pairs = [(e.name, s, RegistryRun(e.name, s).folder) for e in EXPERIMENTS.values() if e.family == "recon"
             for s, _ in e.shared]
    if not pairs:
        return ""
    where = "; ".join(f"{n[len('recon-'):]} at seed {s} is `data/{f}`" for n, s, f in pairs)
    out = f", except the runs already made with every setting but the name ({where}; paper/aggregation.md, amendment of 2026-12-16)"
    selecting = selection_seeds()
    if selecting:
        out += (f". Seeds {', '.join(map(str, selecting))} are the stage-2 seeds that selected these constants, so "
                "only the other seeds are independent of the selection")
    return out


def _verdict_label(r: dict) -> str:
    """A claim's verdict across seeds (``across_seeds``), marked if within noise."""
    return r["verdict"] + (" (within noise)" if r["within_noise"] else "")


def _tr_ratio(three, zero) -> str:
    """Tr at N_d = 3 over Tr at N_d = 0 (replication.counts.Counts), one decimal."""
    return f"{three.Tr / zero.Tr:.1f}" if zero.Tr else "inf"


def held_out_section(data_dir: Path, data: dict[int, SeedRuns], res: dict[str, dict]) -> list[str]:
    """The recon family read on the seeds that took no part in the selection (paper/aggregation.md,
    amendment of 2026-12-16 (b)): the stage-2 criterion per held-out seed, and each claim's verdict
    across the held-out seeds beside ``res``, its verdict across all the seeds of ``data``. Markdown lines."""
    seeds = list(data)
    selecting = selection_seeds()
    if not selecting:
        return []
    held = [s for s in EXPERIMENTS["recon-main"].seeds if s not in selecting]
    out = [f"**Seeds that took no part in the selection** (seeds {', '.join(map(str, held))}; "
           "paper/aggregation.md, amendment of 2026-12-16 (b)). The stage-2 criterion (Tr at N_d = 3 at least "
           f"{sensitivity_design.TR_RATIO_MIN:g} x Tr at N_d = 0, and Ta/T at N_d = 3 at most {sensitivity_design.TA_T_MAX:g}, in the last "
           f"{sensitivity_design.FULL_WINDOW:,} training episodes and in the test episodes) on recon-main and recon-sweep-nd0:", ""]
    rows = sensitivity_read.held_out_criterion(data_dir, held)
    if not rows:
        return out + [f"data/ holds recon-main and recon-sweep-nd0 at none of seeds {', '.join(map(str, held))} yet."]
    out += ["| seed | Tr3/Tr0 train | Tr3/Tr0 test | Ta/T3 train | Ta/T3 test | criterion |", "|---|---|---|---|---|---|"]
    for r in rows:
        tr0, te0, tr3, te3 = r["counts"]
        out.append(f"| {r['seed']} | {_tr_ratio(tr3, tr0)} | {_tr_ratio(te3, te0)} | {tr3.ta_over_t:.2f} | {te3.ta_over_t:.2f} | "
                   f"{'holds' if r['holds'] else 'fails'} |")
    k = sum(r["holds"] for r in rows)
    label = sensitivity_rules.held_out_label(rows, len(held))
    out += ["", f"The criterion holds at {k} of the {len(rows)} held-out seeds in data/"
            + (f": the selection is **{label}**." if label else f" so far (of {len(held)}); the label waits for all of them."), ""]
    present = [s for s in held if s in seeds]
    if len(present) < 2:
        return out + ["Claims on the held-out seeds: they need at least two of them in data/."]
    mine = family_verdicts({s: data[s] for s in present}, "recon")
    out += [f"Each claim's verdict across the held-out seeds {', '.join(map(str, present))}, beside its verdict across "
            f"seeds {', '.join(map(str, seeds))} (above):", "", "| claim | all seeds | held-out seeds |", "|---|---|---|"]
    differ = []
    for cid in RULES:
        out.append(f"| {cid} | {_verdict_label(res[cid])} | {_verdict_label(mine[cid])} |")
        if res[cid]["parts"] and mine[cid]["parts"] and res[cid]["verdict"] != mine[cid]["verdict"]:
            differ.append(f"{cid} ({res[cid]['verdict']} -> {mine[cid]['verdict']})")
    testable = sum(bool(res[c]["parts"] and mine[c]["parts"]) for c in RULES)
    out += ["", f"Of the {testable} claims testable on both, "
            + (f"{len(differ)} {'differs' if len(differ) == 1 else 'differ'} on the held-out seeds: {'; '.join(differ)}."
               if differ else "none differs on the held-out seeds.")]
    return out


def across_seeds_section(data_dir: Path, family: str, data: dict[int, SeedRuns], seed0: dict[str, Outcome]) -> list[str]:
    """The REPORT.md section of verdicts across the seeds of ``data`` (``seed_data``: every seed at
    which data/ holds the family's main run) of one family (markdown lines), each claim's verdict
    beside the seed-0 report's (``seed0``: ``judge_claims`` on the archive's constants at seed 0), and the
    list of the verdicts that differ from it."""
    seeds = list(data)
    out = [f"## Verdicts across seeds: {FAMILIES[family]}", ""]
    if family == "recon":
        chosen = sensitivity_design.read_chosen()
        out += ["The paper's experiments at the constants that the sensitivity study selected "
                f"(`paper/selected-constants.json`: {chosen.get('point') or 'no point; the archive constants'}), "
                f"in `data/recon/`{_shared_note()}.", ""] if chosen else [
                "The sensitivity study has not yet selected its constants (`paper/selected-constants.json` is "
                "absent), so this family has no runs yet.", ""]
    else:
        out += ["The archive's constants (`paper/constants.md`), fixed before any data: seed 0 in `data/<run>/`, "
                "other seeds in `data/paper/`.", ""]
    if not seeds:
        return out + ["data/ holds no main run of this family yet.", ""]
    if len(seeds) < 2:
        return out + [f"data/ holds this family's main run at seed {seeds[0]} only; the verdicts across seeds "
                      "(rules in `paper/aggregation.md`) need at least two.", ""]
    res = family_verdicts(data, family)
    out += [f"Seeds {', '.join(map(str, seeds))}; rules in `paper/aggregation.md` (a part holds if its seed mean "
            "passes and it holds in at least 60% of the seeds; 95% bootstrap interval over seeds). \"seed-0 "
            "report\": the verdict in the section Verdicts (the archive's constants, seed 0).", "",
            "| claim | verdict | seed-0 report | part | per seed | mean [95% CI] | seeds holding | margin | seeds to flip |",
            "|---|---|---|---|---|---|---|---|---|"]
    changed = []
    for cid, r in res.items():
        label = _verdict_label(r)
        before = seed0[cid].verdict
        if r["parts"] and r["verdict"] != before:
            changed.append(f"{cid} ({before} -> {r['verdict']})")
        if not r["parts"]:
            out.append(f"| {cid} | {label} | {before} | {_untestable_reason(r)} | | | | | |")
        for i, (text, a) in enumerate(r["parts"]):
            d = stat_digits([*a.values, a.mean, *a.ci])
            vals = ", ".join(fmt(v, d) for v in a.values)
            shown = label + (" **fragile**" if r.get("fragile") else "")
            out.append(f"| {cid if i == 0 else ''} | {shown if i == 0 else ''} | {before if i == 0 else ''} | {text} | "
                       f"{vals} | {fmt(a.mean, d)} [{fmt(a.ci[0], d)}, {fmt(a.ci[1], d)}] | {_seeds_holding(a, r, seeds)} | "
                       f"{margin_cell(a)} | {a.seeds_to_flip} |")
    testable = sum(bool(r["parts"]) for r in res.values())
    out += ["", f"Of the {testable} claims testable here (each at every seed whose plan runs all of its experiments), "
            + (f"{len(changed)} {'differs' if len(changed) == 1 else 'differ'} from the seed-0 report: {'; '.join(changed)}."
                if changed
               else "none differs from the seed-0 report.")]
    weak = [cid for cid, r in res.items() if r.get("fragile")]
    out += ["", "**Fragile verdicts** (paper/mechanism.md, step 5: a deciding part lies less than one half-width of its "
            "95% interval from its threshold, or one seed's outcome would change it; margin in those half-widths, "
            "positive on the side where the part holds): " + (", ".join(weak) if weak else "none") + "."]
    if family == "recon":
        out += [""] + held_out_section(data_dir, data, res)
    out += ["", "**Tables 1 and 2 across seeds** (per 1,000 episodes; mean over the seeds at which the run "
            "exists, and the 95% bootstrap interval over them)", ""]
    for split, what in (("train", "Table 1: last training block"), ("test", "Table 2: test episodes")):
        out += [f"*{what}*", "", seeds_table_markdown(seeds_table(data_dir, split, family, seeds, data)), ""]
    return out
