# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # What raises Tr: the mechanism and ablation study
#
# The pre-registered study of `paper/mechanism.md`, read from `data/` by
# `replication.studies.mechanism`. Counts per 1,000 episodes. Four figures: the deceiver sweeps
# beside the paper's Tables 1-2; Tr split into reach share and dwell; step 1's test of the
# mechanism (c' + c'' <= 0); the ablation at p14 across seeds. Dots are seeds; bars or bands are
# 95% bootstrap intervals of the mean over seeds (`scipy.stats.bootstrap`, as in the report).

# %%
import matplotlib.pyplot as plt
import numpy as np

from replication import plotting as P
from replication.aggregate import interval
from replication.paper import table_tr as paper_sweep_tr
from replication.studies.mechanism import design as mechanism_design
from replication.studies.mechanism import read as mechanism_read
from replication.studies.mechanism import rules as mechanism_rules
from replication.studies.sensitivity import design as sensitivity_design
from replication.studies.sensitivity import rules as sensitivity_rules

P.style()
DATA_DIR, RESULTS_DIR = P.params()
PAPER = paper_sweep_tr()
SWEEPS = {pid: mechanism_read.sweep_frame(DATA_DIR, pid) for pid in mechanism_read.sweep_points()}
NAMES = {None: "archive's constants (p12), seed 0"}


def name(pid):
    return NAMES.get(pid) or f"{pid}, seeds {', '.join(map(str, mechanism_read.sweep_seeds(pid)))}"


def mean_ci(values):
    values = list(values)
    lo, hi = interval(values) if len(values) > 1 else (values[0], values[0])
    return float(np.mean(values)), lo, hi


# %% [markdown]
# ## The deceiver sweeps beside the paper's
#
# The paper's Tr grows at each step to N_d = 3 and falls at 4 (its Tables 1 and 2). A step at the
# first deceiver to a level that stays flat is a different shape, whatever its Tr3/Tr0. The top
# row gives Tr itself; the bottom row puts every sweep on one scale, the share of its rise from
# N_d = 0 to 3 (seed means): 0 at N_d = 0, 1 at N_d = 3. The shape criterion (step 3) reads it
# directly: it needs the share to grow at each step, to stay below 0.5 at N_d = 1 (dashed) and
# to fall below 1 at N_d = 4. A sweep with no rise to N_d = 3 has no such share and is left out
# of the bottom row.

# %%
fig, axes = plt.subplots(2, 2, figsize=(11, 7.8), sharex=True, sharey="row", height_ratios=(1.25, 1))
colours = ["0.45", "tab:blue", "tab:green", "tab:purple", "tab:brown"]
for col, split, what in zip(range(2), ("train", "test"), ("last 1,000 training episodes (Table 1)", "1,000 test episodes (Table 2)")):
    ax, rel = axes[0, col], axes[1, col]
    paper = [PAPER[split][k] for k in range(5)]
    ax.plot(range(5), paper, "D-", color=P.PAPER_COLOUR, label="paper (reported)")
    rel.plot(range(5), mechanism_rules.rise_shares(paper), "D-", color=P.PAPER_COLOUR)
    for colour, (pid, frame) in zip(colours, SWEEPS.items()):
        if not len(frame) or frame["N_d"].nunique() < 5:
            continue
        stats = [mean_ci(frame.loc[frame["N_d"] == k, f"Tr_{split}"]) for k in range(5)]
        m = [s[0] for s in stats]
        ax.errorbar(np.arange(5) + 0.04, m, yerr=[[s[0] - s[1] for s in stats], [s[2] - s[0] for s in stats]],
                    fmt="o-", color=colour, capsize=3, label=name(pid))
        ax.scatter(frame["N_d"] + 0.12, frame[f"Tr_{split}"], s=9, color=colour, alpha=0.5)
        if m[3] > m[0]:
            rel.plot(np.arange(5) + 0.04, mechanism_rules.rise_shares(m), "o-", color=colour)
    ax.set_title(what, fontsize=10)
    rel.axhline(mechanism_rules.FIRST_SHARE_MAX, ls="--", color="0.4", lw=1)
    rel.annotate("the criterion's limit at N_d = 1", (0.0, mechanism_rules.FIRST_SHARE_MAX), xytext=(2, 3),
                 textcoords="offset points", fontsize=7, color="0.35")
    rel.axhline(1.0, ls=":", color="0.6", lw=1)
    rel.set_xticks(range(5))
    rel.set_xlabel("deceivers N_d")
