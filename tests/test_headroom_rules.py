"""The headroom study's decision rules (paper/headroom.md, parts 2 and 3), on synthetic arms."""

import pytest

from replication.studies.headroom import rules as H

SPREAD = (0.9, 0.95, 1.0, 1.05, 1.1)  # five seeds about a level


def arm(level):
    return [level * f for f in SPREAD]


def synthetic_runs(levels: dict[str, float], ta_over_t: float = 0.2) -> dict:
    """experiment -> seed -> the study's per-run values, five seeds spread about each level."""
    from replication.studies.headroom import design as D

    return {n: {s: {"test_Tr": v * f, "train_Tr": v * f, "test_Ta_over_T": ta_over_t} for s, f in zip(D.STUDY_SEEDS, SPREAD)}
            for n, v in levels.items()}


def serve(monkeypatch, runs: dict) -> None:
    """The report reads ``runs`` as data/'s, with the archive's highest test Tr."""
    from replication.studies.headroom import report as R

    monkeypatch.setattr(R, "study_runs", lambda view: runs)
    monkeypatch.setattr(R, "highest_test_tr", lambda view: (27_265.0, "recon/recon-sweep-nd4-s0"))


def test_above_needs_both_the_ratio_and_the_test():
    assert H.above(arm(20_000), arm(10_000))["above"]  # ratio 2, tight seeds
    assert not H.above(arm(13_000), arm(10_000))["above"]  # significant, but a ratio of 1.3 < 1.4
    wide = [2_000, 60_000, 5_000, 40_000, 1_000]
    r = H.above(wide, arm(10_000))
    assert r["ratio"] > 1.4 and not r["above"]  # the ratio, but not significant
    assert H.above(arm(14_000), arm(10_000))["ratio"] == pytest.approx(1.4)


@pytest.mark.parametrize("full,no_reward,still,none,readings", [
    (30_000, 15_000, 10_000, 2_000, ["learned luring"]),
    (10_000, 10_500, 10_000, 2_000, ["bodies"]),
    (20_000, 19_000, 8_000, 2_000, ["moving bodies, another policy"]),
    (5_000, 5_000, 5_000, 4_500, []),
])
def test_the_control_readings_are_the_pre_registered_ones(full, no_reward, still, none, readings):
    got = H.control_readings(arm(full), arm(no_reward), arm(still), arm(none))
    assert got["readings"] == readings


def test_one_seed_that_decides_a_reading_is_found():
    arms = {"full": arm(30_000), "no_reward": arm(15_000), "still": [20_000, 20_500, 21_000, 21_500, 23_000],
            "none": arm(2_000)}

    def decide(**a):
        return H.control_readings(a["full"], a["no_reward"], a["still"], a["none"])["readings"]

    assert decide(**arms) == ["learned luring"]  # full / still = 1.415
    assert ("still", 0) in H.seeds_that_flip(arms, decide)  # without still's lowest seed: 1.395, bodies
    steady = {"full": arm(30_000), "no_reward": arm(15_000), "still": arm(10_000), "none": arm(2_000)}
    assert H.seeds_that_flip(steady, decide) == []


def test_the_no_preference_share_and_its_test():
    assert H.NO_PREFERENCE_SHARE[3] == pytest.approx(0.4) and H.NO_PREFERENCE_SHARE[0] == 1.0
    assert H.share_below_no_preference([0.2, 0.25, 0.3, 0.22, 0.28], 3)["below"]
    near = H.share_below_no_preference([0.38, 0.42, 0.40, 0.39, 0.41], 3)
    assert not near["below"] and near["ci"][0] < 0.4 < near["ci"][1]


def test_the_first_deceivers_share_of_the_rise():
    assert H.first_deceiver_share({0: 1_000, 1: 8_000, 2: 9_000, 3: 11_000}) == pytest.approx(0.7)
    assert H.first_deceiver_share({0: 1_000, 1: 1_500, 2: 2_000, 3: 900}) != H.first_deceiver_share({0: 1, 1: 1, 2: 1, 3: 1})  # NaN


