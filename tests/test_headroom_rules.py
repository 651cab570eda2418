"""The headroom study's decision rules (paper/headroom.md, parts 2 and 3), on synthetic arms."""

import pytest

from replication.studies.headroom import rules as H

SPREAD = (0.9, 0.95, 1.0, 1.05, 1.1)  # five seeds about a level


def arm(level):
    return [level * f for f in SPREAD]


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
    assert "Reading: **learned luring**; no single seed changes it." in text
    assert "p03: not judged yet" in text and "Part 3" in text and "Not judged yet: it needs all five seeds of hidden" in text
    monkeypatch.setattr(R, "study_runs", lambda view: {k: v for k, v in runs.items() if k != D.arm_name("still")})
    assert "Not judged yet: it needs all five seeds of the full" in "\n".join(R.section(None))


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
