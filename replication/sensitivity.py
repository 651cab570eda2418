"""The pre-registered sensitivity study (paper/sensitivity.md) read from data/: its responses, the
stage-1 selection, the stage-2 criterion, the distance to the paper's tables, the ablation
reading, the REPORT.md section and the command line that records the study's decisions.

The design (points, run names, lengths, seeds, thresholds, the recorded decisions) is
``replication.sensitivity_design``'s; every name of it is re-exported here.

All counts are per 1,000 episodes; Ta/T is the share of defender-attacking contacts made on
attackers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from replication.analysis.stats import fmt
from replication.paper import reference_counts as paper_reference
from replication.runfiles import MANIFEST
from replication.sensitivity_design import (  # noqa: F401  (the design, re-exported)
    ABLATION_ARMS,
    ABLATION_SEEDS,
    ABLATION_TA_T_DROP,
    ABLATION_TR_FACTOR,
    ARCHIVE_POINT,
    BASE_POINT,
    CHOSEN_FILE,
    FULL_EPISODES,
    FULL_SEEDS,
    FULL_WINDOW,
    N_SELECT,
    POINT,
    POINTS,
    REPO_DIR,
    SCREEN_EPISODES,
    SCREEN_SEEDS,
    SCREEN_WINDOW,
    SELECTION_FILE,
    TA_T_MAX,
    TR0_SCREEN_MAX,
    TR_RATIO_MIN,
    Point,
    ablation_experiment,
    ablation_name,
    ablation_points,
    full_name,
    read_chosen,
    read_selection,
    screen_name,
    selected_ablation_point,
)


# ----------------------------------------------------------------- responses
@dataclass(frozen=True)
class Counts:
    """T, Ta, Tr per 1,000 episodes over some episodes of one run."""

    T: float
    Ta: float
    Tr: float
    lured: float | None = None

    @property
    def ta_over_t(self) -> float:
        return self.Ta / self.T if self.T else math.nan


def window_counts(blocks, window: int, episodes: int) -> Counts:
    """Counts per 1,000 episodes over the last ``window`` training episodes, from a compact log
    (replication.metrics.blocks: first_episode, episodes, T, Ta, Tr, lured)."""
    last = blocks[blocks["first_episode"] >= episodes - window]
    n = int(last["episodes"].sum())
    if n != window:
        raise ValueError(f"the log covers {n} of the last {window} episodes")
    per = 1000.0 / n
    lured = float((last["lured"] * last["episodes"]).sum() / n)
    return Counts(float(last["T"].sum()) * per, float(last["Ta"].sum()) * per, float(last["Tr"].sum()) * per, lured)


def test_counts(stats: dict) -> Counts:
    per = 1000.0 / stats["episodes"]
    return Counts(stats["T"] * per, stats["Ta"] * per, stats["Tr"] * per, stats.get("lured"))


def tr_ratio(tr3: float, tr0: float) -> float:
    return tr3 / max(tr0, 1.0)


def screen_score(tr3: float, tr0: float) -> float:
    """Ranking score of the screen: log((Tr3 + 100) / (Tr0 + 100))."""
    return math.log((tr3 + 100.0) / (tr0 + 100.0))


@dataclass(frozen=True)
class ScreenResult:
    point: str
    tr0: float
    """Mean over seeds of Tr at N_d = 0, last 2,000 training episodes, per 1,000 episodes."""
    tr3: float
    ta_t3: float
    """Mean over seeds of Ta/T at N_d = 3 (same window)."""
    lured3_test: float
    score: float
    """Mean over seeds (paired by seed) of ``screen_score``."""

    @property
    def low_tr0(self) -> bool:
        return self.tr0 <= TR0_SCREEN_MAX

    @property
    def luring(self) -> bool:
        return self.ta_t3 <= TA_T_MAX


def select(results: list[ScreenResult], n: int = N_SELECT) -> list[str]:
    """The stage-2 points, in rank order (paper/sensitivity.md, "Stage 1 decision"):
    1. points passing both filters, by score (highest first; ties: lower Ta/T at N_d = 3);
    2. then points passing filter (i) only, by Ta/T at N_d = 3 (lowest first);
    3. then the rest, by Tr at N_d = 0 (lowest first).
    The archive point p12 runs at stage 2 in any case and takes no place here."""
    pool = [r for r in results if r.point != ARCHIVE_POINT]
    both = sorted((r for r in pool if r.low_tr0 and r.luring), key=lambda r: (-r.score, r.ta_t3, r.point))
    low = sorted((r for r in pool if r.low_tr0 and not r.luring), key=lambda r: (r.ta_t3, r.point))
    rest = sorted((r for r in pool if not r.low_tr0), key=lambda r: (r.tr0, r.point))
    return [r.point for r in (both + low + rest)[:n]]


def meets_criterion(pairs: list[tuple[Counts, Counts, Counts, Counts]]) -> bool:
    """Stage-2 criterion at a point. ``pairs``: per seed, (train N_d=0, test N_d=0, train N_d=3,
    test N_d=3). Holds if for every seed, in the training window and in the test episodes,
    Tr(N_d = 3) >= 2 x Tr(N_d = 0) and Ta/T at N_d = 3 <= 0.6."""
    if not pairs:
        return False
    for train0, test0, train3, test3 in pairs:
        for zero, three in ((train0, train3), (test0, test3)):
            if not three.Tr >= TR_RATIO_MIN * zero.Tr:
                return False
            if not three.ta_over_t <= TA_T_MAX:
                return False
    return True


def paper_distance(ours: dict[tuple[str, int], Counts], paper: dict[tuple[str, int], dict[str, float]]) -> float:
    """Mean of |ln(max(ours, 1) / paper)| over {train window, test} x {N_d = 0, 3} x {T, Ta, Tr};
    ``ours`` holds seed means, keyed like ``paper`` by (split, N_d) with split "train" or "test"."""
    terms = []
    for key, ref in paper.items():
        c = ours[key]
        for q in ("T", "Ta", "Tr"):
            terms.append(abs(math.log(max(getattr(c, q), 1.0) / ref[q])))
    return sum(terms) / len(terms)


# ----------------------------------------------------------------- reading the study's runs
def _run_folder(data_dir: Path, experiment: str, seed: int) -> Path:
    """The folder under data/ that holds the study's run (``Run.folder``: some of its runs are
    published under another experiment's name, replication.experiments._sensitivity_shared)."""
    from replication.experiments import Run

    return Path(data_dir) / Run(experiment, seed).folder


