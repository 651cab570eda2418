"""The headroom study's section of REPORT.md: what data/ holds of it, and each pre-registered test
once all of its runs have landed (paper/headroom.md; rules in ``rules``).

Its runs are read by ``read.study_runs``, through the one DataView the report builder gives.
"""

from __future__ import annotations

import hashlib

import numpy as np

from replication import paper as PP
from replication.dataview import DataView
from replication.runfiles import BEHAVIOUR, MANIFEST
from replication.studies.headroom import design, rules
from replication.studies.headroom.read import highest_test_tr, progress, study_runs
from replication.studies.mechanism import rules as mechanism_rules

NAME = "headroom"


def brief(view: DataView) -> list[str]:
    """The study's lines after REPORT's answer point by point: none (its answer is on the first
    screen, ``first_screen_answer``; its tests are in ``section``)."""
    return []


def first_screen_answer(view: DataView) -> list[str]:
    """The study's answer for the first screen of README.md and REPORT.md, in the words that
    paper/headroom.md (amendment of 2026-12-21, item 3) fixed before the readings existed; it
    follows the sentence on the p14 ablation, so it starts in lower case; part 1's sentence
    (``part1_answer``, amendment of 2026-12-22 (b)) comes last. None until part 2's arms have all
    five seeds."""
    runs = study_runs(view)
    arms = _control_arms(runs)
    if any(v is None for v in arms.values()):
        return []
    got = rules.control_readings(**arms)
    c = got["comparisons"]
    need = rules.RATIO * max(float(np.mean(arms["no_reward"])), float(np.mean(arms["still"])))
    high, _ = highest_test_tr(view)
    readings = got["readings"]
    meaning = MEANING[readings[0]] if len(readings) == 1 else (BOTH if readings else NONE)
    out = [f"at {design.CONTROL_POINT} (reward constants of that search at which Tr without deceivers is "
           f"{_fmt(float(np.mean(arms['none'])))}), where the same question {'can' if need <= high else 'cannot'} be answered "
           f"(deception there needs Tr of {_fmt(need)}; the highest of any run here is {_fmt(high)}), the headroom study "
           f"reads {_named(readings, '*')} (Tr with the deception reward is {c['full>no_reward']['ratio']:.2f} "
           f"times Tr without it, {c['full>still']['ratio']:.2f} times Tr with still deceivers; still deceivers give "
           f"{c['still>none']['ratio']:.2f} times Tr without deceivers): {meaning}. " + _flip_sentence(arms, readings)]
    hidden = _values(runs, design.hidden_name(3))
    if hidden is not None:
        ta_hidden = _values(runs, design.hidden_name(3), "test_Ta_over_T")
        share = rules.share_below_no_preference(ta_hidden, 3)
        vs = rules.comparison(hidden, arms["full"])
        ta_full = _values(runs, design.sweep_experiment(design.CONTROL_POINT, 3), "test_Ta_over_T")
        diff = rules.welch_difference(ta_hidden, ta_full)
        out.append(f"When defenders cannot tell deceivers from attackers (an extension), Ta/T is {share['mean']:.2f} "
                   f"({'below' if share['below'] else 'not below'} the {share['no_preference']:.1f} that no preference "
                   f"gives; {float(np.mean(ta_full)):.2f} with roles visible, a difference of {diff['difference']:+.2f} "
                   f"{_ci(*diff['ci'], '{:+.2f}')}, descriptive) and Tr is {vs['ratio']:.2f} times Tr with roles visible "
                   f"({'above' if vs['above'] else 'not above'} it by the pre-registered rule).")
    return out + part1_answer(runs, view)


def _flip_sentence(arms: dict[str, list[float]], readings: list[str]) -> str:
    """Which single seeds, left out, change part 2's reading: REPORT's reading line and, since the
    amendment of 2026-12-25 (c) of paper/headroom.md, the first screen."""
    flips = rules.seeds_that_flip(arms, lambda **a: rules.control_readings(**a)["readings"])
    it = "them" if len(readings) > 1 else "it"
    return (f"Left out alone, each of these seeds changes {it}: {_flips(flips)}." if flips
            else f"No single seed left out changes {it}.")


