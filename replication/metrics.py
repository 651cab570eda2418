"""What a run measures: per-episode sums (the log's columns), test statistics, and their bytes.

The per-episode log has one row per episode. Columns: episode; return/<agent>; term/<role>/<term>
(the reward term summed over the episode's steps and over the agents of that role); T, Ta, Tr
(defender-attacking contacts, those with attackers, attacker-target contacts; per pair per step,
summed over steps); contacts/<agent>; lured (share of defender-steps whose nearest attacking agent
is a deceiver); deceiver_distance (mean distance of a deceiver to its nearest defender, over
deceivers and steps; empty without deceivers).

The byte form of logs is fixed here: floats with 6 significant digits, deterministic gzip.
"""

from __future__ import annotations

import gzip
import io

import numpy as np
import pandas as pd

from replication.env.rewards import TERMS
from replication.env.world import BattlefieldEnv

# Which roles each reward term applies to (see replication.env.rewards)
TERM_ROLES = {
    "defender": ("commander", "guardian"),
    "attacker": ("attacker",),
    "deceiver": ("deceiver",),
    "attacking": ("attacker", "deceiver"),
}
# Reward terms that are identically zero under each deceiver reward (no column in the log)
INACTIVE_TERMS = {
    "deception": ("deceiver/evade_distance",),
    "evade": ("deceiver/gauss_quadratic", "deceiver/attacker_distance"),
    "none": ("deceiver/gauss_quadratic", "deceiver/attacker_distance", "deceiver/evade_distance", "deceiver/intercepted"),
}
BLOCK = 100
"""Episodes per row of a compact log (``blocks``)."""


class EpisodeStats:
    """Per-episode sums over the steps of a batch of E parallel episodes (columns: module docstring)."""

    def __init__(self, env: BattlefieldEnv, first_episode: int):
        E, N = env.n_worlds, env.n_agents
        self.env, self.first = env, first_episode
        self.returns = np.zeros((E, N))
        self.terms = np.zeros((len(TERMS), E, N))
        self.counts = np.zeros((3, E), dtype=np.int64)
        self.contacts = np.zeros((E, N), dtype=np.int64)
        self.lured = np.zeros(E)
        self.dec_dist = np.zeros(E)
        self.first_reach = np.zeros(E, dtype=np.int64)  # 0 = no attacker-target contact yet
        self.steps = 0
        roles = np.array(env.roles)
        inactive = INACTIVE_TERMS[env.cfg.deceiver_reward]
        self.term_cols = []  # (column, term index, agent mask)
        for k, term in enumerate(TERMS):
            if term in inactive:
                continue
            for role in TERM_ROLES[term.split("/")[0]]:
                mask = roles == role
                if mask.any():
                    self.term_cols.append((f"term/{role}/{term.split('/')[1]}", k, mask))

    def add(self, reward: np.ndarray, info: dict) -> None:
        self.returns += reward
        self.terms += np.stack([info["terms"][t] for t in TERMS])
        self.counts += np.stack([info["T"], info["Ta"], info["Tr"]])
        self.contacts += info["contacts"]
        self.lured += info["lured"].mean(axis=1)
        if self.env.n_dec:
            self.dec_dist += info["deceiver_nearest_defender"].mean(axis=1)
        self.steps += 1
        self.first_reach[(self.first_reach == 0) & (np.asarray(info["Tr"]) > 0)] = self.steps

    def columns(self) -> dict[str, np.ndarray]:
        env, E = self.env, self.env.n_worlds
        cols: dict[str, np.ndarray] = {"episode": np.arange(self.first, self.first + E)}
        for i, name in enumerate(env.names):
            cols[f"return/{name}"] = self.returns[:, i]
        for col, k, mask in self.term_cols:
            cols[col] = self.terms[k][:, mask].sum(axis=1)
        cols["T"], cols["Ta"], cols["Tr"] = self.counts
        for i, name in enumerate(env.names):
            cols[f"contacts/{name}"] = self.contacts[:, i]
        cols["lured"] = self.lured / self.steps
        cols["deceiver_distance"] = self.dec_dist / self.steps if env.n_dec else np.full(E, np.nan)
        return cols

    def reach(self) -> dict[str, np.ndarray]:
        """Per episode: ``Tr`` and ``first_reach``, the first step (1 to episode_len) at which an
        attacker touches a target (0 if none does). Not part of the log's columns."""
        return {"episode": np.arange(self.first, self.first + self.env.n_worlds), "Tr": self.counts[2].copy(),
                "first_reach": self.first_reach.copy()}

    def csv(self, header: bool) -> str:
        """The batch as CSV text (floats with 6 significant digits)."""
        cols = self.columns()
        lines = [",".join(cols)] if header else []
        fmt = [("{:d}" if np.issubdtype(v.dtype, np.integer) else "{:.6g}") for v in cols.values()]
        for row in zip(*cols.values()):
            lines.append(",".join("" if (f != "{:d}" and np.isnan(x)) else f.format(x) for f, x in zip(fmt, row)))
        return "\n".join(lines) + "\n"


