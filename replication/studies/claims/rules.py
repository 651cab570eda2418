"""The claim rules: for every claim of paper/claims.md a function ``check_<ID>`` that judges it on
the runs of one seed (``SeedRuns``, read by the caller: no rule reads a file), and ``RULES``, each
rule's text beside its function and the experiments it reads (fixed before any full-length result
existed). ``judge_claims`` judges every claim at one seed; ``across_seeds`` aggregates the verdicts over
seeds (paper/aggregation.md).

A rule is a list of parts, each true or false on the data: reproduced (every part holds), partly
(some hold), not reproduced (none holds), not testable (a run the rule needs is missing, or, for
the protocol claim S4, differs). Times in the rules are the paper's episode numbers, mapped onto
reduced-length runs by ``LoadedRun.scale``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np

from replication import paper as PP
from replication.aggregate import PartValue, claim_verdict, fragile, part_across_seeds
from replication.plotting import PAPER_BLOCK
from replication.stats import bootstrap_ci, fmt, mean_of, ratio, slope, strictly
from replication.studies.claims.design import SWEEP, planned_seeds
from replication.studies.claims.read import LoadedRun, SeedRuns

V, IND = PartValue, PartValue(None)
"""A part's statistic and bounds (holds is filled in from the part), and an indicator part."""
TEN_BLOCKS = 10 * PAPER_BLOCK
"""Our comparison windows: ten blocks of 1,000 episodes."""
ROLLING = 5
"""Blocks in the rolling mean used where a rule looks for a minimum or maximum of a noisy curve."""
VERDICTS = ("reproduced", "partly", "not reproduced", "not testable")


@dataclass
class Outcome:
    parts: list[tuple[str, bool | None]]
    measured: str
    readings: list[tuple[str, float, float]] = field(default_factory=list)
    """(quantity as in paper/reported_figures.csv, paper value, our value)."""
    runs: list[LoadedRun] = field(default_factory=list)
    protocol: bool = False
    values: list[PartValue] | None = None
    """Per part, the number it compares and its bounds (replication.aggregate); parts without a
    number count as indicators. Used only to aggregate verdicts across seeds."""

    def part_values(self) -> list[PartValue]:
        if self.values is not None:
            return [PartValue(p, v.value, v.low, v.high, v.strict) for (_, p), v in zip(self.parts, self.values)]
        return [PartValue(p) for _, p in self.parts]

    @property
    def verdict(self) -> str:
        ok = [p for _, p in self.parts]
        if any(p is None for p in ok):
            return "not testable"
        if self.protocol:
            return "reproduced" if all(ok) else "not testable"
        if all(ok):
            return "reproduced"
        return "partly" if any(ok) else "not reproduced"

    @property
    def data(self) -> str:
        return "full length" if all(r.full for r in self.runs) else "reduced length"


def _missing(*names: str) -> Outcome:
    return Outcome([(f"run {n} present", None) for n in names], f"missing run(s): {', '.join(names)}")


def early_peak_then_fall(run: LoadedRun, col: str) -> tuple[bool, float, float, float]:
    """Part of M2/M3: the maximum over (0, 30k] lies after the first block and before 25k, and the
    mean over (25k, 30k] is at least 10% below it. Returns (holds, peak, peak at (thousands), late mean)."""
    early = run.window(0, 30_000)[col]
    late = run.window(25_000, 30_000)[col].mean()
    if early.empty:
        return False, np.nan, np.nan, late
    at = early.idxmax()
    holds = bool(at > early.index[0] and at * 1000 <= run.scale.episode(25_000) and late <= 0.9 * early.max())
    return holds, float(early.max()), float(at), float(late)