def part1_answer(runs: dict, view: DataView) -> list[str]:
    """Part 1's sentence for the first screen (paper/headroom.md, amendment of 2026-12-22 (b), item
    4): the shape criterion at each point where it is judged, in test, with part (b) beside the
    paper's share, and whether the test could have gone either way there."""
    out = []
    high, _ = highest_test_tr(view)
    for pid in design.SWEEPS:
        judged = part1_judged(runs, pid)
        if judged is None or judged["test"]["verdict"].startswith("not judged"):
            continue
        j = judged["test"]
        b = _share_part(j)
        tr3 = float(np.mean(j["per_seed"][3]))
        out.append(f"On five seeds at {pid}, the graded rise that the paper reports (the shape criterion) "
                   f"**{j['verdict']}** in test ({_why(j)}): the first deceiver gives {b.value:.0%} {_ci(b.lo, b.hi, '{:.0%}')} of "
                   f"the rise to N_d = 3 (it must be below {b.threshold:.0%}; the paper: "
                   f"{mechanism_rules.shape(PP.table_tr()['test'])['first_share']:.0%}){_share_above_one(j)}. That test "
                   f"could have gone either way there: (b)'s threshold is a share, which any rising sweep can meet, and Tr at N_d = 3, "
                   f"{_fmt(tr3)}, is {tr3 / high:.0%} of the highest of any run. " + _verdict_flip_sentence(j))
    return out


def headline_column(view: DataView) -> dict | None:
    """The first screen's column for CONTROL_POINT (paper/headroom.md, amendment of 2026-12-22 (c)),
    in the keys of ``report.headline.headline_rows``: test Tr at N_d = 0 and 3, the first deceiver's
    share of the rise (once N_d = 1-2 have five seeds too), Tr with deceivers that have no reward and
    with still deceivers, and the seeds each rests on. None until part 2's arms have all five seeds."""
    runs = study_runs(view)
    arms = _control_arms(runs)
    if any(v is None for v in arms.values()):
        return None
    seeds = list(design.STUDY_SEEDS)
    judged = part1_judged(runs, design.CONTROL_POINT)
    first = (float("nan") if judged is None else
             _share_part(judged["test"]).value)
    return {"tr0": float(np.mean(arms["none"])), "tr3": float(np.mean(arms["full"])), "first": first,
            "none": float(np.mean(arms["no_reward"])), "still": float(np.mean(arms["still"])),
            "seeds": seeds, "first_seeds": seeds, "none_seeds": seeds, "still_seeds": seeds}


MEANING = {
    "learned luring": "the p14 reading (bodies, not deception) does not hold where deception could show; p14's test "
                      "could not have shown it",
    "bodies": "where the test could pass, the deceivers' reward adds nothing beyond their bodies, as at p14",
    "moving bodies, another policy": "the deceivers' movement raises Tr and their reward does not, neither luring nor "
                                     "bodies alone",
}
"""What each part-2 reading means for the p14 ablation, as paper/headroom.md fixed it."""

BOTH = ("two pre-registered readings hold at once: still deceivers raise Tr above no deceivers, deceivers that move "
        "without the reward raise it above still ones, and the deception reward raises it above neither; so the p14 verdict's "
        "\"not deception\" stands where the test could pass, and the bodies that matter are moving ones")
"""The one pair of readings that can hold together (bodies; moving bodies, another policy), said in the four
comparisons that make both hold, then what the p14 verdict becomes; paper/headroom.md (amendment of 2026-12-21,
item 3, and of 2026-12-25 and 2026-12-25 (b))."""
NONE = "no pre-registered reading holds: this study neither confirms nor overturns the p14 verdict"
"""Where no reading holds (amendment of 2026-12-25 (b))."""


