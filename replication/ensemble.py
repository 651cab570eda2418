"""The quick reproduction check's rule and its reference ensembles (paper/aggregation.md, amendment
of 2026-12-21).

A run's **curve statistics** come from its training log in 100-episode blocks, in the windows of
1,000 episodes after the first (episodes 1,000-9,999 at the quick length): log(1 + Tr) and
log(1 + T) per 1,000 episodes, each role's mean return per agent-episode (attackers, defenders,
and deceivers where there are any), and Ta/T where there are deceivers. A run is scored against a
reference ensemble by its largest standardised distance from the ensemble (``score``), and flagged
when that exceeds ``threshold``: the larger of a Bonferroni Student t quantile and the conformal
quantile of the ensemble's own leave-one-out scores.

Everything here is pure: statistics in, numbers out. Reading runs is ``replication.reproduce``'s
and ``replication.bench.power``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ALPHA = 0.05
"""The false-alarm rate the threshold is set for."""
CURVE_WINDOW = 1_000
"""Episodes per window."""
WARMUP = 1_000
"""Episodes before the first window (the first update comes at episode 1,024)."""
MARGIN = 1.0
"""The equivalence margin, in pooled between-seed standard deviations."""
ROUNDING = 1e-9
"""Allowance for floating-point rounding, relative to max(1, |mean|): at a zero spread here, and at
each end of replication.reproduce's interval."""
ROLE_PREFIXES = {"attackers": ("attacker",), "defenders": ("commander", "guardian"), "deceivers": ("deceiver",)}
"""Role -> the agent-name prefixes of its agents (their return/<agent> columns)."""
STATISTIC_FAMILIES = ("log(1 + Tr)", "log(1 + T)", "attackers' return", "defenders' return", "deceivers' return", "Ta/T")


# ----------------------------------------------------------------- statistics of one run
def windows(episodes: int) -> list[tuple[int, int]]:
    """(first, last) episode of each window of a log of ``episodes`` training episodes: the whole
    1,000-episode windows after the first ``WARMUP``; a log too short for one has the last
    min(1,000, episodes) episodes as its one window."""
    out = [(a, a + CURVE_WINDOW - 1) for a in range(WARMUP, episodes - CURVE_WINDOW + 1, CURVE_WINDOW)]
    return out or [(max(0, episodes - CURVE_WINDOW), episodes - 1)]


def _role_columns(columns) -> dict[str, list[str]]:
    out = {}
    for role, prefixes in ROLE_PREFIXES.items():
        cols = [c for c in columns if c.startswith("return/") and c.split("/", 1)[1].rsplit("_", 1)[0] in prefixes]
        if cols:
            out[role] = cols
    return out


def curve_statistics(blocks, episodes: int) -> dict[str, float]:
    """The curve statistics of a run from its block log (replication.metrics.blocks: first_episode,
    episodes, T, Ta, Tr, return/<agent>, ...) over its first ``episodes`` episodes, as an ordered
    mapping "<family>, episodes a-b" -> value. Counts are per 1,000 episodes before the logarithm;
    a return is the mean over the role's agents and the window's episodes; Ta/T is NaN where T = 0.
    ValueError if the blocks do not cover a window whole."""
    roles = _role_columns(blocks.columns)
    deceivers = "deceivers" in roles
    first = blocks["first_episode"].to_numpy()
    out: dict[str, dict[str, float]] = {f: {} for f in STATISTIC_FAMILIES}
    for a, b in windows(episodes):
        rows = blocks[(first >= a) & (first <= b)]
        n = int(rows["episodes"].sum())
        if n != b - a + 1:
            raise ValueError(f"the log covers {n:,} of the {b - a + 1:,} episodes {a:,}-{b:,}")
        label = f"episodes {a:,}-{b:,}"
        w = rows["episodes"].to_numpy(dtype=float)
        T, Ta, Tr = (float(rows[c].sum()) for c in ("T", "Ta", "Tr"))
        out["log(1 + Tr)"][label] = math.log1p(Tr * 1000.0 / n)
        out["log(1 + T)"][label] = math.log1p(T * 1000.0 / n)
        for role, cols in roles.items():
            out[f"{role}' return"][label] = float((rows[cols].to_numpy(dtype=float).mean(axis=1) * w).sum() / n)
        if deceivers:
            out["Ta/T"][label] = Ta / T if T > 0 else math.nan
    return {f"{fam}, {label}": v for fam, vals in out.items() for label, v in vals.items()}