def test_the_report_judges_each_part_once_its_runs_are_in(monkeypatch):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", 3): 30_000, D.arm_name("none"): 15_000, D.arm_name("still"): 10_000,
              D.sweep_experiment("p03", 0): 2_000}
    runs = {name: {s: {"test_Tr": v * f, "train_Tr": v * f, "test_Ta_over_T": 0.4} for s, f in zip(D.STUDY_SEEDS, SPREAD)}
            for name, v in levels.items()}
    monkeypatch.setattr(R, "study_runs", lambda view: runs)
    text = "\n".join(R.section(None))
    assert "Reading: **learned luring**. No single seed left out changes it." in text
    assert "p03: not judged yet" in text and "Part 3" in text and "Not judged yet: it needs all five seeds of hidden" in text
    monkeypatch.setattr(R, "study_runs", lambda view: {k: v for k, v in runs.items() if k != D.arm_name("still")})
    assert ("Not judged yet: it needs all five seeds of the full, no-reward, still and N_d = 0 arms; missing: "
            f"{D.arm_name('still')} seeds 0, 1, 2, 3, 4.") in "\n".join(R.section(None))
    assert f"missing: {D.hidden_name(3)} seeds 0, 1, 2, 3, 4." in text  # part 3: the full arm is in, hidden roles are not


def test_a_study_command_is_named_by_study_and_command():
    import contextlib
    import io

    from replication.cli import main

    for argv, message in ((["study", "nosuch", "x"], "unknown study 'nosuch'; known: claims, sensitivity, mechanism, headroom"),
                          (["study", "headroom", "nosuch"], "study headroom has no command 'nosuch'; its commands: behaviour")):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            assert main(argv) == 2
        assert err.getvalue() == f"error: {message}\n"


def test_a_comparison_gives_its_interval_margin_and_seeds_to_flip():
    clear = H.comparison([23_000, 25_000, 21_000, 24_000, 26_000], [10_000, 11_000, 9_000, 10_500, 11_500])
    assert clear["above"] and clear["ci"][0] < clear["ratio"] < clear["ci"][1] and clear["margin"] > 1 and not clear["flips"]
    # Just at the threshold: the margin is within one half-width, and the arm that carries it can flip it.
    near = H.comparison([13_900, 14_000, 13_800, 14_100, 17_000], [10_000, 10_100, 9_900, 10_050, 9_950])
    assert near["above"] and abs(near["margin"]) < 1 and ("a", 4) in near["flips"]
    below = H.comparison([12_000, 12_300, 11_800, 12_100, 12_500], [10_000, 10_200, 9_800, 10_100, 9_900])
    assert not below["above"] and below["margin"] < 0


def test_the_share_margin_is_positive_below_no_preference_and_the_difference_is_descriptive():
    low = H.share_below_no_preference([0.30, 0.32, 0.28, 0.31, 0.29], 3)
    assert H.share_margin(low) > 0
    high = H.share_below_no_preference([0.45, 0.47, 0.43, 0.46, 0.44], 3)
    assert H.share_margin(high) < 0 and not high["below"]
    d = H.welch_difference([0.30, 0.32, 0.28, 0.31, 0.29], [0.22, 0.20, 0.21, 0.23, 0.20])
    assert d["ci"][0] < d["difference"] < d["ci"][1] and d["difference"] == pytest.approx(0.088)


