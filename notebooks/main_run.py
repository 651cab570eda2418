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
# # Main run: paper Figs 3-6
#
# Three deceivers with the deception reward, 81,000 training episodes (`data/main`). Each curve is
# a sum over blocks of 1,000 consecutive training episodes, as in the paper. Grey marks (and Fig 6's
# blue squares) are the paper's numbers (`paper/reported_figures.csv`, claims M1-M6 of
# `paper/claims.md`). The run is the paper family's main run, at the archive's constants (point p12
# of `paper/sensitivity.md`), seed 0; the titles say so. On a reduced-length run the blocks are
# shorter and the marks are rescaled (see the figure titles).
#
# Built by `python -m replication.figures`; parameters come from `REPLICATION_DATA` and
# `REPLICATION_RESULTS`.

# %%
import matplotlib.pyplot as plt
import pandas as pd

from replication import paper as PP
from replication import plotting as P
from replication.dataview import load_run
from replication.studies.sensitivity.design import ARCHIVE_POINT

P.style()
DATA_DIR, RESULTS_DIR = P.params()
EXP = "main"

log, test, cfg = load_run(DATA_DIR, EXP)
n = P.n_episodes(log)
B = P.block_size_for(n)
S = P.PaperScale(n, P.PAPER_EPISODES[EXP], B)
roles = P.role_returns(log)
rewards = P.block_sums(roles, P.data_columns(roles), B)
counts = P.block_sums(log, ["T", "Ta", "Tr"], B)
print(f"{EXP}: {n:,} training episodes, blocks of {B:,}, {len(counts)} blocks")
END = P.PAPER_EPISODES[EXP]
RISE_END = PP.value("M1", "end of the early reward rise (episode)")
GAIN_FROM = PP.value("M1", "attacking team gains and defenders lose from (episode)")
T_PEAK, T_LO, T_HI = (PP.value("M2", q) for q in ("T early maximum per 1000 episodes", "T lower end of range per 1000 episodes",
                                                  "T upper end of range per 1000 episodes"))
TA_T = PP.value("M3", "Ta/T (about one tenth)")
MID = PP.episodes("M3", "Ta/T (about one tenth)")
TR_MID = PP.value("M4", "Tr per 1000 episodes (about once per episode)")
TR_OVER_TA = PP.value("M5", "Tr exceeds Ta from (episode)")
LAST = {k: PP.table("train", 3, k) for k in ("T", "Ta", "Tr")}  # Table 1 = Fig 4-6's last block
TEST = {k: PP.table("test", 3, k) for k in ("T", "Ta", "Tr")}
k = lambda v: f"{v / 1000:g}k"
AT = f"archive's constants (point {ARCHIVE_POINT}), seed {cfg['seed']}"  # what every title names: the run's point and seed

# %% [markdown]
# ## Fig 3: reward per role (claim M1)

# %%
fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
P.plot_reward_panels(axes, rewards, B)
for ax in axes:
    # the early-rise label in the lower panel, where no curve is high at 10k-18k (the guardians' is, above)
    P.mark_episode(ax, S.x(RISE_END), f"paper: fast rise\nends ~{k(RISE_END)}" if ax is axes[1] else "")
    P.mark_episode(ax, S.x(GAIN_FROM), f"paper: attackers gain,\ndefenders lose\nafter {k(GAIN_FROM)}" if ax is axes[0] else "",
                   side="left")
    ax.legend(loc="best")
P.title(axes[0], f"Fig 3, main run at the {AT}: reward of each role", S)
P.savefig(fig, RESULTS_DIR, "fig03_main_rewards");

# %% [markdown]
# ## Fig 4: T, interceptions of any attacking agent (claims M2, M6)

# %%
fig, ax = plt.subplots(figsize=(8, 4.5))
P.plot_counts(ax, counts, ["T"], block=B)
BAND_FROM = PP.episodes("M2", "T lower end of range per 1000 episodes")[0]
P.mark_level(ax, 0, S.x(BAND_FROM), S.y(T_PEAK), f"paper: early maximum {PP.fmt(T_PEAK)}")
P.mark_band(ax, S.x(BAND_FROM), S.x(END), S.y(T_LO), S.y(T_HI), f"paper: {PP.fmt(T_LO)}-{PP.fmt(T_HI)} after {k(BAND_FROM)}")
P.mark_value(ax, S.x(END), S.y(LAST["T"]), f"paper: {PP.fmt(LAST['T'])}", xytext=(-70, -27))  # below the band, clear of its edge
ax.legend(handles=[*ax.get_legend_handles_labels()[0], P.paper_legend_handle()], loc="best")
P.floor(ax)
P.title(ax, f"Fig 4, main run at the {AT}: T", S)
P.savefig(fig, RESULTS_DIR, "fig04_main_T");

