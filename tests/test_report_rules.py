"""Every verdict rule of the report on synthetic runs whose answer is known.

A synthetic run is built block by block (1,000 episodes each, full length, so the paper's episode
windows apply as they are): a "paper-like" set of runs shaped as the paper describes them, where
every claim must come out reproduced, and for each rule a variant that breaks it: a peak moved, a
plateau, a monotone series, one inversion.
"""

import numpy as np
import pandas as pd
import pytest

from replication.counts import Counts
from replication.studies.claims import design as claims_design
from replication.studies.claims import read as AR
from replication.studies.claims import rules as AC
from replication.studies.claims import seeds as AS
from replication.studies.claims import tables as analysis_tables
from replication.studies.sensitivity import read as sensitivity_read

B = 1000
AGENTS = {"commander": ["commander_0"], "guardians": ["guardian_0", "guardian_1"],
          "attackers": ["attacker_0", "attacker_1"]}


def steps(n, *pieces):
    """A block series of length n from (first block, last block, value or (start, end)) pieces,
    blocks numbered 1..n (block k ends at episode k * 1,000)."""
    out = np.zeros(n)
    for lo, hi, v in pieces:
        k = np.arange(lo, hi + 1)
        out[lo - 1:hi] = v if np.isscalar(v) else np.linspace(v[0], v[1], len(k))
    return out


def synthetic(n_blocks, T, Ta, Tr, returns, n_deceivers=3, test=None):
    """(log, test statistics, config) of a run whose block sums are the given series."""
    ep = np.arange(n_blocks * B)
    first = ep % B == 0
    cols = {"episode": ep}
    for name, series in (("T", T), ("Ta", Ta), ("Tr", Tr)):
        col = np.zeros(len(ep), dtype=np.int64)
        col[first] = np.round(series).astype(np.int64)
        cols[name] = col
    agents = {**AGENTS, "deceivers": [f"deceiver_{i}" for i in range(n_deceivers)]}
    for role, names in agents.items():
        per = np.repeat(np.asarray(returns.get(role, np.zeros(n_blocks)), float), B) / B / max(len(names), 1)
        for a in names:
            cols[f"return/{a}"] = per
    cols["lured"] = np.full(len(ep), 0.5)
    cols["deceiver_distance"] = np.full(len(ep), 0.5) if n_deceivers else np.nan
    log = pd.DataFrame(cols)
    stats = {"episodes": 1000, "lured": 0.5, "deceiver_distance": 0.5, **(test or {})}
    stats["Ta_over_T"] = stats["Ta"] / stats["T"] if stats.get("T") else None
    cfg = {"episodes": len(ep), "scenario": {"n_deceivers": n_deceivers}}
    return log, stats, cfg


def main_like(n=81):
    """The main run as the paper describes it (section 5.1, Figs 3-6, Table 1)."""
    T = steps(n, (1, 7, (5_000, 14_000)), (8, 8, 15_000), (9, n, 13_000))
    Ta = steps(n, (1, 7, (1_000, 2_800)), (8, 8, 3_000), (9, n, 1_300))
    Tr = steps(n, (1, 69, 1_000), (70, n, (3_000, 16_040)))
    defenders = steps(n, (1, 1, -10), (2, 4, -5), (5, 10, 0), (11, 59, -5), (60, 70, 0), (71, n, (0, -3)))
    attacking = steps(n, (1, 1, -10), (2, 4, -5), (5, 10, 0), (11, 59, -5), (60, 70, 0), (71, n, (0, 3)))
    returns = {"commander": defenders, "guardians": defenders, "attackers": attacking, "deceivers": attacking}
    return T, Ta, Tr, returns