def _named(readings: list[str], mark: str) -> str:
    """The readings, each marked apart (a reading's name can hold a comma), or "no reading"."""
    return " and ".join(f"{mark}{r}{mark}" for r in readings) or f"{mark}no reading{mark}"


def _values(runs: dict, name: str, key: str = "test_Tr") -> list[float] | None:
    """An arm's per-seed values, or None until all of its seeds are in data/."""
    got = runs.get(name, {})
    if set(got) != set(design.STUDY_SEEDS):
        return None
    return [got[s][key] for s in design.STUDY_SEEDS]


def _reused() -> list[tuple[str, int]]:
    return [(name, seed) for name, _, _, shared in design.experiments() for seed, _ in shared]


def _fmt(x: float) -> str:
    return f"{x:,.0f}"


def section(view: DataView) -> list[str]:
    runs = study_runs(view)
    have, planned = progress(runs)
    out = ["## The headroom study: deception where Tr has room to rise", "",
           "Pre-registered in `paper/headroom.md` before any of its runs: the deceiver sweep at p03 and p17 at seeds 0-4, "
           "the controls at p03 with N_d = 3 (deceivers without reward, still deceivers, evading deceivers), and hidden "
           "roles as an extension. An arm is *above* another if the ratio of their mean test Tr is at least "
           f"{rules.RATIO} and a one-sided Welch test on log(1 + Tr) gives p < {rules.TEST_LEVEL} "
           "(`replication/studies/headroom/rules.py`).",
           "", f"data/ holds {have} of the study's {planned} runs ({planned - len(_reused())} to make; the rest, seeds 0-1 "
           "at p03 and p17, are the sensitivity and mechanism studies' runs).", "",
           "| experiment | seeds in data/ | test Tr per 1,000 episodes, by seed |", "|---|---|---|"]
    for name, *_ in design.experiments():
        got = runs.get(name, {})
        out.append(f"| {name} | {len(got)} of {len(design.STUDY_SEEDS)} | "
                   + ", ".join(f"s{s} {_fmt(v['test_Tr'])}" for s, v in sorted(got.items())) + " |")
    out.append("")
    out += part1_lines(runs) + part2_lines(runs) + part3_lines(runs)
    out += behaviour_lines(view, runs)
    return out


def _ci(lo: float, hi: float, fmt: str = "{:.2f}") -> str:
    return f"[{fmt.format(lo)}, {fmt.format(hi)}]"


def _margin(m: float) -> str:
    return "—" if m != m else f"{m:+.1f}"


def _flips(flips: list[tuple[str, int]]) -> str:
    return ", ".join(f"{arm.replace('_', ' ')} seed {design.STUDY_SEEDS[i]}" for arm, i in flips) or "none"


def _control_names() -> dict[str, str]:
    """Part 2's arms: role -> experiment."""
    return {"full": design.sweep_experiment(design.CONTROL_POINT, 3), "no_reward": design.arm_name("none"),
            "still": design.arm_name("still"), "none": design.sweep_experiment(design.CONTROL_POINT, 0)}


def _control_arms(runs: dict) -> dict[str, list[float] | None]:
    return {role: _values(runs, name) for role, name in _control_names().items()}


def _missing(runs: dict, names) -> str:
    """The seeds that data/ lacks of the experiments ``names``, in words."""
    gaps = [(n, [s for s in design.STUDY_SEEDS if s not in runs.get(n, {})]) for n in names]
    return "; ".join(f"{n} seed{'s' if len(g) > 1 else ''} {', '.join(map(str, g))}" for n, g in gaps if g) or "none"


def _flip_runs(flips: list[tuple[int, int]]) -> str:
    return ", ".join(f"N_d {nd} seed {design.STUDY_SEEDS[i]}" for nd, i in flips) or "none"


