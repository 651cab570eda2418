"""The mechanism and ablation study (paper/mechanism.md) read from data/: step 1's prediction
against the stage-2 criterion per point, Tr as a product (step 2), the shape of each deceiver
sweep (step 3), the ablation at p14 across seeds (step 4), and the REPORT.md section.

All counts are per 1,000 episodes. A "sweep" maps N_d (0-4) to the experiments with that many
deceivers at one point.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from replication import mechanism as M
from replication import sensitivity as S
from replication.aggregate import PartValue, part_across_seeds
from replication.analysis.stats import fmt, margin_cell
from replication.dataview import view_of
from replication.experiments import Run
from replication.metrics import decompose_tr
from replication.numerics import short_label
from replication.paper import table_tr as paper_sweep_tr
from replication.runfiles import LOG, TEST_REACH

FIRST_SHARE_MAX = 0.5
"""Shape criterion (b): the first deceiver gives less than this share of the rise from 0 to 3."""
ABLATION_TR_FACTOR, ABLATION_TA_T_DROP = S.ABLATION_TR_FACTOR, S.ABLATION_TA_T_DROP


# ----------------------------------------------------------------- step 1
def step1_rows(data_dir: Path) -> list[dict]:
    """Per point with a prediction (mechanism.judged_points): c', c'', b, the prediction, per seed
    the criterion's quantities, and the outcome (None while a run is missing)."""
    rows = []
    for pid in M.judged_points():
        cp, cdp, b = M.reward_values(pid)
        pairs = {s: S.paired_counts(data_dir, S.full_name(pid, 0), S.full_name(pid, 3), s) for s in S.FULL_SEEDS}
        done = [p for p in pairs.values() if p is not None]
        outcome = S.meets_criterion(done) if len(done) == len(S.FULL_SEEDS) else None
        pred = M.predicted(pid)
        rows.append({"point": pid, "c_prime": cp, "c_dprime": cdp, "b": b, "predicted": pred, "pairs": pairs,
                     "criterion": outcome, "agrees": None if outcome is None else outcome == pred,
                     "secondary": pid in M.SECONDARY})
    return rows


def made_on(data_dir: Path, pid: str) -> list[str]:
    """The numeric platforms (numerics.short_label) of a point's step-1 runs in data/, sorted."""
    return platforms_of(data_dir, [(S.full_name(pid, nd), s) for nd in (0, 3) for s in S.FULL_SEEDS])


def platforms_of(data_dir: Path, runs) -> list[str]:
    """The numeric platforms (numerics.short_label) that made the (experiment, seed) runs found in
    data/, sorted; a run without a readable manifest is left out."""
    view, labels = view_of(data_dir), set()
    for exp, s in runs:
        try:
            labels.add(short_label(view.manifest(Run(exp, s).folder)["numeric_platform"]))
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return sorted(labels)


def _count_verdict(k: int, n: int) -> str:
    """The verdict when ``k`` of ``n`` reward-only points agree with the prediction."""
    if k == n:
        return "supported"
    return "partly supported" if 3 * k >= 2 * n else "not supported"


def _tally(rows: list[dict]) -> tuple[int, int, int]:
    """(points agreeing, points without an outcome yet, points) over the reward-only points."""
    primary = [r["agrees"] for r in rows if not r["secondary"]]
    return sum(bool(a) for a in primary), sum(a is None for a in primary), len(primary)


def criterion_word(outcome: bool | None) -> str:
    """The stage-2 criterion's outcome at a point, as the tables print it."""
    return "n/a" if outcome is None else ("holds" if outcome else "fails")


def mechanism_verdict(rows: list[dict]) -> tuple[str, int, int]:
    """(verdict, points agreeing, points judged) over the reward-only points (paper/mechanism.md)."""
    k, missing, n = _tally(rows)
    return ("not yet testable" if missing else _count_verdict(k, n)), k, n