def run_counts(data, experiment: str, seed: int, window: int) -> tuple[Counts, Counts] | None:
    """(training window, test) counts of a published run, or None if it is not in data/ at the
    experiment's full length. ``data``: a data folder or a ``replication.dataview.DataView``."""
    from replication.dataview import view_of

    view = view_of(data)
    got = view.full_run(experiment, seed)
    if got is None:
        return None
    log, episodes, folder = got
    return window_counts(log, window, episodes), test_counts(view.test_stats(folder))


def tr_curve(data_dir: Path, experiment: str, seed: int, block: int = 1000):
    """Tr per 1,000 episodes in consecutive blocks of ``block`` training episodes of a published
    full-length run, indexed by the block's last episode; None if the run is not in data/."""
    from replication.dataview import view_of

    got = view_of(data_dir).full_run(experiment, seed)
    if got is None:
        return None
    from replication.metrics import block_totals
    from replication.plotting import block_sums

    tr = block_sums(block_totals(got[0]), ["Tr"], block)["Tr"] * (1000.0 / block)
    return tr.set_axis(tr.index * 1000).rename_axis("episode")


def screen_table(data_dir: Path = Path("data")):
    """One row per point and seed with both screen runs published: the responses of the screen."""
    import pandas as pd

    rows = []
    for p in POINTS:
        for s in SCREEN_SEEDS:
            zero = run_counts(data_dir, screen_name(p.id, 0), s, SCREEN_WINDOW)
            three = run_counts(data_dir, screen_name(p.id, 3), s, SCREEN_WINDOW)
            if zero is None or three is None:
                continue
            (tr0, te0), (tr3, te3) = zero, three
            rows.append({"point": p.id, "label": p.label, "seed": s, "Tr0": tr0.Tr, "Tr3": tr3.Tr,
                         "ratio": tr_ratio(tr3.Tr, tr0.Tr), "score": screen_score(tr3.Tr, tr0.Tr),
                         "TaT3": tr3.ta_over_t, "T3": tr3.T, "Ta3": tr3.Ta, "lured3_test": te3.lured,
                         "Tr0_test": te0.Tr, "Tr3_test": te3.Tr, "TaT3_test": te3.ta_over_t})
    return pd.DataFrame(rows)


