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
# directly: it needs the share to grow at each step, to stay below 0.5 at N_d = 1 (dash-dotted) and
# to fall below 1 at N_d = 4. A sweep with no rise to N_d = 3 has no such share and is left out
# of the bottom row. The paper is drawn in black, dashed, with hollow diamonds; every sweep of ours
# in a colour of its own (the archive's constants, p12, in orange).

# %%
fig, axes = plt.subplots(2, 2, figsize=(11, 7.8), sharex=True, sharey="row", height_ratios=(1.25, 1))
colours = ["tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:brown"]  # per sweep, p12 first
PAPER_STYLE = dict(marker="D", ls="--", color="k", mfc="white", mec="k", mew=1.4, lw=1.5, ms=6, zorder=3)
for col, split, what in zip(range(2), ("train", "test"), ("last 1,000 training episodes (Table 1)", "1,000 test episodes (Table 2)")):
    ax, rel = axes[0, col], axes[1, col]
    paper = [PAPER[split][k] for k in range(5)]
    ax.plot(range(5), paper, label="paper (reported)", **PAPER_STYLE)
    rel.plot(range(5), mechanism_rules.rise_shares(paper), **PAPER_STYLE)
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
    rel.axhline(mechanism_rules.FIRST_SHARE_MAX, ls="-.", color="0.4", lw=1, label="the criterion's limit at N_d = 1")
    rel.axhline(1.0, ls=":", color="0.6", lw=1, label="share 1: the level at N_d = 3")
    rel.set_xticks(range(5))
    rel.set_xlabel("deceivers N_d")
axes[0, 0].set_ylabel("Tr per 1,000 episodes")
axes[1, 0].set_ylabel("share of the rise from N_d = 0 to 3")
handles, labels = (a + b for a, b in zip(axes[0, 0].get_legend_handles_labels(), axes[1, 0].get_legend_handles_labels()))
fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.01), ncol=3,
           fontsize=8, frameon=False)  # below the panels, clear of every sweep's points and lines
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
# points at the same c' + c'' are set side by side (by b, then in list order); grey crosses, in a
# row of their own that is drawn only while some are: runs missing. The legend says all of this.

# %%
rows = mechanism_read.step1_rows(DATA_DIR)
fig, ax = plt.subplots(figsize=(8, 4.5))
markers = {-0.05: "s", -0.3: "o", -1.0: "^"}
offset = {-0.05: -0.45, -0.3: 0.0, -1.0: 0.45}  # points that share c' + c'' side by side, by b
colour = {True: "tab:red", False: "tab:blue"}
# test Tr3/Tr0 per point and seed, where both runs of the seed exist (pairs: tr0, te0, tr3, te3)
RATIO = {r["point"]: {s: sensitivity_rules.tr_ratio(p[3].Tr, p[1].Tr) for s, p in r["pairs"].items() if p is not None} for r in rows}
MISSING = [r for r in rows if len(RATIO[r["point"]]) < len(r["pairs"])]  # drawn as grey crosses in a row of their own
VALUES = [v for by in RATIO.values() for v in by.values()]
DATA_LO = min(0.8, min(VALUES, default=1.0) / 1.5)  # room below the lowest ratio for its label
MISSING_Y = DATA_LO / 1.4  # the "runs missing" row, below every ratio; only drawn when a run is missing
YLIM = (MISSING_Y / 1.7 if MISSING else DATA_LO, max(12.0, 1.6 * max(VALUES, default=1.0)))  # room for labels
YTICKS = [2.0 ** k for k in range(int(np.ceil(np.log2(DATA_LO))), int(np.log2(YLIM[1])) + 1)]


def side_by_side(x, used, step=0.3):
    """``x`` moved right in steps until it is ``step`` from every place in ``used`` (then added to it)."""
    while any(abs(x - m) < step for m in used):
        x += step
    used.append(x)
    return x


missing_x, drawn_x = [], []  # places taken by points with runs missing, and by points drawn
to_label = []  # (text, {seed: (x, y)}) of each point drawn
for r in rows:
    x = r["c_prime"] + r["c_dprime"] + offset[r["b"]] + (0.9 if r["secondary"] else 0.0)
    c = colour[bool(r["predicted"])]
    ys = RATIO[r["point"]]
    if r in MISSING:
        x = side_by_side(x, missing_x)
        ax.scatter(x, MISSING_Y, marker="x", color="0.6", s=20)
        ax.annotate(r["point"], (x, MISSING_Y), xytext=(0, -8), textcoords="offset points", fontsize=7, color="0.5",
                    rotation=90, ha="center", va="top")
        continue
    x = side_by_side(x, drawn_x)  # e.g. p08 and p14: the same c' + c'' and b
    xs = {s: x + (s - 0.5) * 0.15 for s in ys}
    ax.plot(list(xs.values()), list(ys.values()), color=c, lw=0.6, alpha=0.6)
    for s in ys:
        ax.scatter(xs[s], ys[s], marker=markers[r["b"]], facecolors=c if r["criterion"] else "none", edgecolors=c, s=40)
    to_label.append((r["point"] + ("" if r["agrees"] else " (disagrees)"), {s: (xs[s], ys[s]) for s in ys}))
