"""Shared loading, block sums and plot style for the figure notebooks (``notebooks/``).

One place for what every figure shares: the colour of each role (taken from the renderer, so the
curves match the rendered episodes: defenders red, the commander dark red, attackers blue,
deceivers green), the paper's axis wording, and the block sums the paper plots.

The paper plots "sum per 1,000 episodes" against "episodes (thousands)": block k holds the
episodes k*B .. k*B+B-1 (episodes numbered from 0 in start order) with B = 1000. Short runs (the
reduced-length ``--quick`` runs) use a smaller block, ``block_size_for``; their figures say so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from replication.aggregate import interval
from replication.env.render import COLOURS
from replication.paper import PAPER_EPISODES  # noqa: F401  (re-exported: the notebooks' x axes)
from replication.provenance import REPO_DIR

PAPER_BLOCK = 1000
"""Episodes per block in the paper's figures and Table 1."""
ROLE_GROUPS = ("commander", "guardians", "attackers", "deceivers")
"""The paper's role groups, as its reward figures draw them (an agent's role: env.world.ROLES)."""
ROLE_PREFIX = {"commander": "commander_", "guardians": "guardian_", "attackers": "attacker_", "deceivers": "deceiver_"}
ROLE_COLOURS = {
    "commander": COLOURS["commander"],
    "guardians": COLOURS["guardian"],
    "defenders": COLOURS["guardian"],
    "attackers": COLOURS["attacker"],
    "deceivers": COLOURS["deceiver"],
}
COUNT_COLOURS = {
    "T": COLOURS["guardian"],   # defenders' interceptions of any attacking agent
    "Ta": COLOURS["commander"],  # interceptions of attackers
    "Tr": COLOURS["attacker"],  # attackers on a target
}
COUNT_LABELS = {
    "T": "T: interceptions of attacking agents",
    "Ta": "Ta: interceptions of attackers",
    "Tr": "Tr: attackers reaching targets",
}
PAPER_COLOUR = "0.35"
"""Grey for the paper's reported values (markers, bands)."""
X_LABEL = "episodes (thousands)"


def y_label(block: int = PAPER_BLOCK, what: str = "") -> str:
    """The paper's ordinate wording, for blocks of ``block`` episodes."""
    unit = f"sum per {block:,} episodes"
    return f"{what} ({unit})" if what else unit


def style() -> None:
    """Matplotlib defaults for every figure (legible at 8-12 pt on a 150 dpi PNG)."""
    import matplotlib as mpl

    mpl.rcParams.update({
        "figure.dpi": 100,
        "savefig.dpi": 150,
        "font.size": 10,
        "axes.titlesize": 11,
        "axes.labelsize": 10,
        "legend.fontsize": 9,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "svg.hashsalt": "replication",  # stable ids in SVG output
        "svg.fonttype": "none",
    })


# --- data ----------------------------------------------------------------------------------------

INDEX_COLUMNS = ("episode", "episodes")
"""Columns of a log that place its rows (a compact log's rows also have a length), never summed."""


def data_columns(frame: pd.DataFrame) -> list[str]:
    """The columns of a log or a ``role_returns`` frame that ``block_sums`` sums."""
    return [c for c in frame.columns if c not in INDEX_COLUMNS]


def episode_count(log: pd.DataFrame) -> int:
    """Training episodes in (a slice of) a log of either form (``replication.dataview.load_run``)."""
    return int(log["episodes"].sum()) if "episodes" in log else len(log)


def n_episodes(log: pd.DataFrame) -> int:
    """Episodes of the run: one past the last episode of a log of either form (``replication.dataview.load_run``)."""
    last = log.iloc[log["episode"].to_numpy().argmax()]
    return int(last["episode"] + (last["episodes"] if "episodes" in log else 1))