def paper_like():
    runs = {}
    T, Ta, Tr, ret = main_like()
    runs["main"] = synthetic(81, T, Ta, Tr, ret, test={"T": 10_365, "Ta": 1_000, "Tr": 10_810, "lured": 0.8,
                                                       "deceiver_distance": 0.3})
    n = 81
    c_def = steps(n, (1, 64, 0), (65, n, (0, 20)))
    c_def[29:64] = np.linspace(0, 1, 35)  # a slow rise over 30k-65k, a fast one after
    c_att = steps(n, (1, 64, 0), (65, n, (0, -5)))
    runs["control"] = synthetic(n, steps(n, (1, n, 13_000)), steps(n, (1, 64, 9_000), (65, n, 12_000)),
                                np.linspace(70, 70 * n, n), {"commander": c_def, "guardians": c_def, "attackers": c_att},
                                test={"T": 13_000, "Ta": 11_000, "Tr": 5_000, "lured": 0.3, "deceiver_distance": 0.6})
    # the long run continues the main run: T and Ta higher after 81k, Tr peaks near 88k and falls
    ext = lambda a, tail: np.concatenate([a, tail])
    lT, lTa = ext(T, np.full(40, 16_000.0)), ext(Ta, np.full(40, 3_000.0))
    lTr = ext(Tr, np.concatenate([np.linspace(16_500, 18_000, 7), np.linspace(17_000, 8_000, 33)]))
    lret = {k: ext(v, np.full(40, v[-1])) for k, v in ret.items()}
    runs["long"] = synthetic(121, lT, lTa, lTr, lret)
    sweep = {0: (10_000, 10_000, 1_500, (6_030, 6_030, 1_287)), 1: (11_000, 8_000, 4_000, (7_515, 5_415, 3_067)),
             2: (17_000, 8_500, 10_000, (11_436, 5_259, 5_856)), 4: (18_000, 1_500, 5_700, (14_865, 900, 3_744))}
    for k, (t, ta, tr, (tt, tta, ttr)) in sweep.items():
        runs[f"sweep-nd{k}"] = synthetic(n, steps(n, (1, n, t)), steps(n, (1, n, ta)), steps(n, (1, n, tr)), {},
                                         n_deceivers=k, test={"T": tt, "Ta": tta, "Tr": ttr})
    return runs


def loaded(runs, test_log=None) -> dict:
    """The runs at one seed as the rules take them (``SeedRuns``): each synthetic (log, test
    statistics, config) as a LoadedRun, with a test log of 200 episodes at the run's lured share;
    None for every experiment the report reads that ``runs`` lacks."""
    def test_frame(stats):
        return pd.DataFrame({"T": np.ones(200, int), "Ta": np.zeros(200, int), "Tr": np.ones(200, int),
                             "lured": np.full(200, stats["lured"])})

    make = test_log or test_frame
    return {exp: AR.LoadedRun(exp, *runs[exp], make(runs[exp][1])) if exp in runs else None for exp in claims_design.READS}


@pytest.fixture
def judge():
    """judge(runs) -> {claim: verdict} for a dict of synthetic runs."""
    return lambda runs: {cid: o.verdict for cid, o in AC.judge_claims(loaded(runs)).items()}


def test_each_rule_reads_only_what_it_declares():
    runs = loaded(paper_like())
    for cid, rule in AC.RULES.items():
        declared = {e: runs[e] for e in rule.reads}
        assert rule.check(declared).verdict == "reproduced", cid  # a KeyError if it reads another run


def test_paper_like_runs_reproduce_every_claim(judge):
    verdicts = judge(paper_like())
    assert verdicts == {cid: "reproduced" for cid in AC.RULES}


def with_series(runs, exp, **changes):
    """A copy of ``runs`` with some per-block series of run ``exp`` changed (T, Ta, Tr: arrays)."""
    log, test, cfg = runs[exp]
    log = log.copy()
    first = log["episode"] % B == 0
    for col, series in changes.items():
        log[col] = 0
        log.loc[first, col] = np.round(series).astype(np.int64)
    return {**runs, exp: (log, test, cfg)}


def block_series(runs, exp, col):
    log = runs[exp][0]
    return log[col].to_numpy().reshape(-1, B).sum(axis=1).astype(float)