ax.axhline(sensitivity_design.TR_RATIO_MIN, ls="--", color="0.4", lw=1)
ax.axvline(0.0, ls=":", color="0.6", lw=1)
ax.set_yscale("log")
ax.set_yticks([MISSING_Y, *YTICKS] if MISSING else YTICKS)
ax.set_yticklabels((["runs\nmissing"] if MISSING else []) + [f"{v:g}" for v in YTICKS])
ax.set_ylim(*YLIM)
ax.set_xlim(ax.get_xlim())  # fixed before the labels are placed in display units

# Labels: each point's name beside it, at the first of these places that clears every label and
# marker drawn so far and stays inside the axes: above, below, right, left, then diagonally; else
# moved away from it (up or down) in steps of one line, with a thin line to the point.
renderer = fig.canvas.get_renderer()
pt = fig.dpi / 72.0  # display units per point
mark_boxes = [(*ax.transData.transform(xy), 0.5 * np.sqrt(40) * pt) for _, by in to_label for xy in by.values()]  # s=40
placed, frame = [], ax.get_window_extent(renderer)


def clear(box):
    if box.x0 < frame.x0 or box.x1 > frame.x1 or box.y0 < frame.y0 or box.y1 > frame.y1:
        return False
    if any(box.overlaps(b) for b in placed):
        return False
    return not any(box.x0 - r < x < box.x1 + r and box.y0 - r < y < box.y1 + r for x, y, r in mark_boxes)


for text, by in to_label:
    top = max(by.values(), key=lambda xy: xy[1])
    low = min(by.values(), key=lambda xy: xy[1])
    right = max(by.values(), key=lambda xy: xy[0])
    left = min(by.values(), key=lambda xy: xy[0])
    tries = [(top, (0, 5), "center", "bottom", False), (low, (0, -5), "center", "top", False),
             (right, (6, 0), "left", "center", False), (left, (-6, 0), "right", "center", False),
             (top, (4, 4), "left", "bottom", False), (top, (-4, 4), "right", "bottom", False),
             (low, (4, -4), "left", "top", False), (low, (-4, -4), "right", "top", False)]
    tries += [t for k in range(1, 8) for t in ((top, (0, 5 + 9 * k), "center", "bottom", True),
                                              (low, (0, -5 - 9 * k), "center", "top", True))]
    for xy, off, ha, va, lead in tries:
        kw = dict(xytext=off, textcoords="offset points", fontsize=7, ha=ha, va=va)
        a = ax.annotate(text, xy, **kw)
        box = a.get_window_extent(renderer).padded(1.0 * pt)
        a.remove()
        if clear(box) or (xy, off, ha, va, lead) == tries[-1]:
            placed.append(box)
            if lead:  # the same text, with a thin line to its point
                kw["arrowprops"] = dict(arrowstyle="-", color="0.5", lw=0.5, shrinkA=0, shrinkB=3)
            ax.annotate(text, xy, **kw)
            break

ax.set_xlabel("c' + c''  (a step on a target pays c'; one interception costs c''); secondary points shifted right")
ax.set_ylabel("test Tr3 / Tr0 (seeds 0 and 1)")
Line = plt.Line2D
handles = [Line([], [], marker=m, ls="", color="0.3", label=f"b = {b:g}") for b, m in markers.items()]
handles += [Line([], [], marker="o", ls="", color=colour[v], label=f"predicted to {'hold' if v else 'fail'}")
            for v in (True, False)]
handles += [Line([], [], marker="o", ls="", color="0.3", label="filled: criterion holds"),
            Line([], [], marker="o", ls="", mfc="none", mec="0.3", label="hollow: criterion fails"),
            Line([], [], color="0.3", lw=0.6, label="thin line: a point's two seeds"),
            Line([], [], ls="--", color="0.4", lw=1, label=f"criterion: Tr3/Tr0 = {sensitivity_design.TR_RATIO_MIN:g}"),
            Line([], [], ls="", label="(disagrees): not as predicted")]
if MISSING:
    handles.append(Line([], [], marker="x", ls="", color="0.6", label="runs missing"))
ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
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
ARM_COLOURS = ["0.45", "tab:blue", "tab:green", "tab:purple", "tab:brown"]  # per arm
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for ax, (what, get) in zip(axes, (("Tr per 1,000 test episodes", lambda c: c.Tr), ("Ta/T (test)", lambda c: c.ta_over_t))):
    for i, (arm, by_seed) in enumerate(counts.items()):
        vals = [get(c) for c in by_seed.values() if not (arm == "no deceivers" and what.startswith("Ta"))]
        if not vals:
            continue
        m, lo, hi = mean_ci(vals)
        ax.bar(i, m, color=ARM_COLOURS[i % len(ARM_COLOURS)], alpha=0.35)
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