axes[0, 0].set_ylabel("Tr per 1,000 episodes")
axes[1, 0].set_ylabel("share of the rise from N_d = 0 to 3")
fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", bbox_to_anchor=(0.5, 0.01), ncol=3,
           fontsize=8, frameon=False)  # below the panels, clear of every sweep's points
fig.suptitle("Tr by number of deceivers: mean over seeds with 95% interval (dots: seeds)", fontsize=11)
P.savefig(fig, RESULTS_DIR, "mechanism_sweeps");

# %% [markdown]
# ## Tr as reach share x dwell (test episodes)
#
# Tr per 1,000 episodes = 1,000 x (share of episodes in which an attacker reaches a target) x
# (mean Tr in those episodes). The left panel says whether attackers get through at all, the
# right how long they stay once there.

# %%
fig, axes = plt.subplots(1, 3, figsize=(14, 4))
for colour, (pid, frame) in zip(colours, SWEEPS.items()):
    if not len(frame):
        continue
    for ax, col in zip(axes, ("reach_share", "first_step", "dwell")):
        stats = [mean_ci(frame.loc[frame["N_d"] == k, col]) for k in sorted(frame["N_d"].unique())]
        ks = sorted(frame["N_d"].unique())
        ax.errorbar(np.array(ks) + 0.04, [s[0] for s in stats], yerr=[[s[0] - s[1] for s in stats], [s[2] - s[0] for s in stats]],
                    fmt="o-", color=colour, capsize=3, label=name(pid))
        ax.scatter(frame["N_d"] + 0.12, frame[col], s=9, color=colour, alpha=0.5)
for ax, title in zip(axes, ("share of episodes with attacker-target contact", "first step of contact (of 25)",
                            "dwell: Tr per reaching episode")):
    ax.set_title(title, fontsize=10)
    ax.set_xticks(range(5))
    ax.set_xlabel("deceivers N_d")
axes[0].legend(fontsize=8)
P.savefig(fig, RESULTS_DIR, "mechanism_decomposition");

# %% [markdown]
# ## Step 1: does c' + c'' <= 0 predict the pattern?
#
# Tr3/Tr0 in the test episodes per point and seed, against c' + c''. The stage-2 criterion needs
# at least 2 (dashed line) at every seed, in training too, with Ta/T at N_d = 3 at most 0.6.
# Colour: the prediction (red: the criterion should hold, c' + c'' <= 0; blue: it should fail).
# Filled markers: the criterion holds at the point; open: it fails; a point agrees with the
# prediction when it is red and filled, or blue and open. A thin line joins a point's two seeds;
# points at the same c' + c'' are set side by side (by b, then in list order); grey crosses: runs
# missing.

# %%
rows = mechanism_read.step1_rows(DATA_DIR)
fig, ax = plt.subplots(figsize=(8, 4.5))
markers = {-0.05: "s", -0.3: "o", -1.0: "^"}
offset = {-0.05: -0.45, -0.3: 0.0, -1.0: 0.45}  # points that share c' + c'' side by side, by b
colour = {True: "tab:red", False: "tab:blue"}
# test Tr3/Tr0 per point and seed, where both runs of the seed exist (pairs: tr0, te0, tr3, te3)
RATIO = {r["point"]: {s: sensitivity_rules.tr_ratio(p[3].Tr, p[1].Tr) for s, p in r["pairs"].items() if p is not None} for r in rows}
YLIM = (0.3, max(12.0, 1.6 * max((v for by in RATIO.values() for v in by.values()), default=1.0)))  # room for labels
YTICKS = [2.0 ** k for k in range(int(np.log2(YLIM[1])) + 1)]
placed = []  # (x centre, half-width in x, log10 y) of the labels drawn so far
# One point of the figure in data units (x, decades of y), for telling whether two labels overlap.
PT_X, PT_Y = 17.0 / (8 * 72 * 0.8), np.log10(YLIM[1] / YLIM[0]) / (4.5 * 72 * 0.8)


def label(text, x, y, **kw):
    """A point's label above it, raised in steps of one line until it clears every label drawn so far."""
    half, off = 2.0 * len(text) * PT_X, 6
    while any(abs(x - a) < half + h and abs(np.log10(y) + off * PT_Y - b) < 9 * PT_Y for a, h, b in placed):
        off += 9
    placed.append((x, half, np.log10(y) + off * PT_Y))
    ax.annotate(text, (x, y), xytext=(0, off), textcoords="offset points", fontsize=7, ha="center", **kw)