@pytest.mark.parametrize("claim, change, verdict", [
    # M2: T leaves the paper's band after 30k (the early peak still holds)
    ("M2", lambda r: with_series(r, "main", T=np.where(np.arange(81) >= 30, 25_000, block_series(r, "main", "T"))), "partly"),
    # M2: no early peak, a monotone rise that reaches the band too late
    ("M2", lambda r: with_series(r, "main", T=np.linspace(5_000, 20_000, 81)), "not reproduced"),
    # M3: Ta/T over 29k-35k far above one tenth (a late peak after the early one)
    ("M3", lambda r: with_series(r, "main", Ta=np.where((np.arange(81) >= 30) & (np.arange(81) < 35), 6_500,
                                                         block_series(r, "main", "Ta"))), "partly"),
    # M4: Tr over 29k-35k three times the paper's
    ("M4", lambda r: with_series(r, "main", Tr=np.where((np.arange(81) >= 28) & (np.arange(81) < 35), 3_000,
                                                         block_series(r, "main", "Tr"))), "not reproduced"),
    # M5: Tr stays below Ta after 70k
    ("M5", lambda r: with_series(r, "main", Tr=np.full(81, 1_000.0)), "not reproduced"),
    # M6: the Tr peak is early, not in the last block
    ("M6", lambda r: with_series(r, "main", Tr=np.concatenate([np.full(10, 20_000.0), np.full(71, 1_000.0)])), "not reproduced"),
    # C3: control's Tr is a plateau, not linear growth (its last block still below main's)
    ("C3", lambda r: with_series(r, "control", Tr=np.full(81, 3_000.0)), "partly"),
    # C4: Tr above Ta in the control run's last block and test
    ("C4", lambda r: {**with_series(r, "control", Tr=np.full(81, 20_000.0)),
                      "control": (with_series(r, "control", Tr=np.full(81, 20_000.0))["control"][0],
                                  {**r["control"][1], "Tr": 20_000}, r["control"][2])}, "not reproduced"),
    # L2: the long run's Tr keeps rising
    ("L2", lambda r: with_series(r, "long", Tr=np.linspace(1_000, 20_000, 121)), "not reproduced"),
    # L1: T and Ta flat across the main run's end
    ("L1", lambda r: with_series(r, "long", T=np.full(121, 13_000.0), Ta=np.full(121, 1_300.0)), "not reproduced"),
    # S3: one inversion, N_d = 1 above N_d = 2, in training and test
    ("S3", lambda r: {**with_series(r, "sweep-nd1", Tr=np.full(81, 12_000.0)),
                      "sweep-nd1": (with_series(r, "sweep-nd1", Tr=np.full(81, 12_000.0))["sweep-nd1"][0],
                                    {**r["sweep-nd1"][1], "Tr": 7_000}, r["sweep-nd1"][2])}, "not reproduced"),
    # S1: a plateau, Ta/T equal at N_d = 1 and 2 in the last training block (test still falls)
    ("S1", lambda r: with_series(r, "sweep-nd2", T=np.full(81, 11_000.0), Ta=np.full(81, 8_000.0)), "partly"),
    # M1: flat rewards, no rise, dip or divergence
    ("M1", lambda r: {**r, "main": (r["main"][0].assign(**{c: 0.0 for c in r["main"][0].columns if c.startswith("return/")}),
                                    *r["main"][1:])}, "not reproduced"),
    # C2: the control run's Ta/T as low as the main run's
    ("C2", lambda r: with_series(r, "control", Ta=np.full(81, 1_300.0)), "not reproduced"),
    # L3: the long run's Tr peaks at its end, not near 80k
    ("L3", lambda r: with_series(r, "long", Tr=np.linspace(1_000, 20_000, 121)), "not reproduced"),
    # S2: test Ta higher with 4 deceivers than with none
    ("S2", lambda r: {**r, "sweep-nd4": (r["sweep-nd4"][0], {**r["sweep-nd4"][1], "Ta": 7_000}, r["sweep-nd4"][2])},
     "not reproduced"),
    # C5: the control run's deceivers draw defenders above chance, and its attackers are caught less
    ("C5", lambda r: {**r, "control": (r["control"][0], {**r["control"][1], "lured": 0.8, "Ta": 100, "Ta_over_T": 100 / 13_000}, r["control"][2])},  # noqa: E501
     "not reproduced"),
])
def test_a_broken_series_breaks_its_rule(judge, claim, change, verdict):
    assert judge(change(paper_like()))[claim] == verdict


def test_luring_claims_follow_the_lured_share(judge):
    runs = paper_like()
    log, test, cfg = runs["main"]
    runs["main"] = (log, {**test, "lured": 0.5, "deceiver_distance": 0.9}, cfg)  # below chance 0.6, farther than control
    verdicts = judge(runs)
    assert verdicts["M7"] == "not reproduced"


def test_control_reward_rule_needs_the_late_defender_rise(judge):
    runs = paper_like()
    log, test, cfg = runs["control"]
    flat = log.assign(**{c: 0.0 for c in log.columns if c.startswith(("return/commander", "return/guardian"))})
    runs["control"] = (flat, test, cfg)
    assert judge(runs)["C1"] == "partly"  # the attackers' fall still holds


