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
# # Deception where Tr has room to rise: the headroom study
#
# The pre-registered study of `paper/headroom.md`, read from `data/` by
# `replication.studies.headroom` (each file checked against its manifest). Test episodes, counts
# per 1,000 episodes. Three figures: the arms at p03 with N_d = 3 beside the thresholds their
# comparisons must pass; the deceiver sweeps at p03 and p17; what the defenders do in each arm.
# Dots are seeds; bars are 95% bootstrap intervals of the mean over seeds, drawn once an arm has
# two seeds. An arm with fewer than five seeds is drawn as it stands and named "in progress"; the
# verdicts are REPORT's, and they wait for all five.

# %%
import matplotlib.pyplot as plt
import numpy as np

from replication import plotting as P
from replication.aggregate import interval
from replication.dataview import DataView
from replication.paper import table_tr as paper_sweep_tr
from replication.runfiles import BEHAVIOUR
from replication.studies.headroom import design, rules
from replication.studies.headroom.behaviour import BEHAVIOUR_COMMAND, REPLAYED
from replication.studies.headroom.read import highest_test_tr, study_runs

P.style()
DATA_DIR, RESULTS_DIR = P.params()
VIEW = DataView(DATA_DIR)
RUNS = study_runs(VIEW)
HIGH, HIGH_RUN = highest_test_tr(VIEW)
N_SEEDS = len(design.STUDY_SEEDS)
print(f"highest test Tr in data/: {HIGH:,.0f} ({HIGH_RUN})" if HIGH > 0 else "no finished test in data/")
print(f"{sum(len(v) for v in RUNS.values())} of the study's {len(design.experiments()) * N_SEEDS} runs in data/")


def values(name, key="test_Tr"):
    return [v[key] for _, v in sorted(RUNS.get(name, {}).items())]


def draw_arm(ax, x, vals, colour):
    """Seeds as dots, the mean as a bar with its 95% interval (from two seeds)."""
    if not vals:
        ax.text(x, 0, "no runs\nyet", ha="center", va="bottom", fontsize=8, color="0.5")
        return
    m = float(np.mean(vals))
    ax.bar(x, m, width=0.6, color=colour, alpha=0.35)
    if len(vals) > 1:
        lo, hi = interval(vals)
        ax.errorbar(x, m, yerr=[[m - lo], [hi - m]], color=colour, capsize=4, lw=1.5)
    ax.scatter(x + np.linspace(-0.15, 0.15, len(vals)), vals, s=14, color=colour, zorder=3)


def label(name, text):
    n = len(RUNS.get(name, {}))
    return text if n in (0, N_SEEDS) else f"{text}\n({n} of {N_SEEDS} seeds,\nin progress)"


# %% [markdown]
# ## The arms at p03, N_d = 3
#
# Arms: no deceivers (N_d = 0); three deceivers that stand still (*still*), that are rewarded for
# distance from the defenders (*evade*), that have no reward (*no reward*), or that have the
# deception reward (*full*); and the full arm with hidden roles. Left: test Tr per arm. Part 2
# reads *learned luring* where the full arm lies above both the arm without reward and the still
# arm; "above" needs a
# ratio of at least 1.4 of the means, and a one-sided Welch test on log(1 + Tr). The dashed lines
# are 1.4 times those two arms' means: the full arm's mean must clear both. The dotted line is the
# highest test Tr of any run in data/: a threshold above it could not be reached (the p14
# ablation's case). Right: Ta/T, the share of the defenders' contacts that are with attackers;
# the dash-dotted line is the share that no preference between attackers and deceivers gives,
# 2 / (N_d + 2) = 0.4. Hidden roles (part 3, an extension) ask whether it falls below that line
# when defenders cannot tell the roles apart.

