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
# # Across seeds: training curves and Tables 1-2 with intervals over seeds
#
# Two families of the paper's experiments (`replication.report.FAMILIES`): the archive's constants,
# fixed before any data (seed 0 in `data/<run>/`, other seeds in `data/paper/`), and the constants
# the sensitivity study selected (`data/recon/`, once `paper/selected-constants.json` exists).
#
# Each training curve: every seed as a thin line, their mean as a thick one, and the 95% bootstrap
# interval of the mean over seeds as a band (`replication.plotting.plot_seeds`,
# `scipy.stats.bootstrap`). The sweep figure: each seed's value as a dot, the mean over seeds with
# its 95% interval over seeds, and the paper's value in grey. Where a family holds one seed of a
# run, its line has no band. Rules and verdicts across seeds: `paper/aggregation.md`, REPORT.md.
#
# Built by `python -m replication.figures`; parameters come from `REPLICATION_DATA` and
# `REPLICATION_RESULTS`.

# %%
import matplotlib.pyplot as plt
import numpy as np

from replication import paper as PP
from replication import plotting as P
from replication.studies.claims.design import FAMILIES, SWEEP
from replication.studies.claims.read import seed_data, seeds_present
from replication.studies.claims.tables import seeds_table, seeds_table_markdown, sweep_values

P.style()
DATA_DIR, RESULTS_DIR = P.params()
SEEDS = {f: seeds_present(DATA_DIR, f) for f in FAMILIES}
DATA = {f: seed_data(DATA_DIR, seeds, f) for f, seeds in SEEDS.items()}  # each run loaded once
for f, seeds in SEEDS.items():
    print(f"{f} ({FAMILIES[f]}): main run at seeds {seeds or 'none'}")


def runs_of(family: str, exp: str) -> dict:
    """seed -> Run of ``exp`` in ``family``, for the seeds of its main run at which it exists."""
    return {s: d[exp] for s, d in DATA[family].items() if d[exp] is not None}


# %% [markdown]
# ## Training curves of the main, control and long runs
#
# Per family and experiment: the defenders' and the attacking team's reward per block (Figs 3, 8,
# 12), and T, Ta, Tr per block (Figs 4-6, 9-11, 13-15). Grey diamonds: the paper's last-block
# values of the main run (Table 1, N_d = 3).

# %%
LAST = {k: PP.table("train", 3, k) for k in ("T", "Ta", "Tr")}
PANELS = (("reward", ("defenders", "attacking team")), ("T", ("T",)), ("Ta", ("Ta",)), ("Tr", ("Tr",)))
COLOURS = {"defenders": P.ROLE_COLOURS["defenders"], "attacking team": P.ROLE_COLOURS["attackers"], **P.COUNT_COLOURS}
for family in FAMILIES:
    for exp in ("main", "control", "long"):
        runs = runs_of(family, exp)
        if not runs:
            continue
        first = next(iter(runs.values()))
        fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True)
        for ax, (what, cols) in zip(axes.flat, PANELS):
            for col in cols:
                curves = {s: r.blocks[col] for s, r in runs.items()}
                P.plot_seeds(ax, curves, COLOURS[col], col)
            if what == "reward":
                ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
            elif exp == "main":
                P.mark_value(ax, first.scale.x(P.PAPER_EPISODES["main"]), first.y(LAST[what]),
                             f"paper: {PP.fmt(LAST[what])}", xytext=(-70, 8))
            ax.set_ylabel(P.y_label(first.block, what))
            ax.legend(fontsize=7.5, loc="best")
        for ax in axes[1]:
            ax.set_xlabel(P.X_LABEL)
        P.floor(*axes.flat[1:])
        where = f"across seeds {', '.join(map(str, runs))}" if len(runs) > 1 else f"at seed {next(iter(runs))} only"
        fig.suptitle(f"{exp} run {where}: {FAMILIES[family]}"
                     + ("" if first.full else f"\n({first.scale.note()})"), y=1.0)
        fig.tight_layout()
        P.savefig(fig, RESULTS_DIR, f"seeds_{family}_{exp}")
        plt.show()

# %% [markdown]
# ## Tables 1 and 2 across seeds, and the sweep figure
#
# Mean over seeds [95% bootstrap interval over seeds], per 1,000 episodes, beside the paper. As in
# the training curves above, every panel has its own legend (here under its axis, clear of the data).

# %%
nd = np.arange(len(SWEEP))
STYLE = {"train": dict(marker="o", ls="-"), "test": dict(marker="s", ls="--")}
NAME = {"train": "last training block", "test": "test"}
for family in FAMILIES:
    if not SEEDS[family]:
        continue
    tables = {split: seeds_table(DATA_DIR, split, family, SEEDS[family], DATA[family]) for split in ("train", "test")}
    for split, t in tables.items():
        print(f"{family}, {NAME[split]}\n{seeds_table_markdown(t)}")
    fig, axes = plt.subplots(1, 3, figsize=(13, 5.0))
    for split, t in tables.items():
        dx = -0.08 if split == "train" else 0.08
        for ax, q, colour in ((axes[0], "Ta/T %", P.COUNT_COLOURS["Ta"]), (axes[1], "Ta", P.COUNT_COLOURS["Ta"]),
                              (axes[2], "Tr", P.COUNT_COLOURS["Tr"])):
            for k, exp in SWEEP.items():
                vals = [sweep_values(r, split)[q] for r in runs_of(family, exp).values()]
                ax.plot(np.full(len(vals), k + dx), vals, ".", color=colour, alpha=0.45, ms=5)
            y = t[q].to_numpy(float)
            err = np.vstack([y - t[f"{q} lo"].to_numpy(float), t[f"{q} hi"].to_numpy(float) - y])
            ax.errorbar(nd + dx, y, yerr=err, color=colour, capsize=3, lw=1.6, label=f"ours, {NAME[split]}", **STYLE[split])
            ax.plot(nd, t[f"paper {q}"], color=P.PAPER_COLOUR, mfc="none", mew=1.5, lw=1.0, label=f"paper, {NAME[split]}",
                    **STYLE[split])
    for ax, what, claim in zip(axes, ("Ta/T (%)", "Ta per 1,000 episodes", "Tr per 1,000 episodes"), ("S1", "S2", "S3")):
        ax.set_xticks(nd)
        ax.set_xlabel("number of deceivers N_d")
        ax.set_ylabel(what)
        ax.set_ylim(bottom=0)
        ax.set_title(f"{what.split(' ')[0]} ({claim})")
        handles, labels = ax.get_legend_handles_labels()
        train, test = ([labels.index(f"{who}, {NAME[split]}") for who in ("ours", "paper")] for split in NAME)
        dots = plt.Line2D([], [], marker=".", ls="", ms=5, alpha=0.45, color=handles[train[0]].lines[0].get_color(),
                          label="ours, each seed")
        P.legend_below(ax, handles=[*(handles[i] for i in train), dots, *(handles[i] for i in test)],
                       labels=[*(labels[i] for i in train), dots.get_label(), *(labels[i] for i in test)], gap=0.18)
    axes[0].set_ylim(0, 105)
    n = tables["train"]["seeds"]
    fig.suptitle(f"Deceiver sweep across seeds ({FAMILIES[family]}): seeds per N_d "
                 + ", ".join(f"{k}: {int(v)}" for k, v in n.items())
                 + "\ndots: each seed; markers and bars: mean and 95% interval over seeds", y=1.04)
    fig.tight_layout()
    P.savefig(fig, RESULTS_DIR, f"seeds_{family}_sweep")
    plt.show()