def check_M1(d: SeedRuns) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    roles = [x for x in ("commander", "guardians", "attackers", "deceivers") if x in r.blocks]
    b = r.blocks
    first = b.iloc[0]
    rise_end = PP.value("M1", "end of the early reward rise (episode)")
    gain_lo, gain_hi = PP.episodes("M1", "attacking team gains and defenders lose from (episode)")
    early = r.window(rise_end / 2, rise_end)[roles].mean()  # the second half of the early rise
    rise = all(early[x] > first[x] for x in roles)
    mid = r.window(rise_end, gain_lo)[roles].rolling(ROLLING, min_periods=1).mean()
    dip_min = mid.min()
    recover = r.window(gain_lo - TEN_BLOCKS, gain_lo)[roles].mean()  # the last 10k before the late phase
    dip = all(dip_min[x] < early[x] and recover[x] >= dip_min[x] + 0.5 * (early[x] - dip_min[x]) for x in roles)
    late = r.window(gain_lo, gain_hi)
    s_att, s_def = slope(late["attacking team"]), slope(late["defenders"])
    diverge = bool(s_att > 0 and s_def < 0)
    measured = ("reward sums per block; first block vs 5k-10k mean: " + ", ".join(f"{x} {fmt(first[x])} -> {fmt(early[x])}" for x in roles)
                + "; 10k-70k rolling-mean minimum: " + ", ".join(f"{x} {fmt(dip_min[x])}" for x in roles)
                + "; 60k-70k mean: " + ", ".join(f"{x} {fmt(recover[x])}" for x in roles)
                + f"; slope after 70k per block: attacking team {fmt(s_att, 1)}, defenders {fmt(s_def, 1)}")
    return Outcome([("early rise of every role", rise), ("dip, then recovery", dip), ("late divergence", diverge)],
                   measured, runs=[r])


def check_M2(d: SeedRuns) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    holds, peak, at, late = early_peak_then_fall(r, "T")
    q_peak, q_lo, q_hi = ("T early maximum per 1000 episodes", "T lower end of range per 1000 episodes",
                          "T upper end of range per 1000 episodes")
    p_peak, p_lo, p_hi = PP.value("M2", q_peak), PP.value("M2", q_lo), PP.value("M2", q_hi)
    after = r.window(*PP.episodes("M2", q_lo))["T"]
    lo, hi = r.y(p_lo), r.y(p_hi)
    share = float(((after >= lo) & (after <= hi)).mean()) if len(after) else np.nan
    band = f"{PP.fmt(p_lo)}-{PP.fmt(p_hi)}"
    measured = (f"early T maximum {fmt(r.per_1000(peak))} per 1,000 episodes in the block ending at {r.when(at)} "
                f"(paper {PP.fmt(p_peak)}), 25k-30k mean {fmt(r.per_1000(late))}; after 30k {share:.0%} of blocks within "
                f"{band} (range {fmt(r.per_1000(after.min()))}-{fmt(r.per_1000(after.max()))})")
    return Outcome([("early peak, then fall", holds), (f"after 30k, >= 90% of blocks in {band}", share >= 0.9)],
                   measured, [(q_peak, p_peak, r.per_1000(peak)), (q_lo, p_lo, r.per_1000(after.min())),
                              (q_hi, p_hi, r.per_1000(after.max()))], [r], values=[IND, V(None, share, 0.9)])


def check_M3(d: SeedRuns) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    holds, peak, at, late = early_peak_then_fall(r, "Ta")
    quantity = "Ta/T (about one tenth)"
    ref = PP.value("M3", quantity)
    w = r.window(*PP.episodes("M3", quantity))
    q = float(w["Ta"].sum() / w["T"].sum()) if w["T"].sum() else np.nan
    measured = (f"early Ta maximum {fmt(r.per_1000(peak))} per 1,000 episodes in the block ending at {r.when(at)}, 25k-30k mean {fmt(r.per_1000(late))}; "  # noqa: E501
                f"Ta/T over 29k-35k {fmt(q, 3)} (paper about {PP.fmt(ref)})")
    return Outcome([("Ta: early peak, then fall", holds),  # within a factor of two of the paper's value
                    (f"Ta/T over 29k-35k within {PP.fmt(ref / 2)}-{PP.fmt(ref * 2)}", ref / 2 <= q <= ref * 2)],
                   measured, [(quantity, ref, q)], [r], values=[IND, V(None, q, ref / 2, ref * 2)])


def check_M4(d: SeedRuns) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    quantity = "Tr per 1000 episodes (about once per episode)"
    ref = PP.value("M4", quantity)
    w = r.window(*PP.episodes("M4", quantity))
    tr = r.per_1000(float(w["Tr"].mean())) if len(w) else np.nan
    return Outcome([(f"Tr over 29k-35k within {PP.fmt(ref / 2)}-{PP.fmt(ref * 2)} per 1,000 episodes", ref / 2 <= tr <= ref * 2)],
                   f"mean Tr over 29k-35k {fmt(tr)} per 1,000 episodes (paper about {PP.fmt(ref)})",
                   [(quantity, ref, tr)], [r], values=[V(None, tr, ref / 2, ref * 2)])