# %%
ARMS = [(design.sweep_experiment(design.CONTROL_POINT, 0), "N_d = 0", "0.4"),
        (design.arm_name("still"), "still", "tab:brown"),
        (design.arm_name("evade"), "evade", "tab:olive"),
        (design.arm_name("none"), "no reward", "tab:blue"),
        (design.sweep_experiment(design.CONTROL_POINT, 3), "full", "tab:red"),
        (design.hidden_name(3), "full,\nhidden roles", "tab:purple")]
"""Part 2's arms (no deceivers; still, evading, unrewarded and fully rewarded deceivers) and part 3's
hidden roles, as (experiment, short label, colour)."""
fig, (ax, ax_share) = plt.subplots(1, 2, figsize=(13, 4.8), width_ratios=(1.4, 1))
for x, (name, text, colour) in enumerate(ARMS):
    draw_arm(ax, x, values(name), colour)
for name, what, colour in ((design.arm_name("none"), "no reward", "tab:blue"), (design.arm_name("still"), "still", "tab:brown")):
    if values(name):
        ax.axhline(rules.RATIO * float(np.mean(values(name))), ls="--", color=colour, lw=1,
                   label=f"{rules.RATIO} x the mean with deceivers {what}")
if HIGH > 0:  # a data folder with no finished test has none
    ax.axhline(HIGH, ls=":", color="k", lw=1, label=f"highest test Tr in data/ ({HIGH:,.0f})")
    ax.set_ylim(0, 1.4 * HIGH)
ax.set_xticks(range(len(ARMS)), [label(n, t) for n, t, _ in ARMS], fontsize=8)
ax.set_ylabel("test Tr per 1,000 episodes")
ax.set_xlim(-0.6, len(ARMS) - 0.4)
if ax.get_legend_handles_labels()[0]:
    ax.legend(fontsize=8, loc="upper left")
ax.set_title(f"Tr at {design.CONTROL_POINT}, N_d = 3 unless marked", fontsize=10)
SHARE_ARMS = ARMS[1:]
for x, (name, text, colour) in enumerate(SHARE_ARMS):
    draw_arm(ax_share, x, values(name, "test_Ta_over_T"), colour)
ax_share.axhline(2 / (3 + 2), ls="-.", color="0.3", lw=1, label="no preference, 2 / (N_d + 2)")
ax_share.set_xticks(range(len(SHARE_ARMS)), [label(n, t) for n, t, _ in SHARE_ARMS], fontsize=8)
ax_share.set_ylim(0, 1.1)
ax_share.set_xlim(-0.6, len(SHARE_ARMS) - 0.4)
ax_share.set_ylabel("Ta/T (test)")
ax_share.legend(fontsize=8, loc="upper right")
ax_share.set_title("defenders' contacts with attackers, as a share", fontsize=10)
P.savefig(fig, RESULTS_DIR, "headroom_arms");

# %% [markdown]
# ## The deceiver sweeps at p03 and p17
#
# Part 1 judges the paper's graded rise (the shape criterion of `paper/mechanism.md`, step 3) on
# five seeds: Tr must rise at each step to N_d = 3, the first deceiver must give less than half of
# that rise, and Tr must fall at N_d = 4. The paper's Table 2 is drawn in black, dashed, on its own
# scale. Log scale: p17's seeds differ by up to sevenfold.

