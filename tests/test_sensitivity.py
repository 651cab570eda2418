"""The sensitivity study: its pre-registered design as code, and its rules on series with known answers."""

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from replication.counts import Counts, window_counts
from replication.experiments import EXPERIMENTS, plan, resolve
from replication.paper import reference_counts as paper_reference
from replication.studies.sensitivity import cli as sensitivity_cli
from replication.studies.sensitivity import design as sensitivity_design
from replication.studies.sensitivity import read as sensitivity_read
from replication.studies.sensitivity import report as sensitivity_report
from replication.studies.sensitivity import rules as sensitivity_rules

REPO = Path(__file__).resolve().parents[1]


def test_preregistered_design_table_is_the_code():
    text = (REPO / "paper" / "sensitivity.md").read_text()
    rows = re.findall(r"^\| (p\d\d) \| ([-\d.]+) \| ([-\d.]+) \| ([-\d.]+) \|", text, flags=re.M)
    assert [r[0] for r in rows] == [p.id for p in sensitivity_design.POINTS]
    for pid, cp, cdp, b in rows:
        cfg = resolve(sensitivity_design.screen_name(pid, 3)).scenario
        assert (cfg.c_prime, cfg.c_dprime, cfg.b) == (float(cp), float(cdp), float(b)), pid


def test_design_varies_the_named_factors_and_p12_is_the_archive():
    assert resolve(sensitivity_design.full_name("p12", 3)).scenario == resolve("main").scenario
    assert resolve(sensitivity_design.full_name("p12", 0)).scenario == resolve("sweep-nd0").scenario
    assert resolve(sensitivity_design.screen_name("p19", 0)).scenario.target_contact == "defender"
    assert resolve(sensitivity_design.screen_name("p20", 3)).scenario.defender_spawn == "near_targets"
    fast = resolve(sensitivity_design.screen_name("p21", 3)).scenario
    assert (fast.defender_accel, fast.defender_max_speed) == (fast.attacker_accel, fast.attacker_max_speed)
    assert resolve(sensitivity_design.ablation_name("p05", "none")).scenario.deceiver_reward == "none"


def test_p12s_full_runs_and_evade_ablation_are_the_archives_own_runs():
    """paper/sensitivity.md, amendment of 2026-12-15: p12 is not trained twice."""
    from replication.experiments import Run

    assert [Run(sensitivity_design.full_name("p12", 3), s).folder for s in sensitivity_design.FULL_SEEDS] == ["main", "paper/main-s1"]
    folders = [Run(sensitivity_design.full_name("p12", 0), s).folder for s in sensitivity_design.FULL_SEEDS]
    assert folders == ["sweep-nd0", "paper/sweep-nd0-s1"]
    assert Run(sensitivity_design.ablation_name("p12", "evade"), 0).folder == "control"
    assert Run(sensitivity_design.full_name("p11", 3), 1).folder == "sensitivity/full-p11-nd3-s1"
    assert sensitivity_read._run_folder(Path("d"), sensitivity_design.full_name("p12", 3), 1) == Path("d") / "paper" / "main-s1"


def test_screen_plan_runs_every_point_at_both_deceiver_counts_and_seeds():
    runs = plan("sensitivity")
    screen = [r for r in runs if r.experiment.startswith("screen-")]
    assert len(screen) == len(sensitivity_design.POINTS) * 2 * len(sensitivity_design.SCREEN_SEEDS)
    assert all(EXPERIMENTS[r.experiment].episodes == 25_000 for r in screen)
    assert screen[0].seed == 0 and screen[-1].seed == 1  # seed 0 of every point first
    # all in data/sensitivity/ but p12's stage-2 runs at seed 1: the paper family's (amendment of 2026-12-15)
    assert {r.id for r in runs if not r.id.startswith("sensitivity/")} <= {"paper/main-s1", "paper/sweep-nd0-s1"}


def counts(T, Ta, Tr):
    return Counts(T, Ta, Tr)


