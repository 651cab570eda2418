"""The headroom study's section of REPORT.md: what data/ holds of it, and each pre-registered test
once all of its runs have landed (paper/headroom.md; rules in ``rules``).

Its runs are read by ``read.study_runs``, through the one DataView the report builder gives.
"""

from __future__ import annotations

from replication.dataview import DataView
from replication.runfiles import BEHAVIOUR
from replication.studies.headroom import design, rules
from replication.studies.headroom.read import study_runs

NAME = "headroom"


def brief(view: DataView) -> list[str]:
    """The study's answer for the first screen of README.md and REPORT.md (it follows the sentence on
    the p14 ablation, so it may start in lower case): none until its answer is in (part 1 needs every
    run)."""
    return []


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
    planned = sum(len(design.STUDY_SEEDS) for _ in design.experiments())
    have = sum(len(v) for v in runs.values())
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
    out += ["### Part 1: the sweep where Tr has room (shape criterion of paper/mechanism.md, step 3)", ""]
    for pid, nds in design.SWEEPS.items():
        nds = sorted({*nds, *[k for p, k in design.LAST if p == pid]})
        means = {}
        for key in ("train_Tr", "test_Tr"):
            vals = {nd: _values(runs, design.sweep_experiment(pid, nd), key) for nd in nds}
            means[key] = {nd: sum(v) / len(v) for nd, v in vals.items() if v is not None}
        if not all(nd in means["test_Tr"] for nd in range(4)):
            out.append(f"- {pid}: not judged yet (N_d = 0-3 need all five seeds).")
            continue
        for key, label in (("train_Tr", "training"), ("test_Tr", "test")):
            m = means[key]
            share = rules.first_deceiver_share(m)
            falls = f"Tr4 {'<' if m[4] < m[3] else '>='} Tr3" if 4 in m else "N_d = 4 not in data/"
            out.append(f"- {pid}, {label}: Tr by N_d " + ", ".join(_fmt(m[k]) for k in sorted(m))
                       + f"; rises at each step: {'yes' if m[0] < m[1] < m[2] < m[3] else 'no'}; first deceiver's share "
                       f"of the rise {share:.2f} (graded if < 0.5); {falls}.")
    out.append("")
    arms = {"full": _values(runs, design.sweep_experiment(design.CONTROL_POINT, 3)), "no_reward": _values(runs, design.arm_name("none")),
            "still": _values(runs, design.arm_name("still")), "none": _values(runs, design.sweep_experiment(design.CONTROL_POINT, 0))}
    out += ["### Part 2: the controls at p03, N_d = 3", ""]
    if any(v is None for v in arms.values()):
        out += ["Not judged yet: it needs all five seeds of the full, no-reward, still and N_d = 0 arms.", ""]
    else:
        got = rules.control_readings(**arms)
        flips = rules.seeds_that_flip(arms, lambda **a: rules.control_readings(**a)["readings"])
        out += ["| comparison | ratio of means | one-sided Welch p | above |", "|---|---|---|---|"]
        out += [f"| {k.replace('>', ' over ')} | {c['ratio']:.2f} | {c['p']:.3g} | {'yes' if c['above'] else 'no'} |"
                for k, c in got["comparisons"].items()]
        out += ["", f"Reading: **{', '.join(got['readings']) or 'no reading'}**; "
                + (f"one seed changes it: {', '.join(f'{a} seed {i}' for a, i in flips)}." if flips
                   else "no single seed changes it."), ""]
    hidden = {nd: _values(runs, design.hidden_name(nd)) for nd in design.HIDDEN_NDS}
    out += ["### Part 3: hidden roles at p03 (an extension)", ""]
    if hidden[3] is None or arms["full"] is None:
        out += ["Not judged yet: it needs all five seeds of hidden roles at N_d = 3 and of the full arm.", ""]
    else:
        share = rules.share_below_no_preference(_values(runs, design.hidden_name(3), "test_Ta_over_T"), 3)
        vs = rules.above(hidden[3], arms["full"])
        out += [f"- Ta/T with hidden roles at N_d = 3: {share['mean']:.3f} [{share['ci'][0]:.3f}, {share['ci'][1]:.3f}] "
                f"against {share['no_preference']:.1f} with no preference (one-sided p {share['p']:.3g}): "
                f"{'below' if share['below'] else 'not below'}.",
                f"- Tr with hidden roles over Tr with roles visible (N_d = 3): ratio {vs['ratio']:.2f}, p {vs['p']:.3g}: "
                f"{'above' if vs['above'] else 'not above'}.", ""]
    out += behaviour_lines(view)
    return out


MEASURES = (("near_target", "near a target", "{:.2f}"), ("contacts_attackers", "contacts with attackers", "{:,.0f}"),
            ("contacts_deceivers", "with deceivers", "{:,.0f}"), ("dist_attacker", "to nearest attacker", "{:.2f}"),
            ("dist_deceiver", "to nearest deceiver", "{:.2f}"), ("reach_share", "reach share", "{:.2f}"),
            ("dwell", "dwell", "{:.1f}"))


def behaviour_lines(view: DataView) -> list[str]:
    """Part 4: the seed means of each experiment's behaviour measures, from data/headroom-behaviour.json."""
    from replication.studies.headroom.behaviour import BEHAVIOUR_COMMAND, NEAR

    out = ["### Part 4: what the defenders do (test episodes)", ""]
    record = view.sealed(BEHAVIOUR, BEHAVIOUR_COMMAND) if view is not None else None
    if not record:
        return out + [f"No measures yet (`{BEHAVIOUR_COMMAND}` writes data/{BEHAVIOUR}).", ""]
    out += [f"Means over the seeds measured; near a target: the share of defender-steps within {NEAR} of a target; "
            "contacts per 1,000 episodes; distances in world units; reach share and dwell as in the mechanism study's "
            "step 2.", "", "| experiment | seeds | " + " | ".join(m[1] for m in MEASURES) + " |",
            "|---" * (len(MEASURES) + 2) + "|"]
    for name, *_ in design.experiments():
        got = [record["runs"][f] for f in (view.folder(name, s) for s in design.STUDY_SEEDS) if f in record["runs"]]
        if not got:
            continue
        cells = []
        for key, _, fmt in MEASURES:
            vals = [g[key] for g in got if g.get(key) is not None]
            cells.append(fmt.format(sum(vals) / len(vals)) if vals else "—")
        out.append(f"| {name} | {len(got)} | " + " | ".join(cells) + " |")
    if record.get("not_replayed"):
        out += ["", f"Not measured: {len(record['not_replayed'])} runs made on another numeric platform, where alone a "
                "replay reproduces their test episodes: " + ", ".join(sorted(record["not_replayed"])) + "."]
    return out + [""]
