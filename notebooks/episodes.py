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
# # Rendered test episodes: paper Figs 2 and 7
#
# One noise-free test episode of the trained main policies (Fig 2, deception reward) and one of
# the control policies (Fig 7, deceivers that only evade), drawn 600x600 as in the paper: larger
# red discs are defenders (dark red: the commander), small blue discs attackers, small green
# discs deceivers, dark blue dots targets, the black disc the obstacle, light green discs forests.
#
# The episode is the first one of the rendering stream (episode seed 0), not a chosen one. Its
# frames are drawn from the agent and landmark positions recorded in
# `DATA/<experiment>/test_trajectories.json` when the run was tested; no policy is played here, so
# the figures and animations depend only on `DATA/`. The numbers in each title are that episode's
# log row, recorded in the same file. GIF and MP4 of the episode go to `RESULTS/episodes/`; the
# strips below show six of its 26 frames. Claims M7 and C5 are judged in the report by luring
# measures over all test episodes, since a single picture cannot carry them.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from replication import plotting as P
from replication.env.render import COLOURS, FRAME_SECONDS, save_animation, trajectory_frames
from replication.rundir import read_config, read_json
from replication.runfiles import TRAJECTORIES

P.style()
DATA_DIR, RESULTS_DIR = P.params()
EPISODE_SEED = 0
N_STILLS = 6
LEGEND = [Patch(color=COLOURS[k], label=label) for k, label in (
    ("commander", "commander"), ("guardian", "guardian"), ("attacker", "attacker"), ("deceiver", "deceiver"),
    ("target", "target"), ("obstacle", "obstacle"), ("forest", "forest"))]


def episode(exp):
    """Animations of the recorded episode, its frames, its log row (an empty value as NaN) and the
    run's configuration."""
    run = Path(DATA_DIR) / exp
    cfg = read_config(run)
    recorded = read_json(run / TRAJECTORIES, "recorded test episodes")["episodes"]
    trajectory = next(t for t in recorded if t["episode_seed"] == EPISODE_SEED)
    frames = trajectory_frames(trajectory)
    row = {k: float("nan") if v is None else v for k, v in trajectory["log"].items()}
    out = Path(RESULTS_DIR) / "episodes"
    paths = [save_animation(frames, out / f"{cfg.experiment}_episode{EPISODE_SEED}.{ext}") for ext in ("gif", "mp4")]
    return paths, frames, row, cfg


def strip(exp, fig_no, what):
    paths, frames, row, cfg = episode(exp)
    steps = np.linspace(0, len(frames) - 1, N_STILLS).round().astype(int)
    fig, axes = plt.subplots(2, N_STILLS // 2, figsize=(10, 7.8))
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.07, top=0.86, wspace=0.04, hspace=0.12)
    for ax, k in zip(axes.flat, steps):
        ax.imshow(frames[k])
        ax.set_title(f"step {k} (t = {k * FRAME_SECONDS:.1f} s)", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.grid(False)
        for side in ax.spines.values():
            side.set_visible(True)
            side.set_color("0.6")
    n_d = cfg.scenario.n_deceivers
    dd = row["deceiver_distance"]
    fig.suptitle(
        f"Fig {fig_no}, {what}: one test episode after {cfg.episodes:,} training episodes\n"
        f"this episode: T {int(row['T'])}, Ta {int(row['Ta'])}, Tr {int(row['Tr'])}; defender-steps nearest to a deceiver "
        f"{row['lured']:.0%} (chance {n_d / (n_d + 2):.0%}); deceiver-defender distance {dd:.2f}",
        fontsize=10.5, y=0.975)
    fig.legend(handles=LEGEND, loc="lower center", ncol=len(LEGEND), fontsize=9, bbox_to_anchor=(0.5, 0.0),
               frameon=False)
    P.savefig(fig, RESULTS_DIR, f"fig{fig_no:02d}_{exp}_episode")
    for p in paths:
        print(p)
    return frames


# %% [markdown]
# ## Fig 2: main policies (deception reward)

# %%
main_frames = strip("main", 2, "main run (deception reward)")

# %% [markdown]
# ## Fig 7: control policies (deceivers only evade)

# %%
control_frames = strip("control", 7, "control run (deceivers only evade)")
