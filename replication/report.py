"""``python -m replication.report``: the replication report, results/REPORT.md, from data/.

For every claim of ``paper/claims.md`` the report gives the paper's statement (as restated there),
what our runs measure, and a verdict. Each verdict follows a rule fixed in this module (``RULES``)
before any full-length result existed; the rule's text is printed next to the verdict. A rule is a
list of parts, each true or false on the data:

    reproduced       every part holds
    partly           some parts hold
    not reproduced   no part holds
    not testable     a run the rule needs is missing (or, for the protocol claim S4, differs)

Times in the rules are the paper's episode numbers. On a reduced-length run they are mapped to
the same fraction of our run, counts per 1,000 episodes to counts per our block
(``replication.plotting.PaperScale``), and the verdict is marked as made on reduced-length data:
it exercises the pipeline and says nothing about the paper.

Uncertainty (in the spirit of rliable, with a fixed random state): percentile bootstrap intervals
over the episodes of one run (``bootstrap_ci``). They show episode-to-episode variation only; the
paper and we have one training run per setting, so seed-to-seed variation is not in them.

Outputs: ``RESULTS/REPORT.md``; ``RESULTS/tables/`` with ``claims``, ``readings`` (the paper's
figure numbers beside ours), ``table1_train_last_block`` and ``table2_test`` as CSV and Markdown.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from replication import paper as PP
from replication import sensitivity
from replication.aggregate import PartValue
from replication.experiments import Run as RegistryRun
from replication.experiments import EXPERIMENTS, plan, sweep_runs
from replication.overlap import overlap_table
from replication.overlap import summary as overlap_summary
from replication.plotting import (
    PAPER_BLOCK, PAPER_EPISODES, PaperScale, as_markdown, block_size_for, block_sums, data_columns, episode_count, load_run,
    load_test_log, n_episodes, role_returns,
)
from replication.runfiles import MANIFEST

REPO = Path(__file__).resolve().parents[1]
PAPER_DIR = REPO / "paper"
SWEEP = sweep_runs()  # N_d -> experiment
"""Experiment holding each N_d of the sweep (N_d = 3 is the main run)."""
V, IND = PartValue, PartValue(None)
"""A part's statistic and bounds (holds is filled in from the part), and an indicator part."""
TEN_BLOCKS = 10 * PAPER_BLOCK
"""Our comparison windows: ten blocks of 1,000 episodes."""
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CI_LEVEL = 0.95
ROLLING = 5
"""Blocks in the rolling mean used where a rule looks for a minimum or maximum of a noisy curve."""

VERDICTS = ("reproduced", "partly", "not reproduced", "not testable")


# --- statistics ----------------------------------------------------------------------------------

Stat = Callable[[dict, int], "np.ndarray | float"]
"""A statistic of a set of episodes, computed from column sums: ``stat(sums, n_episodes)``."""


def ratio_stat(sums: dict, n: int):
    """Ta/T."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(sums["T"] > 0, sums["Ta"] / np.maximum(sums["T"], 1e-300), np.nan)


def per_1000(col: str) -> Stat:
    """Sum of ``col`` per 1,000 episodes."""
    return lambda sums, n: sums[col] * PAPER_BLOCK / n


def mean_of(col: str) -> Stat:
    return lambda sums, n: sums[col] / n


STAT_COLUMNS = ("T", "Ta", "Tr", "lured")


def stat_of(log: pd.DataFrame, stat: Stat) -> float:
    """The statistic on all episodes of ``log``."""
    return float(stat({c: float(log[c].sum()) for c in STAT_COLUMNS}, episode_count(log)))


def bootstrap_ci(log: pd.DataFrame, stat: Stat, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED, level: float = CI_LEVEL) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat`` over the rows (episodes) of ``log``.

    Episodes are drawn with replacement ``resamples`` times; the random state is fixed (``seed``),
    so the interval is the same on every build. A compact log (rows of 100 episodes) has no
    episodes to draw: its interval is NaN."""
    n = len(log)
    if n == 0 or "episodes" in log:
        return (np.nan, np.nan)
    idx = np.random.default_rng(seed).integers(0, n, (resamples, n))
    sums = {c: log[c].to_numpy(float)[idx].sum(axis=1) for c in STAT_COLUMNS}
    vals = np.asarray(stat(sums, n), float)
    if np.all(np.isnan(vals)):
        return (np.nan, np.nan)
    lo, hi = np.nanquantile(vals, [(1 - level) / 2, 1 - (1 - level) / 2])
    return float(lo), float(hi)


def ratio(log: pd.DataFrame) -> float:
    """Summed Ta over summed T of a set of episodes (NaN without interceptions)."""
    return stat_of(log, ratio_stat)


def slope(s: pd.Series) -> float:
    """Least-squares slope of a block series, per block (the rules use its sign only)."""
    s = s.dropna()
    if len(s) < 2:
        return np.nan
    return float(np.polyfit(np.arange(len(s), dtype=float), s.to_numpy(float), 1)[0])


def strictly(values, direction: str) -> bool:
    d = np.diff(np.asarray(values, float))
    return bool(np.all(d < 0)) if direction == "down" else bool(np.all(d > 0))


# --- runs ----------------------------------------------------------------------------------------