def screen_results(table) -> list[ScreenResult]:
    """Seed means of the points whose every screen run is published."""
    out = []
    for pid, g in table.groupby("point", sort=True):
        if len(g) < len(SCREEN_SEEDS):
            continue
        out.append(ScreenResult(pid, float(g["Tr0"].mean()), float(g["Tr3"].mean()), float(g["TaT3"].mean()),
                                float(g["lured3_test"].mean()), float(g["score"].mean())))
    return out


def paired_counts(data_dir: Path, zero: str, three: str, seed: int) -> tuple[Counts, ...] | None:
    """(train N_d=0, test N_d=0, train N_d=3, test N_d=3) counts of experiments ``zero`` and
    ``three`` at ``seed`` (training window: the last FULL_WINDOW episodes), the argument of
    ``meets_criterion``; None unless both are in data/ at full length."""
    a, b = run_counts(data_dir, zero, seed, FULL_WINDOW), run_counts(data_dir, three, seed, FULL_WINDOW)
    return None if a is None or b is None else (*a, *b)


def stage2_table(data_dir: Path = Path("data"), points=None):
    """One row per stage-2 point and seed with all four of its runs published (train window and test)."""
    import pandas as pd

    rows = []
    for pid in points or [ARCHIVE_POINT, *read_selection().get("stage2", [])]:
        for s in FULL_SEEDS:
            counts = paired_counts(data_dir, full_name(pid, 0), full_name(pid, 3), s)
            if counts is None:
                continue
            row = {"point": pid, "seed": s}
            for (split, nd), c in zip((("train", 0), ("test", 0), ("train", 3), ("test", 3)), counts):
                row.update({f"{q}{nd}_{split}": getattr(c, q) for q in ("T", "Ta", "Tr")})
            rows.append(row)
    return pd.DataFrame(rows)


def stage2_verdicts(t2, paper: dict) -> dict[str, dict]:
    """Per stage-2 point with every seed done: whether the criterion holds, and the distance D."""
    out = {}
    for pid, g in t2.groupby("point", sort=False):
        if len(g) < len(FULL_SEEDS):
            continue
        pairs = [(Counts(r.T0_train, r.Ta0_train, r.Tr0_train), Counts(r.T0_test, r.Ta0_test, r.Tr0_test),
                  Counts(r.T3_train, r.Ta3_train, r.Tr3_train), Counts(r.T3_test, r.Ta3_test, r.Tr3_test)) for r in g.itertuples()]
        out[pid] = {"criterion": meets_criterion(pairs), "distance": paper_distance(_seed_means(g), paper)}
    return out


def _seed_means(g) -> dict[tuple[str, int], Counts]:
    """Counts of one stage-2 point averaged over its seeds' rows, keyed by (split, N_d)."""
    return {(sp, nd): Counts(g[f"T{nd}_{sp}"].mean(), g[f"Ta{nd}_{sp}"].mean(), g[f"Tr{nd}_{sp}"].mean())
            for sp in ("train", "test") for nd in (0, 3)}


def held_out_criterion(data_dir: Path, seeds) -> list[dict]:
    """The stage-2 criterion at each of ``seeds`` (the recon family's seeds that took no part in
    the selection; paper/aggregation.md, amendment of 2026-12-16 (b)) where data/ holds recon-main
    and recon-sweep-nd0: [{"seed", "counts": (train N_d=0, test N_d=0, train N_d=3, test N_d=3),
    "holds"}]."""
    out = []
    for s in seeds:
        counts = paired_counts(data_dir, "recon-sweep-nd0", "recon-main", s)
        if counts is not None:
            out.append({"seed": s, "counts": counts, "holds": meets_criterion([counts])})
    return out