def test_the_report_has_a_table_per_test_once_its_runs_are_in(monkeypatch):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", nd): v for nd, v in enumerate((2_000, 8_500, 12_000, 16_000, 15_000))}
    levels |= {D.arm_name("none"): 15_000, D.arm_name("still"): 10_000, D.hidden_name(3): 24_000}
    runs = {name: {s: {"test_Tr": v * f, "train_Tr": v * f, "test_Ta_over_T": 0.2 * f} for s, f in zip(D.STUDY_SEEDS, SPREAD)}
            for name, v in levels.items()}
    monkeypatch.setattr(R, "study_runs", lambda view: runs)
    text = "\n".join(R.section(None))
    for row in ("| p03 | test | (b) first deceiver's share | < 0.5 | (b) was 0.70-0.74",
                "| p03 | training | (c) Tr3 - Tr4 | > 0 |", "| full over no reward |", "| still over none |",
                "| Ta/T, hidden roles, N_d = 3, below no preference | < 0.4", "| Tr, hidden over visible roles, N_d = 3 |",
                "| Ta/T, hidden minus visible roles (descriptive) |"):
        assert row in text, row
    assert "p17: not judged yet" in text
    assert ("- p03: the shape criterion, on the means over seeds 0, 1, 2, 3, 4: in training **holds** (all three parts hold; "
            "runs that change it, left out alone: none), in test **holds** (all three parts hold; runs that change it, "
            "left out alone: none).") in text
    assert "| p03 | test | (a) smallest step | > 0 | not stated | 3,500 [" in text and "| yes | 5/5 | none |" in text
    assert "| Tr, hidden over visible roles, N_d = 3 |" in text and text.count("| seeds to flip |") == 3
    # Ta/T with hidden roles just below 0.4 (p = 0.032): leaving out seed 1, 2 or 4 alone makes it not below.
    runs[D.hidden_name(3)] = {s: {**v, "test_Ta_over_T": ta} for (s, v), ta in
                              zip(runs[D.hidden_name(3)].items(), (0.30, 0.36, 0.38, 0.39, 0.37))}
    text = "\n".join(R.section(None))
    assert "| yes | hidden seed 1, hidden seed 2, hidden seed 4 |" in text


def test_seeds_holding_and_seeds_to_flip_of_the_shape_criterion():
    # Seed means by N_d: 2,000, 10,140, 12,000, 16,000, 15,300: (b) is 8,140 / 14,000 = 0.58, failing;
    # without N_d = 1's seed 2 (15,000) it is 6,925 / 14,000 = 0.49, holding. No other run moves a part.
    per_seed = {0: [2000, 1900, 2100, 2050, 1950], 1: [9000, 8000, 15000, 9500, 9200],
                2: [12000, 11000, 13000, 12500, 11500], 3: [16000, 15000, 17000, 16500, 15500],
                4: [15000, 14000, 16000, 17000, 14500]}
    assert H.shape_seeds_to_flip(per_seed) == [[], [(1, 2)], []]
    # Own sweeps: (a) fails at seed 2 only (15,000 then 13,000); (b) holds at seed 1 only (0.47; seed 0's
    # share is exactly 0.5, not below it); (c) fails at seed 3 only (17,000 > 16,500).
    from replication.studies.mechanism.rules import shape_seeds_holding

    assert shape_seeds_holding(per_seed) == [4, 1, 4]
    assert shape_seeds_holding({nd: v for nd, v in per_seed.items() if nd < 4}) == [4, 1]
    # With two seeds at an N_d, none of them is left out.
    assert H.shape_seeds_to_flip({nd: v[:2] for nd, v in per_seed.items()}) == [[], [], []]


def test_the_runs_that_change_the_shape_verdict():
    """The verdict holds only where (a), (b) and (c) all hold (amendment of 2026-12-25 (d)): a run that
    flips one part flips the verdict only where the other parts hold."""
    per_seed = {0: [2000, 1900, 2100, 2050, 1950], 1: [9000, 8000, 15000, 9500, 9200],
                2: [12000, 11000, 13000, 12500, 11500], 3: [16000, 15000, 17000, 16500, 15500],
                4: [15000, 14000, 16000, 17000, 14500]}
    assert H.shape_verdict_seeds_to_flip(per_seed) == [(1, 2)]  # (b) alone fails; N_d = 1's seed 2 moves it
    # With Tr rising from N_d = 3 to 4, (c) fails whatever run is left out, so no single run changes the verdict.
    assert H.shape_verdict_seeds_to_flip({**per_seed, 4: [v + 3_000 for v in per_seed[4]]}) == []