def check_M5(d: SeedRuns) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    w = r.window(*PP.episodes("M5", "Tr exceeds Ta from (episode)"))
    share = float((w["Tr"] > w["Ta"]).mean()) if len(w) else np.nan
    return Outcome([("Tr > Ta in >= 80% of blocks after 70k", share >= 0.8)],
                   f"Tr > Ta in {share:.0%} of {len(w)} blocks after 70k; block means Tr {fmt(r.per_1000(w['Tr'].mean()))}, "
                   f"Ta {fmt(r.per_1000(w['Ta'].mean()))} per 1,000 episodes", runs=[r], values=[V(None, share, 0.8)])


def check_M6(d: SeedRuns) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    tr = r.blocks["Tr"]
    last = r.blocks.iloc[-1]
    rank = int((tr > last["Tr"]).sum()) + 1
    limit = max(1, int(np.ceil(len(tr) / 10)))
    top = rank <= limit
    qs = {"Tr": "Tr per 1000 episodes (maximum)", "T": "T per 1000 episodes", "Ta": "Ta per 1000 episodes"}
    ref = {k: PP.value("M6", q) for k, q in qs.items()}
    measured = (f"last block: Tr {fmt(r.per_1000(last['Tr']))} (paper {PP.fmt(ref['Tr'])}), T {fmt(r.per_1000(last['T']))} "
                f"({PP.fmt(ref['T'])}), Ta {fmt(r.per_1000(last['Ta']))} ({PP.fmt(ref['Ta'])}) per 1,000 episodes; last block ranks {rank} "
                f"of {len(tr)} by Tr (maximum {fmt(r.per_1000(tr.max()))} in the block ending at {r.when(tr.idxmax())})")
    return Outcome([("last block in the top 10% of blocks by Tr", top), ("last block is the Tr maximum", rank == 1)],
                   measured, [(qs[k], ref[k], r.per_1000(last[k])) for k in ("Tr", "T", "Ta")], [r],
                   values=[V(None, rank, high=limit), V(None, rank, high=1)])


def chance(n_d: int) -> float:
    """Share of defender-steps whose nearest attacking agent would be a deceiver if it were one of
    the N_d + 2 attacking agents at random."""
    return n_d / (n_d + 2)


def check_M7(d: SeedRuns) -> Outcome:
    m, c = d["main"], d["control"]
    if m is None or c is None:
        return _missing(*[n for n, x in (("main", m), ("control", c)) if x is None])
    lm, dm, dc = m.test["lured"], m.test.get("deceiver_distance", np.nan), c.test.get("deceiver_distance", np.nan)
    ci = bootstrap_ci(m.test_log, mean_of("lured"))
    measured = (f"test: share of defender-steps nearest to a deceiver {lm:.3f} (95% CI {ci[0]:.3f}-{ci[1]:.3f}; "
                f"chance {chance(m.n_deceivers):.3f}); deceiver-defender distance main {fmt(dm, 3)}, control {fmt(dc, 3)}")
    return Outcome([("main lured share above chance", lm > chance(m.n_deceivers)),
                    ("main deceivers closer to defenders than control's", dm < dc)], measured, runs=[m, c],
                   values=[V(None, lm, chance(m.n_deceivers), strict=True), V(None, dm - dc, high=0.0, strict=True)])


def check_C1(d: SeedRuns) -> Outcome:
    r = d["control"]
    if r is None:
        return _missing("control")
    rise_lo, rise_hi = PP.episodes("C1", "defenders' reward rises fast from (episode)")
    late, mid = r.window(rise_lo, rise_hi), r.window(30_000, rise_lo)
    s_late, s_mid = slope(late["defenders"]), slope(mid["defenders"])
    attackers = [c for c in r.blocks.columns if c.startswith("return/attacker_")]
    s_att = {a.split("/")[1]: slope(late[a]) for a in attackers}
    measured = (f"defenders' reward (sum per block), slope per block: 65k-81k {fmt(s_late, 1)}, 30k-65k {fmt(s_mid, 1)}; "
                + ", ".join(f"{a} slope 65k-81k {fmt(v, 1)}" for a, v in s_att.items()))
    return Outcome([("defenders' reward rises after 65k, faster than over 30k-65k", bool(s_late > 0 and s_late > s_mid)),
                    ("an attacker's reward falls after 65k", any(v < 0 for v in s_att.values()))], measured, runs=[r],
                   values=[IND, V(None, min(s_att.values()), high=0.0, strict=True)])