def held_out_label(rows: list[dict], n_seeds: int) -> str | None:
    """"confirmed", "partly confirmed" or "not confirmed" once all ``n_seeds`` held-out seeds are
    in ``rows`` (``held_out_criterion``), else None."""
    if len(rows) < n_seeds:
        return None
    k = sum(r["holds"] for r in rows)
    return "confirmed" if k == n_seeds else ("partly confirmed" if k else "not confirmed")


def choose(verdicts: dict[str, dict]) -> str | None:
    """The selected point (paper/sensitivity.md, "Selection"): the smallest distance D among the
    points where the criterion holds; None if it holds nowhere."""
    ok = sorted((v["distance"], pid) for pid, v in verdicts.items() if v["criterion"])
    return ok[0][1] if ok else None


def ablation_table(data_dir: Path = Path("data"), points=None):
    """One row per ablation point and arm published at full length (seed 0): training window and
    test counts (T, Ta, Tr, Ta/T; the lured share in the test)."""
    import pandas as pd

    rows = []
    for pid in points or ablation_points():
        for arm in ABLATION_ARMS:
            c = run_counts(data_dir, ablation_experiment(pid, arm), ABLATION_SEEDS[0], FULL_WINDOW)
            if c is None:
                continue
            train, test = c
            rows.append({"point": pid, "arm": arm, "Tr_train": train.Tr, "TaT_train": train.ta_over_t, "T_test": test.T,
                         "Ta_test": test.Ta, "Tr_test": test.Tr, "TaT_test": test.ta_over_t, "lured_test": test.lured})
    return pd.DataFrame(rows, columns=["point", "arm", "Tr_train", "TaT_train", "T_test", "Ta_test", "Tr_test", "TaT_test",
                                       "lured_test"])


def ablation_parts(deception: Counts, none: Counts) -> tuple[bool, bool]:
    """The two parts of the pre-registered ablation reading (test episodes): Tr with the deception
    reward >= 1.5 x Tr without reward; Ta/T with it at least 0.1 lower."""
    return (bool(deception.Tr >= ABLATION_TR_FACTOR * none.Tr),
            bool(deception.ta_over_t <= none.ta_over_t - ABLATION_TA_T_DROP))


def deception_beyond_bodies(deception: Counts, none: Counts) -> bool:
    """The ablation reading (one seed: a description, not a verdict): both ``ablation_parts`` hold."""
    return all(ablation_parts(deception, none))


def ablation_arms(t) -> dict[str, dict[str, Counts]]:
    """Per point of an ``ablation_table``, its arms' test counts (arm -> Counts)."""
    return {pid: {r.arm: Counts(r.T_test, r.Ta_test, r.Tr_test) for r in g.itertuples()}
            for pid, g in t.groupby("point", sort=False)}


def _ablation_lines(data_dir: Path, t=None) -> list[str]:
    t = ablation_table(data_dir) if t is None else t
    out = ["**Ablation** (N_d = 3 at seed 0, test episodes and last 1,000 training episodes; paper/sensitivity.md, "
           "\"Ablation reading\": deception counts as more than extra bodies if test Tr with the deception reward is "
           f"at least {ABLATION_TR_FACTOR:g} x Tr without reward and test Ta/T at least {ABLATION_TA_T_DROP:g} lower; one "
           "seed, so a description, not a verdict).", ""]
    if not len(t):
        return out + ["No ablation run is in data/ yet.", ""]
    out += ["| point | deceivers | Tr train / test | Ta/T train / test | lured (test) |", "|---|---|---|---|---|"]
    for r in t.itertuples():
        out.append(f"| {r.point} | {r.arm} | {fmt(r.Tr_train)} / {fmt(r.Tr_test)} | {fmt(r.TaT_train, 2)} / "
                   f"{fmt(r.TaT_test, 2)} | {fmt(r.lured_test, 2)} |")
    out.append("")
    for pid, arms in ablation_arms(t).items():
        if "deception" in arms and "none" in arms:
            d, n = arms["deception"], arms["none"]
            tr_ok, ta_ok = ablation_parts(d, n)
            out.append(f"- {pid}: deception {'is' if tr_ok and ta_ok else 'is not'} more than extra bodies "
                       f"by the reading: test Tr {fmt(d.Tr)} against {fmt(n.Tr)} without reward, "
                       f"{d.Tr / max(n.Tr, 1.0):.2f} x ({'meets' if tr_ok else 'below'} {ABLATION_TR_FACTOR:g} x); Ta/T "
                       f"{fmt(d.ta_over_t, 2)} against {fmt(n.ta_over_t, 2)} ({'at least' if ta_ok else 'less than'} "
                       f"{ABLATION_TA_T_DROP:g} lower).")
        else:
            wait = [ablation_experiment(pid, a) for a in ("deception", "none") if a not in arms]
            out.append(f"- {pid}: the reading waits for {' and '.join(wait)} (seed {ABLATION_SEEDS[0]}).")
    return out + [""]