def test_the_shape_verdict_waits_for_n_d_4_only_where_a_and_b_hold():
    from replication.studies.headroom import report as R
    from replication.studies.mechanism import rules as M

    rising = {0: [1_000, 1_100], 1: [3_000, 3_200], 2: [6_000, 6_100], 3: [9_000, 9_500]}
    assert R.shape_verdict(M.shape_parts(rising)).startswith("not judged")
    assert R.shape_verdict(M.shape_parts({**rising, 4: [8_000, 8_500]})) == "holds"
    assert R.shape_verdict(M.shape_parts({**rising, 4: [9_900, 9_800]})) == "fails"
    assert R.shape_verdict(M.shape_parts({**rising, 1: [8_000, 8_000]})) == "fails"  # (b): 0.84 of the rise


def test_what_each_test_can_detect_is_what_the_preregistration_states():
    from pathlib import Path

    from replication.studies.headroom import design as D

    text = " ".join((Path(__file__).resolve().parents[1] / "paper" / "headroom.md").read_text().split())
    for number in ("1.44", "0.21", "23,200", "27,265", "0.70-0.74", "1.38", "0.024", "0.017"):
        assert number in text and any(number in v for v in D.DETECTABLE.values()), number


@pytest.mark.parametrize("levels, reading, words", [
    ((30_000, 15_000, 10_000, 2_000), "learned luring", "does not hold where deception could show"),
    ((16_000, 15_500, 15_000, 2_000), "bodies", "adds nothing beyond their bodies"),
    ((16_000, 15_500, 8_000, 2_000), "moving bodies, another policy", "neither luring nor bodies alone"),
])
def test_the_answer_states_the_reading_in_the_preregistered_words(monkeypatch, levels, reading, words):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    names = (D.sweep_experiment("p03", 3), D.arm_name("none"), D.arm_name("still"), D.sweep_experiment("p03", 0))
    runs = {n: {s: {"test_Tr": v * f, "train_Tr": v * f, "test_Ta_over_T": 0.2} for s, f in zip(D.STUDY_SEEDS, SPREAD)}
            for n, v in zip(names, levels)}
    monkeypatch.setattr(R, "study_runs", lambda view: runs)
    monkeypatch.setattr(R, "highest_test_tr", lambda view: (27_265.0, "recon/recon-sweep-nd4-s0"))
    text = " ".join(R.first_screen_answer(None))
    assert f"reads *{reading}*" in text and words in text
    # p03 is defined where the first screen first names it (tests/test_readme.py's term check)
    assert text.startswith("at p03 (reward constants of that search at which Tr without deceivers is 2,000), where")
    assert R.first_screen_answer(None) and not R.brief(None)
    monkeypatch.setattr(R, "study_runs", lambda view: {k: v for k, v in runs.items() if k != D.arm_name("still")})
    assert R.first_screen_answer(None) == []