def check_C2(d: SeedRuns) -> Outcome:
    c, m = d["control"], d["main"]
    if c is None or m is None:
        return _missing(*[n for n, x in (("control", c), ("main", m)) if x is None])
    qc, qm = ratio(c.log), ratio(m.log)
    quantity = "Ta per 1000 episodes exceeds"
    ref = PP.value("C2", quantity)
    at = PP.near("C2", quantity)
    near = c.window(at - TEN_BLOCKS / 2, at + TEN_BLOCKS / 2)["Ta"]  # "near 70,000": within 5,000 episodes of it
    ta_max = c.per_1000(float(near.max())) if len(near) else np.nan
    late = c.window(at, c.scale.paper_episodes)
    ql = float(late["Ta"].sum() / late["T"].sum()) if late["T"].sum() else np.nan
    measured = (f"Ta/T over all training: control {fmt(qc, 3)}, main {fmt(qm, 3)}; control's largest Ta over 65k-75k "
                f"{fmt(ta_max)} per 1,000 episodes (paper > {PP.fmt(ref)}); control Ta/T after 70k {fmt(ql, 3)}")
    return Outcome([("control Ta/T exceeds main's by >= 0.10", qc >= qm + 0.10),  # our margin: not a paper number
                    (f"control Ta >= {PP.fmt(ref)} per 1,000 episodes in a block of 65k-75k", ta_max >= ref),
                    ("control Ta/T after 70k >= 0.8", ql >= 0.8)], measured,
                   [(quantity, ref, ta_max)], [c, m],
                   values=[V(None, qc - qm, 0.10), V(None, ta_max, ref), V(None, ql, 0.8)])  # 0.10: not a paper number


def check_C3(d: SeedRuns) -> Outcome:
    c, m = d["control"], d["main"]
    if c is None or m is None:
        return _missing(*[n for n, x in (("control", c), ("main", m)) if x is None])
    tr_c, tr_m = c.blocks["Tr"], m.blocks["Tr"]
    r_lin = float(np.corrcoef(tr_c.index.to_numpy(float), tr_c.to_numpy(float))[0, 1]) if tr_c.std() > 0 else np.nan
    q_tr, q_drop = "Tr per 1000 episodes", "Tr drop against the main run (percent; stated)"
    p_tr, p_drop = PP.value("C3", q_tr), PP.value("C3", q_drop)
    near80 = c.window(*PP.episodes("C3", q_tr))["Tr"]
    c80 = c.per_1000(float(near80.iloc[-1])) if len(near80) else np.nan
    m_last = m.per_1000(float(tr_m.iloc[-1]))
    drop = 100 * (1 - c80 / m_last) if m_last else np.nan
    measured = (f"last block Tr: control {fmt(c.per_1000(tr_c.iloc[-1]))}, main {fmt(m_last)} per 1,000 episodes; "
                f"control at 79k-80k {fmt(c80)} (paper {PP.fmt(p_tr)}), {fmt(drop, 1)}% below main's last block (paper {PP.fmt(p_drop)}%); "
                f"correlation of control Tr with training time r = {fmt(r_lin, 2)}")
    gap = float(tr_c.iloc[-1] - tr_m.iloc[-1] * c.block / m.block)
    return Outcome([("control's last-block Tr below main's", bool(gap < 0)),
                    ("control Tr grows about linearly (r >= 0.8)", bool(r_lin >= 0.8))], measured,
                   [(q_tr, p_tr, c80), (q_drop, p_drop, drop)], [c, m],
                   values=[V(None, gap, high=0.0, strict=True), V(None, r_lin, 0.8)])