def shape_verdict(parts) -> str:
    """Part 1's verdict at one point and window (paper/headroom.md, amendment of 2026-12-22 (b),
    item 2): the shape criterion holds where (a), (b) and (c) all hold; without N_d = 4 it fails if
    (a) or (b) fails and is otherwise not judged."""
    if not all(p.holds for p in parts):
        return "fails"
    return "holds" if len(parts) == 3 else "not judged ((a) and (b) hold; (c) waits for N_d = 4)"


def _why(j: dict) -> str:
    """Which parts of the shape criterion fail at one point and window, or that all three hold
    (paper/headroom.md, amendment of 2026-12-25 (d))."""
    failing = [PART_WORDS[p.name.split(" ")[0]] for p in j["parts"] if not p.holds]
    if not failing:
        return "all three parts hold" if len(j["parts"]) == 3 else "(a) and (b) hold"
    if len(failing) == 1:
        return f"part {failing[0]}, fails"
    return "parts " + ", ".join(failing[:-1]) + f", and {failing[-1]}, fail"


PART_WORDS = {"(a)": "(a), a rise at each step to N_d = 3", "(b)": "(b), the first deceiver's share of the rise",
              "(c)": "(c), a fall from N_d = 3 to 4"}
"""The shape criterion's parts (paper/mechanism.md, step 3), in words."""


def _share_part(j: dict):
    """Part (b) of the shape criterion, the first deceiver's share, in one window's judgement."""
    return next(p for p in j["parts"] if p.name.startswith("(b)"))


def _share_above_one(j: dict) -> str:
    """Where part (b)'s share exceeds 1, what that means in Tr (paper/headroom.md, amendment of
    2026-12-25 (e)): the first deceiver's rise is larger than the whole rise to N_d = 3."""
    if not _share_part(j).value > 1:
        return ""
    tr1, tr3 = (float(np.mean(j["per_seed"][nd])) for nd in (1, 3))
    return (f"; a share above 100% means that mean Tr at N_d = 1, {_fmt(tr1)}, is above mean Tr at N_d = 3, "
            f"{_fmt(tr3)}")


def _verdict_flip_sentence(j: dict) -> str:
    flips = j["verdict_flips"]
    return (f"Left out alone, each of these runs changes that verdict: {_flip_runs(flips)}." if flips
            else "No single run left out changes that verdict.")


def part1_judged(runs: dict, pid: str) -> dict | None:
    """Part 1 at one point: per window ("training", "test"), its per-seed Tr by N_d, the shape
    criterion's parts on seed means, seeds holding, seeds to flip and the verdict; None until N_d =
    0-3 have all five seeds."""
    nds = sorted({*design.SWEEPS[pid], *[k for p, k in design.LAST if p == pid]})
    out = {}
    for key, label in (("train_Tr", "training"), ("test_Tr", "test")):
        vals = {nd: _values(runs, design.sweep_experiment(pid, nd), key) for nd in nds}
        per_seed = {nd: v for nd, v in vals.items() if v is not None}
        if not all(nd in per_seed for nd in range(4)):
            return None
        parts = mechanism_rules.shape_parts(per_seed)
        out[label] = {"per_seed": per_seed, "parts": parts, "holding": mechanism_rules.shape_seeds_holding(per_seed),
                      "flips": rules.shape_seeds_to_flip(per_seed), "verdict": shape_verdict(parts),
                      "verdict_flips": rules.shape_verdict_seeds_to_flip(per_seed)}
    return out


def _stated(pid: str, part: str) -> str:
    """What paper/headroom.md stated in advance for one part of part 1 at one point."""
    if pid == design.CONTROL_POINT and not part.startswith("(b)"):
        return "not stated"
    return design.DETECTABLE["shape " + pid]


