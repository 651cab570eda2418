"""The mechanism and ablation study (paper/mechanism.md): its design, its rules on known numbers,
and the decomposition of Tr on the published runs."""

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from replication import rundir as R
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
        stats = json.loads((DATA / run / R.TEST_STATS).read_text())
        d = mechanism_read.decomposition(DATA, run)["test"]
        assert d["episodes"] == stats["episodes"]
        assert d["Tr_per_1000"] == pytest.approx(1000 * stats["Tr"] / stats["episodes"], rel=1e-12)
        reach = pd.read_csv(DATA / run / R.TEST_REACH)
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
    from replication import summary as SU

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
    from replication import summary as SU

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
    from replication import summary as SU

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
        (folder / R.MANIFEST).write_text(json.dumps({"numeric_platform": platform} if platform else {}))

    manifest("full-p18-nd0", 0, {"cpu_vendor": "GenuineIntel", "torch_cpu_capability": "AVX512"})
    manifest("full-p18-nd0", 1, {"cpu_vendor": "GenuineIntel", "torch_cpu_capability": "AVX512"})
    manifest("sweep-p18-nd1", 0, {"cpu_vendor": "AuthenticAMD", "torch_cpu_capability": "AVX2"})
    manifest("sweep-p18-nd1", 1, None)
    runs = [("full-p18-nd0", 0), ("full-p18-nd0", 1), ("sweep-p18-nd1", 0), ("sweep-p18-nd1", 1), ("sweep-p18-nd2", 0)]
    assert mechanism_read.platforms_of(tmp_path, runs) == ["AMD AVX2", "Intel AVX512"]
    assert mechanism_read.platforms_of(tmp_path, []) == []