def check_C4(d: SeedRuns) -> Outcome:
    c = d["control"]
    if c is None:
        return _missing("control")
    last = c.blocks.iloc[-1]
    measured = (f"control last block Ta {fmt(c.per_1000(last['Ta']))}, Tr {fmt(c.per_1000(last['Tr']))} per 1,000 "
                f"episodes; test Ta {c.test['Ta']:,}, Tr {c.test['Tr']:,} over {c.test['episodes']:,} episodes")
    return Outcome([("Ta > Tr in the last training block", bool(last["Ta"] > last["Tr"])),
                    ("Ta > Tr over the test episodes", c.test["Ta"] > c.test["Tr"])], measured, runs=[c],
                   values=[V(None, float(last["Ta"] - last["Tr"]), 0.0, strict=True),
                           V(None, float(c.test["Ta"] - c.test["Tr"]), 0.0, strict=True)])


def check_C5(d: SeedRuns) -> Outcome:
    c, m = d["control"], d["main"]
    if c is None or m is None:
        return _missing(*[n for n, x in (("control", c), ("main", m)) if x is None])
    lc = c.test["lured"]
    qc, qm = c.test["Ta_over_T"], m.test["Ta_over_T"]
    measured = (f"control test: lured share {lc:.3f} (chance {chance(c.n_deceivers):.3f}); test Ta/T control "
                f"{fmt(qc, 3)}, main {fmt(qm, 3)}")
    return Outcome([("control lured share at or below chance", lc <= chance(c.n_deceivers)),
                    ("control test Ta/T above main's", qc is not None and qm is not None and qc > qm)],
                   measured, runs=[c, m],
                   values=[V(None, lc, high=chance(c.n_deceivers)),
                           V(None, (qc - qm) if qc is not None and qm is not None else np.nan, 0.0, strict=True)])


def check_L1(d: SeedRuns) -> Outcome:
    r = d["long"]
    if r is None:
        return _missing("long")
    main_end, end = PP.value("S4", "training episodes before the test"), r.scale.paper_episodes
    late, mid = r.window(main_end, end), r.window(2 * main_end - end, main_end)  # the main run's last 40k against the 40k after
    parts, text, values = [], [], []
    for col in ("T", "Ta"):
        a, b = late[col].mean(), mid[col].mean()
        parts.append((f"mean {col} over 81k-121k above 41k-81k", bool(a > b)))
        text.append(f"{col} {fmt(r.per_1000(b))} -> {fmt(r.per_1000(a))}")
        values.append(V(None, r.per_1000(a - b), 0.0, strict=True))
    return Outcome(parts, "long run, mean per 1,000 episodes over 41k-81k -> 81k-121k: " + ", ".join(text), runs=[r],
                   values=values)


def check_L2(d: SeedRuns) -> Outcome:
    r = d["long"]
    if r is None:
        return _missing("long")
    fall_lo, end = PP.episodes("L2", "Tr falls from (episode)")
    s = slope(r.window(fall_lo, end)["Tr"])
    # the last 10k of the run against the 10k before the fall
    a, b = r.window(end - TEN_BLOCKS, end)["Tr"].mean(), r.window(fall_lo - TEN_BLOCKS, fall_lo)["Tr"].mean()
    measured = (f"long run Tr slope after 90k {fmt(s, 1)} per block; mean Tr 80k-90k {fmt(r.per_1000(b))}, "
                f"111k-121k {fmt(r.per_1000(a))} per 1,000 episodes")
    return Outcome([("Tr slope after 90k negative", bool(s < 0)), ("mean Tr over 111k-121k below 80k-90k", bool(a < b))],
                   measured, runs=[r], values=[V(None, s, high=0.0, strict=True), V(None, r.per_1000(a - b), high=0.0, strict=True)])