def side_by_side(x, used, step=0.3):
    """``x`` moved right in steps until it is ``step`` from every place in ``used`` (then added to it)."""
    while any(abs(x - m) < step for m in used):
        x += step
    used.append(x)
    return x


missing_x, drawn_x = [], []  # places taken by points with runs missing, and by points drawn
for r in rows:
    x = r["c_prime"] + r["c_dprime"] + offset[r["b"]] + (0.9 if r["secondary"] else 0.0)
    c = colour[bool(r["predicted"])]
    ys = RATIO[r["point"]]
    if len(ys) < len(r["pairs"]):
        x = side_by_side(x, missing_x)
        ax.scatter(x, 0.5, marker="x", color="0.6", s=20)
        ax.annotate(r["point"], (x, 0.5), xytext=(0, -8), textcoords="offset points", fontsize=7, color="0.5",
                    rotation=90, ha="center", va="top")
        continue
    x = side_by_side(x, drawn_x)  # e.g. p08 and p14: the same c' + c'' and b
    xs = {s: x + (s - 0.5) * 0.15 for s in ys}
    ax.plot(list(xs.values()), list(ys.values()), color=c, lw=0.6, alpha=0.6)
    for s in ys:
        ax.scatter(xs[s], ys[s], marker=markers[r["b"]], facecolors=c if r["criterion"] else "none", edgecolors=c, s=40)
    top = max(ys, key=ys.get)
    label(r["point"] + ("" if r["agrees"] else " (disagrees)"), xs[top], ys[top])
ax.axhline(sensitivity_design.TR_RATIO_MIN, ls="--", color="0.4", lw=1)
ax.axvline(0.0, ls=":", color="0.6", lw=1)
ax.set_yscale("log")
ax.set_yticks([0.5, *YTICKS])
ax.set_yticklabels(["runs\nmissing", *(f"{v:g}" for v in YTICKS)])
ax.set_ylim(*YLIM)
ax.set_xlabel("c' + c''  (a step on a target pays c'; one interception costs c''); secondary points shifted right")
ax.set_ylabel("test Tr3 / Tr0 (seeds 0 and 1)")
handles = [plt.Line2D([], [], marker=m, ls="", color="0.3", label=f"b = {b:g}") for b, m in markers.items()]
handles += [plt.Line2D([], [], marker="o", ls="", color=colour[v], label=f"predicted to {'hold' if v else 'fail'}")
            for v in (True, False)]
ax.legend(handles=handles, fontsize=8, loc="upper right")
verdict, k, n = mechanism_rules.mechanism_verdict(rows)
ax.set_title(f"Step 1: mechanism {verdict} ({k} of {n} reward-only points agree)", fontsize=10)
P.savefig(fig, RESULTS_DIR, "mechanism_step1");

# %% [markdown]
# ## Step 4: the ablation at p14 across seeds
#
# Test Tr and Ta/T for N_d = 3 with the deception reward, deceivers without reward, deceivers that
# only evade, and no deceivers. If deception did more than add bodies, the deception arm would
# beat the no-reward arm on Tr (by 1.5 x) and on Ta/T (by 0.1 lower).

# %%
counts = mechanism_read.ablation_counts(DATA_DIR)
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for ax, (what, get) in zip(axes, (("Tr per 1,000 test episodes", lambda c: c.Tr), ("Ta/T (test)", lambda c: c.ta_over_t))):
    for i, (arm, by_seed) in enumerate(counts.items()):
        vals = [get(c) for c in by_seed.values() if not (arm == "no deceivers" and what.startswith("Ta"))]
        if not vals:
            continue
        m, lo, hi = mean_ci(vals)
        ax.bar(i, m, color=colours[i % len(colours)], alpha=0.35)
        ax.errorbar(i, m, yerr=[[m - lo], [hi - m]], color="k", capsize=4)
        ax.scatter(i + 0.12 + 0.05 * np.arange(len(vals)), vals, s=12, color="k")
    ax.set_xticks(range(len(counts)))
    ax.set_xticklabels([f"{a}\n({len(b)} seeds)" for a, b in counts.items()], fontsize=8)
    ax.set_title(what, fontsize=10)
verdict, parts, seeds = mechanism_rules.ablation_verdict(counts)
fig.suptitle(f"Ablation at {mechanism_design.ABLATION_POINT}, N_d = 3: "
             + (verdict if verdict else "waiting for the no-reward arm at seeds 1-4"),
             fontsize=11)
P.savefig(fig, RESULTS_DIR, "mechanism_ablation");