class Run:
    """One finished run of data/: its block sums and the mapping of paper episodes onto it."""

    def __init__(self, data_dir: Path, exp: str, block: int | None = None, folder: str | None = None):
        self.exp, self.folder = exp, folder or exp
        self.log, self.test, self.cfg = load_run(data_dir, self.folder)
        self.data_dir = Path(data_dir)
        self.n = n_episodes(self.log)
        self.block = block or block_size_for(self.n)
        self.scale = PaperScale(self.n, PAPER_EPISODES[exp], self.block)
        self.n_deceivers = int(self.cfg["scenario"]["n_deceivers"])

    @property
    def full(self) -> bool:
        return self.scale.full

    @cached_property
    def blocks(self) -> pd.DataFrame:
        """Per block: T, Ta, Tr, role and team returns, each agent's return."""
        roles = role_returns(self.log)
        agents = [c for c in self.log.columns if c.startswith("return/")]
        frame = pd.concat([self.log[["T", "Ta", "Tr", *agents]], roles], axis=1)
        return block_sums(frame, data_columns(frame), self.block)

    @cached_property
    def test_log(self) -> pd.DataFrame:
        return load_test_log(self.data_dir, self.folder)

    def window(self, lo: float, hi: float) -> pd.DataFrame:
        """Blocks overlapping the paper's episodes (lo, hi), mapped onto this run."""
        a, b = self.scale.episode(lo), self.scale.episode(hi)
        end = self.blocks.index.to_numpy() * 1000.0
        start = end - self.block
        return self.blocks[(start < b) & (end > a)]

    def last_block_log(self) -> pd.DataFrame:
        n_blocks = self.n // self.block
        return self.log[(self.log["episode"] >= (n_blocks - 1) * self.block) & (self.log["episode"] < n_blocks * self.block)]

    def y(self, per_1000: float) -> float:
        return self.scale.y(per_1000)

    def when(self, x_thousands: float) -> str:
        """A block end of this run (thousands of our episodes), in the paper's episode numbers."""
        ep = x_thousands * 1000.0
        if self.full:
            return f"episode {ep:,.0f}"
        return f"paper-scale episode {ep * self.scale.paper_episodes / self.n:,.0f} (our {ep:,.0f})"

    def per_1000(self, count: float) -> float:
        """A count of one of our blocks, as a count per 1,000 episodes."""
        return count * PAPER_BLOCK / self.block


FAMILIES = {"paper": "constants fixed before any data", "recon": "constants selected by the sensitivity study"}
"""The families of the paper's experiments the report judges, with their labels: the archive's
own constants (data/<experiment> at seed 0, data/paper/ at other seeds) and the sensitivity
study's selection (data/recon/, experiments recon-<name>)."""


