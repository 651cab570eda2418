"""The mechanism study's section of REPORT.md ("What raises Tr"), from a DataView."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from replication.aggregate import interval
from replication.dataview import DataView, view_of
from replication.paper import table_tr as paper_sweep_tr
from replication.stats import fmt, margin_cell
from replication.studies.mechanism import design as mechanism_design
from replication.studies.mechanism.read import (
    ablation_counts,
    decomposition_table,
    made_on,
    platforms_of,
    step1_decomposition,
    step1_margins,
    step1_rows,
    sweep_experiments,
    sweep_per_seed,
    sweep_points,
    sweep_seeds,
    sweep_tr,
)
from replication.studies.mechanism.rules import (
    IN_SAMPLE,
    ablation_verdict,
    criterion_word,
    mechanism_verdict,
    shape,
    shape_parts,
    shape_seeds_holding,
    still_open_phrase,
    tally,
)
from replication.studies.sensitivity import design as sensitivity_design
from replication.studies.sensitivity import rules as sensitivity_rules
from replication.studies.sensitivity.design import ABLATION_TA_T_DROP, ABLATION_TR_FACTOR

NAME = "mechanism"


def brief(view: DataView) -> list[str]:
    """The study's sentences for the top of REPORT.md: none (its answer is part of the summary,
    replication.report.summary)."""
    return []



# ----------------------------------------------------------------- report
def _seed_mean_ci(values) -> str:
    if not values:
        return "n/a"
    lo, hi = interval(values)
    d = 2 if max(abs(v) for v in values) < 10 else 0
    return f"{fmt(float(np.mean(values)), d)} [{fmt(lo, d)}, {fmt(hi, d)}]"


def section(view: DataView | Path = Path("data")) -> list[str]:
    """The REPORT.md section of the study (Markdown lines); ``view``: the report's DataView (or a data folder)."""
    data_dir = view_of(view)
    out = ["## What raises Tr: the mechanism and ablation study", "",
           "Pre-registered in `paper/mechanism.md` (committed before its first run). Counts per 1,000 episodes.", ""]
    rows = step1_rows(data_dir)
    out += _step1_lines(data_dir, rows) + _step2_lines(data_dir, rows) + _step3_lines(data_dir) + _step4_lines(data_dir)
    return out