def test_window_counts_scale_to_1000_episodes():
    blocks = pd.DataFrame({"first_episode": [0, 100, 200, 300], "episodes": [100] * 4, "T": [1, 2, 3, 4],
                           "Ta": [0, 1, 1, 2], "Tr": [5, 5, 5, 5], "lured": [0.1, 0.2, 0.3, 0.5]})
    c = window_counts(blocks, 200, 400)
    assert (c.T, c.Ta, c.Tr) == (35.0, 15.0, 50.0) and c.lured == pytest.approx(0.4)
    with pytest.raises(ValueError):
        window_counts(blocks, 500, 400)


def result(pid, tr0, tr3, ta_t3, score=None):
    return sensitivity_rules.ScreenResult(pid, tr0, tr3, ta_t3, 0.5, sensitivity_rules.screen_score(tr3, tr0) if score is None else score)


def test_selection_ranks_both_filters_then_filter_i_then_the_rest():
    results = [
        result("p01", 1000, 1000, 0.3),    # both filters, score 0
        result("p02", 1000, 5000, 0.5),    # both, high score
        result("p03", 1000, 9000, 0.9),    # (i) only
        result("p04", 9000, 20000, 0.2),   # (ii) only: counts as "the rest"
        result("p05", 8000, 8000, 0.9),    # neither, lowest Tr0 of the rest
        result("p12", 100, 9000, 0.1),     # the archive point never takes a place
    ]
    assert sensitivity_rules.select(results) == ["p02", "p01", "p03", "p05"]


def test_criterion_needs_every_seed_both_splits_and_luring():
    ok = (counts(10, 10, 1000), counts(10, 10, 900), counts(100, 30, 2500), counts(100, 30, 1800))
    assert sensitivity_rules.meets_criterion([ok, ok])
    low_test = (ok[0], ok[1], ok[2], counts(100, 30, 1700))  # test ratio 1.89
    assert not sensitivity_rules.meets_criterion([ok, low_test])
    no_lure = (ok[0], ok[1], counts(100, 61, 2500), ok[3])   # Ta/T 0.61 in training
    assert not sensitivity_rules.meets_criterion([ok, no_lure])
    assert not sensitivity_rules.meets_criterion([])


def test_paper_distance_is_zero_at_the_paper_and_grows_with_a_factor():
    paper = {("train", 0): {"T": 9666, "Ta": 9666, "Tr": 1446}, ("test", 3): {"T": 10365, "Ta": 4254, "Tr": 10810}}
    same = {k: Counts(**v) for k, v in paper.items()}
    assert sensitivity_rules.paper_distance(same, paper) == 0
    double = {k: Counts(2 * v["T"], 2 * v["Ta"], 2 * v["Tr"]) for k, v in paper.items()}
    assert sensitivity_rules.paper_distance(double, paper) == pytest.approx(0.6931, abs=1e-4)


def stage2(rows):
    cols = [f"{q}{nd}_{sp}" for nd in (0, 3) for sp in ("train", "test") for q in ("T", "Ta", "Tr")]
    return pd.DataFrame([{"point": p, "seed": s, **dict(zip(cols, v))} for p, s, v in rows])


def test_choose_takes_the_closest_point_among_those_meeting_the_criterion():
    paper = paper_reference()
    like = lambda k: [paper[(sp, nd)][q] * k for nd in (0, 3) for sp in ("train", "test") for q in ("T", "Ta", "Tr")]
    table = stage2([("p03", 0, like(1.0)), ("p03", 1, like(1.1)),    # the paper's pattern, close to its numbers
                    ("p06", 0, like(2.0)), ("p06", 1, like(2.0)),    # the pattern, but twice the paper's counts
                    ("p12", 0, [1, 1, 100] * 2 + [1, 1, 100] * 2), ("p12", 1, [1, 1, 100] * 4)])  # no Tr rise
    verdicts = sensitivity_rules.stage2_verdicts(table, paper)
    assert verdicts["p03"]["criterion"] and verdicts["p06"]["criterion"] and not verdicts["p12"]["criterion"]
    assert verdicts["p03"]["distance"] < verdicts["p06"]["distance"]
    assert sensitivity_rules.choose(verdicts) == "p03"
    assert sensitivity_rules.choose({"p12": verdicts["p12"]}) is None
    one_seed = sensitivity_rules.stage2_verdicts(table[table["seed"] == 0], paper)
    assert one_seed == {}  # a point is judged only with every seed