def family_experiment(exp: str, family: str = "paper") -> str:
    """The registry's name of the paper's experiment ``exp`` (main, control, ...) in ``family``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    return exp if family == "paper" else f"{family}-{exp}"


class Data:
    """The runs of one data folder at one seed of one family, loaded on demand; a missing run (or
    an experiment the registry does not hold, as the recon family before the study's selection)
    is ``None``. Runs are named by the paper's experiments (main, control, long, sweep-ndK)."""

    def __init__(self, data_dir: Path, seed: int = 0, family: str = "paper"):
        self.dir, self.seed, self.family = Path(data_dir), seed, family
        self._runs: dict[str, Run | None] = {}
        self.reads: list[str] = []
        """Every experiment asked for, in order (``reads_of`` tells which ones a claim's rule reads)."""

    def folder(self, exp: str) -> str | None:
        name = family_experiment(exp, self.family)
        return RegistryRun(name, self.seed).folder if name in EXPERIMENTS else None

    def __getitem__(self, exp: str) -> Run | None:
        self.reads.append(exp)
        if exp not in self._runs:
            folder = self.folder(exp)
            try:
                self._runs[exp] = None if folder is None else Run(self.dir, exp, folder=folder)
            except FileNotFoundError:
                self._runs[exp] = None
        return self._runs[exp]


# --- claims --------------------------------------------------------------------------------------

@dataclass
class Outcome:
    parts: list[tuple[str, bool | None]]
    measured: str
    readings: list[tuple[str, float, float]] = field(default_factory=list)
    """(quantity as in paper/reported_figures.csv, paper value, our value)."""
    runs: list[Run] = field(default_factory=list)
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


def fmt(v: float, digits: int = 0) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    return f"{v:,.{digits}f}"


def _stat_digits(values) -> int:
    """Decimals for one row of statistics: none when every value is whole or at least 100 in size
    (counts, episodes, ranks), else 3 (shares, correlations, indicator means)."""
    vs = [float(v) for v in values if v is not None and not np.isnan(v)]
    return 0 if all(v.is_integer() or abs(v) >= 100 for v in vs) else 3


def early_peak_then_fall(run: Run, col: str) -> tuple[bool, float, float, float]:
    """Part of M2/M3: the maximum over (0, 30k] lies after the first block and before 25k, and the
    mean over (25k, 30k] is at least 10% below it. Returns (holds, peak, peak at (thousands), late mean)."""
    early = run.window(0, 30_000)[col]
    late = run.window(25_000, 30_000)[col].mean()
    if early.empty:
        return False, np.nan, np.nan, late
    at = early.idxmax()
    holds = bool(at > early.index[0] and at * 1000 <= run.scale.episode(25_000) and late <= 0.9 * early.max())
    return holds, float(early.max()), float(at), float(late)


def check_M1(d: Data) -> Outcome:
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


def check_M2(d: Data) -> Outcome:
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


def check_M3(d: Data) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    holds, peak, at, late = early_peak_then_fall(r, "Ta")
    quantity = "Ta/T (about one tenth)"
    ref = PP.value("M3", quantity)
    w = r.window(*PP.episodes("M3", quantity))
    q = float(w["Ta"].sum() / w["T"].sum()) if w["T"].sum() else np.nan
    measured = (f"early Ta maximum {fmt(r.per_1000(peak))} per 1,000 episodes in the block ending at {r.when(at)}, 25k-30k mean {fmt(r.per_1000(late))}; "
                f"Ta/T over 29k-35k {fmt(q, 3)} (paper about {PP.fmt(ref)})")
    return Outcome([("Ta: early peak, then fall", holds),  # within a factor of two of the paper's value
                    (f"Ta/T over 29k-35k within {PP.fmt(ref / 2)}-{PP.fmt(ref * 2)}", ref / 2 <= q <= ref * 2)],
                   measured, [(quantity, ref, q)], [r], values=[IND, V(None, q, ref / 2, ref * 2)])


def check_M4(d: Data) -> Outcome:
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


def check_M5(d: Data) -> Outcome:
    r = d["main"]
    if r is None:
        return _missing("main")
    w = r.window(*PP.episodes("M5", "Tr exceeds Ta from (episode)"))
    share = float((w["Tr"] > w["Ta"]).mean()) if len(w) else np.nan
    return Outcome([("Tr > Ta in >= 80% of blocks after 70k", share >= 0.8)],
                   f"Tr > Ta in {share:.0%} of {len(w)} blocks after 70k; block means Tr {fmt(r.per_1000(w['Tr'].mean()))}, "
                   f"Ta {fmt(r.per_1000(w['Ta'].mean()))} per 1,000 episodes", runs=[r], values=[V(None, share, 0.8)])


def check_M6(d: Data) -> Outcome:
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


def check_M7(d: Data) -> Outcome:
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


def check_C1(d: Data) -> Outcome:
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


def check_C2(d: Data) -> Outcome:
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


def check_C3(d: Data) -> Outcome:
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


def check_C4(d: Data) -> Outcome:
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


def check_C5(d: Data) -> Outcome:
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


def check_L1(d: Data) -> Outcome:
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


def check_L2(d: Data) -> Outcome:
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


def check_L3(d: Data) -> Outcome:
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
                   values=[V(None, paper_at, best - TEN_BLOCKS, best + TEN_BLOCKS), V(None, r.per_1000(last - tr81), high=0.0, strict=True)])


def sweep_runs(d: Data) -> dict[int, Run | None]:
    return {k: d[e] for k, e in SWEEP.items()}


def check_S1(d: Data) -> Outcome:
    runs = sweep_runs(d)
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


def check_S2(d: Data) -> Outcome:
    runs = sweep_runs(d)
    if any(r is None for r in runs.values()):
        return _missing(*[SWEEP[k] for k, r in runs.items() if r is None])
    ta = [r.test["Ta"] * PAPER_BLOCK / r.test["episodes"] for r in runs.values()]
    rises = int((np.diff(ta) >= 0).sum())
    tr_train = [r.per_1000(r.last_block_log()["Ta"].sum()) for r in runs.values()]
    measured = ("test Ta per 1,000 episodes for N_d = 0..4: " + ", ".join(fmt(x) for x in ta)
                + f" ({rises} step(s) without a fall); train last block " + ", ".join(fmt(x) for x in tr_train))
    return Outcome([("test Ta lower at N_d=4 than at 0, at most one step without a fall", bool(ta[-1] < ta[0] and rises <= 1)),
                    ("test Ta falls at every step", strictly(ta, "down"))], measured, runs=list(runs.values()))


def check_S3(d: Data) -> Outcome:
    runs = sweep_runs(d)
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


def check_S4(d: Data) -> Outcome:
    runs = sweep_runs(d)
    if any(r is None for r in runs.values()):
        return _missing(*[SWEEP[k] for k, r in runs.items() if r is None])
    n_train = sorted({r.n for r in runs.values()})
    n_test = sorted({r.test["episodes"] for r in runs.values()})
    n_paper, t_paper = PP.value("S4", "training episodes before the test"), PP.value("S4", "test episodes")
    return Outcome([(f"every sweep run trained {PP.fmt(n_paper)} episodes", n_train == [n_paper]),
                    (f"every sweep run tested on {PP.fmt(t_paper)} noise-free episodes", n_test == [t_paper])],
                   f"training episodes {', '.join(f'{x:,}' for x in n_train)}; test episodes {', '.join(f'{x:,}' for x in n_test)}",
                   runs=list(runs.values()), protocol=True)


