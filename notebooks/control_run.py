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
# # Control run: paper Figs 8-11
#
# The controlled experiment: the three deceivers are rewarded only for staying out of the
# defenders' reach (`data/control`), 81,000 episodes. Solid lines are the control run, dashed
# faint lines the main run (deception reward) for comparison. Both runs use seed 0, so they share
# start states and initial networks: their counts coincide until updates begin and then part.
# Grey marks are the paper's numbers for claims C1-C4 (`paper/claims.md`).

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from replication import paper as PP
from replication import plotting as P
from replication.dataview import load_run

P.style()
DATA_DIR, RESULTS_DIR = P.params()


def blocks(exp):
    log, test, cfg = load_run(DATA_DIR, exp)
    n = P.n_episodes(log)
    B = P.block_size_for(n)
    roles = P.role_returns(log)
    agents = [c for c in log.columns if c.startswith("return/attacker_")]
    rewards = P.block_sums(pd.concat([roles, log[agents]], axis=1), P.data_columns(roles) + agents, B)
    counts = P.block_sums(log, ["T", "Ta", "Tr"], B)
    return dict(log=log, test=test, n=n, B=B, S=P.PaperScale(n, P.PAPER_EPISODES[exp], B), rewards=rewards, counts=counts)


ctl, main = blocks("control"), blocks("main")
B, S = ctl["B"], ctl["S"]
if main["B"] != B:
    raise ValueError(f"control and main runs have different block sizes ({B} vs {main['B']}); compare like with like")
MAIN = dict(ls="--", alpha=0.55, lw=1.2)
print(f"control: {ctl['n']:,} episodes, main: {main['n']:,} episodes, blocks of {B:,}")
END = P.PAPER_EPISODES["control"]
RISE_FROM = PP.value("C1", "defenders' reward rises fast from (episode)")
TA_OVER = PP.value("C2", "Ta per 1000 episodes exceeds")
TA_NEAR = PP.near("C2", "Ta per 1000 episodes exceeds")
TR_CTL, TR_CTL_AT = PP.value("C3", "Tr per 1000 episodes"), PP.episodes("C3", "Tr per 1000 episodes")[1]
TR_MAIN = PP.table("train", 3, "Tr")
k = lambda v: f"{v / 1000:g}k"

# %% [markdown]
# ## Fig 8: reward per role (claim C1)
#
# The lower panel also shows each attacker on its own (thin): the paper reports one attacker's
# reward falling after about 65,000 episodes.

# %%
fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
P.plot_reward_panels(axes, ctl["rewards"], B, " (control)", lw=1.8)
P.plot_reward_panels(axes, main["rewards"], B, " (main)", **MAIN)
for i, a in enumerate(c for c in ctl["rewards"].columns if c.startswith("return/attacker_")):
    axes[1].plot(ctl["rewards"].index, ctl["rewards"][a], color=P.ROLE_COLOURS["attackers"], lw=0.8,
                 ls=(0, (1, 1)) if i else (0, (3, 1)), label=f"{a.split('/')[1]} (control)")
for ax in axes:
    P.mark_episode(ax, S.x(RISE_FROM), f"paper: defenders rise,\nan attacker falls\nafter {k(RISE_FROM)}" if ax is axes[0] else "",
                   side="left")
    ax.legend(loc="best", ncol=2, fontsize=8)
P.title(axes[0], "Fig 8, control run (solid) vs main run (dashed): reward of each role", S)
P.savefig(fig, RESULTS_DIR, "fig08_control_rewards");

# %% [markdown]
# ## Fig 9: T (claim C2)

# %%
fig, ax = plt.subplots(figsize=(8, 4.5))
P.plot_counts(ax, ctl["counts"], ["T"], " (control)", B, lw=1.8)
P.plot_counts(ax, main["counts"], ["T"], " (main)", B, **MAIN)
ax.legend(loc="best")
P.floor(ax)
P.title(ax, "Fig 9, control run vs main run: T", S)
P.savefig(fig, RESULTS_DIR, "fig09_control_T");

