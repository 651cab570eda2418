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
# # Sensitivity study: which unstated constants decide the central claim
#
# The pre-registered design (`paper/sensitivity.md`): every point at N_d = 0 and N_d = 3, screened
# at 25,000 episodes with seeds 0 and 1 (`data/sensitivity/screen-*`). Counts per 1,000 episodes
# over the last 2,000 training episodes. Each cell shows the mean over the seeds done, and the
# range across seeds; grey cells are not run yet. The paper's values are marked on the colour bars.

# %%
import matplotlib.pyplot as plt
import numpy as np

from replication import plotting as P
from replication.paper import reference_counts as paper_reference
from replication.studies.sensitivity import design as sensitivity_design
from replication.studies.sensitivity import read as sensitivity_read
from replication.studies.sensitivity import report as sensitivity_report

P.style()
DATA_DIR, RESULTS_DIR = P.params()
table = sensitivity_read.screen_table(DATA_DIR)
paper = paper_reference()
print(f"{table['point'].nunique() if len(table) else 0} of {len(sensitivity_design.POINTS)} points screened at one seed or more")

# %% [markdown]
# ## The factorial: (c', c'') against b, and the one-factor variations of p05

# %%
FACTORIAL = [p for p in sensitivity_design.POINTS[:18]]
ROWS = sorted({(p.label.split(" b=")[0]) for p in FACTORIAL}, key=lambda r: [p.label.split(" b=")[0] for p in FACTORIAL].index(r))
COLS = ["b=-0.05", "b=-0.3", "b=-1"]
OAT = [sensitivity_design.BASE_POINT] + [p.id for p in sensitivity_design.POINTS[18:]]
PANELS = [("Tr0", "Tr at N_d = 0", paper[("train", 0)]["Tr"], "viridis", 0),
          ("Tr3", "Tr at N_d = 3", paper[("train", 3)]["Tr"], "viridis", 0),
          ("ratio", "Tr(N_d=3) / Tr(N_d=0)", paper[("train", 3)]["Tr"] / paper[("train", 0)]["Tr"], "magma", 2),
          ("TaT3", "Ta/T at N_d = 3", paper[("train", 3)]["Ta"] / paper[("train", 3)]["T"], "cividis", 2)]


def cell(pid, col):
    g = table[table["point"] == pid] if len(table) else table
    if not len(g):
        return np.nan, ""
    v = g[col]
    rng = f"\n{v.min():,.{2 if col in ('ratio', 'TaT3') else 0}f}-{v.max():,.{2 if col in ('ratio', 'TaT3') else 0}f}" if len(v) > 1 else ""
    return float(v.mean()), rng


fig, axes = plt.subplots(2, 4, figsize=(17, 8.5), gridspec_kw={"height_ratios": [6, 4]})
for k, (col, title, ref, cmap, digits) in enumerate(PANELS):
    ax = axes[0, k]
    grid = np.full((len(ROWS), len(COLS)), np.nan)
    for p in FACTORIAL:
        r, c = ROWS.index(p.label.split(" b=")[0]), COLS.index("b=" + p.label.split(" b=")[1])
        grid[r, c], spread = cell(p.id, col)
        text = "not run" if np.isnan(grid[r, c]) else f"{p.id}\n{grid[r, c]:,.{digits}f}{spread}"
        ax.text(c, r, text, ha="center", va="center", fontsize=7.5, color="black" if np.isnan(grid[r, c]) else "white")
    finite = grid[np.isfinite(grid)]
    vmax = max(float(finite.max()) if finite.size else 1.0, ref)
    norm = plt.matplotlib.colors.Normalize(0, 1.0 if col == "TaT3" else vmax)
    im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, norm=norm, aspect="auto")
    ax.set_facecolor("0.85")
    ax.set_xticks(range(len(COLS)), COLS)
    ax.set_yticks(range(len(ROWS)), ROWS if k == 0 else [""] * len(ROWS))
    ax.set_title(title)
    ax.grid(False)
    bar = fig.colorbar(im, ax=ax, fraction=0.05)
    bar.ax.axhline(ref, color="red", lw=2)
    ax2 = axes[1, k]
    vals = [cell(pid, col)[0] for pid in OAT]
    los = [table[table["point"] == pid][col].min() if len(table) and (table["point"] == pid).any() else np.nan for pid in OAT]
    his = [table[table["point"] == pid][col].max() if len(table) and (table["point"] == pid).any() else np.nan for pid in OAT]
    x = np.arange(len(OAT))
    ax2.bar(x, np.nan_to_num(vals), color=P.COUNT_COLOURS["Tr"] if col.startswith("Tr") or col == "ratio" else P.COUNT_COLOURS["Ta"])
    err = np.vstack([np.nan_to_num(np.array(vals) - np.array(los)), np.nan_to_num(np.array(his) - np.array(vals))])
    ax2.errorbar(x, np.nan_to_num(vals), yerr=err, fmt="none", color="black", capsize=3)
    ax2.axhline(ref, color="red", lw=1.5, ls="--", label="paper")
    for xi, v in zip(x, vals):
        if np.isnan(v):
            ax2.text(xi, 0, "not run", ha="center", va="bottom", fontsize=7.5, rotation=90)
    ax2.set_xticks(x, ["p05 base", "p19 contact\n0.105", "p20 near\ntargets", "p21 fast\ndefenders"], fontsize=8)
    ax2.set_title(f"{title}: p05 and one factor changed", fontsize=9.5)
    if k == 0:
        ax2.legend(fontsize=8)