_M3, _M4 = PP.value("M3", "Ta/T (about one tenth)"), PP.value("M4", "Tr per 1000 episodes (about once per episode)")
RULES: dict[str, tuple[str, Callable[[Data], Outcome]]] = {
    "M1": ("Main run, role returns per block (commander, guardians, attackers, deceivers). (1) Each role's mean over "
           "5k-10k is above its first block. (2) Each role's 5-block rolling mean dips over 10k-70k below its 5k-10k "
           "mean, and its 60k-70k mean recovers at least half of that dip. (3) After 70k the least-squares slope of "
           "the attacking team's reward is positive and the defenders' negative.", check_M1),
    "M2": ("Main run T. (1) Its maximum over the first 30k lies after the first block and no later than 25k, and its "
           "mean over 25k-30k is at least 10% lower. (2) At least 90% of the blocks after 30k lie within "
           f"{PP.fmt(PP.value('M2', 'T lower end of range per 1000 episodes'))}-"
           f"{PP.fmt(PP.value('M2', 'T upper end of range per 1000 episodes'))} per 1,000 episodes.", check_M2),
    "M3": ("Main run Ta. (1) Same early peak-then-fall test as M2 (1), on Ta. (2) Summed Ta over summed T in the "
           f"blocks of 29k-35k lies within {PP.fmt(_M3 / 2)}-{PP.fmt(_M3 * 2)}.", check_M3),
    "M4": (f"Main run: the mean Tr per block over 29k-35k lies within {PP.fmt(_M4 / 2)}-{PP.fmt(_M4 * 2)} per 1,000 "
           "episodes (about once per episode, within a factor of two).", check_M4),
    "M5": ("Main run: Tr > Ta in at least 80% of the blocks after 70k.", check_M5),
    "M6": ("Main run Tr. (1) The last block is among the top 10% of blocks by Tr. (2) It is the maximum. The paper's "
           "magnitudes are listed beside ours but do not enter the verdict (its reward constants are unknown).", check_M6),
    "M7": ("Judged by luring measures over the main run's test episodes, not by pictures. (1) The share of "
           "defender-steps whose nearest attacking agent is a deceiver exceeds chance, N_d/(N_d+2). (2) The mean "
           "distance from a deceiver to its nearest defender is smaller than in the control run.", check_M7),
    "C1": ("Control run. (1) The defenders' reward slope over 65k-81k is positive and steeper than over 30k-65k. "
           "(2) At least one attacker's reward slope over 65k-81k is negative.", check_C1),
    "C2": ("(1) Control's Ta/T over all training exceeds the main run's by at least 0.10. (2) Control's Ta reaches "
           f"{PP.fmt(PP.value('C2', 'Ta per 1000 episodes exceeds'))} per 1,000 episodes in some block of 65k-75k. "
           "(3) Control's Ta/T over the blocks after 70k is at least 0.8.", check_C2),
    "C3": ("(1) Control's last-block Tr is below the main run's last-block Tr. (2) Control's block Tr correlates "
           "with training time at r >= 0.8 (about linear growth). The drop at 79k-80k against main's last block is "
           f"listed beside the paper's {PP.fmt(PP.value('C3', 'Tr drop against the main run (percent; stated)'))}%.", check_C3),
    "C4": ("Control run: (1) Ta > Tr in the last training block; (2) Ta > Tr over the test episodes.", check_C4),
    "C5": ("Judged by luring measures over the control run's test episodes, not by pictures. (1) The share of "
           "defender-steps whose nearest attacking agent is a deceiver is at or below chance, N_d/(N_d+2). "
           "(2) Test Ta/T is higher than the main run's (attackers are caught more).", check_C5),
    "L1": ("Long run: mean T (1) and mean Ta (2) over the blocks of 81k-121k are above their means over 41k-81k.", check_L1),
    "L2": ("Long run: (1) the least-squares slope of Tr over the blocks after 90k is negative; (2) mean Tr over "
           "111k-121k is below mean Tr over 80k-90k.", check_L2),
    "L3": ("Long run: (1) the 5-block centred rolling mean of Tr peaks within 70k-90k; (2) Tr in the last block is "
           "below Tr in the block ending at 81k.", check_L3),
    "S1": ("Sweep N_d = 0..4 (N_d = 3 is the main run): Ta/T falls at every step of N_d (1) in the last training "
           "block and (2) over the test episodes.", check_S1),
    "S2": ("Sweep, test episodes: (1) Ta at N_d = 4 is below N_d = 0 with at most one step that does not fall; "
           "(2) Ta falls at every step. Both: reproduced; (1) only: partly.", check_S2),
    "S3": ("Sweep: Tr rises at every step from N_d = 0 to 3 (1) in the last training block and (2) over the test "
           "episodes. Whether N_d = 4 falls below N_d = 3 (as in both of the paper's tables) is listed.", check_S3),
    "S4": (f"Protocol: every sweep run trained {PP.fmt(PP.value('S4', 'training episodes before the test'))} episodes and "
           f"was tested on {PP.fmt(PP.value('S4', 'test episodes'))} noise-free episodes. "
           "Otherwise not testable on these data.", check_S4),
}


# --- the paper -----------------------------------------------------------------------------------