def test_the_ablation_extends_to_the_selected_point_with_recon_control_as_its_evade_arm(monkeypatch):
    """paper/sensitivity.md, amendment of 2026-12-16."""
    from replication import experiments as E

    monkeypatch.setattr(sensitivity_design, "read_selection", lambda: {"stage2": ["p11", "p18"], "best": "p11"})
    for chosen, extra in (({}, None), ({"point": None}, None), ({"point": "p11"}, None), ({"point": "p12"}, None),
                          ({"point": "p18", "scenario": sensitivity_design.POINT["p18"].scenario}, "p18")):
        monkeypatch.setattr(sensitivity_design, "read_chosen", lambda: chosen)
        assert sensitivity_design.selected_ablation_point() == extra
        selected = [chosen["point"]] if chosen.get("point") else []
        assert sensitivity_design.ablation_points() == list(dict.fromkeys(["p12", "p11", *selected]))
        ablations = [r.experiment for r in E.plan("sensitivity") if r.experiment.startswith("ablate-")]
        assert ablations == ["ablate-p12-none", "ablate-p11-none", "ablate-p11-evade", *([f"ablate-{extra}-none"] if extra else [])]
    rebuilt = {e.name: e for e in [*E._sensitivity(), *E._recon(sensitivity_design.read_chosen())]}
    monkeypatch.setattr(E, "EXPERIMENTS", {**E.EXPERIMENTS, **rebuilt})
    E._check_registry()  # the evade arm at p18 has every setting of recon-control
    assert sensitivity_read._run_folder(Path("d"), "ablate-p18-evade", 0) == Path("d") / "recon" / "recon-control-s0"
    assert sensitivity_read._run_folder(Path("d"), "ablate-p11-evade", 0) == Path("d") / "sensitivity" / "ablate-p11-evade-s0"
    arm, control = resolve("ablate-p18-evade"), resolve("recon-control")
    assert (arm.scenario, arm.maddpg, arm.run, arm.episodes, arm.seed) == (control.scenario, control.maddpg, control.run,
                                                                          control.episodes, control.seed)


def test_recon_family_runs_the_paper_plan_at_the_selected_constants():
    from replication import experiments as E

    assert E._recon({}) == []  # nothing before the study has chosen
    fam = {e.name: e for e in E._recon({"point": "p06", "scenario": sensitivity_design.POINT["p06"].scenario})}
    assert set(fam) == {"recon-main", "recon-control", "recon-long", "recon-sweep-nd0", "recon-sweep-nd1",
                        "recon-sweep-nd2", "recon-sweep-nd4"}
    assert fam["recon-main"].seeds == (0, 1, 2, 3, 4) and fam["recon-long"].seeds == (0, 1, 2)
    assert fam["recon-control"].scenario == {"c_prime": 2.0, "deceiver_reward": "evade"}
    assert fam["recon-sweep-nd1"].scenario == {"c_prime": 2.0, "n_deceivers": 1}
    archive = {e.name: e for e in E._recon({"point": None, "scenario": {}})}
    assert archive["recon-main"].scenario == {}


def test_deception_counts_as_more_than_extra_bodies_only_with_more_targets_and_fewer_catches():
    none = Counts(T=1000, Ta=500, Tr=1000)  # Ta/T 0.5
    assert sensitivity_rules.deception_beyond_bodies(Counts(1000, 400, 1500), none)  # 1.5 x Tr, Ta/T 0.1 lower
    assert not sensitivity_rules.deception_beyond_bodies(Counts(1000, 400, 1499), none)  # too few targets reached
    assert not sensitivity_rules.deception_beyond_bodies(Counts(1000, 401, 3000), none)  # attackers caught as often
    assert sensitivity_design.ablation_experiment("p12", "deception") == "full-p12-nd3"
    assert sensitivity_design.ablation_experiment("p12", "none") == "ablate-p12-none"