def block_size_for(n_episodes: int, block: int = PAPER_BLOCK) -> int:
    """``block`` for full-length runs; ``n_episodes // 10`` (at least 1) when fewer than ten blocks fit."""
    return int(min(block, max(n_episodes // 10, 1)))


def block_sums(log: pd.DataFrame, columns: Sequence[str], block: int = PAPER_BLOCK) -> pd.DataFrame:
    """Sums of ``columns`` over blocks of ``block`` episodes, indexed by block end in thousands.

    Block k holds episodes k*block .. k*block+block-1; the block ending at episode 81,000 (index
    81.0) is the paper's "80,001-81,000". An incomplete last block is dropped."""
    n_blocks = n_episodes(log) // block
    if n_blocks < 1:
        raise ValueError(f"fewer than {block} episodes in the log")
    if "episodes" in log and (block % int(log["episodes"].iloc[0]) or (log["episode"] % block + log["episodes"] > block).any()):
        raise ValueError(f"a compact log of {int(log['episodes'].iloc[0])}-episode rows cannot be summed in blocks of {block}")
    k = log["episode"].to_numpy() // block
    keep = k < n_blocks
    sums = log.loc[keep, list(columns)].groupby(k[keep]).sum(min_count=1)
    sums.index = (sums.index + 1) * block / 1000.0
    sums.index.name = X_LABEL
    return sums


def agents_of(log: pd.DataFrame, role: str) -> list[str]:
    """Agent names of one role (``commander``, ``guardians``, ``attackers``, ``deceivers``) in a log."""
    prefix = "return/" + ROLE_PREFIX[role]
    return [c.split("/", 1)[1] for c in log.columns if c.startswith(prefix)]


def role_returns(log: pd.DataFrame) -> pd.DataFrame:
    """Per row of a log (an episode, or a compact log's 100 episodes), the summed return of each
    role's agents; a role without agents is left out. The log's index columns come first.

    Also ``defenders`` (commander + guardians) and ``attacking team`` (attackers + deceivers)."""
    out = {}
    for role in ROLE_GROUPS:
        cols = ["return/" + a for a in agents_of(log, role)]
        if cols:
            out[role] = log[cols].sum(axis=1)
    df = pd.DataFrame(out, index=log.index)
    df["defenders"] = df[[r for r in ("commander", "guardians") if r in df]].sum(axis=1)
    df["attacking team"] = df[[r for r in ("attackers", "deceivers") if r in df]].sum(axis=1)
    for i, c in enumerate(c for c in INDEX_COLUMNS if c in log):
        df.insert(i, c, log[c])
    return df


# --- paper marks on our axes ---------------------------------------------------------------------

class PaperScale:
    """Places the paper's numbers on the axes of one of our runs.

    For a full-length run this is the identity. For a reduced-length run, paper episodes are mapped
    to the same fraction of our run (x) and paper counts per 1,000 episodes to counts per ``block``
    (y), so the marks sit where the same shape would put them."""

    def __init__(self, n_episodes: int, paper_episodes: int, block: int):
        self.n_episodes, self.paper_episodes, self.block = int(n_episodes), int(paper_episodes), int(block)
        self.full = self.n_episodes >= self.paper_episodes and self.block == PAPER_BLOCK

    def x(self, paper_episode: float) -> float:
        """Paper episode -> our axis (thousands of our episodes)."""
        return paper_episode * self.n_episodes / self.paper_episodes / 1000.0

    def episode(self, paper_episode: float) -> float:
        """Paper episode -> our episode number."""
        return paper_episode * self.n_episodes / self.paper_episodes

    def y(self, per_1000: float) -> float:
        """Paper count per 1,000 episodes -> count per our block."""
        return per_1000 * self.block / PAPER_BLOCK

    def note(self) -> str:
        if self.full:
            return ""
        return (f"reduced-length run ({self.n_episodes:,} episodes, blocks of {self.block}); "
                f"paper marks rescaled")


def mark_value(ax, x: float, y: float, text: str, colour=PAPER_COLOUR, marker: str = "D", xytext=(6, 6)) -> None:
    """A reported value: a hollow marker at (x, y) with a short label ("paper: 16,040")."""
    ax.plot([x], [y], marker=marker, ms=8, mfc="none", mec=colour, mew=1.8, ls="none", zorder=5)
    ax.annotate(text, (x, y), xytext=xytext, textcoords="offset points", fontsize=8.5, color=colour)


def mark_level(ax, x0: float, x1: float, y: float, text: str, colour=PAPER_COLOUR, lift: float | None = None) -> None:
    """A reported level over an episode range: a dashed horizontal segment with a label just above
    its left end or, where a curve runs close above the segment, ``lift`` points above its middle
    with a line down to it."""
    ax.plot([x0, x1], [y, y], ls="--", lw=1.5, color=colour, zorder=4)
    if lift is None:
        ax.annotate(text, (x0, y), xytext=(2, 4), textcoords="offset points", fontsize=8.5, color=colour)
    else:
        ax.annotate(text, ((x0 + x1) / 2, y), xytext=(0, lift), textcoords="offset points", fontsize=8.5, color=colour,
                    ha="center", va="bottom", arrowprops=dict(arrowstyle="-", color=colour, lw=0.8, shrinkA=0, shrinkB=0))


def mark_band(ax, x0: float, x1: float, lo: float, hi: float, text: str, colour=PAPER_COLOUR) -> None:
    """A reported range over an episode range: a hatched band with a label."""
    ax.fill_between([x0, x1], [lo, lo], [hi, hi], facecolor="none", edgecolor=colour, hatch="///", lw=0.8,
                    alpha=0.6, zorder=1)
    ax.annotate(text, (x1, hi), xytext=(-2, 3), textcoords="offset points", fontsize=8.5, color=colour, ha="right")


def mark_episode(ax, x: float, text: str = "", colour=PAPER_COLOUR, side: str = "right", at: float = 1.0) -> None:
    """A reported moment of training: a dotted vertical line, labelled on ``side`` at height ``at``
    (a fraction of the axes, 1 = top)."""
    ax.axvline(x, ls=":", lw=1.2, color=colour, zorder=1)
    if text:
        dx, ha = (3, "left") if side == "right" else (-3, "right")
        ax.annotate(text, (x, at), xycoords=("data", "axes fraction"), xytext=(dx, -4), textcoords="offset points",
                    fontsize=8.5, color=colour, ha=ha, va="top")


def paper_legend_handle(label: str = "paper (reported)", colour=PAPER_COLOUR, marker: str = "D", ls: str = "--"):
    """A legend entry for marks of the paper's values (by default the grey marks of ``mark_*``)."""
    from matplotlib.lines import Line2D

    return Line2D([], [], marker=marker, mfc="none", mec=colour, ls=ls, color=colour, label=label)


def legend_below(ax, ncol: int = 2, gap: float = 0.2, **kw):
    """The legend of one panel, centred under its x axis label, clear of the data."""
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -gap), ncol=ncol, frameon=False,
                     **{"fontsize": 8, "handlelength": 2.4, "columnspacing": 1.2, **kw})


# --- curves --------------------------------------------------------------------------------------

def plot_reward_curves(ax, rewards: pd.DataFrame, roles: Iterable[str] = ROLE_GROUPS, label_suffix: str = "",
                       block: int = PAPER_BLOCK, **line_kw) -> None:
    """Block sums of role returns (a ``block_sums`` of ``role_returns``), one line per role."""
    for role in roles:
        if role in rewards:
            ax.plot(rewards.index, rewards[role], color=ROLE_COLOURS[role], label=f"{role}{label_suffix}", **line_kw)
    ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(y_label(block, "reward"))


def plot_reward_panels(axes, rewards: pd.DataFrame, block: int = PAPER_BLOCK, label_suffix: str = "", **line_kw) -> None:
    """Two panels: the defenders' roles (commander, guardians) above, the attacking roles
    (attackers, deceivers) below; their reward scales differ by an order of magnitude."""
    top, bottom = axes
    plot_reward_curves(top, rewards, ("commander", "guardians"), label_suffix, block, **line_kw)
    plot_reward_curves(bottom, rewards, ("attackers", "deceivers"), label_suffix, block, **line_kw)
    top.set_xlabel("")


def plot_counts(ax, counts: pd.DataFrame, columns: Iterable[str] = ("T",), label_suffix: str = "",
                block: int = PAPER_BLOCK, colours: dict | None = None, **line_kw) -> None:
    """Block sums of interception/contact counts (``T``, ``Ta``, ``Tr``), one line per column."""
    colours = {**COUNT_COLOURS, **(colours or {})}
    for col in columns:
        ax.plot(counts.index, counts[col], color=colours[col], label=f"{COUNT_LABELS.get(col, col)}{label_suffix}",
                **line_kw)
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(y_label(block, "count"))


def seed_band(curves: dict[int, pd.Series]) -> pd.DataFrame:
    """Per block, the mean over seeds and its 95% bootstrap interval (replication.aggregate.interval,
    scipy.stats.bootstrap over the seeds); columns mean, lo, hi, indexed like the curves (blocks
    that some seed lacks are left out)."""

    frame = pd.concat(curves, axis=1).dropna()
    rows = [(frame.loc[i].mean(), *interval(frame.loc[i].to_numpy())) for i in frame.index]
    return pd.DataFrame(rows, index=frame.index, columns=["mean", "lo", "hi"])


def plot_seeds(ax, curves: dict[int, pd.Series], colour, label: str) -> pd.DataFrame:
    """Each seed's block series as a thin line, their mean as a thick one with its 95% interval as
    a band; returns the band (see ``seed_band``)."""
    band = seed_band(curves)
    if len(curves) == 1:
        ax.plot(band.index, band["mean"], color=colour, lw=2, label=f"{label}, seed {next(iter(curves))} only")
        return band
    for series in curves.values():
        ax.plot(series.index, series, color=colour, lw=0.6, alpha=0.45)
    ax.fill_between(band.index, band["lo"], band["hi"], color=colour, alpha=0.2, lw=0)
    ax.plot(band.index, band["mean"], color=colour, lw=2,
            label=f"{label}, mean of {len(curves)} seeds (95% CI band; thin: each seed)")
    return band


def floor(*axes, headroom: float = 0.12) -> None:
    """Start the y axis at zero and leave ``headroom`` (a fraction) above the autoscaled top for
    the labels of marks; call after every curve and mark."""
    for ax in axes:
        top = ax.get_ylim()[1]
        ax.set_ylim(0, top * (1 + headroom))


def title(ax, text: str, scale: PaperScale | None = None) -> None:
    """Axis title, with the reduced-length note on a second line where it applies."""
    note = scale.note() if scale is not None else ""
    ax.set_title(text + (f"\n({note})" if note else ""))


def savefig(fig, results_dir: str | Path, name: str) -> list[Path]:
    """Write ``results_dir/figures/name.png`` (150 dpi) and ``.svg``, close the figure, and show the
    PNG in the notebook when run in a Jupyter kernel (``show_png``); return the two paths."""
    import matplotlib.pyplot as plt

    out = Path(results_dir) / "figures"
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    fig.savefig(paths[0], dpi=150, bbox_inches="tight", metadata={"Software": None})
    fig.savefig(paths[1], bbox_inches="tight", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    show_png(paths[0])
    return paths


def in_kernel() -> bool:
    """Whether this code runs in a Jupyter kernel (an executed notebook), not a plain interpreter
    or a terminal IPython."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


def show_png(path: str | Path) -> None:
    """Display the PNG file ``path`` as an output of the running notebook cell; nothing outside a
    kernel. The output holds the file's bytes (base64), with no size or other metadata, so an
    executed notebook changes exactly when the figure file does."""
    if not in_kernel():
        return
    from IPython.display import Image, display

    display(Image(filename=str(path), format="png"))


def params(default_data: str = "data", default_results: str = "results") -> tuple[Path, Path]:
    """DATA_DIR and RESULTS_DIR of a notebook: REPLICATION_DATA / REPLICATION_RESULTS as given
    (relative to the working folder), else the defaults below the repository's root."""
    import os


    data = Path(os.environ["REPLICATION_DATA"]) if os.environ.get("REPLICATION_DATA") else REPO_DIR / default_data
    results = Path(os.environ["REPLICATION_RESULTS"]) if os.environ.get("REPLICATION_RESULTS") else REPO_DIR / default_results
    results.mkdir(parents=True, exist_ok=True)
    return data, results


def as_markdown(df: pd.DataFrame, floatfmt="{:,.2f}") -> str:
    """A small DataFrame as a GitHub Markdown table (no tabulate dependency).

    ``floatfmt``: a format string or a function for floats."""
    def fmt(v):
        if v is None or v is pd.NA:
            return ""
        if isinstance(v, (float, np.floating)):
            if np.isnan(v):
                return ""
            return floatfmt(v) if callable(floatfmt) else floatfmt.format(v)
        if isinstance(v, (int, np.integer)):
            return f"{v:,}"
        return str(v)

    cols = [str(df.index.name or "")] + [str(c) for c in df.columns] if df.index.name else [str(c) for c in df.columns]
    # itertuples, not iterrows: a row of iterrows is one Series, which turns the int columns of an
    # all-numeric frame into floats.
    rows = [[fmt(v) for v in (row if df.index.name else row[1:])] for row in df.itertuples(name=None)]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"