fig.suptitle("Sensitivity screen (25,000 episodes, last 2,000; seeds 0 and 1): mean and range across seeds; "
             "red: the paper (line on the colour bars, dashed in the bars)", y=1.0)
fig.tight_layout()
P.savefig(fig, RESULTS_DIR, "sensitivity_screen");

# %% [markdown]
# ## Stage 2: the criterion at full length
#
# 81,000 episodes at p12 (the archive's constants) and the points the screen selected, seeds 0
# and 1: dots are seeds, bars their mean. The pre-registered criterion (paper/sensitivity.md)
# needs, at every seed, in the last 1,000 training episodes and in the 1,000 test episodes,
# Tr(N_d = 3) >= 2 x Tr(N_d = 0) (dashed line, right) and Ta/T at N_d = 3 <= 0.6 (dashed line,
# middle). Red: the paper's values (Table 1 and 2). Tr spans 500 to 27,000 across the points, hence
# the log scale on the left.

# %%
t2 = sensitivity_read.stage2_table(DATA_DIR)
sel = sensitivity_design.read_selection()
stage2_points = [sensitivity_design.ARCHIVE_POINT, *sel.get("stage2", [])]
fig, axes = plt.subplots(1, 3, figsize=(14, 4.4))
x = np.arange(len(stage2_points))
SPLIT = {"train": ("last 1,000 training episodes", -0.2), "test": ("test", 0.2)}
for split, (name, dx) in SPLIT.items():
    for ax, value, ref in (
        (axes[0], lambda g: g[f"Tr0_{split}"], paper[(split, 0)]["Tr"]),
        (axes[1], lambda g: g[f"Ta3_{split}"] / g[f"T3_{split}"], paper[(split, 3)]["Ta"] / paper[(split, 3)]["T"]),
        (axes[2], lambda g: g[f"Tr3_{split}"] / g[f"Tr0_{split}"].clip(lower=1.0), paper[(split, 3)]["Tr"] / paper[(split, 0)]["Tr"]),
    ):
        means = []
        for xi, pid in zip(x, stage2_points):
            g = t2[t2["point"] == pid] if len(t2) else t2
            v = value(g).to_numpy(float) if len(g) else np.array([])
            ax.plot(np.full(len(v), xi + dx), v, "o", color="black", ms=4, zorder=3)
            means.append(v.mean() if len(v) else np.nan)
            if not len(v):
                ax.text(xi, 0.02, "not run", ha="center", va="bottom", fontsize=7.5, rotation=90,
                        transform=ax.get_xaxis_transform())
        ax.bar(x + dx, np.nan_to_num(means), width=0.38, color=P.COUNT_COLOURS["Tr"] if split == "train" else "0.7",
               label=name)
        ax.plot(x + dx, np.full(len(x), ref), "_", color="red", ms=18, mew=2)
axes[0].set_ylabel("Tr at N_d = 0 per 1,000 episodes (log scale)")
axes[0].set_yscale("log")
axes[0].set_ylim(bottom=100)
axes[1].set_ylabel("Ta/T at N_d = 3")
axes[1].axhline(sensitivity_design.TA_T_MAX, color="black", ls="--", lw=1)
axes[1].set_ylim(0, 1.05)
axes[2].set_ylabel("Tr(N_d = 3) / Tr(N_d = 0)")
axes[2].axhline(sensitivity_design.TR_RATIO_MIN, color="black", ls="--", lw=1)
axes[2].set_yscale("log")
for ax in axes:
    ax.set_xticks(x, stage2_points)
axes[0].legend(fontsize=8)
fig.suptitle("Stage 2 (81,000 episodes, seeds 0 and 1): dots seeds, bars means, red the paper, dashed the criterion", y=1.02)
fig.tight_layout()
P.savefig(fig, RESULTS_DIR, "sensitivity_stage2");