def points_that_hold(chosen: dict) -> list[str]:
    """The stage-2 points at which the pre-registered criterion holds, as recorded in ``chosen``
    (paper/selected-constants.json)."""
    return [pid for pid, v in chosen.get("stage2", {}).items() if v.get("criterion")]


def brief(data_dir: Path = Path("data"), ablation=None) -> list[str]:
    """The study's answer in two sentences for the top of REPORT.md (empty before the selection):
    where the criterion holds and fails, the selected point, and the ablation reading per point
    (``ablation``: the ``ablation_table`` if already read)."""
    chosen = read_chosen()
    if not chosen:
        return []
    verdicts, held = chosen.get("stage2", {}), points_that_hold(chosen)
    failed = [pid for pid in verdicts if pid not in held]
    out = (f"**Which constants decide the headline claims** (the pre-registered sensitivity study, [below](#which-constants-decide-the-headline-claims)): "  # noqa: E501
           f"the paper's pattern holds at {', '.join(held) or 'no stage-2 point'}"
           + (f" and fails at {', '.join(failed)}" if failed else "") + "; the recon family runs at "
           + (f"**{chosen['point']}** ({POINT[chosen['point']].label})." if chosen.get("point") else "the archive's constants."))
    arms = ablation_arms(ablation_table(data_dir) if ablation is None else ablation)
    readings = {pid: deception_beyond_bodies(a["deception"], a["none"]) for pid, a in arms.items()
                if "deception" in a and "none" in a}
    if readings:
        beyond = [pid for pid, ok in readings.items() if ok]
        out += (f" In the ablation (N_d = 3, seed 0, at {', '.join(readings)}) deception is more than extra bodies "
                f"at {', '.join(beyond) if beyond else 'none of them'}.")
    return [out, ""]


