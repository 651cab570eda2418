"""The quick reproduction check's rule (paper/aggregation.md, amendment of 2026-12-21) on known
numbers: the windows, the curve statistics of a block log, the score, the threshold with its
leave-one-out calibration, the false-alarm rate on honest synthetic ensembles (normal and
heavy-tailed) and its power on shifted ones, and the platform-equivalence test."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import t

from replication import ensemble as E


def test_windows_skip_the_warmup():
    assert E.windows(10_000) == [(a, a + 999) for a in range(1000, 10_000, 1000)]
    assert E.windows(2_500) == [(1000, 1999)]
    assert E.windows(500) == [(0, 499)]  # too short for a window after warm-up: the whole log


def block_log(episodes=10_000, Tr=3, T=10, Ta=6, deceivers=True, attacker_return=-1.0):
    n = episodes // 100
    cols = {"first_episode": np.arange(n) * 100, "episodes": 100, "T": T * 100, "Ta": Ta * 100, "Tr": Tr * 100,
            "return/commander_0": 1.0, "return/guardian_0": 2.0, "return/guardian_1": 3.0,
            "return/attacker_0": attacker_return, "return/attacker_1": attacker_return + 2}
    if deceivers:
        cols["return/deceiver_0"] = 5.0
    return pd.DataFrame(cols)


def test_curve_statistics_of_a_block_log():
    s = E.curve_statistics(block_log(), 10_000)
    assert len(s) == 9 * 6  # six families with deceivers
    assert s["log(1 + Tr), episodes 1,000-1,999"] == pytest.approx(math.log1p(3000))
    assert s["log(1 + T), episodes 9,000-9,999"] == pytest.approx(math.log1p(10_000))
    assert s["defenders' return, episodes 1,000-1,999"] == pytest.approx(2.0)  # (1 + 2 + 3) / 3
    assert s["attackers' return, episodes 1,000-1,999"] == pytest.approx(0.0)
    assert s["Ta/T, episodes 5,000-5,999"] == pytest.approx(0.6)
    without = E.curve_statistics(block_log(deceivers=False), 10_000)
    assert len(without) == 9 * 4 and not any(k.startswith(("Ta/T", "deceivers'")) for k in without)


def test_a_log_that_misses_a_block_is_refused():
    log = block_log().drop(index=15)
    with pytest.raises(ValueError, match="covers 900 of the 1,000 episodes 1,000-1,999"):
        E.curve_statistics(log, 10_000)


def test_score_on_known_numbers():
    ref = [{"x": v, "y": 10.0} for v in (1.0, 2.0, 3.0)]  # mean 2, sd 1, zero spread in y
    s = E.score({"x": 4.0, "y": 10.0}, ref)
    assert s.value == pytest.approx(2 / math.sqrt(1 + 1 / 3)) and s.statistic == "x"
    assert E.score({"x": 2.0, "y": 10.5}, ref).value == math.inf  # off a zero spread
    assert E.score({"x": 0.0, "y": 10.0}, ref).distances["x"] < 0


def test_threshold_is_bonferroni_t_or_the_conformal_loo_quantile():
    rng = np.random.default_rng(0)
    ref = [{f"s{j}": float(v) for j, v in enumerate(row)} for row in rng.normal(size=(32, 10))]
    th = E.threshold(ref)
    assert th.bonferroni == pytest.approx(t.ppf(1 - 0.05 / 20, 31))
    loo = sorted(E.score(ref[i], ref[:i] + ref[i + 1:]).value for i in range(32))
    assert th.loo == loo[31]  # r = ceil(0.95 * 33) = 32: the largest of 32
    assert th.value == max(th.bonferroni, th.loo)
    th16 = E.threshold(ref[:16])
    assert th16.loo == sorted(E.score(ref[i], ref[:i] + ref[i + 1:16]).value for i in range(16))[-1]  # r = 17 > 16


def synthetic(n, k, rng, heavy=False, shift=0.0):
    draws = rng.standard_t(2, size=(n, k)) if heavy else rng.normal(size=(n, k))
    return [{f"s{j}": float(v) + shift for j, v in enumerate(row)} for row in draws]


@pytest.mark.parametrize("heavy", [False, True])
def test_false_alarms_of_honest_reruns_stay_near_five_percent(heavy):
    """200 honest reruns against 10 ensembles of 32 with 36 correlated-free statistics: the rule is
    set for at most 5%; heavy tails (t with 2 df) are what the leave-one-out quantile is for."""
    rng = np.random.default_rng(1 + heavy)
    flags = []
    for _ in range(10):
        ref = synthetic(32, 36, rng, heavy)
        flags += E.across(synthetic(20, 36, rng, heavy), ref)
    assert np.mean(flags) <= 0.09


def test_heavy_tails_raise_the_threshold_above_bonferroni():
    rng = np.random.default_rng(3)
    th = E.threshold(synthetic(32, 36, rng, heavy=True))
    assert th.loo > th.bonferroni and th.value == th.loo


def test_a_shifted_run_is_flagged():
    rng = np.random.default_rng(4)
    ref = synthetic(32, 36, rng)
    shifted = synthetic(10, 36, rng, shift=0.0)
    for r in shifted:
        r["s7"] += 8.0  # one statistic eight standard deviations off
    assert all(E.across(shifted, ref))


def test_nested_loo_uses_the_others_alone():
    rng = np.random.default_rng(5)
    runs = synthetic(16, 5, rng)
    runs[3] = {k: v + 50 for k, v in runs[3].items()}  # an outlier among the ensemble
    flags = E.nested_loo(runs)
    assert flags[3] and sum(flags) <= 3


def test_rate_has_a_clopper_pearson_interval():
    r = E.rate([True] + [False] * 31)
    assert (r.flagged, r.n) == (1, 32) and r.lo == pytest.approx(0.000791, abs=1e-5) and r.hi == pytest.approx(0.1622, abs=1e-3)


def test_equivalence_on_known_cases():
    rng = np.random.default_rng(6)
    a, b = rng.normal(size=400), rng.normal(size=400)
    assert E.equivalence(a, b).equivalent  # large samples, same distribution
    far = E.equivalence(a, b + 2.0)
    assert not far.equivalent and far.hi < -1.5
    small = E.equivalence(rng.normal(size=16), rng.normal(size=16))
    assert small.hi - small.lo == pytest.approx(2 * 0.6, abs=0.25)  # a 90% interval about 0.6 s_p each side


def test_judge_pools_only_equivalent_platforms():
    rng = np.random.default_rng(7)
    mk = lambda shift: [{f"log(1 + Tr), episodes {w:,}-{w + 999:,}": float(v) + shift for w, v in zip(range(1000, 10_000, 1000), row)}
                        for row in rng.normal(size=(200, 9))]
    same = E.judge_ensembles(mk(0.0)[0], {"a": mk(0.0), "b": mk(0.0)})
    assert same.pooled and len(same.against) == 1 and same.against[0][3].n == 400
    apart = E.judge_ensembles(mk(0.0)[0], {"a": mk(0.0), "b": mk(3.0)})
    assert not apart.pooled and len(apart.against) == 2 and apart.agrees  # agrees with a, not with b


def test_an_interval_that_crosses_the_margin_is_not_equivalent():
    """Equivalence needs the whole 90% interval inside (-1, +1) s_p, not an overlap with it."""
    a = np.array([-1.0, 1.0] * 8)  # sd about 1.03, n = 16
    e = E.equivalence(a + 1.0, a)
    assert e.lo < 1.0 < e.hi and not e.equivalent
