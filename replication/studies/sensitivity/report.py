"""The sensitivity study's lines of REPORT.md: ``brief`` (its answer near the top) and
``section`` ("Which constants decide the headline claims"), both from a DataView."""

from __future__ import annotations

from pathlib import Path

from replication.dataview import DataView, view_of
from replication.paper import reference_counts as paper_reference
from replication.stats import fmt
from replication.studies.sensitivity.design import (
    ABLATION_SEEDS,
    ABLATION_TA_T_DROP,
    ABLATION_TR_FACTOR,
    ARCHIVE_POINT,
    BASE_POINT,
    CHOSEN_FILE,
    FULL_SEEDS,
    POINT,
    POINTS,
    SCREEN_EPISODES,
    SCREEN_SEEDS,
    SCREEN_WINDOW,
    TA_T_MAX,
    TR0_SCREEN_MAX,
    ablation_experiment,
    read_chosen,
    read_selection,
)
from replication.studies.sensitivity.read import ablation_table, screen_table, stage2_table
from replication.studies.sensitivity.rules import (
    ablation_arms,
    ablation_parts,
    deception_beyond_bodies,
    paper_distance,
    points_that_hold,
    screen_results,
    seed_means,
    stage2_verdicts,
)

NAME = "sensitivity"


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


def brief(view: DataView | Path = Path("data"), ablation=None) -> list[str]:
    """The study's answer in two sentences for the top of REPORT.md (empty before the selection):
    where the criterion holds and fails, the selected point, and the ablation reading per point
    (``view``: the report's DataView, or a data folder; ``ablation``: the ``ablation_table`` if
    already read)."""
    data_dir = view_of(view)
    chosen = read_chosen()
    if not chosen:
        return []
    verdicts, held = chosen.get("stage2", {}), points_that_hold(chosen)
    failed = [pid for pid in verdicts if pid not in held]
    out = (f"**Which constants decide the headline claims** (the pre-registered sensitivity study, [below](#which-constants-decide-the-headline-claims)): "  # noqa: E501
           f"the stage-2 criterion (Tr at N_d = 3 at least twice Tr at N_d = 0, Ta/T at most 0.6) holds at "
           f"{', '.join(held) or 'no stage-2 point'}"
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


def section(view: DataView | Path = Path("data"), ablation=None) -> list[str]:
    """The REPORT.md section "Which constants decide the headline claims" (markdown lines; ``view``:
    the report's DataView, or a data folder)."""
    data_dir = view_of(view)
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
                "`python -m replication study sensitivity select` has recorded the points.", ""]
    t2 = stage2_table(data_dir)
    if len(t2):
        out += ["| point | seeds | Tr0 train / test | Tr3 train / test | Ta/T3 train / test | criterion | distance D |",
                "|---|---|---|---|---|---|---|"]
        verdicts = stage2_verdicts(t2, paper)
        for pid, g in t2.groupby("point", sort=False):
            verdict = (("holds" if verdicts[pid]["criterion"] else "fails") if pid in verdicts
                       else f"{len(g)} of {len(FULL_SEEDS)} seeds")
            means = seed_means(g)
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
        return [f"**Selection.** The stage-2 criterion holds at {', '.join(held)}; the closest to the paper's Tables 1-2 "
                f"(distance D {verdicts[pid]['distance']:.2f}) is **{pid}** ({POINT[pid].label}), recorded in "
                f"`{CHOSEN_FILE}` ({chosen.get('date', 'undated')}) as the constants of the recon family.", ""]
    return [f"**Selection: none.** The stage-2 criterion (pre-registered) holds at no stage-2 point "
            f"({', '.join(verdicts)}), within the ranges covered: {ranges_covered()}. The recon family therefore runs "
            f"at the archive's constants (`{CHOSEN_FILE}`, {chosen.get('date', 'undated')}).", ""]