def test_the_answer_states_part_1_once_it_is_judged(monkeypatch):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", nd): v for nd, v in enumerate((2_000, 8_500, 12_000, 16_000, 15_000))}
    levels |= {D.arm_name("none"): 15_000, D.arm_name("still"): 10_000}
    runs = synthetic_runs(levels)
    serve(monkeypatch, runs)
    text = " ".join(R.first_screen_answer(None))
    assert ("On five seeds at p03, the graded rise that the paper reports (the shape criterion) **holds** in test "
            "(all three parts hold): the first deceiver gives 46% [") in text
    assert ("(it must be below 50%; the paper: 19%). That test could have gone either way there: (b)'s threshold is a "
            "share, which any rising sweep can meet, and Tr at N_d = 3, 16,000, is 59% of the highest of any run. No "
            "single run left out changes that verdict.") in text
    assert "at p17" not in text  # p17 is not judged
    runs[D.sweep_experiment("p03", 1)] = {s: {**v, "test_Tr": 14_000.0} for s, v in runs[D.sweep_experiment("p03", 1)].items()}
    text = " ".join(R.first_screen_answer(None))
    assert ("**fails** in test (parts (a), a rise at each step to N_d = 3, and (b), the first deceiver's share of the "
            "rise, fail): the first deceiver gives 86% [") in text  # 14,000 at N_d = 1 is above 12,000 at N_d = 2
    assert "a share above 100%" not in text
    runs[D.sweep_experiment("p03", 1)] = {s: {**v, "test_Tr": 18_000.0} for s, v in runs[D.sweep_experiment("p03", 1)].items()}
    text = " ".join(R.first_screen_answer(None))
    assert ("the first deceiver gives 114% [") in text  # (18,000 - 2,000) / (16,000 - 2,000)
    assert ("(it must be below 50%; the paper: 19%); a share above 100% means that mean Tr at N_d = 1, 18,000, is "
            "above mean Tr at N_d = 3, 16,000. That test") in text
    assert ("; runs that change it, left out alone: none; a share above 100% means that mean Tr at N_d = 1, 18,000, "
            "is above mean Tr at N_d = 3, 16,000).") in "\n".join(R.part1_lines(runs))
    runs[D.sweep_experiment("p03", 1)] = {s: {**v, "test_Tr": 8_500.0} for s, v in runs[D.sweep_experiment("p03", 1)].items()}
    runs[D.sweep_experiment("p03", 4)] = {s: {**v, "test_Tr": 16_200.0} for s, v in runs[D.sweep_experiment("p03", 4)].items()}
    text = " ".join(R.first_screen_answer(None))
    assert "**fails** in test (part (c), a fall from N_d = 3 to 4, fails)" in text
    assert "Left out alone, each of these runs changes that verdict: N_d 3 seed " in text  # 16,000 against 16,200
    del runs[D.sweep_experiment("p03", 2)]
    assert "On five seeds" not in " ".join(R.first_screen_answer(None))


def test_two_readings_at_once_are_named_apart_and_said_in_their_conditions(monkeypatch):
    """Bodies and moving bodies can hold together (full not above still or no reward; still above
    none; no reward above still). The reading "moving bodies, another policy" holds a comma, so the
    two are named apart, and the sentence says what the four comparisons found."""
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", 3): 16_000, D.arm_name("none"): 18_000, D.arm_name("still"): 12_000,
              D.sweep_experiment("p03", 0): 2_000}
    runs = synthetic_runs(levels)
    serve(monkeypatch, runs)
    text = " ".join(R.first_screen_answer(None))
    assert "reads *bodies* and *moving bodies, another policy*" in text
    assert ("two pre-registered readings hold at once: still deceivers raise Tr above no deceivers, deceivers that "
            "move without the reward raise it above still ones, and the deception reward raises it above neither; so the p14 "
            "verdict's \"not deception\" stands where the test could pass, and the bodies that matter are moving ones") in text
    part2 = "\n".join(R.part2_lines(runs))
    assert "Readings: **bodies** and **moving bodies, another policy** (both hold). No single seed left out changes them." in part2


def test_the_hidden_roles_sentence_sets_ta_over_t_beside_the_visible_arm(monkeypatch):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", 3): (16_000, 0.20), D.arm_name("none"): (15_000, 0.2),
              D.arm_name("still"): (10_000, 0.2), D.sweep_experiment("p03", 0): (2_000, 0.0),
              D.hidden_name(3): (7_000, 0.25)}
    runs = {n: {s: {"test_Tr": v * f, "train_Tr": v * f, "test_Ta_over_T": t * f} for s, f in zip(D.STUDY_SEEDS, SPREAD)}
            for n, (v, t) in levels.items()}
    monkeypatch.setattr(R, "study_runs", lambda view: runs)
    monkeypatch.setattr(R, "highest_test_tr", lambda view: (27_265.0, "recon/recon-sweep-nd4-s0"))
    text = " ".join(R.first_screen_answer(None))
    assert ("Ta/T is 0.25 (below the 0.4 that no preference gives; 0.20 with roles visible, a difference of +0.05 "
            "[") in text
    assert "descriptive" in text


