"""Verdicts across seeds (paper/aggregation.md) on per-seed values with known answers."""

import math

import pytest

from replication import aggregate as A
from replication.stats import stat_digits
from replication.studies.claims.rules import RULES

P = A.PartValue


def test_every_claim_has_a_partly_rule():
    assert set(A.PARTLY) == set(RULES)


def test_a_part_holds_when_its_mean_passes_and_60_percent_of_seeds_hold():
    # Ta/T within 0.05-0.2 at 4 of 5 seeds, mean 0.14
    parts = [P(True, v, 0.05, 0.2) for v in (0.1, 0.12, 0.15, 0.18)] + [P(False, 0.15 + 0.1, 0.05, 0.2)]
    a = A.part_across_seeds(parts)
    assert a.n_hold == 4 and a.mean == pytest.approx(0.16) and a.holds


def test_a_mean_that_passes_is_not_enough_when_most_seeds_fail():
    # two seeds far inside, three just outside: the mean passes, 2 of 5 seeds do not reach 60%
    parts = [P(True, 0.1, 0.05, 0.2)] * 2 + [P(False, 0.21, 0.05, 0.2)] * 3
    a = A.part_across_seeds(parts)
    assert A.part_across_seeds(parts).mean <= 0.2 and not a.holds


def test_an_interval_straddling_the_threshold_is_within_noise():
    parts = [P(v >= 0.8, v, 0.8) for v in (0.70, 0.78, 0.82, 0.90, 0.85)]
    a = A.part_across_seeds(parts)
    assert a.ci[0] < 0.8 < a.ci[1] and a.within_noise
    far = A.part_across_seeds([P(True, v, 0.8) for v in (0.95, 0.96, 0.97, 0.98, 0.99)])
    assert far.holds and not far.within_noise


def test_interval_is_reproducible_and_brackets_the_mean():
    values = [1.0, 2.0, 4.0, 3.0, 5.0]
    assert A.interval(values) == A.interval(values)
    lo, hi = A.interval(values)
    assert lo < 3.0 < hi
    assert A.interval([2.0, 2.0, 2.0]) == (2.0, 2.0)


def test_indicator_parts_count_seeds():
    a = A.part_across_seeds([P(True), P(True), P(False)])
    assert a.holds and a.mean == pytest.approx(2 / 3) and a.within_noise
    b = A.part_across_seeds([P(True), P(False), P(False), P(False), P(False)])
    assert not b.holds


def agg(holds, noise=False):
    return A.PartAcrossSeeds((), 0.0, (0.0, 0.0), 0, 5, holds, noise)


@pytest.mark.parametrize("claim, held, verdict", [
    ("M2", (True, True), "reproduced"),
    ("M2", (True, False), "partly"),
    ("M2", (False, False), "not reproduced"),
    ("M6", (False, True), "not reproduced"),  # the maximum without the top 10% cannot happen; not partly
    ("M6", (True, False), "partly"),
    ("M1", (True, True, False), "not reproduced"),  # without the late divergence
    ("M1", (False, True, True), "partly"),
    ("C2", (False, True, True), "not reproduced"),
    ("M4", (False,), "not reproduced"),
])
def test_claim_verdicts_follow_the_partly_table(claim, held, verdict):
    assert A.claim_verdict(claim, [agg(h) for h in held]) == (verdict, False)


def test_a_deciding_part_within_noise_marks_the_verdict():
    assert A.claim_verdict("M2", [agg(True), agg(False, noise=True)]) == ("partly", True)
    # M1: with (3) failing, whether (1) holds changes nothing: its noise does not mark the verdict
    assert A.claim_verdict("M1", [agg(False, noise=True), agg(True), agg(False)]) == ("not reproduced", False)


def test_missing_seed_results_are_refused():
    with pytest.raises(ValueError):
        A.part_across_seeds([P(True, 1.0), P(None)])
    assert math.isinf(P(True).low)


def test_per_seed_statistics_print_counts_whole_and_shares_to_three_decimals():
    assert stat_digits([75_000.0, 80_000.0, 77_500.0]) == 0      # episodes
    assert stat_digits([12.0, 8.0, 10.0]) == 0                    # ranks
    assert stat_digits([2_212.167, 1_504.333]) == 0               # counts per 1,000 episodes
    assert stat_digits([1.0, 0.0, 0.5]) == 3                      # an indicator's mean
    assert stat_digits([0.082, 0.109]) == 3                       # shares
    assert stat_digits([12.0, 8.0, math.nan]) == 0
