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
# # Long run: paper Figs 12-15
#
# The main setting trained for 121,000 episodes (`data/long`). Solid lines are the long run; the
# main run (81,000 episodes) is dashed and faint. Both use the same seed and settings and training
# is deterministic, so the long run's first 81,000 episodes repeat the main run and the dashed
# curves should hide under the solid ones: a visible check, not a second sample. (The paper does
# not say whether its long run was a separate run.) Grey marks: where the main run stops (81k),
# where the paper says the attackers turn conservative (about 90k, claim L2) and its best
# training length (about 80k, claim L3).

# %%
import matplotlib.pyplot as plt
import pandas as pd

from replication import paper as PP
from replication import plotting as P
from replication.dataview import load_run
from replication.studies.claims.rules import TEN_BLOCKS

P.style()
DATA_DIR, RESULTS_DIR = P.params()
ROLLING = 5  # blocks in the rolling mean of Tr (as in replication.report, claim L3)

log, test, cfg = load_run(DATA_DIR, "long")
n = P.n_episodes(log)
B = P.block_size_for(n)
S = P.PaperScale(n, P.PAPER_EPISODES["long"], B)
roles = P.role_returns(log)
rewards = P.block_sums(roles, P.data_columns(roles), B)
counts = P.block_sums(log, ["T", "Ta", "Tr"], B)

mlog, mtest, _ = load_run(DATA_DIR, "main")
mroles = P.role_returns(mlog)
# the main run is cut into blocks of the long run's size, so the two curves share one ordinate
mrewards = P.block_sums(mroles, P.data_columns(mroles), B)
mcounts = P.block_sums(mlog, ["T", "Ta", "Tr"], B)
# on a reduced-length run, map the main run's episodes onto the long run's time axis
m_n = P.n_episodes(mlog)
stretch = S.x(P.PAPER_EPISODES["main"]) / (m_n / 1000.0) if not S.full else 1.0
mrewards.index = mrewards.index * stretch
mcounts.index = mcounts.index * stretch
MAIN = dict(ls="--", alpha=0.5, lw=1.2)
print(f"long: {n:,} episodes, main: {m_n:,} episodes, blocks of {B:,}")
MAIN_END, END = P.PAPER_EPISODES["main"], P.PAPER_EPISODES["long"]
FALL_FROM = PP.value("L2", "Tr falls from (episode)")
BEST = PP.value("L3", "best training length for the attacking team (episodes)")
TR_MAIN = PP.table("train", 3, "Tr")
k = lambda v: f"{v / 1000:g}k"


def marks(ax, labels=True):
    P.mark_episode(ax, S.x(MAIN_END), f"main run\nends ({k(MAIN_END)})" if labels else "", side="left", at=0.6)
    P.mark_episode(ax, S.x(FALL_FROM), f"paper: attackers turn\nconservative (~{k(FALL_FROM)})" if labels else "")


# %% [markdown]
# ## Fig 12: reward per role

# %%
fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
P.plot_reward_panels(axes, rewards, B, " (long)", lw=1.6)
P.plot_reward_panels(axes, mrewards, B, " (main)", **MAIN)
for ax in axes:
    marks(ax, ax is axes[0])
    ax.legend(loc="best", ncol=2, fontsize=8)
P.title(axes[0], "Fig 12, long run (solid; main run dashed): reward of each role", S)
P.savefig(fig, RESULTS_DIR, "fig12_long_rewards");

# %% [markdown]
# ## Figs 13 and 14: T and Ta (claim L1)

# %%
for col, fig_no in (("T", 13), ("Ta", 14)):
    fig, ax = plt.subplots(figsize=(8, 4.5))
    P.plot_counts(ax, counts, [col], " (long)", B, lw=1.6)
    P.plot_counts(ax, mcounts, [col], " (main)", B, **MAIN)
    marks(ax)
    ax.axvspan(S.x(MAIN_END), S.x(END), color="0.9", zorder=0, label="beyond the main run's length")
    ax.legend(loc="best")
    P.floor(ax)
    P.title(ax, f"Fig {fig_no}, long run (main run dashed): {col}", S)
    P.savefig(fig, RESULTS_DIR, f"fig{fig_no}_long_{col}")

# %% [markdown]
# ## Fig 15: Tr (claims L2, L3)
#
# The thick line is a centred rolling mean over 5 blocks; its peak is what claim L3's rule
# looks at.

# %%
fig, ax = plt.subplots(figsize=(8, 4.5))
P.plot_counts(ax, counts, ["Tr"], " (long)", B, lw=1.0, alpha=0.7)
smooth = counts["Tr"].rolling(ROLLING, center=True, min_periods=1).mean()
ax.plot(smooth.index, smooth, color=P.COUNT_COLOURS["Tr"], lw=2.6, label=f"Tr (long), {ROLLING}-block rolling mean")
P.plot_counts(ax, mcounts, ["Tr"], " (main)", B, **MAIN)
ax.plot([smooth.idxmax()], [smooth.max()], marker="v", ms=9, color=P.COUNT_COLOURS["Tr"], ls="none",
        label=f"peak of the rolling mean ({smooth.idxmax():g}k)")
ax.axvspan(S.x(BEST - TEN_BLOCKS), S.x(BEST + TEN_BLOCKS), color=P.PAPER_COLOUR, alpha=0.12, zorder=0,
           label=f"paper: best length ~{k(BEST)} ({k(BEST - TEN_BLOCKS)[:-1]}-{k(BEST + TEN_BLOCKS)})")
P.mark_value(ax, S.x(MAIN_END), S.y(TR_MAIN), f"paper main: {PP.fmt(TR_MAIN)}", xytext=(-100, -14))
marks(ax)
ax.legend(handles=[*ax.get_legend_handles_labels()[0], P.paper_legend_handle()], loc="best", fontsize=8)
P.floor(ax)
P.title(ax, "Fig 15, long run (main run dashed): Tr", S)
P.savefig(fig, RESULTS_DIR, "fig15_long_Tr");

# %% [markdown]
# ## Long-run numbers by stretch of training (per 1,000 episodes)

# %%
edges = [0, 2 * MAIN_END - END, MAIN_END, FALL_FROM, END - TEN_BLOCKS, END]  # as the rules of claims L1 and L2
rows = {}
for a, b in zip(edges[:-1], edges[1:]):
    w = counts[(counts.index > S.x(a)) & (counts.index <= S.x(b))] * P.PAPER_BLOCK / B
    rows[f"{a // 1000}k-{b // 1000}k"] = w.mean()
print(pd.DataFrame(rows).round(0).to_string())