def report_section(data_dir: Path = Path("data"), ablation=None) -> list[str]:
    """The REPORT.md section "Which constants decide the headline claims" (markdown lines)."""
    table = screen_table(data_dir)
    results = {r.point: r for r in (screen_results(table) if len(table) else [])}
    done = {(r.point, r.seed) for r in table.itertuples()} if len(table) else set()
    paper = paper_reference()
    out = ["## Which constants decide the headline claims", "",
           "The pre-registered sensitivity study (`paper/sensitivity.md`, committed before its first run) varies "
           "the unstated constants that set the attackers' trade-off between reaching a target and being "
           "intercepted. Counts per 1,000 episodes; the screen's responses are taken over the last "
           f"{SCREEN_WINDOW:,} of {SCREEN_EPISODES:,} training episodes, the lured share over 1,000 test episodes. "
           f"The paper: Tr {fmt(paper[('train', 0)]['Tr'])} at N_d = 0 and {fmt(paper[('train', 3)]['Tr'])} at "
           "N_d = 3 (Table 1). Figure: [sensitivity_screen](figures/sensitivity_screen.png).", ""]
    out += [f"**Stage 1 (screen): {len(results)} of {len(POINTS)} points complete at both seeds; "
            f"{len(done)} of {len(POINTS) * len(SCREEN_SEEDS)} point-seeds.**", ""]
    if len(table):
        out += ["| point | constants | seeds | Tr (N_d=0) | Tr (N_d=3) | Tr ratio | Ta/T (N_d=3) | lured (N_d=3, test) | (i) Tr0 <= "
                f"{TR0_SCREEN_MAX:,} | (ii) Ta/T <= {TA_T_MAX} |", "|---|---|---|---|---|---|---|---|---|---|"]
        for pid, g in table.groupby("point", sort=True):
            r = results.get(pid)
            spread = lambda col, d=0: fmt(g[col].mean(), d) + (f" ({fmt(g[col].min(), d)}-{fmt(g[col].max(), d)})" if len(g) > 1 else "")
            flag = lambda ok: "n/a" if r is None else ("yes" if ok else "no")
            out.append(f"| {pid} | {POINT[pid].label} | {len(g)} | {spread('Tr0')} | {spread('Tr3')} | {spread('ratio', 2)} | "
                       f"{spread('TaT3', 2)} | {spread('lured3_test', 2)} | {flag(r and r.low_tr0)} | {flag(r and r.luring)} |")
        out += ["", "Values: mean over the seeds done (range in brackets). Filters and ranking: paper/sensitivity.md, "
                "\"Stage 1 decision\"; they are applied only once all points are complete.", ""]
    sel = read_selection()
    if sel.get("stage2"):
        out += [f"**Selected for stage 2** (by the pre-registered rule): {', '.join(sel['stage2'])}, and {ARCHIVE_POINT}; "
                f"the screen's best point is {sel['best']}.", ""]
    else:
        out += ["**Stage 2 (full length) has not started:** it begins once the screen is complete and "
                "`python -m replication.sensitivity select` has recorded the points.", ""]
    t2 = stage2_table(data_dir)
    if len(t2):
        out += ["| point | seeds | Tr0 train / test | Tr3 train / test | Ta/T3 train / test | criterion | distance D |",
                "|---|---|---|---|---|---|---|"]
        verdicts = stage2_verdicts(t2, paper)
        for pid, g in t2.groupby("point", sort=False):
            verdict = (("holds" if verdicts[pid]["criterion"] else "fails") if pid in verdicts
                       else f"{len(g)} of {len(FULL_SEEDS)} seeds")
            means = _seed_means(g)
            out.append(f"| {pid} | {len(g)} | {fmt(means[('train', 0)].Tr)} / {fmt(means[('test', 0)].Tr)} | "
                       f"{fmt(means[('train', 3)].Tr)} / {fmt(means[('test', 3)].Tr)} | "
                       f"{fmt(means[('train', 3)].ta_over_t, 2)} / {fmt(means[('test', 3)].ta_over_t, 2)} | {verdict} | "
                       f"{fmt(paper_distance(means, paper), 2)} |")
        out += ["", "Figures: [sensitivity_stage2](figures/sensitivity_stage2.png) (the criterion's quantities) and "
                "[sensitivity_stage2_curves](figures/sensitivity_stage2_curves.png) (Tr over training).", ""]
    return out + _selection_lines() + _ablation_lines(data_dir, ablation)


def ranges_covered() -> str:
    """The design's ranges in words (for the plain "no" of the selection)."""
    def values(key, default):
        return sorted({p.scenario.get(key, default) for p in POINTS})
    return (f"c' in {{{', '.join(f'{v:g}' for v in values('c_prime', 10.0))}}}, c'' in "
            f"{{{', '.join(f'{v:g}' for v in values('c_dprime', -5.0))}}}, b in {{{', '.join(f'{v:g}' for v in values('b', -1.0))}}}, "
            f"and, at {BASE_POINT}: " + "; ".join(p.label.split(", ", 1)[1] for p in POINTS if ", " in p.label))


def _selection_lines() -> list[str]:
    chosen = read_chosen()
    if not chosen:
        return []
    verdicts, held = chosen.get("stage2", {}), points_that_hold(chosen)
    if chosen.get("point"):
        pid = chosen["point"]
        return [f"**Selection.** The paper's pattern holds at {', '.join(held)}; the closest to the paper's Tables 1-2 "
                f"(distance D {verdicts[pid]['distance']:.2f}) is **{pid}** ({POINT[pid].label}), recorded in "
                f"`{CHOSEN_FILE}` ({chosen.get('date', 'undated')}) as the constants of the recon family.", ""]
    return [f"**Selection: none.** The paper's pattern (pre-registered criterion) holds at no stage-2 point "
            f"({', '.join(verdicts)}), within the ranges covered: {ranges_covered()}. The recon family therefore runs "
            f"at the archive's constants (`{CHOSEN_FILE}`, {chosen.get('date', 'undated')}).", ""]