def family_of(statistic: str) -> str:
    return statistic.rsplit(", episodes", 1)[0]


def summaries(stats: dict[str, float]) -> dict[str, float]:
    """Each family's mean over its windows (the equivalence test's summaries)."""
    fams: dict[str, list[float]] = {}
    for k, v in stats.items():
        fams.setdefault(family_of(k), []).append(v)
    return {f: float(np.nanmean(v)) for f, v in fams.items()}


# ----------------------------------------------------------------- the score and the threshold
def _matrix(runs: list[dict[str, float]], keys: list[str]) -> np.ndarray:
    missing = [k for r in runs for k in keys if k not in r]
    if missing:
        raise ValueError(f"a reference run lacks the statistic {missing[0]!r}")
    return np.array([[r[k] for k in keys] for r in runs], dtype=float)


@dataclass(frozen=True)
class Score:
    value: float
    """max_j |y_j - m_j| / (s_j sqrt(1 + 1/n)), in prediction standard deviations."""
    statistic: str
    """The statistic that attains it."""
    distances: dict[str, float]
    """Every statistic's standardised distance (signed: positive where y is above the mean)."""


def score(y: dict[str, float], reference: list[dict[str, float]]) -> Score:
    """The run ``y``'s score against the ``reference`` runs (n >= 2), over the statistics of ``y``.

    A statistic with no spread in the reference counts 0 if ``y`` equals its mean to within
    ``ROUNDING`` and infinity otherwise. NaN (Ta/T with T = 0) is left out of the mean and spread;
    a NaN in ``y`` where the reference has defined values counts infinity, and a statistic
    undefined everywhere counts 0."""
    keys = list(y)
    x = _matrix(reference, keys)
    d = {}
    for j, k in enumerate(keys):
        col = x[:, j][np.isfinite(x[:, j])]
        yj = y[k]
        if len(col) == 0:
            d[k] = 0.0 if not math.isfinite(yj) else math.inf
            continue
        if not math.isfinite(yj):
            d[k] = math.inf
            continue
        n = len(col)
        m = float(col.mean())
        s = float(col.std(ddof=1)) if n > 1 else 0.0
        if s == 0.0:
            d[k] = 0.0 if abs(yj - m) <= ROUNDING * max(1.0, abs(m)) else math.copysign(math.inf, yj - m)
        else:
            d[k] = (yj - m) / (s * math.sqrt(1 + 1 / n))
    worst = max(keys, key=lambda k: abs(d[k]))
    return Score(abs(d[worst]), worst, d)


@dataclass(frozen=True)
class Threshold:
    value: float
    """max(bonferroni, loo)."""
    bonferroni: float
    """t_{1 - ALPHA/(2k), n-1}."""
    loo: float | None
    """The conformal quantile of the leave-one-out scores (None for n < 3)."""
    n: int
    k: int


def threshold(reference: list[dict[str, float]], alpha: float = ALPHA) -> Threshold:
    """c(E) of paper/aggregation.md (2026-12-21) for the reference runs E (n >= 2), over the
    statistics of the first run: the larger of the Bonferroni t quantile and the r-th smallest of
    the leave-one-out scores, r = ceil((1 - alpha)(n + 1)) (the largest where r > n)."""
    from scipy.stats import t

    n = len(reference)
    if n < 2:
        raise ValueError(f"a reference needs at least 2 runs, got {n}")
    k = len(reference[0])
    c0 = float(t.ppf(1 - alpha / (2 * k), n - 1))
    loo = None
    if n >= 3:
        scores = sorted(score(reference[i], reference[:i] + reference[i + 1:]).value for i in range(n))
        r = math.ceil((1 - alpha) * (n + 1))
        loo = scores[min(r, n) - 1]
    return Threshold(max(c0, loo if loo is not None else c0), c0, loo, n, k)


def flagged(y: dict[str, float], reference: list[dict[str, float]]) -> tuple[bool, Score, Threshold]:
    """(flagged?, score, threshold) of one run against a reference."""
    s, c = score(y, reference), threshold(reference)
    return s.value > c.value, s, c


# ----------------------------------------------------------------- false alarms
@dataclass(frozen=True)
class Rate:
    flagged: int
    n: int
    lo: float
    hi: float
    """95% Clopper-Pearson interval of the rate."""

    @property
    def rate(self) -> float:
        return self.flagged / self.n if self.n else math.nan