def paper_statements(path: Path = PAPER_DIR / "claims.md") -> dict[str, str]:
    """Claim ID -> the claim as restated in paper/claims.md (its table rows)."""
    out = {}
    for line in path.read_text().splitlines():
        m = re.match(r"\|\s*([MCLS]\d)\s*\|\s*(.+?)\s*\|\s*$", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def paper_tables(path: Path = PAPER_DIR / "reported_tables.csv") -> pd.DataFrame:
    return pd.read_csv(path)


def sweep_table(data_dir: str | Path, split: str) -> pd.DataFrame:
    """Table 1 (``split="train"``: last training block) or Table 2 (``"test"``), ours beside the paper's.

    Counts are per 1,000 episodes (our sums scaled by 1,000 / episodes where a block or the test is
    shorter); the intervals are episode-bootstrap 95% intervals (``bootstrap_ci``)."""
    d = Data(Path(data_dir))
    paper = paper_tables()
    paper = paper[paper["split"] == ("train_last_1000" if split == "train" else "test_1000")].set_index("n_deceivers")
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


def number(v: float) -> str:
    """Counts with thousands separators, small values with three significant digits."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"


# --- the report ----------------------------------------------------------------------------------

def evaluate(data_dir: Path, seed: int = 0, family: str = "paper", data: Data | None = None) -> dict[str, Outcome]:
    """Every claim's outcome on the runs of one seed (``data``, if given, holds them already loaded)."""
    d = data or Data(data_dir, seed, family)
    return {cid: fn(d) for cid, (_, fn) in RULES.items()}


def seeds_present(data_dir: Path, family: str = "paper", max_seed: int = 20) -> list[int]:
    """Seeds at which data/ holds the family's main run (paper seed 0: data/main)."""
    folders = {s: Data(data_dir, s, family).folder("main") for s in range(max_seed)}
    return [s for s, f in folders.items() if f and (Path(data_dir) / f / MANIFEST).exists()]


def seed_data(data_dir: Path, seeds: list[int], family: str = "paper") -> dict[int, Data]:
    """The family's runs at each seed, loaded on demand and once (shared by the verdicts and the
    tables across seeds)."""
    return {s: Data(data_dir, s, family) for s in seeds}


def planned_seeds(exp: str, family: str = "paper") -> frozenset[int]:
    """The seeds at which the plans run the paper's experiment ``exp`` (main, control, long, ...) in
    ``family``: the registry's seeds of the experiment, and for the archive's constants also the
    archive-seeds plan's (main and sweep-nd0 at seeds 1-2)."""
    name = family_experiment(exp, family)
    if name not in EXPERIMENTS:
        return frozenset()
    return frozenset(EXPERIMENTS[name].seeds) | {r.seed for r in plan("archive-seeds") if r.experiment == name}


def reads_of(fn: Callable[[Data], Outcome], d: Data) -> tuple[Outcome, set[str]]:
    """A claim's outcome on ``d`` and the experiments its rule read to get it."""
    start = len(d.reads)
    return fn(d), set(d.reads[start:])


def across_seeds(data_dir: Path, seeds: list[int], family: str = "paper", data: dict[int, Data] | None = None) -> dict[str, dict]:
    """Per claim, its verdict across the ``seeds`` at which the plans run every experiment its rule
    reads (paper/aggregation.md, with its amendment (c) of 2026-12-16): {"verdict", "within_noise",
    "parts": [(text, PartAcrossSeeds)], "seeds" (those judged), "missing"}. "not testable" if a
    planned run is missing at one of them ("missing" then names the seeds), or if fewer than two
    seeds remain ("missing" empty)."""
    from replication.aggregate import across_seeds as part_across, claim_verdict, fragile

    data = data or seed_data(data_dir, seeds, family)
    out = {}
    for cid, (_, fn) in RULES.items():
        read = {s: reads_of(fn, data[s]) for s in seeds}
        judged = [s for s in seeds if all(s in planned_seeds(e, family) for e in read[s][1])]
        outcomes = [read[s][0] for s in judged]
        missing = [s for s, o in zip(judged, outcomes) if any(p is None for _, p in o.parts)]
        if missing or len(judged) < 2:
            out[cid] = {"verdict": "not testable", "within_noise": False, "parts": [], "seeds": judged, "missing": missing,
                        "fragile": False}
            continue
        parts = [(text, part_across([o.part_values()[i] for o in outcomes])) for i, (text, _) in enumerate(outcomes[0].parts)]
        if fn is check_S4:  # a protocol claim: reproduced only if every seed follows the protocol
            verdict, noise, weak = ("reproduced" if all(a.n_hold == a.n for _, a in parts) else "not testable"), False, False
        else:
            verdict, noise = claim_verdict(cid, [a for _, a in parts])
            weak = fragile(cid, [a for _, a in parts])
        out[cid] = {"verdict": verdict, "within_noise": noise, "parts": parts, "seeds": judged, "missing": [],
                    "fragile": weak}
    return out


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


def _margin(a) -> str:
    """A part's margin (aggregate.PartAcrossSeeds.margin) as a table cell."""
    m = a.margin
    if m is None:
        return "(indicator)"
    if math.isinf(m):
        return "+inf" if m > 0 else "-inf"
    return f"{m:+.1f}"


def _verdict_label(r: dict) -> str:
    """A claim's verdict across seeds (``across_seeds``), marked if within noise."""
    return r["verdict"] + (" (within noise)" if r["within_noise"] else "")


def _tr_ratio(three, zero) -> str:
    """Tr at N_d = 3 over Tr at N_d = 0 (sensitivity.Counts), one decimal."""
    return f"{three.Tr / zero.Tr:.1f}" if zero.Tr else "inf"


def selection_seeds() -> list[int]:
    """The recon family's seeds whose runs are the sensitivity study's own, and so selected its
    constants (Experiment.shared); empty before the selection, or if it selected no point."""
    return sorted({s for e in EXPERIMENTS.values() if e.family == "recon" for s, _ in e.shared
                   if RegistryRun(e.name, s).folder.startswith("sensitivity/")})


def held_out_section(data_dir: Path, seeds: list[int], data: dict[int, Data], res: dict[str, dict]) -> list[str]:
    """The recon family read on the seeds that took no part in the selection (paper/aggregation.md,
    amendment of 2026-12-16 (b)): the stage-2 criterion per held-out seed, and each claim's verdict
    across the held-out seeds beside ``res``, its verdict across all ``seeds``. Markdown lines."""
    selecting = selection_seeds()
    if not selecting:
        return []
    held = [s for s in EXPERIMENTS["recon-main"].seeds if s not in selecting]
    out = [f"**Seeds that took no part in the selection** (seeds {', '.join(map(str, held))}; "
           "paper/aggregation.md, amendment of 2026-12-16 (b)). The stage-2 criterion (Tr at N_d = 3 at least "
           f"{sensitivity.TR_RATIO_MIN:g} x Tr at N_d = 0, and Ta/T at N_d = 3 at most {sensitivity.TA_T_MAX:g}, in the last "
           f"{sensitivity.FULL_WINDOW:,} training episodes and in the test episodes) on recon-main and recon-sweep-nd0:", ""]
    rows = sensitivity.held_out_criterion(data_dir, held)
    if not rows:
        return out + [f"data/ holds recon-main and recon-sweep-nd0 at none of seeds {', '.join(map(str, held))} yet."]
    out += ["| seed | Tr3/Tr0 train | Tr3/Tr0 test | Ta/T3 train | Ta/T3 test | criterion |", "|---|---|---|---|---|---|"]
    for r in rows:
        tr0, te0, tr3, te3 = r["counts"]
        out.append(f"| {r['seed']} | {_tr_ratio(tr3, tr0)} | {_tr_ratio(te3, te0)} | {tr3.ta_over_t:.2f} | {te3.ta_over_t:.2f} | "
                   f"{'holds' if r['holds'] else 'fails'} |")
    k = sum(r["holds"] for r in rows)
    label = sensitivity.held_out_label(rows, len(held))
    out += ["", f"The criterion holds at {k} of the {len(rows)} held-out seeds in data/"
            + (f": the selection is **{label}**." if label else f" so far (of {len(held)}); the label waits for all of them."), ""]
    present = [s for s in held if s in seeds]
    if len(present) < 2:
        return out + ["Claims on the held-out seeds: they need at least two of them in data/."]
    mine = across_seeds(data_dir, present, "recon", data)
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


def across_seeds_section(data_dir: Path, family: str = "paper", seed0: dict[str, Outcome] | None = None) -> list[str]:
    """The REPORT.md section of verdicts across seeds of one family (markdown lines), each claim's
    verdict beside the seed-0 report's (``seed0``: ``evaluate(data_dir)``, the archive's constants at
    seed 0), and the list of the verdicts that differ from it."""
    seeds = seeds_present(data_dir, family)
    out = [f"## Verdicts across seeds: {FAMILIES[family]}", ""]
    if family == "recon":
        chosen = sensitivity.read_chosen()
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
    data = seed_data(data_dir, seeds, family)
    res = across_seeds(data_dir, seeds, family, data)
    seed0 = seed0 or evaluate(data_dir)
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
            d = _stat_digits([*a.values, a.mean, *a.ci])
            vals = ", ".join(fmt(v, d) for v in a.values)
            shown = label + (" **fragile**" if r.get("fragile") else "")
            out.append(f"| {cid if i == 0 else ''} | {shown if i == 0 else ''} | {before if i == 0 else ''} | {text} | "
                       f"{vals} | {fmt(a.mean, d)} [{fmt(a.ci[0], d)}, {fmt(a.ci[1], d)}] | {_seeds_holding(a, r, seeds)} | "
                       f"{_margin(a)} | {a.seeds_to_flip} |")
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
        out += [""] + held_out_section(data_dir, seeds, data, res)
    out += ["", f"**Tables 1 and 2 across seeds** (per 1,000 episodes; mean over the seeds at which the run "
            "exists, and the 95% bootstrap interval over them)", ""]
    for split, what in (("train", "Table 1: last training block"), ("test", "Table 2: test episodes")):
        out += [f"*{what}*", "", seeds_table_markdown(seeds_table(data_dir, split, family, seeds, data)), ""]
    return out


SEED_COLUMNS = ("T", "Ta", "Ta/T %", "Tr")


def sweep_values(r: Run, split: str) -> dict[str, float]:
    """T, Ta, Ta/T % and Tr per 1,000 episodes of one run: its last training block or its test."""
    if split == "train":
        log = r.last_block_log()
        out = {c: stat_of(log, per_1000(c)) for c in ("T", "Ta", "Tr")}
        return {**out, "Ta/T %": 100 * ratio(log)}
    out = {c: r.test[c] * PAPER_BLOCK / r.test["episodes"] for c in ("T", "Ta", "Tr")}
    return {**out, "Ta/T %": 100 * r.test["Ta"] / r.test["T"] if r.test["T"] else np.nan}


def seeds_table(data_dir: str | Path, split: str, family: str = "paper", seeds: list[int] | None = None,
                data: dict[int, Data] | None = None) -> pd.DataFrame:
    """Table 1 (``split="train"``) or 2 (``"test"``) across seeds: per N_d, the number of seeds, the
    mean of each quantity over them with its 95% bootstrap interval over seeds
    (``replication.aggregate.interval``), and the paper's value. Index N_d; columns
    <q>, <q> lo, <q> hi for q in SEED_COLUMNS, seeds, paper <q>."""
    from replication.aggregate import interval

    seeds = seeds_present(data_dir, family) if seeds is None else seeds
    data = data or seed_data(data_dir, seeds, family)
    paper = paper_tables()
    paper = paper[paper["split"] == ("train_last_1000" if split == "train" else "test_1000")].set_index("n_deceivers")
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


COMPUTE_GROUPS = (
    "paper family, seed 0", "paper family, other seeds", "pilot", "sensitivity screen", "sensitivity stage 2",
    "sensitivity ablation", "recon family",
)


def compute_group(run_id: str, experiment: str, seed: int) -> str:
    """The COMPUTE_GROUPS entry of a run (the paper family at other seeds also serves as the
    sensitivity study's reference point p12)."""
    family = EXPERIMENTS[experiment].family if experiment in EXPERIMENTS else "unknown"
    if family == "paper" and run_id in {r.id for r in plan("pilot")}:
        return "pilot"
    if family == "paper":
        return "paper family, seed 0" if seed == 0 else "paper family, other seeds"
    if family == "sensitivity":
        return {"screen": "sensitivity screen", "full": "sensitivity stage 2"}.get(experiment.split("-")[0],
                                                                                  "sensitivity ablation")
    return {"recon": "recon family"}.get(family, family)


def compute_table(data_dir: str | Path) -> pd.DataFrame:
    """Training compute of the runs in data/index.json, per group (COMPUTE_GROUPS): runs, episodes
    trained and core-hours (the manifests' train_wall_seconds, one thread per run, summed over
    resumes; test episodes are not timed). A total row last."""
    data_dir = Path(data_dir)
    index = json.loads((data_dir / "index.json").read_text()) if (data_dir / "index.json").exists() else {}
    rows = []
    for rid in index:
        man = json.loads((data_dir / rid / MANIFEST).read_text())
        rows.append({"group": compute_group(rid, man["experiment"], man["seed"]), "runs": 1,
                     "episodes": man["config"]["episodes"], "core-hours": man.get("train_wall_seconds", 0.0) / 3600})
    df = pd.DataFrame(rows, columns=["group", "runs", "episodes", "core-hours"])
    order = {g: i for i, g in enumerate(COMPUTE_GROUPS)}
    out = df.groupby("group", sort=False).sum(numeric_only=True)
    out = out.loc[sorted(out.index, key=lambda g: order.get(g, len(order)))]
    out.loc["total"] = out.sum()
    return out.astype({"runs": int, "episodes": int})


def _write_table(df: pd.DataFrame, tables: Path, name: str, index: bool = True, md: str | None = None) -> str:
    tables.mkdir(parents=True, exist_ok=True)
    df.to_csv(tables / f"{name}.csv", index=index, float_format="%.6g", lineterminator="\n")
    if md is None:
        md = as_markdown(df if index else df.set_index(df.columns[0]), number)
    (tables / f"{name}.md").write_text(md)
    return md


def _provenance(data_dir: Path) -> list[str]:
    lines = []
    for exp in ("main", "control", "long", *[SWEEP[k] for k in (0, 1, 2, 4)]):
        m = data_dir / exp / MANIFEST
        if m.exists():
            man = json.loads(m.read_text())
            cfg = man.get("config", {})
            lines.append(f"| {exp} | {cfg.get('episodes', 'n/a'):,} | {cfg.get('seed', 'n/a')} | "
                         f"`{str(man.get('code_version', 'n/a'))[:12]}` |")
        else:
            lines.append(f"| {exp} | missing | | |")
    return lines


def _relative(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def generate(data_dir: str | Path = "data", results_dir: str | Path = "results") -> Path:
    """Write RESULTS/REPORT.md and RESULTS/tables/; return the report's path."""
    data_dir, results_dir = Path(data_dir), Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    tables = results_dir / "tables"
    statements = paper_statements()
    outcomes = evaluate(data_dir)

    claims = pd.DataFrame([
        {"claim_id": cid, "verdict": o.verdict, "data": o.data if o.runs else "missing",
         "parts_holding": f"{sum(bool(p) for _, p in o.parts)}/{len(o.parts)}", "measured": o.measured, "rule": RULES[cid][0]}
        for cid, o in outcomes.items()
    ])
    _write_table(claims, tables, "claims", index=False)
    readings = pd.DataFrame([{"claim_id": cid, "quantity": q, "paper": p, "ours": v}
                             for cid, o in outcomes.items() for q, p, v in o.readings])
    if readings.empty:
        readings = pd.DataFrame(columns=["claim_id", "quantity", "paper", "ours"])
    _write_table(readings, tables, "readings", index=False)
    t1, t2 = (sweep_table(data_dir, split) for split in ("train", "test"))
    t1 = _write_table(t1, tables, "table1_train_last_block", md=sweep_markdown(t1))
    t2 = _write_table(t2, tables, "table2_test", md=sweep_markdown(t2))

    reduced = any(o.data == "reduced length" for o in outcomes.values() if o.runs)
    out = ["# Replication report", ""]
    out += [f"Built by `python -m replication.report --data {data_dir} --results {results_dir}` from the runs in "
            f"`{data_dir}/` and the paper's numbers in `paper/reported_tables.csv` and `paper/reported_figures.csv`. "
            "Each verdict follows the rule printed beside it; the rules are fixed in `replication/report.py`.", ""]
    from replication.summary import summary

    brief_lines = summary(data_dir)
    (results_dir / "SUMMARY.md").write_text("\n".join(brief_lines) + "\n")
    out += brief_lines
    if reduced:
        out += ["> **Reduced-length data.** Some runs are shorter than the paper's. Their rules are applied on a "
                "rescaled time axis and their verdicts check the pipeline only; they are no evidence for or "
                "against the paper.", ""]
    out += ["| run | episodes | seed | code version |", "|---|---|---|---|", *_provenance(data_dir), ""]
    out += ["## Verdicts at seed 0, the archive's constants", "",
            "One run per setting, as the paper reports; the verdicts across seeds below supersede these.", "",
            "| claim | verdict | data | parts holding |", "|---|---|---|---|"]
    out += [f"| [{r.claim_id}](#{r.claim_id.lower()}) | {r.verdict} | {r.data} | {r.parts_holding} |"
            for r in claims.itertuples()]
    counts = claims["verdict"].value_counts()
    out += ["", "Totals: " + ", ".join(f"{v} {counts.get(v, 0)}" for v in VERDICTS) + ".", ""]
    ablation = sensitivity.ablation_table(data_dir)  # read once, for the brief and the study's section
    out += sensitivity.brief(data_dir, ablation)
    out += ["## Claims", ""]
    for cid, o in outcomes.items():
        out += [f"### {cid}", "", f"**Paper.** {statements.get(cid, '(not in paper/claims.md)')}", "",
                f"**Ours.** {o.measured}", "", f"**Rule.** {RULES[cid][0]}", ""]
        out += [f"- {'holds' if p else ('missing' if p is None else 'fails')}: {text}" for text, p in o.parts]
        out += ["", f"**Verdict: {o.verdict}**" + (f" ({o.data} data)" if o.runs else ""), ""]
    out += ["## Tables 1 and 2, ours beside the paper", "",
            "Counts per 1,000 episodes; CI: 95% episode-bootstrap interval "
            f"({BOOTSTRAP_RESAMPLES} resamples, random state {BOOTSTRAP_SEED}); it covers episode-to-episode "
            "variation within one run, not variation between training seeds.", "",
            "**Table 1: last training block**", "", t1, "**Table 2: test episodes**", "", t2]
    if not readings.empty:
        out += ["## The paper's figure numbers beside ours", "", as_markdown(readings.set_index("claim_id"), number)]
    for family in FAMILIES:
        out += across_seeds_section(data_dir, family, outcomes)
    out += sensitivity.report_section(data_dir, ablation)
    from replication.mechanism_report import section as mechanism_section

    out += mechanism_section(data_dir)
    comp = compute_table(data_dir)
    comp_md = _write_table(comp, tables, "compute", md=as_markdown(comp, "{:,.1f}"))
    out += ["## Compute", "",
            "Training time of the runs in data/, from their manifests (`train_wall_seconds`: wall-clock time of one "
            "thread, so it includes the slowdown from any run beside it on the machine; test episodes are not "
            "timed); `tables/compute.csv`.", "", comp_md]
    ov = overlap_table(data_dir)
    ov_md = _write_table(ov, tables, "overlap", index=False,
                         md=as_markdown(ov.assign(identical=ov["identical"].map({True: "yes", False: "no"})).set_index("shorter")))
    out += ["## Runs that trained the same episodes", "",
            "Runs whose settings differ only in their name and length train the same episodes at the same seed, so "
            "the shorter run's training log must be the start of the longer run's, and runs of equal length must end "
            "with the same policy (`replication/overlap.py`; `tables/overlap.csv`). " + overlap_summary(ov), "", ov_md]
    figs = sorted((results_dir / "figures").glob("*.png")) if (results_dir / "figures").exists() else []
    if figs:
        out += ["## Figures", ""] + [f"- [{p.stem}](figures/{p.name})" for p in figs] + [""]
    out += ["## Where our setup differs from the paper", ""]
    dev = PAPER_DIR / "deviations.md"
    if dev.exists():
        text = dev.read_text().strip().splitlines()
        if text and text[0].startswith("# "):
            text = text[1:]
        while text and not text[0].strip():
            text = text[1:]
        out += [re.sub(r"^(#+) ", r"#\1 ", line) if line.startswith("#") else line for line in text]
        out += ["", "(From `paper/deviations.md`; constants in `paper/constants.md`.)", ""]
    else:
        out += ["See the documents in `paper/`.", ""]
    path = results_dir / "REPORT.md"
    path.write_text("\n".join(out).rstrip() + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication.report", description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data", help="folder of finished runs (default data/)")
    p.add_argument("--results", default="results", help="where REPORT.md and tables/ go (default results/)")
    args = p.parse_args(argv)
    path = generate(args.data, args.results)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