def test_ablation_at_p12_reads_the_archive_runs():
    """At p12 seed 0 the deception arm is data/main, the evade arm data/control, N_d = 0 data/sweep-nd0."""
    data = Path(__file__).resolve().parents[1] / "data"
    if not (data / "main").exists():
        pytest.skip("no published runs")
    t = sensitivity_read.ablation_table(data, ["p12"]).set_index("arm")
    assert {"deception", "evade", "no deceivers"} <= set(t.index)
    stats = __import__("json").loads((data / "control" / "test_stats.json").read_text())
    assert t.loc["evade", "Tr_test"] == pytest.approx(stats["Tr"] * 1000 / stats["episodes"])
    assert t.loc["no deceivers", "TaT_test"] == 1.0  # without deceivers every interception is of an attacker


def test_tr_curve_is_tr_per_1000_episodes_block_by_block():
    """At p12 seed 0 (data/sweep-nd0): 81 blocks; the last is the stage-2 training window's Tr, and
    the blocks' mean is the run's Tr per 1,000 episodes over all its training episodes."""
    import pandas as pd

    data = Path(__file__).resolve().parents[1] / "data"
    if not (data / "sweep-nd0").exists():
        pytest.skip("no published runs")
    c = sensitivity_read.tr_curve(data, sensitivity_design.full_name("p12", 0), 0)
    assert list(c.index[:2]) == [1000, 2000] and len(c) == 81
    train, _ = sensitivity_read.run_counts(data, sensitivity_design.full_name("p12", 0), 0, sensitivity_design.FULL_WINDOW)
    assert c.iloc[-1] == pytest.approx(train.Tr)
    log = pd.read_csv(data / "sweep-nd0" / "episodes.csv.gz", usecols=["Tr"])
    assert c.mean() == pytest.approx(log["Tr"].sum() * 1000 / len(log))
    assert sensitivity_read.tr_curve(data, sensitivity_design.full_name("p12", 0), 7) is None  # a seed not run


def test_the_decisions_are_recorded_in_the_checkout():
    assert (sensitivity_cli.REPO_DIR / "paper" / "sensitivity.md").is_file()
    assert sensitivity_design.SELECTION.path == sensitivity_cli.REPO_DIR / sensitivity_design.SELECTION_FILE


def test_a_recorded_decision_is_written_once_and_never_changed(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sensitivity_cli, "REPO_DIR", tmp_path)
    (tmp_path / "paper").mkdir()
    first = {"stage2": ["p11", "p06"], "best": "p11", "date": "2026-12-15", "screen_manifests_sha256": {"a": "1"}}
    assert sensitivity_cli._record(sensitivity_design.SELECTION, first, ("stage2", "best", "screen_manifests_sha256")) == 0
    written = (tmp_path / sensitivity_design.SELECTION_FILE).read_bytes()
    again = {**first, "date": "2027-01-02"}  # the same result on another day: left as it is
    assert sensitivity_cli._record(sensitivity_design.SELECTION, again, ("stage2", "best", "screen_manifests_sha256")) == 0
    assert (tmp_path / sensitivity_design.SELECTION_FILE).read_bytes() == written and "already records" in capsys.readouterr().out
    other = {**first, "best": "p06"}
    assert sensitivity_cli._record(sensitivity_design.SELECTION, other, ("stage2", "best", "screen_manifests_sha256")) == 2
    assert (tmp_path / sensitivity_design.SELECTION_FILE).read_bytes() == written and "not changed" in capsys.readouterr().err
    assert sensitivity_design.read_selection(tmp_path)["best"] == "p11"


def test_the_report_names_the_selection_or_says_plainly_that_there_is_none(monkeypatch):
    stage2 = {"p12": {"criterion": False, "distance": 0.9}, "p11": {"criterion": True, "distance": 0.4}}
    monkeypatch.setattr(sensitivity_report, "read_chosen", lambda: {"point": "p11", "stage2": stage2, "date": "2026-12-20"})
    assert "is **p11** (c'=10 c''=-5 b=-0.3)" in sensitivity_report._selection_lines()[0]
    stage2["p11"]["criterion"] = False
    monkeypatch.setattr(sensitivity_report, "read_chosen", lambda: {"point": None, "stage2": stage2, "date": "2026-12-20"})
    line = sensitivity_report._selection_lines()[0]
    assert line.startswith("**Selection: none.**") and "c' in {1, 2, 5, 10}" in line and "b in {-1, -0.3, -0.05}" in line
    monkeypatch.setattr(sensitivity_report, "read_chosen", lambda: {})
    assert sensitivity_report._selection_lines() == []