def verdicts_still_open(rows: list[dict]) -> list[str]:
    """The verdicts step 1 can still reach, whatever its missing reward-only points show, best first.
    One verdict means the count is settled before its last runs land (the verdict is still
    reported "not yet testable" until they do: the rule waits for every point)."""
    k, missing, n = _tally(rows)
    reach = {_count_verdict(k + j, n) for j in range(missing + 1)}
    return [v for v in ("supported", "partly supported", "not supported") if v in reach]


def still_open_phrase(rows: list[dict]) -> str:
    """What the missing reward-only points can still decide, in words ("" once none is missing)."""
    missing = _tally(rows)[1]
    if not missing:
        return ""
    open_ = verdicts_still_open(rows)
    if len(open_) == 1:
        who = "the missing point shows" if missing == 1 else f"the {missing} missing points show"
        return f"whatever {who}, the verdict will be *{open_[0]}*"
    return "the verdict can still be " + " or ".join(f"*{v}*" for v in open_)


def step1_record(data_dir: Path) -> dict:
    """Step 1's outcome as paper/mechanism-step1.json records it: the verdict, each point's
    criterion, the distance D of the points where it holds, and ``sweep_points``: up to
    mechanism.MAX_SWEEPS of those (the selected point excepted), smallest D first. ValueError while
    a step-1 run is missing."""
    rows = step1_rows(data_dir)
    if any(r["criterion"] is None for r in rows):
        raise ValueError("step 1 is incomplete: runs missing at " + ", ".join(r["point"] for r in rows if r["criterion"] is None))
    holding = [r["point"] for r in rows if r["criterion"]]
    verdicts = S.stage2_verdicts(S.stage2_table(data_dir, holding), S.paper_reference()) if holding else {}
    order = sorted((verdicts[p]["distance"], p) for p in holding if p in M.sweep_candidates())
    verdict, k, n = mechanism_verdict(rows)
    return {"rule": "paper/mechanism.md, steps 1 and 3", "verdict": verdict, "agreeing": k, "judged": n,
            "criterion": {r["point"]: r["criterion"] for r in rows},
            "distance": {p: verdicts[p]["distance"] for p in holding},
            "sweep_points": [p for _, p in order[:M.MAX_SWEEPS]]}


def record_step1(data_dir: Path = Path("data"), repo_dir: Path | None = None) -> int:
    """Write paper/mechanism-step1.json once (``replication.decision.Decision``): 0 when written or
    already recording the same outcome, 1 while step 1 is incomplete, 2 (``EXIT_REFUSED``) when the
    recorded outcome differs from what the runs now give."""
    from datetime import date

    try:
        rec = step1_record(data_dir)
    except ValueError as err:
        print(f"record-step1: {err}")
        return 1
    status = M.STEP1.at(repo_dir).record({**rec, "date": date.today().isoformat()})
    if status == 0:
        print(f"step 1: mechanism {rec['verdict']}; step 3 sweeps {', '.join(rec['sweep_points']) or 'no point'}")
    return status


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m replication.mechanism_report",
                                description="The mechanism study (paper/mechanism.md): print its report section, "
                                            "or record step 1's outcome once its runs are in data/.")
    p.add_argument("command", choices=("section", "record-step1"))
    p.add_argument("--data", default="data")
    args = p.parse_args(argv)
    if args.command == "record-step1":
        return record_step1(Path(args.data))
    print("\n".join(section(Path(args.data))))
    return 0


# ----------------------------------------------------------------- step 2
def decomposition(data_dir, folder: str, window: int = S.FULL_WINDOW) -> dict:
    """Tr as a product in the run published in ``folder`` of ``data_dir`` (a data folder or a
    DataView): {"test": decompose_tr of its test episodes, "train": the last ``window`` training
    episodes (reach share and dwell; None without a per-episode log)}."""
    view = view_of(data_dir)
    out = {"test": decompose_tr(view.csv(folder, TEST_REACH)), "train": None}
    if LOG in view.outputs(folder):
        log = view.csv(folder, LOG)[["episode", "Tr"]]
        last = log[log["episode"] >= log["episode"].max() + 1 - window]
        hit = last["Tr"] > 0
        out["train"] = {"episodes": len(last), "reach_share": float(hit.mean()),
                        "dwell": float(last.loc[hit, "Tr"].mean()) if hit.any() else 0.0,
                        "Tr_per_1000": 1000.0 * float(last["Tr"].mean())}
    return out