# %% [markdown]
# ## Fig 5: Ta, interceptions of attackers (claims M3, M6)
#
# The lower panel shows the share Ta/T per block; the paper puts it near one tenth over
# episodes 29,000-35,000.

# %%
fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
P.plot_counts(ax, counts, ["Ta"], block=B)
P.mark_value(ax, S.x(END), S.y(LAST["Ta"]), f"paper: {PP.fmt(LAST['Ta'])}", xytext=(-65, 8))
ax.legend(handles=[*ax.get_legend_handles_labels()[0], P.paper_legend_handle()], loc="best")
ax.set_xlabel("")
share = counts["Ta"] / counts["T"]
ax2.plot(share.index, share, color=P.COUNT_COLOURS["Ta"], label="Ta/T")
P.mark_level(ax2, S.x(MID[0]), S.x(MID[1]), TA_T, f"paper: ~{PP.fmt(TA_T)}")
P.floor(ax)
ax2.set_ylim(0, 1.05)
ax2.set_ylabel("Ta/T per block")
ax2.set_xlabel(P.X_LABEL)
ax2.legend(loc="upper right")
P.title(ax, f"Fig 5, main run at the {AT}: Ta", S)
P.savefig(fig, RESULTS_DIR, "fig05_main_Ta");

# %% [markdown]
# ## Fig 6: Tr, attackers reaching targets (claims M4, M5, M6)
#
# Ta is drawn thin for the comparison of claim M5 (Tr above Ta after about 70,000 episodes). The
# paper's Tr over episodes 29,000-35,000 lies just below our Ta curve there, so it is drawn in Tr's
# colour, with hollow squares at its ends, and has its own legend entry.

# %%
fig, ax = plt.subplots(figsize=(8, 4.5))
P.plot_counts(ax, counts, ["Tr"], block=B, lw=2)
P.plot_counts(ax, counts, ["Ta"], block=B, lw=1, alpha=0.6)
TR_MID_TEXT = f"paper: Tr about {PP.fmt(TR_MID)} at {k(MID[0])}-{k(MID[1])}"
ax.plot([S.x(MID[0]), S.x(MID[1])], [S.y(TR_MID)] * 2, ls="--", lw=1.8, marker="s", ms=6, mfc="white",
        mec=P.COUNT_COLOURS["Tr"], mew=1.5, color=P.COUNT_COLOURS["Tr"], zorder=6)
ax.annotate(TR_MID_TEXT.replace(" at ", "\nat "), (S.x((MID[0] + MID[1]) / 2), S.y(TR_MID)), xytext=(0, 42),
            textcoords="offset points", fontsize=8.5, color=P.COUNT_COLOURS["Tr"], ha="center", va="bottom",
            arrowprops=dict(arrowstyle="-", color=P.COUNT_COLOURS["Tr"], lw=0.8, shrinkA=1, shrinkB=0))
P.mark_value(ax, S.x(END), S.y(LAST["Tr"]), f"paper: {PP.fmt(LAST['Tr'])} (maximum)", xytext=(-140, 4))
P.mark_episode(ax, S.x(TR_OVER_TA), f"paper: Tr > Ta\nafter {k(TR_OVER_TA)}", side="left", at=0.35)
ax.legend(handles=[*ax.get_legend_handles_labels()[0],
                   P.paper_legend_handle(TR_MID_TEXT, colour=P.COUNT_COLOURS["Tr"], marker="s"),
                   P.paper_legend_handle("paper, other values (grey)")], loc="upper left")
P.floor(ax)
P.title(ax, f"Fig 6, main run at the {AT}: Tr", S)
P.savefig(fig, RESULTS_DIR, "fig06_main_Tr");

# %% [markdown]
# ## Last block and test, beside the paper (Table 1 and 2, row N_d = 3)

# %%
last = counts.iloc[-1] * P.PAPER_BLOCK / B
summary = pd.DataFrame({
    "ours, last block (per 1,000 episodes)": [last["T"], last["Ta"], last["Tr"]],
    f"paper, {END - P.PAPER_BLOCK + 1:,.0f}-{END:,.0f}": [LAST[c] for c in ("T", "Ta", "Tr")],
    f"ours, test (per 1,000 of {test['episodes']:,} episodes)": [test[c] * P.PAPER_BLOCK / test["episodes"] for c in ("T", "Ta", "Tr")],
    "paper, test": [TEST[c] for c in ("T", "Ta", "Tr")],
}, index=["T", "Ta", "Tr"]).round(0)
print(summary.to_string())