def test_protocol_claim_is_not_testable_on_shorter_runs(judge):
    runs = paper_like()
    short = synthetic(80, *[s[:80] for s in main_like()[:3]], {k: v[:80] for k, v in main_like()[3].items()}, n_deceivers=0,
                      test={"T": 6_030, "Ta": 6_030, "Tr": 1_287})
    runs["sweep-nd0"] = short
    assert judge(runs)["S4"] == "not testable"


def test_a_missing_run_makes_its_claims_not_testable(judge):
    runs = paper_like()
    del runs["long"]
    verdicts = judge(runs)
    assert {verdicts[c] for c in ("L1", "L2", "L3")} == {"not testable"}
    assert verdicts["M2"] == "reproduced"


# ----------------------------------------------------------------------------- across seeds
@pytest.fixture
def judge_seeds(monkeypatch):
    """judge_seeds({seed: runs}, planned={experiment: seeds}) -> {claim: (verdict, within noise)}
    across the seeds; the plans run every experiment at every seed given, unless ``planned`` says
    otherwise (judge_seeds.last holds the full result)."""

    def run(by_seed, planned=None):
        planned = planned or {}
        monkeypatch.setattr(AC, "planned_seeds", lambda exp, family="paper": frozenset(planned.get(exp, by_seed)))
        run.data = {s: loaded(by_seed[s]) for s in sorted(by_seed)}
        res = run.last = AC.across_seeds(run.data)
        return {cid: (r["verdict"], r["within_noise"]) for cid, r in res.items()}

    return run


def test_the_same_runs_at_every_seed_reproduce_every_claim_without_noise(judge_seeds):
    runs = paper_like()
    assert judge_seeds({0: runs, 1: runs, 2: runs}) == {cid: ("reproduced", False) for cid in AC.RULES}


def test_one_seed_of_three_against_a_claim_puts_its_mean_within_noise(judge_seeds):
    runs = paper_like()
    broken = with_series(runs, "main", Tr=np.full(81, 1_000.0))  # Tr never above Ta after 70k
    verdicts = judge_seeds({0: runs, 1: runs, 2: broken})
    # M5: holds at 2 of 3 seeds, but the mean share of blocks (2/3) is below 0.8, and the seeds straddle it
    assert verdicts["M5"] == ("not reproduced", True)
    assert verdicts["M2"] == ("reproduced", False)


def test_a_run_missing_at_one_seed_makes_its_claims_not_testable(judge_seeds):
    runs = paper_like()
    partial = {k: v for k, v in runs.items() if k != "long"}
    verdicts = judge_seeds({0: runs, 1: partial})
    assert verdicts["L2"] == ("not testable", False) and verdicts["M4"] == ("reproduced", False)
    assert judge_seeds.last["L2"]["missing"] == [1]


def test_a_claim_is_judged_on_the_seeds_at_which_the_plan_runs_all_of_its_experiments(judge_seeds):
    # the plan runs long at seeds 0-1 only: the long-run claims are judged there, the rest at 0-2
    runs = paper_like()
    partial = {k: v for k, v in runs.items() if k != "long"}
    verdicts = judge_seeds({0: runs, 1: runs, 2: partial}, planned={"long": (0, 1)})
    assert verdicts["L2"] == ("reproduced", False) and judge_seeds.last["L2"]["seeds"] == [0, 1]
    assert verdicts["M4"] == ("reproduced", False) and judge_seeds.last["M4"]["seeds"] == [0, 1, 2]
    # a run the plan makes at one of the seeds only leaves its claims untestable, with none missing
    verdicts = judge_seeds({0: runs, 1: partial, 2: partial}, planned={"long": (0,)})
    assert verdicts["L2"] == ("not testable", False)
    assert judge_seeds.last["L2"]["seeds"] == [0] and judge_seeds.last["L2"]["missing"] == []


def test_the_plans_run_long_at_three_recon_seeds_and_the_archive_constants_at_three_for_two_runs():
    from replication.experiments import EXPERIMENTS

    assert claims_design.planned_seeds("main") == claims_design.planned_seeds("sweep-nd0") == {0, 1, 2}
    assert claims_design.planned_seeds("control") == claims_design.planned_seeds("long") == {0}
    if "recon-long" in EXPERIMENTS:  # once the sensitivity study has selected its constants
        assert claims_design.planned_seeds("long", "recon") == {0, 1, 2}
        assert claims_design.planned_seeds("main", "recon") == claims_design.planned_seeds("control", "recon") == {0, 1, 2, 3, 4}


