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
# # Deceiver sweep: paper Tables 1 and 2
#
# Runs with N_d = 0..4 deceivers (`data/sweep-nd0` ... `sweep-nd4`; N_d = 3 is `data/main`).
# Table 1 is the last training block, Table 2 the noise-free test episodes. Counts are per 1,000
# episodes; intervals are 95% bootstrap intervals over the episodes of one run
# (`replication.report.bootstrap_ci`, fixed random state): they show episode-to-episode spread,
# not the spread between training seeds. Claims S1-S4 of `paper/claims.md`.

# %%
import matplotlib.pyplot as plt
import numpy as np

from replication import paper as PP
from replication import plotting as P
from replication.dataview import load_run
from replication.studies.claims.design import SWEEP
from replication.studies.claims.tables import sweep_markdown, sweep_table
from replication.studies.sensitivity.design import ARCHIVE_POINT

P.style()
DATA_DIR, RESULTS_DIR = P.params()
tables = {split: sweep_table(DATA_DIR, split) for split in ("train", "test")}
runs = {k: load_run(DATA_DIR, e) for k, e in SWEEP.items()}  # (log, test, config) of each N_d
blocks = {k: P.block_size_for(P.n_episodes(log)) for k, (log, _, _) in runs.items()}
tests = {k: test["episodes"] for k, (_, test, _) in runs.items()}
seeds = sorted({cfg["seed"] for _, _, cfg in runs.values()})
TEST_EPISODES = PP.value("S4", "test episodes")
reduced = any(b != P.PAPER_BLOCK for b in blocks.values()) or any(t != TEST_EPISODES for t in tests.values())
span = lambda v: f"{min(v):,}" if min(v) == max(v) else f"{min(v):,}-{max(v):,}"
note = (f"\n(reduced-length runs: last block of {span(blocks.values())} episodes, {span(tests.values())} test episodes; "
        "counts rescaled to 1,000 episodes)") if reduced else ""

# %% [markdown]
# ## Table 1: last training block, ours beside the paper

# %%
print(sweep_markdown(tables["train"]))

# %% [markdown]
# ## Table 2: test episodes, ours beside the paper

# %%
print(sweep_markdown(tables["test"]))

# %% [markdown]
# ## Ta/T and Tr against N_d (claims S1-S3)
#
# The runs are the paper family's, at the archive's constants (point p12 of `paper/sensitivity.md`),
# seed 0. Filled markers: ours, with 95% bootstrap intervals over the episodes of each run (not over
# seeds); hollow grey markers: the paper. Circles and solid lines: last training block (Table 1);
# squares and dashed lines: test (Table 2). Each panel has its own legend, under its axis.

# %%
nd = np.arange(5)
STYLE = {"train": dict(marker="o", ls="-"), "test": dict(marker="s", ls="--")}
NAME = {"train": "last training block", "test": "test"}
fig, axes = plt.subplots(1, 3, figsize=(13, 5.0))
for split, t in tables.items():
    st = STYLE[split]
    for ax, col, lo, hi, pcol, colour in (
        (axes[0], "Ta/T %", "Ta/T % lo", "Ta/T % hi", "paper Ta/T %", P.COUNT_COLOURS["Ta"]),
        (axes[1], "Ta", "Ta lo", "Ta hi", "paper Ta", P.COUNT_COLOURS["Ta"]),
        (axes[2], "Tr", "Tr lo", "Tr hi", "paper Tr", P.COUNT_COLOURS["Tr"]),
    ):
        y = t[col].astype(float).to_numpy()
        err = np.vstack([y - t[lo].astype(float).to_numpy(), t[hi].astype(float).to_numpy() - y])
        ax.errorbar(nd + (-0.06 if split == "train" else 0.06), y, yerr=err, color=colour, capsize=3, lw=1.6,
                    label=f"ours, {NAME[split]}", **st)
        ax.plot(nd, t[pcol].astype(float), color=P.PAPER_COLOUR, mfc="none", mew=1.5, lw=1.0,
                label=f"paper, {NAME[split]}", **st)
for ax, what in zip(axes, ("Ta/T (%)", "Ta per 1,000 episodes", "Tr per 1,000 episodes")):
    ax.set_xticks(nd)
    ax.set_xlabel("number of deceivers N_d")
    ax.set_ylabel(what)
    ax.set_ylim(bottom=0)
axes[0].set_ylim(0, 105)
axes[0].plot(nd, 100 * 2 / (nd + 2), color="0.55", lw=1.0, ls=":", label="2/(N_d+2): no preference by role")
for ax in axes:  # one legend per panel (Tr has its own colour), below it, clear of the data
    handles, labels = ax.get_legend_handles_labels()
    train, test = ([labels.index(f"{who}, {NAME[split]}") for who in ("ours", "paper")] for split in NAME)
    order = train + [i for i in range(len(labels)) if i not in train + test] + test  # columns: training, test
    P.legend_below(ax, handles=[handles[i] for i in order], labels=[labels[i] for i in order], gap=0.18)
axes[0].set_title("Ta/T (S1)")
axes[1].set_title("Ta (S2)")
axes[2].set_title("Tr (S3)")
fig.suptitle(f"Deceiver sweep at the archive's constants (point {ARCHIVE_POINT}), seed {', '.join(map(str, seeds))}: "
             "ours vs paper (Tables 1 and 2)\n"
             "error bars: 95% bootstrap intervals over the episodes of each run (one run per N_d): "
             "episode-to-episode spread, not an interval over seeds"
             + note, y=1.04)
fig.tight_layout()
P.savefig(fig, RESULTS_DIR, "sweep_vs_nd");