# %% [markdown]
# ## Stage 2: when Tr rises
#
# Tr per 1,000 episodes over training at each stage-2 point (blocks of 1,000 episodes), N_d = 0 and
# N_d = 3, one line per seed. The dotted line marks the screen's length (25,000 episodes): a point
# whose N_d = 0 curve is still low there may rise later, which is why the criterion is judged at
# full length. Red: the paper's Tr at 81,000 episodes (Table 1).

# %%
ND_COLOURS = {0: "tab:orange", 3: "tab:blue"}
fig, axes = plt.subplots(1, len(stage2_points), figsize=(3.2 * len(stage2_points), 3.6), sharey=True, squeeze=False)
for ax, pid in zip(axes[0], stage2_points):
    curves = 0
    for nd, colour in ND_COLOURS.items():
        for s, ls in zip(sensitivity_design.FULL_SEEDS, ("-", "--")):
            c = sensitivity_read.tr_curve(DATA_DIR, sensitivity_design.full_name(pid, nd), s)
            if c is not None:
                ax.plot(c.index / 1000, c.to_numpy(), color=colour, ls=ls, lw=1.2, label=f"N_d = {nd}, seed {s}")
                curves += 1
        ax.plot([81], [paper[("train", nd)]["Tr"]], "_", color="red", ms=14, mew=2)
    ax.axvline(sensitivity_design.SCREEN_EPISODES / 1000, color="0.4", ls=":", lw=1)
    ax.set_xlim(0, 85)
    ax.set_title(f"{pid}: {sensitivity_design.POINT[pid].label}", fontsize=8.5)
    ax.set_xlabel("episodes (thousands)")
    if not curves:
        ax.text(0.5, 0.5, "not run", ha="center", transform=ax.transAxes)
axes[0][0].set_ylabel("Tr per 1,000 episodes")
axes[0][0].legend(fontsize=7)
fig.suptitle("Stage 2: Tr over training at N_d = 0 and 3 (dotted: the screen's length; red: the paper at 81,000)", y=1.03)
fig.tight_layout()
P.savefig(fig, RESULTS_DIR, "sensitivity_stage2_curves");

# %% [markdown]
# ## The ablation: deception or extra bodies?
#
# N_d = 3 at seed 0 for 81,000 episodes with the deception reward, with deceivers without reward,
# with evading deceivers, and N_d = 0, over the 1,000 test episodes (paper/sensitivity.md,
# "Ablation"). One seed, no uncertainty: a description, not a verdict. The five-seed ablation at p14
# (seeds 0-4, with 95% intervals) is figure `mechanism_ablation` of `notebooks/mechanism.py`.

# %%
abl = sensitivity_read.ablation_table(DATA_DIR)
points = list(dict.fromkeys(abl["point"])) or [sensitivity_design.ARCHIVE_POINT]
ARM_COLOURS = {"deception": P.ROLE_COLOURS["deceivers"], "none": "0.6", "evade": P.ROLE_COLOURS["attackers"],
               "no deceivers": P.ROLE_COLOURS["defenders"]}
fig, axes = plt.subplots(len(points), 3, figsize=(12, 3.6 * len(points)), squeeze=False)
for row, pid in zip(axes, points):
    g = abl[abl["point"] == pid].set_index("arm")
    for ax, col, what in zip(row, ("Tr_test", "TaT_test", "lured_test"), ("Tr per 1,000 test episodes", "Ta/T (test)",
                                                                            "lured share (test)")):
        x = np.arange(len(sensitivity_design.ABLATION_ARMS))
        vals = [g.loc[a, col] if a in g.index else np.nan for a in sensitivity_design.ABLATION_ARMS]
        ax.bar(x, np.nan_to_num(vals), color=[ARM_COLOURS[a] for a in sensitivity_design.ABLATION_ARMS])
        for xi, v in zip(x, vals):
            ax.text(xi, 0 if np.isnan(v) else v, "not run" if np.isnan(v) else (f"{v:,.0f}" if col == "Tr_test" else f"{v:.2f}"),
                    ha="center", va="bottom", fontsize=8, rotation=90 if np.isnan(v) else 0)
        ax.set_xticks(x, ["deception\nreward", "no reward", "evade", "N_d = 0"], fontsize=8.5)
        ax.set_title(f"{pid} ({sensitivity_design.POINT[pid].label}): {what}", fontsize=9)
        if col != "Tr_test":
            ax.set_ylim(0, 1.05)
fig.suptitle("Ablation at N_d = 3, seed 0: the deception reward against deceivers without reward, evading deceivers "
             "and no deceivers\nOne seed, no uncertainty shown; the five-seed ablation at p14 is figure mechanism_ablation "
             "(notebooks/mechanism.py)", y=1.0)
fig.tight_layout()
P.savefig(fig, RESULTS_DIR, "sensitivity_ablation");

# %% [markdown]
# ## The screen's responses, point by point

# %%
print("\n".join(sensitivity_report.section(DATA_DIR)))