def test_the_reports_brief_states_where_the_criterion_holds_the_selection_and_the_ablation_reading(monkeypatch):
    monkeypatch.setattr(sensitivity_report, "read_chosen", lambda: {})
    assert sensitivity_report.brief() == []  # nothing to say before the selection
    monkeypatch.setattr(sensitivity_report, "read_chosen", lambda: {"point": "p14", "stage2": {"p12": {"criterion": False},
                                                                              "p14": {"criterion": True}}})
    arm = lambda point, name, tr, ta: {"point": point, "arm": name, "T_test": 1_000.0, "Ta_test": ta, "Tr_test": tr}
    rows = [arm("p12", "deception", 20_000, 400), arm("p12", "none", 19_000, 900),   # Tr 1.05 x: not beyond bodies
            arm("p14", "deception", 30_000, 300), arm("p14", "none", 10_000, 900)]   # 3 x, Ta/T 0.6 lower: beyond
    monkeypatch.setattr(sensitivity_report, "ablation_table", lambda data_dir: pd.DataFrame(rows))
    text = sensitivity_report.brief()[0]
    assert "holds at p14 and fails at p12" in text and "runs at **p14**" in text
    assert text.endswith("(N_d = 3, seed 0, at p12, p14) deception is more than extra bodies at p14.")
    monkeypatch.setattr(sensitivity_report, "read_chosen", lambda: {"point": None, "stage2": {"p12": {"criterion": False}}})
    brief = sensitivity_report.brief()[0]
    assert "holds at no stage-2 point and fails at p12" in brief and "the archive's constants" in brief


def test_the_held_out_seeds_judge_the_selection_by_the_stage2_criterion(monkeypatch):
    """paper/aggregation.md, amendment of 2026-12-16 (b)."""
    zero, good, few = counts(1000, 1000, 5_000), counts(10_000, 4_000, 12_000), counts(10_000, 4_000, 8_000)
    runs = {("recon-sweep-nd0", 2): zero, ("recon-main", 2): good,  # 12,000 >= 2 x 5,000: holds
            ("recon-sweep-nd0", 3): zero, ("recon-main", 3): few}   # 8,000 < 10,000: fails
    monkeypatch.setattr(sensitivity_read, "run_counts", lambda d, e, s, w: (runs[e, s], runs[e, s]) if (e, s) in runs else None)
    rows = sensitivity_read.held_out_criterion(Path("d"), [2, 3, 4])
    assert [(r["seed"], r["holds"]) for r in rows] == [(2, True), (3, False)]  # seed 4 is not in data/
    assert sensitivity_rules.held_out_label(rows, 3) is None  # no label before every held-out seed is in
    assert sensitivity_rules.held_out_label(rows, 2) == "partly confirmed"
    assert sensitivity_rules.held_out_label(rows[:1], 1) == "confirmed" and sensitivity_rules.held_out_label(rows[1:], 1) == "not confirmed"


def test_select_run_again_on_the_committed_data_agrees_with_the_recorded_decision(tmp_path, monkeypatch, capsys):
    """The recorded stage-1 decision is what the committed screen gives: a second ``select`` leaves
    it as it is, though every screen manifest has gained entries since (paper/sensitivity.md,
    amendment of 2026-12-21 (b)); a decision with other points is refused."""
    repo = Path(__file__).resolve().parents[1]
    recorded = (repo / sensitivity_design.SELECTION.name).read_text()
    target = tmp_path / sensitivity_design.SELECTION.name
    target.parent.mkdir(parents=True)
    target.write_text(recorded)
    monkeypatch.setattr(sensitivity_cli, "REPO_DIR", tmp_path)
    assert sensitivity_cli.main(["select", "--data", str(repo / "data")]) == 0
    out = capsys.readouterr().out
    assert "already records this result" in out and "the points are compared, not the manifests" in out
    assert target.read_text() == recorded
    other = json.loads(recorded)
    other["stage2"] = list(reversed(other["stage2"]))
    target.write_text(json.dumps(other))
    assert sensitivity_cli.main(["select", "--data", str(repo / "data")]) == 2