def test_seeds_to_flip_name_the_arm_as_its_table_row_does():
    from replication.studies.headroom import report as R

    assert R._flips([("no_reward", 4), ("still", 1)]) == "no reward seed 4, still seed 1"


def test_the_reading_has_the_defenders_measures_beside_it():
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", 3): 30_000, D.arm_name("none"): 15_000, D.arm_name("still"): 10_000,
              D.sweep_experiment("p03", 0): 2_000}
    runs = {name: {s: {"test_Tr": v * f, "train_Tr": v * f, "test_Ta_over_T": 0.4} for s, f in zip(D.STUDY_SEEDS, SPREAD)}
            for name, v in levels.items()}
    means = {D.sweep_experiment("p03", 3): {"near_target": 0.11, "contacts_deceivers": 9_000.0, "dist_deceiver": 0.3},
             D.arm_name("none"): {"near_target": 0.22, "contacts_deceivers": 4_000.0, "dist_deceiver": 0.5},
             D.arm_name("still"): {"near_target": 0.33, "contacts_deceivers": 1_000.0, "dist_deceiver": 0.9},
             D.sweep_experiment("p03", 0): {"near_target": 0.44}}
    text = " ".join(R.beside_reading(runs, means))
    assert "Beside part 2's reading at p03 (*learned luring*)" in text
    assert "near a target is 0.11 (full), 0.22 (no reward), 0.33 (still), 0.44 (N_d = 0)" in text
    assert "contacts with deceivers per 1,000 episodes 9,000 (full), 4,000 (no reward), 1,000 (still)" in text
    assert "nearest deceiver 0.30 (full), 0.50 (no reward), 0.90 (still)" in text
    del runs[D.arm_name("still")][4]
    assert R.beside_reading(runs, means) == []


def test_where_no_reading_holds_the_p14_verdict_is_neither_confirmed_nor_overturned(monkeypatch):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    # full above still but not above no reward; no reward not above still; still above none: no reading
    levels = {D.sweep_experiment("p03", 3): 16_000, D.arm_name("none"): 14_000, D.arm_name("still"): 11_000,
              D.sweep_experiment("p03", 0): 2_000}
    runs = synthetic_runs(levels)
    serve(monkeypatch, runs)
    text = " ".join(R.first_screen_answer(None))
    assert "reads *no reading*" in text
    assert "no pre-registered reading holds: this study neither confirms nor overturns the p14 verdict" in text


def test_the_answer_says_which_single_seeds_change_the_reading(monkeypatch):
    from replication.studies.headroom import design as D
    from replication.studies.headroom import report as R

    levels = {D.sweep_experiment("p03", 3): 16_000, D.arm_name("none"): 18_000, D.arm_name("still"): 12_000,
              D.sweep_experiment("p03", 0): 2_000}
    runs = synthetic_runs(levels)
    serve(monkeypatch, runs)
    assert "No single seed left out changes them." in " ".join(R.first_screen_answer(None))
    # no reward just 1.43 times still: leaving out no reward's highest seed, or still's lowest, ends "moving bodies"
    for name, trs in ((D.arm_name("none"), (17_679, 17_262, 17_393, 18_340, 21_932)),
                      (D.arm_name("still"), (12_873, 9_367, 16_690, 12_641, 13_258))):
        runs[name] = {s: {**v, "test_Tr": float(t)} for (s, v), t in zip(runs[name].items(), trs)}
    text = " ".join(R.first_screen_answer(None))
    assert "Left out alone, each of these seeds changes them: no reward seed 4, still seed 1." in text