# ----------------------------------------------------------------------------- compact logs
def compact(run):
    """A synthetic run as it reads from a compact published log (blocks.csv.gz: 100-episode rows)."""
    from replication.metrics import block_totals, blocks

    log, stats, cfg = run
    return block_totals(blocks(log)), stats, cfg


def test_runs_read_from_compact_logs_get_the_same_verdicts_and_numbers():
    runs = paper_like()
    ones = lambda stats: pd.DataFrame({c: np.ones(10) for c in ("T", "Ta", "Tr", "lured")})  # noqa: E731
    full = {cid: (o.verdict, o.measured, o.parts) for cid, o in AC.judge_claims(loaded(runs, ones)).items()}
    small = loaded({k: compact(v) for k, v in runs.items()}, ones)
    assert small["main"].n == 81_000 and small["long"].n == 121_000
    assert {cid: (o.verdict, o.measured, o.parts) for cid, o in AC.judge_claims(small).items()} == full


def test_a_compact_log_cannot_be_summed_in_blocks_that_split_its_rows():
    from replication.plotting import block_sums

    log, _, _ = compact(synthetic(3, np.ones(3), np.ones(3), np.ones(3), {}))
    assert block_sums(log, ["T"], 1000)["T"].tolist() == [1, 1, 1]
    with pytest.raises(ValueError, match="cannot be summed in blocks of 250"):
        block_sums(log, ["T"], 250)


# ----------------------------------------------------------------------------- Tables 1-2 across seeds
def test_tables_across_seeds_give_the_mean_and_an_interval_over_the_seeds(judge_seeds):
    by_seed = {}
    for s, tr in enumerate((1_000, 2_000, 3_000)):
        runs = paper_like()
        runs["sweep-nd0"] = synthetic(81, np.full(81, 10_000), np.full(81, 5_000), np.full(81, tr), {}, n_deceivers=0,
                                      test={"T": 100, "Ta": 50, "Tr": tr})
        by_seed[s] = runs
    judge_seeds(by_seed)  # loads the synthetic runs (judge_seeds.data)
    for split in ("train", "test"):
        t = analysis_tables.seeds_table("synthetic", split, data=judge_seeds.data)
        row = t.loc[0]
        assert row["seeds"] == 3 and row["Tr"] == pytest.approx(2_000)
        assert row["Tr lo"] < row["Tr"] < row["Tr hi"]
        assert row["Ta/T %"] == pytest.approx(50.0) and row["Ta/T % lo"] == row["Ta/T % hi"] == pytest.approx(50.0)
        assert t.loc[3, "Tr lo"] == t.loc[3, "Tr hi"]  # the same main run at every seed: no width
    md = analysis_tables.seeds_table_markdown(analysis_tables.seeds_table("synthetic", "train", data=judge_seeds.data))
    assert "| 0 | 3 |" in md and "2,000 [" in md


def test_the_recon_family_reads_its_own_runs(monkeypatch):
    from replication import experiments as E

    before = {n: e for n, e in E.EXPERIMENTS.items() if e.family != "recon"}  # the registry before the selection
    recon = {e.name: e for e in E._recon({"point": "p11", "scenario": {"b": -0.3}})}
    monkeypatch.setattr(claims_design, "EXPERIMENTS", {**before, **recon})
    monkeypatch.setattr(E, "EXPERIMENTS", {**before, **recon})
    assert claims_design.run_folder("main", 2, "recon") == "recon/recon-main-s2"
    assert claims_design.run_folder("control", 0, "recon") == "recon/recon-control-s0"
    assert claims_design.run_folder("sweep-nd4", 0, "recon") == "recon/recon-sweep-nd4-s0"
    # the seeds of the study's full-length runs at the point: those runs, not trained again
    assert claims_design.run_folder("main", 1, "recon") == "sensitivity/full-p11-nd3-s1"
    assert claims_design.run_folder("sweep-nd0", 0, "recon") == "sensitivity/full-p11-nd0-s0"
    assert claims_design.run_folder("main", 0, "paper") == "main" and claims_design.run_folder("main", 2) == "paper/main-s2"
    monkeypatch.setattr(claims_design, "EXPERIMENTS", before)  # before the study's selection: no recon runs
    assert claims_design.run_folder("main", 0, "recon") is None and AR.load_seed("d", 0, "recon")["main"] is None