def sweep_experiments(pid: str | None) -> dict[int, str]:
    """N_d -> experiment of the sweep at a point: the paper family (None: the archive's constants,
    seed 0), the recon family at the selected point, or the step-3 sweep."""
    if pid is None:
        return {nd: ("main" if nd == 3 else f"sweep-nd{nd}") for nd in range(5)}
    if pid == S.read_chosen().get("point"):
        return {nd: ("recon-main" if nd == 3 else f"recon-sweep-nd{nd}") for nd in range(5)}
    return {nd: (S.full_name(pid, nd) if nd in (0, 3) else M.sweep_name(pid, nd)) for nd in range(5)}


def sweep_seeds(pid: str | None) -> tuple[int, ...]:
    if pid is None:
        return (0,)
    if pid == S.read_chosen().get("point"):
        from replication.experiments import RECON_SEEDS

        return RECON_SEEDS
    return M.SEEDS


def decomposition_table(data_dir: Path, pid: str | None, seeds=None) -> pd.DataFrame:
    """One row per N_d of a sweep: the test decomposition's seed means (reach share, first step,
    dwell, Tr per 1,000) and, where per-episode logs exist, the training window's; the number of
    seeds the row averages. Rows only where every seed's run is in data/."""
    view, rows = view_of(data_dir), []
    for nd, exp in sweep_experiments(pid).items():
        parts = []
        for s in seeds or sweep_seeds(pid):
            folder = Run(exp, s).folder
            if TEST_REACH not in view.outputs(folder):
                parts = None
                break
            parts.append(decomposition(view, folder))
        if not parts:
            continue
        row = {"N_d": nd, "seeds": len(parts)}
        for k in ("reach_share", "first_step", "dwell", "Tr_per_1000"):
            row[f"test_{k}"] = float(np.mean([p["test"][k] for p in parts]))
        if all(p["train"] for p in parts):
            for k in ("reach_share", "dwell", "Tr_per_1000"):
                row[f"train_{k}"] = float(np.mean([p["train"][k] for p in parts]))
        rows.append(row)
    return pd.DataFrame(rows)


def step1_decomposition(data_dir: Path, step1: list[dict] | None = None) -> pd.DataFrame:
    """Tr as a product at step 1's points: one row per point and N_d (0, 3) whose runs at both of
    ``sensitivity.FULL_SEEDS`` are in data/, with the seed means of the test decomposition (reach
    share, first step, dwell, Tr per 1,000 test episodes). ``step1``: step1_rows, if already read."""
    view, rows = view_of(data_dir), []
    for r in step1_rows(view) if step1 is None else step1:
        for nd in (0, 3):
            folders = [Run(S.full_name(r["point"], nd), s).folder for s in S.FULL_SEEDS]
            if not all(TEST_REACH in view.outputs(d) for d in folders):
                continue
            parts = [decompose_tr(view.csv(d, TEST_REACH)) for d in folders]
            rows.append({"point": r["point"], "c_sum": r["c_prime"] + r["c_dprime"], "b": r["b"], "N_d": nd,
                         "secondary": r["secondary"], "criterion": r["criterion"],
                         **{k: float(np.mean([p[k] for p in parts])) for k in ("reach_share", "first_step", "dwell",
                                                                                "Tr_per_1000")}})
    return pd.DataFrame(rows, columns=["point", "c_sum", "b", "N_d", "secondary", "criterion", "reach_share",
                                       "first_step", "dwell", "Tr_per_1000"])