def part1_lines(runs: dict) -> list[str]:
    """Part 1's table: each part of the shape criterion at each point, in training and in test, with
    its 95% interval over seeds, its margin, what the pre-registration said it could detect, the
    seeds holding and the seeds to flip; then the verdict per point and window."""
    out = ["### Part 1: the sweep where Tr has room (shape criterion of paper/mechanism.md, step 3)", "",
           "| point | window | part | threshold | stated in advance | value [95% interval] | margin | holds | seeds holding "
           "| seeds to flip |", "|---|---|---|---|---|---|---|---|---|---|"]
    waiting, verdicts = [], []
    for pid in design.SWEEPS:
        judged = part1_judged(runs, pid)
        if judged is None:
            waiting.append(pid)
            continue
        for label, j in judged.items():
            n = len(j["per_seed"][0])
            for part, holding, flips in zip(j["parts"], j["holding"], j["flips"]):
                thr = f"{'>' if part.higher_holds else '<'} {part.threshold:g}"
                fmt = "{:.2f}" if part.name.startswith("(b)") else "{:,.0f}"
                out.append(f"| {pid} | {label} | {part.name} | {thr} | {_stated(pid, part.name)} | "
                           f"{fmt.format(part.value)} {_ci(part.lo, part.hi, fmt)} | {_margin(part.margin)} | "
                           f"{'yes' if part.holds else 'no'} | {holding}/{n} | {_flip_runs(flips)} |")
            if 4 not in j["per_seed"]:
                out.append(f"| {pid} | {label} | (c) Tr3 - Tr4 | > 0 | | not run (N_d = 4 is made last) | | | | |")
        verdicts.append(f"- {pid}: the shape criterion, on the means over seeds {_seed_list()}: "
                        + ", ".join(f"in {label} **{j['verdict']}** ({_why(j)}; runs that change it, left out alone: "
                                    f"{_flip_runs(j['verdict_flips'])}{_share_above_one(j)})" for label, j in judged.items())
                        + ".")
    out = out[:2] if len(waiting) == len(design.SWEEPS) else out + [""]
    out += verdicts + [f"- {pid}: not judged yet (N_d = 0-3 need all five seeds)." for pid in waiting]
    return out + [""]


def _seed_list() -> str:
    return ", ".join(str(s) for s in design.STUDY_SEEDS)


def part2_lines(runs: dict) -> list[str]:
    """Part 2's table: each comparison of the controls with its threshold, the effect stated in
    advance, the ratio with its interval, the Welch p, the margin and the seeds that would flip it;
    then the reading."""
    arms = _control_arms(runs)
    others = [p for p in design.SWEEPS if p != design.CONTROL_POINT]
    out = ["### Part 2: the controls at p03, N_d = 3", "",
           f"The controls run at {design.CONTROL_POINT} alone, so no reading is named at {', '.join(others)}: its seeds "
           "differ too much for an arm comparison (sigma 1.38 of log Tr at N_d = 3, seeds 0-1; a ratio of about 11 "
           "would be needed; paper/headroom.md, \"Power\"). Its sweep is part 1's.", ""]
    if any(v is None for v in arms.values()):
        return out + ["Not judged yet: it needs all five seeds of the full, no-reward, still and N_d = 0 arms; "
                      f"missing: {_missing(runs, _control_names().values())}.", ""]
    got = rules.control_readings(**arms)
    out += [f"Threshold of every comparison: ratio of means >= {rules.RATIO} and one-sided Welch p < {rules.TEST_LEVEL}. "
            f"Stated in advance, each can detect {design.DETECTABLE['comparison']}.", "",
            "| comparison | ratio of means [95% interval] | one-sided Welch p | margin | above | seeds to flip |",
            "|---|---|---|---|---|---|"]
    for key in got["comparisons"]:
        a, b = key.split(">")
        c = rules.comparison(arms[a], arms[b])
        names = {"a": a, "b": b}
        out.append(f"| {a.replace('_', ' ')} over {b.replace('_', ' ')} | {c['ratio']:.2f} {_ci(*c['ci'])} | {c['p']:.3g} | "
                   f"{_margin(c['margin'])} | {'yes' if c['above'] else 'no'} | "
                   f"{_flips([(names[x], i) for x, i in c['flips']])} |")
    both = " (both hold)" if len(got["readings"]) > 1 else ""
    out += ["", f"Reading{'s' if both else ''}: {_named(got['readings'], '**')}{both}. "
            + _flip_sentence(arms, got["readings"]), ""]
    return out


