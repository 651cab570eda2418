"""The mechanism and ablation study (paper/mechanism.md): its design, its rules on known numbers,
and the decomposition of Tr on the published runs."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replication import runfiles
from replication.aggregate import PartValue, part_across_seeds
from replication.counts import Counts
from replication.decision import EXIT_REFUSED
from replication.experiments import Run, plan, resolve
from replication.metrics import decompose_tr
from replication.paper import table_tr as paper_sweep_tr
from replication.studies.mechanism import cli as mechanism_cli
from replication.studies.mechanism import design as mechanism_design
from replication.studies.mechanism import read as mechanism_read
from replication.studies.mechanism import rules as mechanism_rules

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"


def test_the_prediction_follows_c_prime_plus_c_dprime_and_b():
    assert mechanism_design.predicted("p14") is True and mechanism_design.predicted("p18") is True   # c' + c'' = 0 and -10
    assert mechanism_design.predicted("p12") is False and mechanism_design.predicted("p10") is False  # c' + c'' = 5 > 0
    assert mechanism_design.predicted("p13") is None                                 # b = -0.05: no prediction


def test_step_one_runs_the_points_the_pre_registration_lists():
    text = (REPO / "paper" / "mechanism.md").read_text()
    assert mechanism_design.step1_points() == ("p02", "p03", "p05", "p06", "p08", "p09", "p15", "p17", "p19", "p20", "p21")
    for pid in mechanism_design.step1_points():
        assert pid in text
    runs = plan("mechanism")
    assert [r.id for r in runs[:4]] == [f"sensitivity/ablate-p14-none-s{s}" for s in (1, 2, 3, 4)]
    assert runs[4].id == "sensitivity/full-p02-nd3-s0"
    sweeps = mechanism_design.read_step1().get("sweep_points", [])  # step 3's runs join the plan once step 1 is recorded
    assert len(runs) == 4 + 4 * len(mechanism_design.step1_points()) + 3 * len(mechanism_design.SEEDS) * len(sweeps)
    assert [r.id for r in runs[4 + 4 * len(mechanism_design.step1_points()):]] == [
        f"mechanism/{mechanism_design.sweep_name(p, nd)}-s{s}" for p in sweeps for nd in (1, 2, 4) for s in mechanism_design.SEEDS]


def test_step_three_can_sweep_every_point_predicted_to_hold(monkeypatch):
    """A stage-2 point where the criterion holds (p18) can be swept as well as a step-1 point (p03);
    the selected point cannot (the recon family holds its sweep)."""
    candidates = mechanism_design.sweep_candidates()
    assert "p18" in candidates and "p03" in candidates and "p14" not in candidates
    monkeypatch.setattr(mechanism_design, "read_step1", lambda repo_dir=None: {"sweep_points": ["p03", "p18"]})
    added = [r.id for r in plan("mechanism")[4 + 4 * len(mechanism_design.step1_points()):]]
    assert added == [f"mechanism/sweep-{p}-nd{nd}-s{s}" for p in ("p03", "p18") for nd in (1, 2, 4) for s in (0, 1)]
    for pid in ("p03", "p18"):
        for nd, exp in mechanism_read.sweep_experiments(pid).items():
            assert resolve(exp, 1).scenario.n_deceivers == nd  # the registry defines every run of the sweep


def test_tr_is_reach_share_times_dwell():
    reach = pd.DataFrame({"Tr": [0, 10, 30, 0, 20], "first_reach": [None, 4, 2, None, 10]})
    d = decompose_tr(reach)
    assert d["reach_share"] == 0.6 and d["dwell"] == 20.0 and d["first_step"] == pytest.approx(16 / 3)
    assert d["Tr_per_1000"] == pytest.approx(1000 * reach["Tr"].mean())


def test_the_published_decomposition_multiplies_back_to_the_test_statistics():
    for run in ("main", "sweep-nd0", "recon/recon-sweep-nd0-s3"):
        stats = json.loads((DATA / run / runfiles.TEST_STATS).read_text())
        d = mechanism_read.decomposition(DATA, run)["test"]
        assert d["episodes"] == stats["episodes"]
        assert d["Tr_per_1000"] == pytest.approx(1000 * stats["Tr"] / stats["episodes"], rel=1e-12)
        reach = pd.read_csv(DATA / run / runfiles.TEST_REACH)
        assert ((reach["Tr"] > 0) == reach["first_reach"].notna()).all()  # reached iff any contact
        assert reach["first_reach"].dropna().between(1, 25).all()


def test_the_shape_criterion_on_the_papers_tables_and_on_a_step():
    paper = paper_sweep_tr()
    assert mechanism_rules.shape(paper["train"])["holds"] and mechanism_rules.shape(paper["test"])["holds"]
    step = {0: 9000.0, 1: 22000.0, 2: 22500.0, 3: 24000.0, 4: 23000.0}  # rises, but the first deceiver gives 87%
    s = mechanism_rules.shape(step)
    assert s["rises"] and not s["graded"] and s["falls_at_4"] and not s["holds"]
    assert s["first_share"] == pytest.approx(13000 / 15000)
    flat = {0: 20000.0, 1: 19000.0, 2: 21000.0, 3: 20500.0, 4: 20000.0}
    assert not mechanism_rules.shape(flat)["rises"]


def test_rise_shares_run_from_zero_at_no_deceivers_to_one_at_three():
    assert mechanism_rules.rise_shares([9000.0, 22000.0, 22500.0, 24000.0, 23000.0]) == pytest.approx(
        [0.0, 13 / 15, 13.5 / 15, 1.0, 14 / 15])
    assert all(math.isnan(v) for v in mechanism_rules.rise_shares([20500.0, 1.0, 2.0, 20000.0, 3.0]))  # no rise, no share


def test_the_mechanism_verdict_counts_the_reward_only_points():
    def rows(agree, n=13, secondary_disagree=0):
        out = [{"agrees": i < agree, "criterion": True, "secondary": False} for i in range(n)]
        return out + [{"agrees": False, "criterion": True, "secondary": True}] * secondary_disagree

    assert mechanism_rules.mechanism_verdict(rows(13, secondary_disagree=3))[0] == "supported"
    assert mechanism_rules.mechanism_verdict(rows(9))[0] == "partly supported"  # 9 of 13 >= two thirds
    assert mechanism_rules.mechanism_verdict(rows(8))[0] == "not supported"
    assert mechanism_rules.mechanism_verdict([{"agrees": None, "criterion": None, "secondary": False}])[0] == "not yet testable"


def test_the_ablation_reading_across_seeds():
    def counts(tr_dec, tr_none, tat_dec, tat_none):
        return {"deception": {s: Counts(1000.0, 1000.0 * tat_dec[s], tr_dec[s]) for s in range(5)},
                "none": {s: Counts(1000.0, 1000.0 * tat_none[s], tr_none[s]) for s in range(5)}}

    five = lambda v: [v] * 5  # noqa: E731
    beyond = counts(five(30000.0), [10000.0, 12000.0, 9000.0, 11000.0, 10000.0], five(0.2), [0.5, 0.45, 0.55, 0.5, 0.6])
    assert mechanism_rules.ablation_verdict(beyond)[0] == "deception beyond bodies"
    bodies = counts(five(24000.0), [26900.0, 25000.0, 23000.0, 24000.0, 22000.0], [0.3, 0.32, 0.25, 0.28, 0.4], five(0.17))
    assert mechanism_rules.ablation_verdict(bodies)[0] == "bodies, not deception"
    mixed = counts(five(30000.0), five(10000.0), five(0.3), five(0.3))
    assert mechanism_rules.ablation_verdict(mixed)[0] == "mixed"
    one_seed = {"deception": {0: Counts(1.0, 1.0, 1.0)}, "none": {0: Counts(1.0, 1.0, 1.0)}}
    assert mechanism_rules.ablation_verdict(one_seed)[0] is None


def test_margins_and_seeds_to_flip():
    holds = part_across_seeds([PartValue(True, v, low=0.1) for v in (0.30, 0.32, 0.28, 0.31, 0.29)])
    assert holds.holds and holds.margin > 1 and holds.seeds_to_flip == 3 and not holds.fragile  # 5 hold, 3 needed
    close = part_across_seeds([PartValue(v >= 0.1, v, low=0.1) for v in (0.09, 0.13, 0.11, 0.12, 0.07)])
    assert close.holds and abs(close.margin) < 1 and close.seeds_to_flip == 1 and close.fragile
    fails = part_across_seeds([PartValue(False, v, high=0.6) for v in (0.8, 0.9, 0.85)])
    assert not fails.holds and fails.margin < -1 and fails.seeds_to_flip == 2
    flag = part_across_seeds([PartValue(h) for h in (True, True, False, True, True)])
    assert flag.margin is None and flag.seeds_to_flip == 2
    point = part_across_seeds([PartValue(True, 0.3, high=0.6)] * 3)
    assert point.margin == math.inf


def test_step_one_record_waits_for_every_run_and_then_is_what_data_gives(tmp_path):
    (tmp_path / mechanism_design.STEP1_FILE).parent.mkdir(parents=True)
    complete = all(r["criterion"] is not None for r in mechanism_read.step1_rows(DATA))
    assert mechanism_cli.record_step1(DATA, repo_dir=tmp_path) == (0 if complete else 1)
    if not complete:
        assert not (tmp_path / mechanism_design.STEP1_FILE).exists()
    else:  # the committed record is the one data/ gives, and a second call finds it unchanged
        new = mechanism_design.read_step1(tmp_path)
        assert {k: v for k, v in new.items() if k != "date"} == {k: v for k, v in mechanism_design.read_step1().items() if k != "date"}
        assert mechanism_cli.record_step1(DATA, repo_dir=tmp_path) == 0
        other = {**new, "sweep_points": list(reversed(new["sweep_points"]))}  # a record the runs do not give
        (tmp_path / mechanism_design.STEP1_FILE).write_text(json.dumps(other))
        assert mechanism_cli.record_step1(DATA, repo_dir=tmp_path) == EXIT_REFUSED  # refused, file unchanged
        assert json.loads((tmp_path / mechanism_design.STEP1_FILE).read_text()) == other


def test_the_answer_states_the_mechanism_verdict_and_where_the_prediction_failed():
    from replication.report import summary as SU

    def row(pid, predicted, criterion, secondary=False):
        agrees = None if criterion is None else criterion == predicted
        return {"point": pid, "predicted": predicted, "criterion": criterion, "agrees": agrees, "secondary": secondary}

    judged = [row(f"q{i:02d}", True, True) for i in range(9)] + [row("q09", True, False), row("q10", False, True),
                                                                   row("q11", False, False), row("q12", False, False)]
    (line,) = SU.mechanism_sentence(judged + [row("q19", True, None, secondary=True)])
    assert "**partly supported**" in line and "11 of 13 points" in line
    assert "fails at q09, where it was predicted to hold" in line and "holds at q10, where it was predicted to fail" in line
    assert "secondary" not in line  # q19 is not judged yet

    assert SU.mechanism_sentence(judged[:-1] + [row("q12", False, None)]) == []  # one reward-only point missing: no verdict yet


def test_the_in_progress_line_names_the_secondary_points_left_and_what_follows_them(monkeypatch):
    from replication.report import summary as SU

    def rows(left):
        return ([{"point": f"q{i:02d}", "predicted": True, "criterion": i < 8, "agrees": i < 8, "secondary": False}
                 for i in range(13)]
                + [{"point": p, "predicted": True, "criterion": None if p in left else True,
                    "agrees": None if p in left else True, "secondary": True} for p in ("q19", "q20", "q21")])

    monkeypatch.setattr(SU, "read_step1", lambda: {})  # step 1's outcome not yet recorded
    line = " ".join(SU.in_progress(DATA, rows(["q20", "q21"])))
    assert "secondary points q20, q21 are still to run" in line and "mechanism has" not in line  # the verdict is final
    assert f"step 3's sweeps follow, at up to {mechanism_design.MAX_SWEEPS} points" in line
    assert "secondary point q21 is still to run" in " ".join(SU.in_progress(DATA, rows(["q21"])))
    line = " ".join(SU.in_progress(DATA, rows([])))  # step 1 complete, its outcome not recorded
    assert "secondary point" not in line and f"step 3's sweeps are still to run, at up to {mechanism_design.MAX_SWEEPS}" in line
    monkeypatch.setattr(SU, "read_step1", lambda: {"sweep_points": ["p03", "p18"]})
    monkeypatch.setattr(SU.mechanism_read, "sweep_tr", lambda data_dir, pid, seeds=None: None)  # neither sweep whole yet
    assert "step 3's sweeps (N_d = 0-4) at p03, p18 are still to run" in " ".join(SU.in_progress(DATA, rows([])))
    monkeypatch.setattr(SU.mechanism_read, "sweep_tr", lambda data_dir, pid, seeds=None: None if pid == "p18" else {})  # p03 swept
    assert "step 3's sweep (N_d = 0-4) at p18 is still to run" in " ".join(SU.in_progress(DATA, rows([])))


def test_the_answer_names_the_parts_of_the_shape_criterion_each_sweep_misses(monkeypatch):
    from replication.report import summary as SU

    monkeypatch.setattr(SU.sensitivity_design, "read_chosen", lambda: {"point": "q14"})
    paper = paper_sweep_tr()  # graded as the criterion asks
    step = {0: 9000.0, 1: 22000.0, 2: 21500.0, 3: 24000.0, 4: 23000.0}  # a step, then flat
    late = {0: 1000.0, 1: 2000.0, 2: 3000.0, 3: 4000.0, 4: 5000.0}  # graded, but no fall at N_d = 4
    assert SU.graded_sentence({"q14": {"train": step, "test": step}}) == []  # no step-3 sweep yet
    (line,) = SU.graded_sentence({"q14": {"train": step, "test": step}, "q03": paper,
                                  "q19": {"train": paper["train"], "test": late}})
    assert "appears at 1 of the 3 points swept" in line
    assert "q14 misses (a) and (b) (the first deceiver's share of the rise: 87% in training, 87% in test)" in line
    assert "q03 holds" in line and "q19 misses (c) in test." in line


def test_the_verdicts_still_open_are_those_the_missing_points_can_reach():
    def rows(agree, disagree, missing):
        return ([{"agrees": True, "secondary": False}] * agree + [{"agrees": False, "secondary": False}] * disagree
                + [{"agrees": None, "secondary": False}] * missing + [{"agrees": None, "secondary": True}])

    assert mechanism_rules.verdicts_still_open(rows(7, 4, 2)) == ["partly supported", "not supported"]  # 9 of 13 if both agree
    assert mechanism_rules.verdicts_still_open(rows(7, 5, 1)) == ["not supported"]  # at most 8 of 13
    assert "will be *not supported*" in mechanism_rules.still_open_phrase(rows(7, 5, 1))
    assert mechanism_rules.verdicts_still_open(rows(12, 0, 1)) == ["supported", "partly supported"]
    assert mechanism_rules.still_open_phrase(rows(9, 4, 0)) == ""  # every point judged: the verdict itself is reported


def test_step_one_points_split_test_tr_into_reach_share_and_dwell():
    """At every judged step-1 point, the decomposition's Tr per 1,000 test episodes (the seed mean of
    1000 x reach share x dwell) is the seed mean of the test Tr the criterion reads."""
    rows = mechanism_read.step1_rows(DATA)
    table = mechanism_read.step1_decomposition(DATA, rows)
    judged = [r for r in rows if r["criterion"] is not None]
    assert judged and len(table) >= 2 * len(judged)
    for r in judged:
        for nd, test in ((0, 1), (3, 3)):
            got = table[(table["point"] == r["point"]) & (table["N_d"] == nd)]
            mean_tr = sum(p[test].Tr for p in r["pairs"].values()) / len(r["pairs"])
            assert got["Tr_per_1000"].item() == pytest.approx(mean_tr, rel=1e-9), (r["point"], nd)
    assert (table["reach_share"].between(0, 1) & table["first_step"].between(1, 25)).all()


def test_a_sweep_names_every_platform_its_runs_were_made_on(tmp_path):
    """The step-3 table's "made on" column: the platforms of the runs found, each once; a run
    missing from data/ or without a platform in its manifest adds none."""
    def manifest(exp, seed, platform):
        folder = tmp_path / Run(exp, seed).folder
        folder.mkdir(parents=True)
        (folder / runfiles.MANIFEST).write_text(json.dumps({"numeric_platform": platform} if platform else {}))

    manifest("full-p18-nd0", 0, {"cpu_vendor": "GenuineIntel", "torch_cpu_capability": "AVX512"})
    manifest("full-p18-nd0", 1, {"cpu_vendor": "GenuineIntel", "torch_cpu_capability": "AVX512"})
    manifest("sweep-p18-nd1", 0, {"cpu_vendor": "AuthenticAMD", "torch_cpu_capability": "AVX2"})
    manifest("sweep-p18-nd1", 1, None)
    runs = [("full-p18-nd0", 0), ("full-p18-nd0", 1), ("sweep-p18-nd1", 0), ("sweep-p18-nd1", 1), ("sweep-p18-nd2", 0)]
    assert mechanism_read.platforms_of(tmp_path, runs) == ["AMD AVX2", "Intel AVX512"]
    assert mechanism_read.platforms_of(tmp_path, []) == []


# ----------------------------------------------------------------- step 5 for steps 1 and 3
def _units(tr, ta=None, t=None):
    """Per-episode units of a run: Tr per episode, and T, Ta (default: no interceptions)."""
    n = len(tr)
    return {"episodes": np.ones(n), "T": np.asarray(t if t is not None else [0] * n, float),
            "Ta": np.asarray(ta if ta is not None else [0] * n, float), "Tr": np.asarray(tr, float)}


def test_a_criterion_part_margin_is_signed_by_the_side_on_which_it_holds():
    rng = np.random.default_rng(1)
    zero = _units(rng.poisson(5, 1000))
    three = _units(rng.poisson(15, 1000), ta=rng.poisson(1, 1000), t=rng.poisson(5, 1000) + 1)
    ratio, ta_t = mechanism_rules.criterion_parts(zero, three, 0, "test")
    assert ratio.holds and ratio.value == pytest.approx(3, rel=0.05) and ratio.lo < ratio.value < ratio.hi
    assert ratio.margin > 1                      # three times Tr0 with a tight interval: far above 2
    assert ta_t.holds and ta_t.margin > 1        # Ta/T about 1/6, far below 0.6
    near = mechanism_rules.criterion_parts(zero, _units(rng.poisson(9.8, 1000)), 0, "test")[0]
    assert not near.holds and -1 < near.margin < 0   # just under 2: fails within one half-width


def test_a_holding_point_flips_with_one_seed_and_a_failing_one_needs_each_failing_seed():
    hold = mechanism_rules.Part("Tr3/Tr0", 3.0, 2.0, True, 2.5, 3.5, 0, "test")
    fail0 = mechanism_rules.Part("Tr3/Tr0", 1.5, 2.0, True, 1.0, 2.0, 0, "train")
    fail1 = mechanism_rules.Part("Tr3/Tr0", 1.0, 2.0, True, 0.9, 1.1, 1, "test")
    assert hold.margin == pytest.approx(2.0) and fail0.margin == pytest.approx(-1.0)
    assert mechanism_rules.point_seeds_to_flip([hold, hold]) == 1
    assert mechanism_rules.point_seeds_to_flip([hold, fail0]) == 1
    assert mechanism_rules.point_seeds_to_flip([fail0, fail1]) == 2
    assert mechanism_rules.point_margin([hold, fail0, fail1]) is fail1   # the failing part farthest from holding


def test_the_step_one_verdict_is_fragile_where_one_seed_moves_the_count_across_a_boundary():
    def points(agree, flips, margins):
        return [{"agrees": a, "flip": f, "margin": m} for a, f, m in zip(agree, flips, margins)]
    # 8 of 13 agree: one disagreeing point that one seed would flip makes it "partly supported"
    eight = points([True] * 8 + [False] * 5, [1] * 8 + [1, 2, 2, 2, 2], [5] * 8 + [-0.6, -30, -30, -30, -30])
    f = mechanism_rules.verdict_fragility(eight)
    assert (f["seeds_to_flip"], f["direction"], f["toward"], f["fragile"]) == (1, "up", "partly supported", True)
    # the same count where every disagreeing point needs both seeds and lies far away: not fragile
    firm = points([True] * 8 + [False] * 5, [1] * 8 + [2] * 5, [5] * 8 + [-30] * 5)
    assert mechanism_rules.verdict_fragility(firm) == {"seeds_to_flip": 2, "direction": "up", "near": 0, "needed": 1,
                                                       "toward": "partly supported", "fragile": False}
    # 6 of 13: three points must change; two seeds each
    six = points([True] * 6 + [False] * 7, [1] * 6 + [2] * 7, [5] * 6 + [-30] * 7)
    assert mechanism_rules.verdict_fragility(six)["seeds_to_flip"] == 6
    # supported: any one agreeing point's seed breaks it
    assert mechanism_rules.verdict_fragility(points([True] * 13, [1] * 13, [5] * 13))["toward"] == "partly supported"


def test_the_shape_parts_on_seed_means_with_their_seeds_holding():
    graded = {0: [1000, 1100], 1: [3000, 3100], 2: [6000, 6100], 3: [9000, 9100], 4: [5000, 5100]}
    a, b, c = mechanism_rules.shape_parts(graded)
    assert a.holds and b.holds and c.holds
    assert b.value == pytest.approx(2000 / 8000) and b.margin > 0
    assert mechanism_rules.shape_seeds_holding(graded) == [2, 2, 2]
    step = {0: [1000, 1000], 1: [8000, 9000], 2: [8500, 9500], 3: [9000, 9800], 4: [9500, 9900]}
    a, b, c = mechanism_rules.shape_parts(step)
    assert a.holds and not b.holds and not c.holds and b.margin < 0
    assert mechanism_rules.shape_seeds_holding(step) == [2, 0, 0]


def test_step_one_margins_agree_with_the_criterion_on_the_published_runs():
    rows = mechanism_read.step1_rows(DATA)
    margins = mechanism_read.step1_margins(DATA, rows)
    parts = mechanism_read.step1_parts(DATA, rows)
    for r in rows:
        assert all(p.holds for p in parts[r["point"]]) == r["criterion"], r["point"]
    assert margins["split"] == {"shaped": (5, 5), "tests": (3, 8)}
    assert margins["verdict"]["fragile"] and margins["verdict"]["seeds_to_flip"] == 1