# %% [markdown]
# ## Fig 10: Ta and the share Ta/T (claim C2)

# %%
fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
P.plot_counts(ax, ctl["counts"], ["Ta"], " (control)", B, lw=1.8)
P.plot_counts(ax, main["counts"], ["Ta"], " (main)", B, **MAIN)
P.mark_level(ax, S.x(TA_NEAR - 5_000), S.x(TA_NEAR + 5_000), S.y(TA_OVER), f"paper: > {PP.fmt(TA_OVER)}\nnear {k(TA_NEAR)}")
ax.legend(handles=[*ax.get_legend_handles_labels()[0], P.paper_legend_handle()], loc="best")
ax.set_xlabel("")
P.floor(ax)
for run, kw, name in ((ctl, dict(lw=1.8), "control"), (main, MAIN, "main")):
    share = run["counts"]["Ta"] / run["counts"]["T"]
    ax2.plot(share.index, share, color=P.COUNT_COLOURS["Ta"], label=f"Ta/T ({name})", **kw)
P.mark_level(ax2, S.x(TA_NEAR), S.x(END), 1.0, "paper: almost all")
ax2.set_ylim(0, 1.1)
ax2.set_ylabel("Ta/T per block")
ax2.set_xlabel(P.X_LABEL)
ax2.legend(loc="lower left", ncol=2)
P.title(ax, "Fig 10, control run vs main run: Ta", S)
P.savefig(fig, RESULTS_DIR, "fig10_control_Ta");

# %% [markdown]
# ## Fig 11: Tr (claims C3, C4)
#
# A least-squares line over the control run's blocks shows how close to linear its growth is; the
# control run's Ta is drawn thin for claim C4 (Ta above Tr).

# %%
fig, ax = plt.subplots(figsize=(8, 4.5))
tr = ctl["counts"]["Tr"]
P.plot_counts(ax, ctl["counts"], ["Tr"], " (control)", B, lw=1.8)
P.plot_counts(ax, main["counts"], ["Tr"], " (main)", B, **MAIN)
P.plot_counts(ax, ctl["counts"], ["Ta"], " (control)", B, lw=0.9, alpha=0.6)
x = tr.index.to_numpy(float)
k, c0 = np.polyfit(x, tr.to_numpy(float), 1)
r = np.corrcoef(x, tr)[0, 1] if tr.std() > 0 else np.nan
ax.plot(x, k * x + c0, color=P.COUNT_COLOURS["Tr"], lw=0.8, ls="-.", label=f"linear fit, control (r = {r:.2f})")
P.mark_value(ax, S.x(TR_CTL_AT), S.y(TR_CTL), f"paper control: {PP.fmt(TR_CTL)}", xytext=(-120, 6))
P.mark_value(ax, S.x(END), S.y(TR_MAIN), f"paper main: {PP.fmt(TR_MAIN)}", xytext=(-110, 4), marker="s")
ax.legend(handles=[*ax.get_legend_handles_labels()[0], P.paper_legend_handle()], loc="best", fontsize=8)
P.floor(ax)
P.title(ax, "Fig 11, control run vs main run: Tr", S)
P.savefig(fig, RESULTS_DIR, "fig11_control_Tr");

# %% [markdown]
# ## Last blocks and tests side by side

# %%
rows = {}
for name, run in (("control", ctl), ("main", main)):
    last = run["counts"].iloc[-1] * P.PAPER_BLOCK / B
    t = run["test"]
    rows[name] = {"last block T": last["T"], "last block Ta": last["Ta"], "last block Tr": last["Tr"],
                  "test T": t["T"] * P.PAPER_BLOCK / t["episodes"], "test Ta": t["Ta"] * P.PAPER_BLOCK / t["episodes"],
                  "test Tr": t["Tr"] * P.PAPER_BLOCK / t["episodes"], "test lured share": t["lured"],
                  "test deceiver-defender distance": t.get("deceiver_distance", np.nan)}
print("per 1,000 episodes (shares and distances as they are)")
print(pd.DataFrame(rows).round(3).to_string())