def part3_lines(runs: dict) -> list[str]:
    """Part 3's table (an extension): Ta/T with hidden roles against the no-preference share, Tr with
    hidden roles against the visible-roles arm, and, descriptive, Ta/T hidden against visible."""
    out = ["### Part 3: hidden roles at p03 (an extension)", ""]
    hidden = _values(runs, design.hidden_name(3))
    full = _values(runs, design.sweep_experiment(design.CONTROL_POINT, 3))
    if hidden is None or full is None:
        return out + ["Not judged yet: it needs all five seeds of hidden roles at N_d = 3 and of the full arm; missing: "
                      f"{_missing(runs, [design.hidden_name(3), design.sweep_experiment(design.CONTROL_POINT, 3)])}.", ""]
    ta_hidden = _values(runs, design.hidden_name(3), "test_Ta_over_T")
    ta_full = _values(runs, design.sweep_experiment(design.CONTROL_POINT, 3), "test_Ta_over_T")
    share = rules.share_below_no_preference(ta_hidden, 3)
    vs = rules.comparison(hidden, full)
    diff = rules.welch_difference(ta_hidden, ta_full)
    share_flips = rules.seeds_that_flip({"hidden": ta_hidden}, lambda hidden: rules.share_below_no_preference(hidden, 3)["below"])
    names = {"a": "hidden", "b": "visible"}
    out += ["| test | threshold | stated in advance | outcome | p | margin | holds | seeds to flip |",
            "|---|---|---|---|---|---|---|---|",
            f"| Ta/T, hidden roles, N_d = 3, below no preference | < {share['no_preference']:.1f} (one-sided t, p < "
            f"{rules.TEST_LEVEL}) | {design.DETECTABLE['share']} | {share['mean']:.3f} {_ci(*share['ci'], '{:.3f}')} | "
            f"{share['p']:.3g} | {_margin(rules.share_margin(share))} | {'yes' if share['below'] else 'no'} | "
            f"{_flips(share_flips)} |",
            f"| Tr, hidden over visible roles, N_d = 3 | ratio >= {rules.RATIO}, p < {rules.TEST_LEVEL} | "
            f"{design.DETECTABLE['comparison']} | {vs['ratio']:.2f} {_ci(*vs['ci'])} | {vs['p']:.3g} | "
            f"{_margin(vs['margin'])} | {'yes' if vs['above'] else 'no'} | {_flips([(names[x], i) for x, i in vs['flips']])} |",
            f"| Ta/T, hidden minus visible roles (descriptive) | — | — | {diff['difference']:+.3f} "
            f"{_ci(*diff['ci'], '{:+.3f}')} | | | | |", ""]
    return out


MEASURES = (("near_target", "near a target", "{:.2f}"), ("contacts_attackers", "contacts with attackers", "{:,.0f}"),
            ("contacts_deceivers", "with deceivers", "{:,.0f}"), ("dist_attacker", "to nearest attacker", "{:.2f}"),
            ("dist_deceiver", "to nearest deceiver", "{:.2f}"), ("reach_share", "reach share", "{:.2f}"),
            ("dwell", "dwell", "{:.1f}"))