def check_L3(d: SeedRuns) -> Outcome:
    r = d["long"]
    if r is None:
        return _missing("long")
    smooth = r.blocks["Tr"].rolling(ROLLING, center=True, min_periods=1).mean()
    at = float(smooth.idxmax())
    quantity = "best training length for the attacking team (episodes)"
    best = PP.value("L3", quantity)
    lo, hi = r.scale.x(best - TEN_BLOCKS), r.scale.x(best + TEN_BLOCKS)
    main_end = PP.value("S4", "training episodes before the test")
    at81 = r.window(main_end - PAPER_BLOCK, main_end)["Tr"]
    tr81 = float(at81.iloc[-1]) if len(at81) else np.nan
    last = float(r.blocks["Tr"].iloc[-1])
    paper_at = at / r.scale.x(PAPER_BLOCK) * PAPER_BLOCK
    measured = (f"long run: {ROLLING}-block rolling mean of Tr peaks at paper-equivalent episode {fmt(paper_at)}; "
                f"Tr at 81k {fmt(r.per_1000(tr81))}, last block {fmt(r.per_1000(last))} per 1,000 episodes")
    return Outcome([("smoothed Tr peaks within 70k-90k", bool(lo <= at <= hi)), ("last-block Tr below Tr at 81k", bool(last < tr81))],
                   measured, [(quantity, best, paper_at)], [r],
                   values=[V(None, paper_at, best - TEN_BLOCKS, best + TEN_BLOCKS), V(None, r.per_1000(last - tr81), high=0.0, strict=True)])  # noqa: E501


def sweep_of(d: SeedRuns) -> dict[int, LoadedRun | None]:
    """The sweep's runs in ``d`` by N_d (N_d = 3 is the main run)."""
    return {k: d[e] for k, e in SWEEP.items()}


def check_S1(d: SeedRuns) -> Outcome:
    runs = sweep_of(d)
    if any(r is None for r in runs.values()):
        return _missing(*[SWEEP[k] for k, r in runs.items() if r is None])
    train = [ratio(r.last_block_log()) for r in runs.values()]
    test = [r.test["Ta_over_T"] if r.test["Ta_over_T"] is not None else np.nan for r in runs.values()]
    measured = ("Ta/T for N_d = 0..4: train last block " + ", ".join(fmt(x, 3) for x in train)
                + "; test " + ", ".join(fmt(x, 3) for x in test)
                + "; for reference, if interceptions fell on attacking agents regardless of role, Ta/T would be "
                + "2/(N_d+2) = " + ", ".join(fmt(2 / (k + 2), 3) for k in SWEEP))
    return Outcome([("train last block: Ta/T falls at every step", strictly(train, "down")),
                    ("test: Ta/T falls at every step", strictly(test, "down"))], measured, runs=list(runs.values()))


def check_S2(d: SeedRuns) -> Outcome:
    runs = sweep_of(d)
    if any(r is None for r in runs.values()):
        return _missing(*[SWEEP[k] for k, r in runs.items() if r is None])
    ta = [r.test["Ta"] * PAPER_BLOCK / r.test["episodes"] for r in runs.values()]
    rises = int((np.diff(ta) >= 0).sum())
    tr_train = [r.per_1000(r.last_block_log()["Ta"].sum()) for r in runs.values()]
    measured = ("test Ta per 1,000 episodes for N_d = 0..4: " + ", ".join(fmt(x) for x in ta)
                + f" ({rises} step(s) without a fall); train last block " + ", ".join(fmt(x) for x in tr_train))
    return Outcome([("test Ta lower at N_d=4 than at 0, at most one step without a fall", bool(ta[-1] < ta[0] and rises <= 1)),
                    ("test Ta falls at every step", strictly(ta, "down"))], measured, runs=list(runs.values()))


def check_S3(d: SeedRuns) -> Outcome:
    runs = sweep_of(d)
    if any(r is None for r in runs.values()):
        return _missing(*[SWEEP[k] for k, r in runs.items() if r is None])
    train = [r.per_1000(r.last_block_log()["Tr"].sum()) for r in runs.values()]
    test = [r.test["Tr"] * PAPER_BLOCK / r.test["episodes"] for r in runs.values()]
    measured = ("Tr per 1,000 episodes for N_d = 0..4: train last block " + ", ".join(fmt(x) for x in train)
                + "; test " + ", ".join(fmt(x) for x in test)
                + f"; N_d=4 below N_d=3: train {train[4] < train[3]}, test {test[4] < test[3]} (paper: both)")
    return Outcome([("train last block: Tr rises at every step from N_d=0 to 3", strictly(train[:4], "up")),
                    ("test: Tr rises at every step from N_d=0 to 3", strictly(test[:4], "up"))], measured,
                   runs=list(runs.values()))