def sweep_frame(data_dir: Path, pid: str | None) -> pd.DataFrame:
    """Long form of a sweep, one row per N_d and seed with the run in data/: Tr and Ta/T in the last
    1,000 training episodes and in test, and the test decomposition (reach share, first step, dwell)."""
    view, rows = view_of(data_dir), []
    for nd, exp in sweep_experiments(pid).items():
        for s in sweep_seeds(pid):
            got = S.run_counts(view, exp, s, S.FULL_WINDOW)
            folder = Run(exp, s).folder
            if got is None or TEST_REACH not in view.outputs(folder):
                continue
            dec = decompose_tr(view.csv(folder, TEST_REACH))
            rows.append({"N_d": nd, "seed": s, "Tr_train": got[0].Tr, "Tr_test": got[1].Tr,
                         "TaT_train": got[0].ta_over_t, "TaT_test": got[1].ta_over_t, "reach_share": dec["reach_share"],
                         "first_step": dec["first_step"], "dwell": dec["dwell"]})
    return pd.DataFrame(rows, columns=["N_d", "seed", "Tr_train", "Tr_test", "TaT_train", "TaT_test", "reach_share",
                                       "first_step", "dwell"])


# ----------------------------------------------------------------- step 3
def rise_shares(tr) -> list[float]:
    """Tr by N_d (a mapping or sequence indexed 0-4) as shares of its rise from N_d = 0 to 3:
    0 at N_d = 0, 1 at N_d = 3; all NaN where there is no rise (Tr3 <= Tr0)."""
    rise = tr[3] - tr[0]
    return [(tr[k] - tr[0]) / rise if rise > 0 else math.nan for k in range(len(tr))]


def shape(tr: dict[int, float]) -> dict:
    """The shape criterion (paper/mechanism.md, step 3) on Tr by N_d (0-4): (a) rises at each step
    from 0 to 3; (b) first-deceiver share of that rise below 0.5; (c) Tr4 < Tr3."""
    rise = tr[3] - tr[0]
    share = rise_shares(tr)[1]
    a = tr[0] < tr[1] < tr[2] < tr[3]
    b = bool(rise > 0 and share < FIRST_SHARE_MAX)
    c = tr[4] < tr[3]
    return {"rises": a, "first_share": share, "graded": b, "falls_at_4": c, "holds": bool(a and b and c)}


def sweep_tr(data_dir: Path, pid: str | None, seeds=None) -> dict[str, dict[int, float]] | None:
    """Seed means of Tr by N_d in the last 1,000 training episodes ("train") and in test ("test"),
    or None while a run of the sweep is missing."""
    out = {"train": {}, "test": {}}
    for nd, exp in sweep_experiments(pid).items():
        got = [S.run_counts(data_dir, exp, s, S.FULL_WINDOW) for s in seeds or sweep_seeds(pid)]
        if any(g is None for g in got):
            return None
        out["train"][nd] = float(np.mean([g[0].Tr for g in got]))
        out["test"][nd] = float(np.mean([g[1].Tr for g in got]))
    return out


def sweep_points() -> list[str | None]:
    """The sweeps there are or will be: the archive's constants, the selected point, step 3's."""
    return [None, S.read_chosen().get("point"), *M.read_step1().get("sweep_points", [])]


# ----------------------------------------------------------------- step 4
ARMS = {"deception": "recon-main", "none": S.ablation_name(M.ABLATION_POINT, "none"),
        "evade": "recon-control", "no deceivers": "recon-sweep-nd0"}


def ablation_counts(data_dir: Path) -> dict[str, dict[int, S.Counts]]:
    """Arm -> seed -> test counts at p14, for the seeds (0-4) at which data/ holds the arm's run."""
    out = {}
    for arm, exp in ARMS.items():
        out[arm] = {}
        for s in (0, *M.NO_REWARD_SEEDS):
            got = S.run_counts(data_dir, exp, s, S.FULL_WINDOW)
            if got is not None:
                out[arm][s] = got[1]
    return out