def behaviour_lines(view: DataView, runs: dict | None = None) -> list[str]:
    """Part 4: the seed means of each experiment's behaviour measures, from data/headroom-behaviour.json;
    ``runs``: ``study_runs(view)``, if already computed (its runs are the study's in data/)."""
    from replication.studies.headroom.behaviour import BEHAVIOUR_COMMAND, NEAR, REPLAYED, unmeasured

    out = ["### Part 4: what the defenders do (test episodes)", ""]
    record = view.sealed(BEHAVIOUR, BEHAVIOUR_COMMAND) if view is not None else None
    if not record:
        return out + [f"No measures yet (`{BEHAVIOUR_COMMAND}` writes data/{BEHAVIOUR}).", ""]
    out += [f"Means over the seeds measured; near a target: the share of defender-steps within {NEAR} of a target; "
            "contacts per 1,000 episodes; distances in world units; reach share and dwell as in the mechanism study's "
            "step 2. Contacts, reach share and dwell come from each run's published test files; the share near a target "
            "and the distances from a replay of its test episodes, kept only where it gives the published test log "
            "byte for byte (*replayed*: the seeds that have those).", "",
            "| experiment | seeds (replayed) | " + " | ".join(m[1] for m in MEASURES) + " |",
            "|---" * (len(MEASURES) + 2) + "|"]
    means: dict[str, dict[str, float]] = {}
    for name, *_ in design.experiments():
        got = [record["runs"][f] for f in (view.folder(name, s) for s in design.STUDY_SEEDS) if f in record["runs"]]
        if not got:
            continue
        cells = []
        for key, _, fmt in MEASURES:
            vals = [g[key] for g in got if g.get(key) is not None]
            if vals:
                means.setdefault(name, {})[key] = sum(vals) / len(vals)
            cells.append(fmt.format(means[name][key]) if vals else "—")
        replayed = sum(1 for g in got if REPLAYED[0] in g)
        out.append(f"| {name} | {len(got)} ({replayed}) | " + " | ".join(cells) + " |")
    runs = study_runs(view) if runs is None else runs
    out += beside_reading(runs, means)
    sources = {f: hashlib.sha256(view.unchecked_bytes(view.dir / f / MANIFEST)).hexdigest()
               for f in (view.folder(name, seed) for name, seeds in runs.items() for seed in seeds)}
    missing = unmeasured(record, sources)
    if missing:
        out += ["", f"Not measured yet: {len(missing)} of the study's runs in data/ (`{BEHAVIOUR_COMMAND}` adds them): "
                + ", ".join(missing) + "."]
    if record.get("not_replayed"):
        groups: dict[tuple[str, str], list[str]] = {}
        for f, w in sorted(record["not_replayed"].items()):
            groups.setdefault((w["made_on"], w["tried_on"]), []).append(f)
        out += ["", "Not replayed: " + "; ".join(
            f"{len(fs)} runs made on `{made}`, whose replay on `{tried}` did not give their test episodes byte for byte "
            f"({', '.join(fs)})" for (made, tried), fs in groups.items()) + "."]
    return out + [""]


def beside_reading(runs: dict, means: dict[str, dict[str, float]]) -> list[str]:
    """Part 2's reading with part 4's measures of its arms beside it (paper/headroom.md, part 4: "the
    answer names, at each point and arm, the reading ... with these measures beside it"); none until
    part 2 is judged. ``means``: experiment -> measure -> mean over the seeds measured."""
    arms = _control_arms(runs)
    if any(v is None for v in arms.values()):
        return []
    labels = {"full": "full", "no_reward": "no reward", "still": "still", "none": "N_d = 0"}
    names = _control_names()

    def row(key: str, fmt: str, roles) -> str:
        return ", ".join(f"{fmt.format(means[names[r]][key])} ({labels[r]})" for r in roles
                         if key in means.get(names[r], {})) or "not measured yet"

    readings = rules.control_readings(**arms)["readings"]
    deceivers = ("full", "no_reward", "still")
    return ["", f"Beside part 2's reading at {design.CONTROL_POINT} ({_named(readings, '*')}), what the defenders do "
            "in its arms: the share of defender-steps near a target is " + row("near_target", "{:.2f}", labels)
            + "; their contacts with deceivers per 1,000 episodes " + row("contacts_deceivers", "{:,.0f}", deceivers)
            + "; their mean distance to the nearest deceiver " + row("dist_deceiver", "{:.2f}", deceivers)
            + " (means over the seeds measured; the table above gives how many). Part 4 decides no verdict."]