def _step1_lines(data_dir: Path, rows: list[dict]) -> list[str]:
    verdict, k, n = mechanism_verdict(rows)
    out = ["### Step 1: does c' + c'' <= 0 predict the pattern?", "",
           "Prediction: the stage-2 criterion (every seed, training window and test: Tr3 >= 2 x Tr0 and Ta/T3 <= 0.6) "
           "holds where c' + c'' <= 0 and b is -0.3 or -1, and fails where c' + c'' > 0. Runs at 81,000 episodes, "
           "seeds 0-1.", "",
           "| point | c' | c'' | b | c' + c'' | predicted | Tr3/Tr0 train, test (seed 0; seed 1) | Ta/T3 test | criterion | agrees | made on |",  # noqa: E501
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = []
        tat = []
        for s in sensitivity_design.FULL_SEEDS:
            p = r["pairs"][s]
            if p is None:
                cells.append("missing")
                continue
            tr0, te0, tr3, te3 = p
            cells.append(f"{sensitivity_rules.tr_ratio(tr3.Tr, tr0.Tr):.1f}, {sensitivity_rules.tr_ratio(te3.Tr, te0.Tr):.1f}")
            tat.append(f"{te3.ta_over_t:.2f}")
        crit = criterion_word(r["criterion"])
        agree = "n/a" if r["agrees"] is None else ("yes" if r["agrees"] else "**no**")
        label = r["point"] + (" (secondary)" if r["secondary"] else "")
        out.append(f"| {label} | {r['c_prime']:g} | {r['c_dprime']:g} | {r['b']:g} | {r['c_prime'] + r['c_dprime']:g} | "
                   f"{'holds' if r['predicted'] else 'fails'} | {'; '.join(cells)} | {', '.join(tat) or 'n/a'} | {crit} | {agree} | "
                   f"{', '.join(made_on(data_dir, r['point'])) or 'n/a'} |")
    sec = [r for r in rows if r["secondary"] and r["agrees"] is not None]
    missing = tally(rows)[1]
    margins = _step1_margin_lines(data_dir, rows) if not missing else ([], "")
    out += ["", f"**Mechanism: {verdict}**{margins[1]} ({k} of {n} reward-only points agree with the prediction"
            + (f"; {missing} still {'lacks' if missing == 1 else 'lack'} runs: {still_open_phrase(rows)}" if missing else "")
            + "). Secondary points agreeing: "
            + (f"{sum(r['agrees'] for r in sec)} of {len(sec)} judged." if sec else "none judged yet."), ""]
    return out + margins[0]


def _part_text(p) -> str:
    where = f", seed {p.seed}, {'training window' if p.window == 'train' else 'test'}" if p.seed is not None else ""
    op = ">=" if p.higher_holds else "<="
    return f"{p.name} {op} {p.threshold:g}{where}: {fmt(p.value, 2)} [{fmt(p.lo, 2)}, {fmt(p.hi, 2)}]"


def _step1_margin_lines(data_dir, rows: list[dict]) -> tuple[list[str], str]:
    """Step 5 for step 1 (paper/mechanism.md, amendment of 2026-12-21 (b)): per point its deciding
    part nearest to changing, the margin and the seeds to flip; the verdict's fragility; the count
    split into the points that shaped the prediction and those run to test it. Returns (lines, a
    "fragile" mark for the verdict line)."""
    got = step1_margins(data_dir, rows)
    out = ["*Step 1's margins* (paper/mechanism.md, step 5, as its amendment of 2026-12-21 (b) applies it): per point, "
           "the deciding part nearest to changing, with its 95% bootstrap interval (test: over episodes; training "
           "window: over its ten 100-episode blocks), its margin in half-widths of that interval (positive where it "
           "holds), and the seeds whose outcome would have to change to change the point's outcome.", "",
           "| point | sample | criterion | agrees | nearest deciding part [95% CI] | margin | seeds to flip |",
           "|---|---|---|---|---|---|---|"]
    for p in got["points"]:
        m = p["nearest"]
        sample = "secondary" if p["secondary"] else ("shaped the prediction" if p["point"] in IN_SAMPLE else "tests it")
        out.append(f"| {p['point']} | {sample} | {criterion_word(p['criterion'])} | {'yes' if p['agrees'] else '**no**'} | "
                   f"{_part_text(m)} | {m.margin:+.1f} | {p['flip']} |")
    f, split = got["verdict"], got["split"]
    out += ["", f"The verdict's seeds to flip: {f['seeds_to_flip']} (toward *{f['toward']}*: {f['needed']} more point"
            f"{'s' if f['needed'] != 1 else ''} would have to {'agree' if f['direction'] == 'up' else 'disagree'}; "
            f"of the {'disagreeing' if f['direction'] == 'up' else 'agreeing'} points, {f['near']} "
            f"{'lies' if f['near'] == 1 else 'lie'} within one half-width of changing). "
            + ("**Fragile.** " if f["fragile"] else "Not fragile. ")
            + "By sample (the pre-registered verdict counts all 13 together): "
            f"the {split['shaped'][1]} points that shaped the prediction agree at {split['shaped'][0]}; "
            f"the {split['tests'][1]} points run to test it agree at {split['tests'][0]}.", ""]
    return out, (" (fragile)" if f["fragile"] else "")


def _step2_lines(data_dir: Path, step1: list[dict]) -> list[str]:
    out = ["### Step 2: Tr as reach share x dwell", "",
           "Per sweep and N_d (seed means): the share of test episodes in which an attacker reaches a target, the mean "
           "first step at which one does (of 25), the mean dwell (Tr per reaching episode), and their product, Tr per "
           "1,000 test episodes. The training window's share and dwell need per-episode logs (the archive's sweep only).",
           ""]
    for pid in sweep_points():
        t = decomposition_table(data_dir, pid)
        if not len(t):
            continue
        where = "the archive's constants (seed 0)" if pid is None else f"{pid} (seeds {', '.join(map(str, sweep_seeds(pid)))})"
        out += [f"*Sweep at {where}*", "", "| N_d | reach share | first step | dwell | Tr / 1,000 (test) | train: reach share, dwell, Tr |",
                "|---|---|---|---|---|---|"]
        for r in t.to_dict("records"):
            train = (f"{r['train_reach_share']:.2f}, {r['train_dwell']:.1f}, {fmt(r['train_Tr_per_1000'])}"
                     if "train_reach_share" in r and not pd.isna(r.get("train_reach_share")) else "n/a")
            out.append(f"| {r['N_d']} | {r['test_reach_share']:.3f} | {r['test_first_step']:.1f} | {r['test_dwell']:.1f} | "
                       f"{fmt(r['test_Tr_per_1000'])} | {train} |")
        out.append("")
    t = step1_decomposition(data_dir, step1)
    if len(t):
        out += ["*Step 1's points, N_d = 0 and 3 (seeds 0-1)*: the rise from N_d = 0 to 3 split into reach share and "
                "dwell (their ratios from 0 to 3).", "",
                "| point | c' + c'' | b | criterion | reach share 0 → 3 | first step 0 → 3 | dwell 0 → 3 | "
                "Tr / 1,000 (test) 0 → 3 | reach ratio | dwell ratio |", "|---|---|---|---|---|---|---|---|---|---|"]
        for pid, g in t.groupby("point", sort=False):
            by = {int(r["N_d"]): r for r in g.to_dict("records")}
            if set(by) != {0, 3}:
                continue
            a, z = by[0], by[3]
            out.append(f"| {pid}{' (secondary)' if a['secondary'] else ''} | {a['c_sum']:g} | {a['b']:g} | "
                       f"{criterion_word(a['criterion'])} | "
                       f"{a['reach_share']:.3f} → {z['reach_share']:.3f} | {a['first_step']:.1f} → {z['first_step']:.1f} | "
                       f"{a['dwell']:.1f} → {z['dwell']:.1f} | {fmt(a['Tr_per_1000'])} → {fmt(z['Tr_per_1000'])} | "
                       f"{fmt(z['reach_share'] / a['reach_share'] if a['reach_share'] else math.nan, 2)} | "
                       f"{fmt(z['dwell'] / a['dwell'] if a['dwell'] else math.nan, 2)} |")
        out.append("")
    return out


def _step3_lines(data_dir: Path) -> list[str]:
    paper = paper_sweep_tr()
    out = ["### Step 3: is there a graded sweep?", "",
           "Shape criterion on seed means, training window and test alike: (a) Tr0 < Tr1 < Tr2 < Tr3; (b) the first "
           "deceiver gives less than half the rise from 0 to 3; (c) Tr4 < Tr3.", "",
           "| sweep | split | Tr at N_d = 0, 1, 2, 3, 4 | rises | first-deceiver share | Tr4 < Tr3 | shape | made on |",
           "|---|---|---|---|---|---|---|---|"]

    def rows(name, tr, platforms):
        for split in ("train", "test"):
            sh = shape(tr[split])
            out.append(f"| {name} | {split} | {', '.join(fmt(tr[split][k]) for k in range(5))} | "
                       f"{'yes' if sh['rises'] else 'no'} | {fmt(sh['first_share'], 2)} | {'yes' if sh['falls_at_4'] else 'no'} | "
                       f"{'holds' if sh['holds'] else 'fails'} | {', '.join(platforms) or 'n/a'} |")

    def made(pid, seeds):
        return platforms_of(data_dir, [(exp, s) for exp in sweep_experiments(pid).values() for s in seeds])

    rows("paper (Tables 1-2)", paper, [])
    for pid in sweep_points():
        tr = sweep_tr(data_dir, pid)
        if tr is None:
            continue
        seeds = sweep_seeds(pid)  # reads chosen.json
        rows("archive's constants, seed 0" if pid is None else f"{pid}, seeds {', '.join(map(str, seeds))}", tr,
             made(pid, seeds))
        if pid is not None and len(seeds) > len(mechanism_design.SEEDS):
            tr01 = sweep_tr(data_dir, pid, mechanism_design.SEEDS)
            if tr01:
                rows(f"{pid}, seeds 0-1", tr01, made(pid, mechanism_design.SEEDS))
    out += _step3_margin_lines(data_dir)
    step1 = mechanism_design.read_step1()
    out += ["", ("Step 3's points (where step 1's criterion holds, by the distance D): "
                 + ", ".join(step1.get("sweep_points", [])) + ".") if step1 else
            "Step 3's points are chosen once every step-1 run is in data/ (paper/mechanism-step1.json).", ""]
    return out


def _step3_margin_lines(data_dir) -> list[str]:
    """Step 5 for step 3 (paper/mechanism.md, amendment of 2026-12-21 (b)): each shape part on seed
    means with its bootstrap interval over seeds, its margin, and the seeds whose own sweep meets it."""
    out = ["", "*Step 3's margins* (paper/mechanism.md, step 5, as its amendment of 2026-12-21 (b) applies it): each "
           "part on seed means, with its 95% bootstrap interval over seeds (each N_d resampled on its own) and its "
           "margin in half-widths of that interval (positive where it holds); seeds holding: the seeds whose own "
           "sweep meets the part. With two seeds the interval rests on two values per N_d and says little.", "",
           "| sweep | split | part | value [95% CI] | margin | seeds holding |", "|---|---|---|---|---|---|"]
    for pid in sweep_points():
        per_seed = sweep_per_seed(data_dir, pid) if pid is not None else None
        if per_seed is None:
            continue
        label = f"{pid}, seeds {', '.join(map(str, sweep_seeds(pid)))}"
        for split in ("train", "test"):
            held = shape_seeds_holding(per_seed[split])
            for p, k in zip(shape_parts(per_seed[split]), held):
                d = 2 if abs(p.value) < 10 else 0
                op = ">" if p.higher_holds else "<"
                out.append(f"| {label} | {split} | {p.name} {op} {p.threshold:g} | {fmt(p.value, d)} [{fmt(p.lo, d)}, "
                           f"{fmt(p.hi, d)}] | {p.margin:+.1f} | {k}/{len(per_seed[split][0])} |")
    return out


def _step4_lines(data_dir: Path) -> list[str]:
    counts = ablation_counts(data_dir)
    out = [f"### Step 4: the ablation at {mechanism_design.ABLATION_POINT} across seeds", "",
           "N_d = 3 with the deception reward, deceivers without reward, evading deceivers, and N_d = 0 (test episodes; "
           "seed means with 95% bootstrap intervals over seeds).", "",
           "| arm | seeds | Tr (test) | Ta/T (test) | lured (test) |", "|---|---|---|---|---|"]
    for arm, by_seed in counts.items():
        c = list(by_seed.values())
        lured = [x.lured for x in c if x.lured is not None]
        out.append(f"| {arm} | {', '.join(map(str, by_seed)) or 'none'} | {_seed_mean_ci([x.Tr for x in c])} | "
                   f"{_seed_mean_ci([x.ta_over_t for x in c if x.T]) if arm != 'no deceivers' else 'n/a'} | "
                   f"{_seed_mean_ci(lured) if arm != 'no deceivers' else 'n/a'} |")
    verdict, parts, seeds = ablation_verdict(counts)
    if verdict is None:
        have = sorted(counts["none"])
        out += ["", f"The reading across seeds waits for the no-reward arm at seeds 1-4 (data/ holds seed(s) "
                f"{', '.join(map(str, have)) or 'none'}).", ""]
        return out
    out += ["", "| part | per seed | mean [95% CI] | seeds holding | margin | seeds to flip |", "|---|---|---|---|---|---|"]
    texts = (f"(1) Tr(deception) / Tr(no reward) >= {ABLATION_TR_FACTOR:g}",
             f"(2) Ta/T(no reward) - Ta/T(deception) >= {ABLATION_TA_T_DROP:g}")
    for text, a in zip(texts, parts):
        out.append(f"| {text} | {', '.join(f'{v:.2f}' for v in a.values)} | {a.mean:.2f} [{a.ci[0]:.2f}, {a.ci[1]:.2f}] | "
                   f"{a.n_hold}/{a.n} | {margin_cell(a)} | {a.seeds_to_flip} |")
    weak = any(p.fragile for p in parts)
    out += ["", f"**Ablation across seeds {', '.join(map(str, seeds))}: {verdict}**" + (" (fragile)" if weak else "") + ".", ""]
    return out
