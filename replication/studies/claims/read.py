"""The runs of data/ as the report reads them: ``LoadedRun`` (one finished run in memory, its block
sums and the mapping of the paper's episodes onto it) and ``load_seed`` (the runs of one family at
one seed, read once: ``SeedRuns``), and every family at every seed data/ holds (``load_families``).
This is the only module of the claims' study that reads files; which runs it reads is ``design``'s.

``LoadedRun`` is a run read from data/; the registry's run (an experiment at a seed, not yet
read) is ``replication.experiments.Run``.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import pandas as pd

from replication.dataview import load_run, load_test_log, view_of
from replication.plotting import (
    PAPER_BLOCK,
    PAPER_EPISODES,
    PaperScale,
    block_size_for,
    block_sums,
    data_columns,
    n_episodes,
    role_returns,
)
from replication.studies.claims.design import FAMILIES, READS, run_folder


class LoadedRun:
    """One finished run of data/, in memory: its training log, test statistics, configuration and
    test log, its block sums, and the mapping of paper episodes onto it. Built from frames
    (``LoadedRun(exp, log, test, cfg, test_log)``) or read from a data folder (``LoadedRun.read``);
    nothing here reads a file after that."""

    def __init__(self, exp: str, log: pd.DataFrame, test: dict, cfg: dict, test_log: pd.DataFrame,
                 block: int | None = None, folder: str | None = None):
        self.exp, self.folder = exp, folder or exp
        self.log, self.test, self.cfg, self.test_log = log, test, cfg, test_log
        self.n = n_episodes(self.log)
        self.block = block or block_size_for(self.n)
        self.scale = PaperScale(self.n, PAPER_EPISODES[exp], self.block)
        self.n_deceivers = int(self.cfg["scenario"]["n_deceivers"])

    @classmethod
    def read(cls, data_dir: Path, exp: str, folder: str | None = None, block: int | None = None) -> "LoadedRun":
        """The run of the paper's experiment ``exp`` in ``data_dir/folder`` (default: ``exp``);
        FileNotFoundError if it is not there."""
        folder = folder or exp
        log, test, cfg = load_run(data_dir, folder)
        return cls(exp, log, test, cfg, load_test_log(data_dir, folder), block, folder)

    @property
    def full(self) -> bool:
        return self.scale.full

    @cached_property
    def blocks(self) -> pd.DataFrame:
        """Per block: T, Ta, Tr, role and team returns, each agent's return."""
        roles = role_returns(self.log)
        agents = [c for c in self.log.columns if c.startswith("return/")]
        frame = pd.concat([self.log[["T", "Ta", "Tr", *agents]], roles], axis=1)
        return block_sums(frame, data_columns(frame), self.block)

    def window(self, lo: float, hi: float) -> pd.DataFrame:
        """Blocks overlapping the paper's episodes (lo, hi), mapped onto this run."""
        a, b = self.scale.episode(lo), self.scale.episode(hi)
        end = self.blocks.index.to_numpy() * 1000.0
        start = end - self.block
        return self.blocks[(start < b) & (end > a)]

    def last_block_log(self) -> pd.DataFrame:
        n_blocks = self.n // self.block
        return self.log[(self.log["episode"] >= (n_blocks - 1) * self.block) & (self.log["episode"] < n_blocks * self.block)]

    def y(self, per_1000: float) -> float:
        return self.scale.y(per_1000)

    def when(self, x_thousands: float) -> str:
        """A block end of this run (thousands of our episodes), in the paper's episode numbers."""
        ep = x_thousands * 1000.0
        if self.full:
            return f"episode {ep:,.0f}"
        return f"paper-scale episode {ep * self.scale.paper_episodes / self.n:,.0f} (our {ep:,.0f})"

    def per_1000(self, count: float) -> float:
        """A count of one of our blocks, as a count per 1,000 episodes."""
        return count * PAPER_BLOCK / self.block


SeedRuns = dict[str, "LoadedRun | None"]
"""The runs of one family at one seed, by the paper's experiment (main, control, long, sweep-ndK);
``None`` where data/ lacks the run, or the registry holds no such experiment (as the recon family
before the study's selection)."""


def load_seed(data_dir: Path, seed: int = 0, family: str = "paper", experiments=READS) -> SeedRuns:
    """Read the runs of ``family`` at ``seed`` from ``data_dir``, each once (``SeedRuns``)."""
    runs: SeedRuns = {}
    for exp in experiments:
        folder = run_folder(exp, seed, family)
        try:
            runs[exp] = None if folder is None else LoadedRun.read(data_dir, exp, folder)
        except FileNotFoundError:
            runs[exp] = None
    return runs


def seeds_present(data_dir: Path, family: str = "paper", max_seed: int = 20) -> list[int]:
    """Seeds at which data/ holds the family's main run (paper seed 0: data/main)."""
    folders = {s: run_folder("main", s, family) for s in range(max_seed)}
    view = view_of(data_dir)
    return [s for s, f in folders.items() if f and view.manifest(f) is not None]


def seed_data(data_dir: Path, seeds: list[int], family: str = "paper") -> dict[int, SeedRuns]:
    """The family's runs at each seed (``load_seed``), read once and shared by the verdicts and the
    tables across seeds."""
    return {s: load_seed(data_dir, s, family) for s in seeds}


def load_families(data_dir: Path) -> dict[str, dict[int, SeedRuns]]:
    """Every family's runs at every seed data/ holds its main run at (``seed_data``), read once: what
    the report and the summary judge."""
    return {f: seed_data(data_dir, seeds_present(data_dir, f), f) for f in FAMILIES}


def seed_zero(loaded: dict[str, dict[int, SeedRuns]], data_dir: Path) -> SeedRuns:
    """The archive's constants at seed 0 (the seed-0 report's runs), from ``loaded`` if it holds them."""
    return loaded.get("paper", {}).get(0) or load_seed(data_dir)




def families(data_dir) -> dict[str, dict[int, SeedRuns]]:
    """``load_families`` of a data folder or DataView, once per view (the report's sections, its
    tables and the summary all judge the same runs)."""
    view = view_of(data_dir)
    return view.derived("claims: families", lambda: load_families(view))


def seed_zero_runs(data_dir) -> SeedRuns:
    """The archive's constants at seed 0 (``seed_zero`` of ``families``), once per view."""
    view = view_of(data_dir)
    return view.derived("claims: seed 0", lambda: seed_zero(families(view), view))