def ablation_verdict(counts: dict[str, dict[int, S.Counts]]):
    """The step-4 reading across the seeds with both the deception and no-reward arms: (verdict,
    [part (1), part (2)] as aggregate.PartAcrossSeeds, seeds) or (None, [], seeds) with fewer than
    two such seeds, or while a planned seed is missing."""
    seeds = sorted(set(counts["deception"]) & set(counts["none"]))
    if len(seeds) < 2 or len(seeds) < 1 + len(M.NO_REWARD_SEEDS):
        return None, [], seeds
    p1 = [PartValue(None, counts["deception"][s].Tr / max(counts["none"][s].Tr, 1.0), low=ABLATION_TR_FACTOR) for s in seeds]
    p2 = [PartValue(None, counts["none"][s].ta_over_t - counts["deception"][s].ta_over_t, low=ABLATION_TA_T_DROP)
          for s in seeds]
    parts = []
    for ps in (p1, p2):
        ps = [PartValue(p.low <= p.value, p.value, low=p.low) for p in ps]
        parts.append(part_across_seeds(ps))
    k = sum(p.holds for p in parts)
    verdict = {2: "deception beyond bodies", 0: "bodies, not deception", 1: "mixed"}[k]
    return verdict, parts, seeds


# ----------------------------------------------------------------- report
def _seed_mean_ci(values) -> str:
    from replication.aggregate import interval

    if not values:
        return "n/a"
    lo, hi = interval(values)
    d = 2 if max(abs(v) for v in values) < 10 else 0
    return f"{fmt(float(np.mean(values)), d)} [{fmt(lo, d)}, {fmt(hi, d)}]"


def section(data_dir: Path = Path("data")) -> list[str]:
    """The REPORT.md section of the study (Markdown lines); ``data_dir``: a data folder or a DataView."""
    data_dir = view_of(data_dir)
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
        for s in S.FULL_SEEDS:
            p = r["pairs"][s]
            if p is None:
                cells.append("missing")
                continue
            tr0, te0, tr3, te3 = p
            cells.append(f"{S.tr_ratio(tr3.Tr, tr0.Tr):.1f}, {S.tr_ratio(te3.Tr, te0.Tr):.1f}")
            tat.append(f"{te3.ta_over_t:.2f}")
        crit = criterion_word(r["criterion"])
        agree = "n/a" if r["agrees"] is None else ("yes" if r["agrees"] else "**no**")
        label = r["point"] + (" (secondary)" if r["secondary"] else "")
        out.append(f"| {label} | {r['c_prime']:g} | {r['c_dprime']:g} | {r['b']:g} | {r['c_prime'] + r['c_dprime']:g} | "
                   f"{'holds' if r['predicted'] else 'fails'} | {'; '.join(cells)} | {', '.join(tat) or 'n/a'} | {crit} | {agree} | "
                   f"{', '.join(made_on(data_dir, r['point'])) or 'n/a'} |")
    sec = [r for r in rows if r["secondary"] and r["agrees"] is not None]
    missing = _tally(rows)[1]
    out += ["", f"**Mechanism: {verdict}** ({k} of {n} reward-only points agree with the prediction"
            + (f"; {missing} still {'lacks' if missing == 1 else 'lack'} runs: {still_open_phrase(rows)}" if missing else "")
            + "). Secondary points agreeing: "
            + (f"{sum(r['agrees'] for r in sec)} of {len(sec)} judged." if sec else "none judged yet."), ""]
    return out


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
        if pid is not None and len(seeds) > len(M.SEEDS):
            tr01 = sweep_tr(data_dir, pid, M.SEEDS)
            if tr01:
                rows(f"{pid}, seeds 0-1", tr01, made(pid, M.SEEDS))
    step1 = M.read_step1()
    out += ["", ("Step 3's points (where step 1's criterion holds, by the distance D): "
                 + ", ".join(step1.get("sweep_points", [])) + ".") if step1 else
            "Step 3's points are chosen once every step-1 run is in data/ (paper/mechanism-step1.json).", ""]
    return out


def _step4_lines(data_dir: Path) -> list[str]:
    counts = ablation_counts(data_dir)
    out = [f"### Step 4: the ablation at {M.ABLATION_POINT} across seeds", "",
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


if __name__ == "__main__":
    raise SystemExit(main())