# %%
PAPER = paper_sweep_tr()["test"]
fig, axes = plt.subplots(1, len(design.SWEEPS), figsize=(12, 4.2), sharey=True)
for ax, (pid, nds) in zip(axes, design.SWEEPS.items()):
    nds = sorted({*nds, *[k for p, k in design.LAST if p == pid]})
    means, done = [], []
    for nd in nds:
        vals = values(design.sweep_experiment(pid, nd))
        if not vals:
            continue
        ax.scatter(np.full(len(vals), nd) + np.linspace(-0.15, 0.15, len(vals)), vals, s=14, color="tab:red", alpha=0.6)
        m = float(np.mean(vals))
        lo, hi = interval(vals) if len(vals) > 1 else (m, m)
        ax.errorbar(nd + 0.2, m, yerr=[[m - lo], [hi - m]], fmt="o", color="tab:red", capsize=3)
        means.append((nd, m))
        done.append(f"{nd}: {len(vals)}")
    if means:
        ax.plot(*zip(*[(nd + 0.2, m) for nd, m in means]), "-", color="tab:red", lw=1, label=f"{pid}, mean over seeds")
    ax.plot(range(5), [PAPER[k] for k in range(5)], "D--", color="k", mfc="white", ms=5, lw=1, label="paper (Table 2)")
    if HIGH > 0:
        ax.axhline(HIGH, ls=":", color="k", lw=1, label="highest test Tr in data/")
    ax.set_yscale("log")
    ax.set_xticks(range(5))
    ax.set_xlabel("deceivers N_d")
    ax.set_title(f"{pid}: seeds per N_d " + (", ".join(done) if done else "none yet"), fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
axes[0].set_ylabel("test Tr per 1,000 episodes")
P.savefig(fig, RESULTS_DIR, "headroom_sweeps");

# %% [markdown]
# ## What the defenders do
#
# Part 4's measures, from each run's test episodes (`data/headroom-behaviour.json`, written by
# `python -m replication study headroom behaviour`): the share of defender-steps within 0.3 of a
# target; the defenders' contacts with attackers and with deceivers per 1,000 episodes; the mean
# distance of each defender to its nearest attacker and to its nearest deceiver. The share near a
# target and the distances come from a replay that must give the published test log byte for byte;
# a run whose replay waits for a machine of its platform is missing from those panels. Part 4
# decides no verdict: it says what the defenders do beside each reading.

# %%
record = VIEW.sealed(BEHAVIOUR, BEHAVIOUR_COMMAND) or {"runs": {}}


def measure(name, key):
    got = [record["runs"].get(VIEW.folder(name, s), {}).get(key) for s in sorted(RUNS.get(name, {}))]
    return [v for v in got if v is not None]


fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
PANELS = [(("near_target",), "share of defender-steps near a target", ("tab:gray",)),
          (("contacts_attackers", "contacts_deceivers"), "contacts per 1,000 episodes: with attackers | with deceivers",
           ("tab:green", "tab:orange")),
          (("dist_attacker", "dist_deceiver"), "distance to nearest attacker | nearest deceiver",
           ("tab:green", "tab:orange"))]
for ax, (keys, title, colours) in zip(axes, PANELS):
    width = 0.8 / len(keys)
    for i, (key, colour) in enumerate(zip(keys, colours)):
        for x, (name, _, _) in enumerate(ARMS):
            vals = measure(name, key)
            xi = x + (i - (len(keys) - 1) / 2) * width
            if not vals:
                no_deceivers = key == "dist_deceiver" and name == ARMS[0][0]
                if RUNS.get(name) and record["runs"] and not no_deceivers:
                    ax.text(xi, 0.02, "waits for a replay" if key in REPLAYED else "not measured", rotation=90,
                            ha="center", va="bottom", fontsize=7, color="0.5", transform=ax.get_xaxis_transform())
                continue
            ax.bar(xi, float(np.mean(vals)), width=width * 0.9, color=colour, alpha=0.4)
            ax.scatter(xi + np.linspace(-width / 4, width / 4, len(vals)), vals, s=10, color=colour, zorder=3)
    ax.set_xticks(range(len(ARMS)), [t for _, t, _ in ARMS], fontsize=8)
    ax.set_xlim(-0.6, len(ARMS) - 0.4)
    ax.set_title(title, fontsize=10)
if not record["runs"]:
    axes[1].text(0.5, 0.5, f"no measures yet\n(`{BEHAVIOUR_COMMAND}`)", transform=axes[1].transAxes,
                 ha="center", va="center", fontsize=9, color="0.4")
fig.suptitle(f"What the defenders do at {design.CONTROL_POINT} (test episodes; bars: means over the seeds measured, "
             "dots: seeds; green: attackers, orange: deceivers)", fontsize=10)
P.savefig(fig, RESULTS_DIR, "headroom_defenders");