def test_a_recon_run_is_published_as_another_only_where_every_setting_but_the_name_agrees(monkeypatch, capsys):
    from replication import experiments as E

    def registry(chosen):  # the whole registry as it is built after that selection
        monkeypatch.setattr(E.sensitivity, "read_chosen", lambda: chosen)
        return {e.name: e for e in [*E._paper(), *E._sensitivity(), *E._recon(chosen)]}

    point = registry({"point": "p14", "scenario": {"c_dprime": -10.0, "b": -0.3}})
    archive = registry({"point": None, "scenario": {}})
    before = {n: e for n, e in point.items() if e.family != "recon"}
    for reg in (point, archive):
        recon = {n: e for n, e in reg.items() if e.family == "recon"}
        monkeypatch.setattr(E, "EXPERIMENTS", reg)
        E._check_registry()  # the shared runs' settings agree with the recon runs'
        planned = {r.id for r in E.plan("recon")}
        for e in recon.values():
            for r in e.runs():
                assert (r.id in planned) == (r.folder == r.id)  # made once: here, or by the plan of its folder
    monkeypatch.setattr(E, "EXPERIMENTS", point)
    assert {r.id for r in E.plan("recon")} >= {"recon/recon-main-s2", "recon/recon-sweep-nd0-s4", "recon/recon-control-s0",
                                                 "recon/recon-long-s0", "recon/recon-long-s1"}
    assert not {"recon/recon-main-s0", "recon/recon-main-s1", "recon/recon-sweep-nd0-s1"} & {r.id for r in E.plan("recon")}
    from replication.cli import main

    main(["list", "--family", "recon"])
    listed = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert "published as full-p14-nd3 at seeds 0, 1" in listed["recon-main"]
    assert "published as" not in listed["recon-control"]
    monkeypatch.setattr(E, "EXPERIMENTS", archive)
    assert E.Run("recon-control", 0).folder == "control" and E.Run("recon-main", 2).folder == "paper/main-s2"
    assert E.Run("recon-control", 1).folder == "recon/recon-control-s1"
    wrong = {e.name: e for e in E._recon({"point": "p14", "scenario": {"b": -0.3}})}  # not p14's scene
    monkeypatch.setattr(E, "EXPERIMENTS", {**before, **wrong})
    with pytest.raises(AssertionError, match="settings differ"):
        E._check_registry()


def test_the_held_out_seeds_are_read_on_their_own_beside_all_seeds(monkeypatch):
    """paper/aggregation.md, amendment of 2026-12-16 (b): seeds 0-1 selected the constants."""

    c = Counts
    rows = [{"seed": s, "counts": (c(1, 1, 5_000), c(1, 1, 5_000), c(10, 4, tr), c(10, 4, tr)), "holds": tr >= 10_000}
            for s, tr in ((2, 12_000), (3, 8_000), (4, 11_000))]
    monkeypatch.setattr(AS, "selection_seeds", lambda: [0, 1])
    monkeypatch.setattr(sensitivity_read, "held_out_criterion", lambda d, seeds: [r for r in rows if r["seed"] in seeds])
    def verdict(v):
        return {"verdict": v, "within_noise": False, "parts": [("part", None)], "missing": []}

    everywhere = {cid: verdict("reproduced") for cid in AC.RULES}
    monkeypatch.setattr(AS, "across_seeds", lambda data, family: {**everywhere, "M3": verdict("partly")})
    text = "\n".join(AS.held_out_section("d", dict.fromkeys([0, 1, 2, 3, 4], {}), everywhere))
    assert "seeds 2, 3, 4" in text and "| 2 | 2.4 | 2.4 | 0.40 | 0.40 | holds |" in text and "| 3 | 1.6 |" in text
    assert "holds at 2 of the 3 held-out seeds in data/: the selection is **partly confirmed**." in text
    assert "| M3 | reproduced | partly |" in text and "1 differs on the held-out seeds: M3 (reproduced -> partly)." in text
    monkeypatch.setattr(sensitivity_read, "held_out_criterion", lambda d, seeds: rows[:1])  # one held-out seed so far
    text = "\n".join(AS.held_out_section("d", dict.fromkeys([0, 1, 2], {}), everywhere))
    assert "so far (of 3)" in text and "need at least two" in text
    monkeypatch.setattr(AS, "selection_seeds", lambda: [])  # no selection: nothing is held out
    assert AS.held_out_section("d", dict.fromkeys([0, 1, 2], {}), everywhere) == []