def summarize(log: pd.DataFrame) -> dict:
    """Test statistics: sums of T, Ta, Tr over the episodes, Ta/T, mean return per agent, mean lured
    share and (with deceivers) mean deceiver-defender distance."""
    T, Ta, Tr = (int(log[k].sum()) for k in ("T", "Ta", "Tr"))
    out = {"episodes": len(log), "T": T, "Ta": Ta, "Tr": Tr, "Ta_over_T": (Ta / T) if T else None}
    out["mean_return"] = {c.split("/", 1)[1]: float(log[c].mean()) for c in log.columns if c.startswith("return/")}
    out["lured"] = float(log["lured"].mean())
    if log["deceiver_distance"].notna().any():
        out["deceiver_distance"] = float(log["deceiver_distance"].mean())
    return out


def reach_frame(reach: pd.DataFrame) -> pd.DataFrame:
    """The test-phase reach table as written (``test_reach.csv.gz``): episode, Tr, first_reach
    (empty where no attacker reached a target)."""
    out = reach[["episode", "Tr"]].copy()
    out["first_reach"] = reach["first_reach"].where(reach["first_reach"] > 0).astype("Int64")
    return out


def decompose_tr(reach: pd.DataFrame) -> dict:
    """Tr of a set of episodes as a product (paper/mechanism.md, "Decomposition").

    ``reach``: one row per episode with columns Tr and first_reach (NaN or 0 where no attacker
    touched a target). Returns episodes; ``reach_share``, the share of episodes in which an attacker
    reaches a target; ``first_step``, the mean first step at which one does (over those episodes);
    ``dwell``, mean Tr per reaching episode (attacker-target pair-steps); and ``Tr_per_1000`` =
    1000 x reach_share x dwell, which equals 1000 x Tr / episodes."""
    fr = pd.to_numeric(reach["first_reach"], errors="coerce").fillna(0).to_numpy()
    tr = reach["Tr"].to_numpy(float)
    hit = fr > 0
    n, k = len(fr), int(hit.sum())
    share = k / n if n else float("nan")
    dwell = float(tr[hit].mean()) if k else 0.0
    return {"episodes": n, "reached": k, "reach_share": share,
            "first_step": float(fr[hit].mean()) if k else float("nan"),
            "dwell": dwell, "Tr_per_1000": 1000.0 * share * dwell}


def is_count(column: str) -> bool:
    """Whether a log column counts events (summed over a block) rather than measures (averaged)."""
    return column in ("T", "Ta", "Tr") or column.startswith("contacts/")


def block_totals(compact: pd.DataFrame) -> pd.DataFrame:
    """A compact log (``blocks``) as totals per row: column ``episode`` (the row's first episode),
    ``episodes``, and every column summed over the row's episodes (the averages times ``episodes``).
    Sums over rows of this frame equal the sums over the same episodes of the per-episode log, up
    to the 6 significant digits the compact log keeps."""
    out = pd.DataFrame({"episode": compact["first_episode"].to_numpy(), "episodes": compact["episodes"].to_numpy()})
    n = compact["episodes"].to_numpy(float)
    for c in compact.columns:
        if c not in ("first_episode", "episodes"):
            out[c] = compact[c] if is_count(c) else compact[c].to_numpy(float) * n
    return out


def blocks(log: pd.DataFrame, size: int = BLOCK) -> pd.DataFrame:
    """A compact log: one row per ``size`` consecutive episodes (the last block may be shorter).

    Columns: first_episode, episodes, then every count column (T, Ta, Tr, contacts/*) summed and
    every other column (returns, terms, lured, deceiver_distance) averaged over the block's episodes.
    """
    key = log["episode"].to_numpy() // size
    grouped = log.drop(columns="episode").groupby(key, sort=True)
    counts = [c for c in log.columns if is_count(c)]
    out = pd.DataFrame({"first_episode": grouped.size().index.to_numpy() * size, "episodes": grouped.size().to_numpy()})
    for c in log.columns:
        if c == "episode":
            continue
        out[c] = (grouped[c].sum() if c in counts else grouped[c].mean()).to_numpy()
    return out


def frame_csv_bytes(df: pd.DataFrame) -> bytes:
    """A table's CSV bytes (floats with 6 significant digits, LF line ends)."""
    return df.to_csv(index=False, float_format="%.6g", lineterminator="\n").encode()


def gzip_bytes(raw: bytes) -> bytes:
    """Deterministic gzip (no timestamp or file name in the header)."""
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0, compresslevel=9) as g:
        g.write(raw)
    return buf.getvalue()