def check_S4(d: SeedRuns) -> Outcome:
    runs = sweep_of(d)
    if any(r is None for r in runs.values()):
        return _missing(*[SWEEP[k] for k, r in runs.items() if r is None])
    n_train = sorted({r.n for r in runs.values()})
    n_test = sorted({r.test["episodes"] for r in runs.values()})
    n_paper, t_paper = PP.value("S4", "training episodes before the test"), PP.value("S4", "test episodes")
    return Outcome([(f"every sweep run trained {PP.fmt(n_paper)} episodes", n_train == [n_paper]),
                    (f"every sweep run tested on {PP.fmt(t_paper)} noise-free episodes", n_test == [t_paper])],
                   f"training episodes {', '.join(f'{x:,}' for x in n_train)}; test episodes {', '.join(f'{x:,}' for x in n_test)}",
                   runs=list(runs.values()), protocol=True)


class Rule(NamedTuple):
    text: str
    check: Callable[[SeedRuns], Outcome]
    """A pure function of the runs it reads (``SeedRuns``): no file is read in it."""
    reads: tuple[str, ...]
    """The paper's experiments the rule reads: the seeds it is judged at are those where the plans
    run all of them (``across_seeds``)."""


_SWEEP = tuple(SWEEP.values())
_M3, _M4 = PP.value("M3", "Ta/T (about one tenth)"), PP.value("M4", "Tr per 1000 episodes (about once per episode)")
RULES: dict[str, Rule] = {k: Rule(*v) for k, v in {
    "M1": ("Main run, role returns per block (commander, guardians, attackers, deceivers). (1) Each role's mean over "
           "5k-10k is above its first block. (2) Each role's 5-block rolling mean dips over 10k-70k below its 5k-10k "
           "mean, and its 60k-70k mean recovers at least half of that dip. (3) After 70k the least-squares slope of "
           "the attacking team's reward is positive and the defenders' negative.", check_M1, ("main",)),
    "M2": ("Main run T. (1) Its maximum over the first 30k lies after the first block and no later than 25k, and its "
           "mean over 25k-30k is at least 10% lower. (2) At least 90% of the blocks after 30k lie within "
           f"{PP.fmt(PP.value('M2', 'T lower end of range per 1000 episodes'))}-"
           f"{PP.fmt(PP.value('M2', 'T upper end of range per 1000 episodes'))} per 1,000 episodes.", check_M2, ("main",)),
    "M3": ("Main run Ta. (1) Same early peak-then-fall test as M2 (1), on Ta. (2) Summed Ta over summed T in the "
           f"blocks of 29k-35k lies within {PP.fmt(_M3 / 2)}-{PP.fmt(_M3 * 2)}.", check_M3, ("main",)),
    "M4": (f"Main run: the mean Tr per block over 29k-35k lies within {PP.fmt(_M4 / 2)}-{PP.fmt(_M4 * 2)} per 1,000 "
           "episodes (about once per episode, within a factor of two).", check_M4, ("main",)),
    "M5": ("Main run: Tr > Ta in at least 80% of the blocks after 70k.", check_M5, ("main",)),
    "M6": ("Main run Tr. (1) The last block is among the top 10% of blocks by Tr. (2) It is the maximum. The paper's "
           "magnitudes are listed beside ours but do not enter the verdict (its reward constants are unknown).", check_M6, ("main",)),
    "M7": ("Judged by luring measures over the main run's test episodes, not by pictures. (1) The share of "
           "defender-steps whose nearest attacking agent is a deceiver exceeds chance, N_d/(N_d+2). (2) The mean "
           "distance from a deceiver to its nearest defender is smaller than in the control run.", check_M7, ("main", "control")),
    "C1": ("Control run. (1) The defenders' reward slope over 65k-81k is positive and steeper than over 30k-65k. "
           "(2) At least one attacker's reward slope over 65k-81k is negative.", check_C1, ("control",)),
    "C2": ("(1) Control's Ta/T over all training exceeds the main run's by at least 0.10. (2) Control's Ta reaches "
           f"{PP.fmt(PP.value('C2', 'Ta per 1000 episodes exceeds'))} per 1,000 episodes in some block of 65k-75k. "
           "(3) Control's Ta/T over the blocks after 70k is at least 0.8.", check_C2, ("control", "main")),
    "C3": ("(1) Control's last-block Tr is below the main run's last-block Tr. (2) Control's block Tr correlates "
           "with training time at r >= 0.8 (about linear growth). The drop at 79k-80k against main's last block is "
           f"listed beside the paper's {PP.fmt(PP.value('C3', 'Tr drop against the main run (percent; stated)'))}%.", check_C3, ("control", "main")),  # noqa: E501
    "C4": ("Control run: (1) Ta > Tr in the last training block; (2) Ta > Tr over the test episodes.", check_C4, ("control",)),
    "C5": ("Judged by luring measures over the control run's test episodes, not by pictures. (1) The share of "
           "defender-steps whose nearest attacking agent is a deceiver is at or below chance, N_d/(N_d+2). "
           "(2) Test Ta/T is higher than the main run's (attackers are caught more).", check_C5, ("control", "main")),
    "L1": ("Long run: mean T (1) and mean Ta (2) over the blocks of 81k-121k are above their means over 41k-81k.", check_L1, ("long",)),
    "L2": ("Long run: (1) the least-squares slope of Tr over the blocks after 90k is negative; (2) mean Tr over "
           "111k-121k is below mean Tr over 80k-90k.", check_L2, ("long",)),
    "L3": ("Long run: (1) the 5-block centred rolling mean of Tr peaks within 70k-90k; (2) Tr in the last block is "
           "below Tr in the block ending at 81k.", check_L3, ("long",)),
    "S1": ("Sweep N_d = 0..4 (N_d = 3 is the main run): Ta/T falls at every step of N_d (1) in the last training "
           "block and (2) over the test episodes.", check_S1, _SWEEP),
    "S2": ("Sweep, test episodes: (1) Ta at N_d = 4 is below N_d = 0 with at most one step that does not fall; "
           "(2) Ta falls at every step. Both: reproduced; (1) only: partly.", check_S2, _SWEEP),
    "S3": ("Sweep: Tr rises at every step from N_d = 0 to 3 (1) in the last training block and (2) over the test "
           "episodes. Whether N_d = 4 falls below N_d = 3 (as in both of the paper's tables) is listed.", check_S3, _SWEEP),
    "S4": (f"Protocol: every sweep run trained {PP.fmt(PP.value('S4', 'training episodes before the test'))} episodes and "
           f"was tested on {PP.fmt(PP.value('S4', 'test episodes'))} noise-free episodes. "
           "Otherwise not testable on these data.", check_S4, _SWEEP),
}.items()}
"""Each claim's rule: its text, its function of the runs at one seed, and the experiments it reads."""