def rate(flags: list[bool]) -> Rate:
    from scipy.stats import binomtest

    k, n = int(sum(flags)), len(flags)
    if n == 0:
        return Rate(0, 0, math.nan, math.nan)
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    return Rate(k, n, float(ci.low), float(ci.high))


def nested_loo(runs: list[dict[str, float]]) -> list[bool]:
    """Whether each run is flagged against the others, with the threshold made from the others alone."""
    return [flagged(runs[i], runs[:i] + runs[i + 1:])[0] for i in range(len(runs))]


def across(judged: list[dict[str, float]], reference: list[dict[str, float]]) -> list[bool]:
    """Whether each run of ``judged`` is flagged against ``reference``."""
    c = threshold(reference)
    return [score(y, reference).value > c.value for y in judged]


# ----------------------------------------------------------------- platform equivalence
@dataclass(frozen=True)
class Equivalence:
    summary: str
    diff: float
    """mean(a) - mean(b), in the summary's unit."""
    sd: float
    """The pooled between-seed standard deviation s_p."""
    lo: float
    hi: float
    """The 90% Welch confidence interval of the difference, in units of s_p."""
    equivalent: bool
    """Whether (lo, hi) lies inside (-MARGIN, +MARGIN)."""


def equivalence(a: list[float], b: list[float], summary: str = "", margin: float = MARGIN) -> Equivalence:
    """Two one-sided Welch t tests at 5% each (a 90% interval) of mean(a) - mean(b) against
    +-margin * s_p. Both groups need at least 2 values."""
    from scipy.stats import t

    xa, xb = np.asarray(a, float), np.asarray(b, float)
    na, nb = len(xa), len(xb)
    va, vb = xa.var(ddof=1), xb.var(ddof=1)
    d = float(xa.mean() - xb.mean())
    sp = math.sqrt(((na - 1) * va + (nb - 1) * vb) / (na + nb - 2))
    se = math.sqrt(va / na + vb / nb)
    if se == 0 or sp == 0:
        same = d == 0
        return Equivalence(summary, d, sp, 0.0 if same else -math.inf, 0.0 if same else math.inf, same)
    df = (va / na + vb / nb) ** 2 / ((va / na) ** 2 / (na - 1) + (vb / nb) ** 2 / (nb - 1))
    h = float(t.ppf(0.95, df)) * se
    lo, hi = (d - h) / sp, (d + h) / sp
    return Equivalence(summary, d, sp, lo, hi, bool(-margin < lo and hi < margin))


def platform_equivalence(a: list[dict[str, float]], b: list[dict[str, float]]) -> list[Equivalence]:
    """The equivalence test on every summary (``summaries``) of two platforms' ensembles."""
    sa, sb = [summaries(r) for r in a], [summaries(r) for r in b]
    return [equivalence([r[f] for r in sa], [r[f] for r in sb], f) for f in sa[0]]


# ----------------------------------------------------------------- the verdict against an experiment's ensembles
@dataclass(frozen=True)
class Judgement:
    agrees: bool
    pooled: bool
    """Whether the platforms' ensembles were pooled (all summaries equivalent)."""
    against: list[tuple[str, bool, Score, Threshold]]
    """(reference's name, flagged?, score, threshold) for each reference judged against."""


def judge_ensembles(y: dict[str, float], ensembles: dict[str, list[dict[str, float]]]) -> Judgement:
    """The verdict on ``y`` against an experiment's ensembles (platform -> runs): pooled if every
    pair of platforms passes the equivalence test on every summary, else each platform alone, and
    the run agrees if it agrees with any."""
    groups = {p: runs for p, runs in ensembles.items() if len(runs) >= 2}
    if not groups:
        raise ValueError("no reference ensemble with at least 2 runs")
    names = sorted(groups)
    pooled = len(names) > 1 and all(e.equivalent for i, p in enumerate(names) for q in names[i + 1:]
                                    for e in platform_equivalence(groups[p], groups[q]))
    refs = {"pooled (" + " + ".join(names) + ")": [r for p in names for r in groups[p]]} if pooled else \
        {p: groups[p] for p in names}
    against = []
    for name, ref in refs.items():
        f, s, c = flagged(y, ref)
        against.append((name, f, s, c))
    return Judgement(any(not f for _, f, _, _ in against), pooled, against)