def main(argv: list[str] | None = None) -> int:
    import argparse
    import hashlib
    import sys
    from datetime import date

    ap = argparse.ArgumentParser(prog="python -m replication.sensitivity",
                                 description="The sensitivity study's stage-1 responses and selection (paper/sensitivity.md).")
    ap.add_argument("command", choices=("screen", "select", "choose"),
                    help="screen: print the responses; select: record the stage-2 points; "
                         "choose: apply the stage-2 criterion and record the selected constants")
    ap.add_argument("--data", default="data")
    args = ap.parse_args(argv)
    data = Path(args.data)
    if args.command == "choose":
        return _choose(data)
    table = screen_table(data)
    results = screen_results(table) if len(table) else []
    for r in results:
        print(f"{r.point}  Tr0 {r.tr0:8.0f}  Tr3 {r.tr3:8.0f}  Ta/T3 {r.ta_t3:5.2f}  lured3 {r.lured3_test:5.2f}  "
              f"score {r.score:+.2f}  {'(i)' if r.low_tr0 else '   '} {'(ii)' if r.luring else ''}")
    print(f"{len(results)} of {len(POINTS)} points complete")
    if args.command == "screen":
        return 0
    if len(results) < len(POINTS):
        print("select: the screen is not complete; run `make sensitivity` first", file=sys.stderr)
        return 2
    chosen = select(results)
    used = {}
    for p in POINTS:
        for nd in (0, 3):
            for s in SCREEN_SEEDS:
                m = _run_folder(data, screen_name(p.id, nd), s) / MANIFEST
                used[str(m.parent.relative_to(data))] = hashlib.sha256(m.read_bytes()).hexdigest()
    record = {"stage2": chosen, "best": chosen[0], "date": date.today().isoformat(),
              "rule": "paper/sensitivity.md, Stage 1 decision", "screen_manifests_sha256": used}
    print(f"stage 2: {', '.join(chosen)} (and {ARCHIVE_POINT}); best point {chosen[0]}")
    return _record(SELECTION_FILE, record, ("stage2", "best", "screen_manifests_sha256"))


def _record(name: Path, record: dict, same: tuple[str, ...]) -> int:
    """Write a decision of the study into the repository once (``replication.decision.Decision``):
    a second call with the same result (the keys ``same``) leaves the file as it is, its date
    included; a different result is refused (exit status 2), since a recorded decision is never
    changed (paper/sensitivity.md)."""
    from replication.decision import Decision

    return Decision(name, "paper/sensitivity.md", REPO_DIR).record(record, same)


def _choose(data: Path) -> int:
    import sys
    from datetime import date

    sel = read_selection()
    if not sel.get("stage2"):
        print("choose: no stage-2 points recorded yet (run `select` after the screen)", file=sys.stderr)
        return 2
    points = [ARCHIVE_POINT, *sel["stage2"]]
    verdicts = stage2_verdicts(stage2_table(data, points), paper_reference())
    missing = [p for p in points if p not in verdicts]
    if missing:
        print(f"choose: stage 2 is not complete at {', '.join(missing)}", file=sys.stderr)
        return 2
    for pid, v in verdicts.items():
        print(f"{pid}  criterion {'holds' if v['criterion'] else 'fails'}  D {v['distance']:.3f}")
    best = choose(verdicts)
    record = {"point": best, "scenario": POINT[best].scenario if best else {}, "date": date.today().isoformat(),
              "rule": "paper/sensitivity.md, Selection", "stage2": verdicts}
    print(f"selected: {best} ({POINT[best].label})" if best else
          "the paper's pattern holds at no stage-2 point: the seeds study uses the archive's constants")
    return _record(CHOSEN_FILE, record, ("point", "scenario", "stage2"))


if __name__ == "__main__":
    raise SystemExit(main())