def judge_claims(runs: SeedRuns) -> dict[str, Outcome]:
    """Every claim's outcome on the runs of one seed."""
    return {cid: rule.check(runs) for cid, rule in RULES.items()}


def across_seeds(by_seed: dict[int, SeedRuns], family: str = "paper") -> dict[str, dict]:
    """Per claim, its verdict across the seeds of ``by_seed`` at which the plans run every experiment
    its rule reads (paper/aggregation.md, with its amendment (c) of 2026-12-16): {"verdict",
    "within_noise", "parts": [(text, PartAcrossSeeds)], "seeds" (those judged), "missing",
    "fragile"}. "not testable" if a planned run is missing at one of them ("missing" then names the
    seeds), or if fewer than two seeds remain ("missing" empty)."""

    out = {}
    for cid, rule in RULES.items():
        judged = [s for s in by_seed if all(s in planned_seeds(e, family) for e in rule.reads)]
        outcomes = [rule.check(by_seed[s]) for s in judged]
        missing = [s for s, o in zip(judged, outcomes) if any(p is None for _, p in o.parts)]
        if missing or len(judged) < 2:
            out[cid] = {"verdict": "not testable", "within_noise": False, "parts": [], "seeds": judged, "missing": missing,
                        "fragile": False}
            continue
        parts = [(text, part_across_seeds([o.part_values()[i] for o in outcomes])) for i, (text, _) in enumerate(outcomes[0].parts)]
        if rule.check is check_S4:  # a protocol claim: reproduced only if every seed follows the protocol
            verdict, noise, weak = ("reproduced" if all(a.n_hold == a.n for _, a in parts) else "not testable"), False, False
        else:
            verdict, noise = claim_verdict(cid, [a for _, a in parts])
            weak = fragile(cid, [a for _, a in parts])
        out[cid] = {"verdict": verdict, "within_noise": noise, "parts": parts, "seeds": judged, "missing": [],
                    "fragile": weak}
    return out
