"""Which runs the paper's claims are judged on: the sweep's experiments, the families (the
archive's constants and the sensitivity study's selection), the experiments read at a seed, and
the seeds the plans run them at. The rules themselves are in ``rules``; the claims' statements in
paper/claims.md."""

from __future__ import annotations

from replication.experiments import EXPERIMENTS, plan, sweep_runs
from replication.experiments import Run as RegistryRun

SWEEP = sweep_runs()  # N_d -> experiment
"""Experiment holding each N_d of the sweep (N_d = 3 is the main run)."""


FAMILIES = {"paper": "constants fixed before any data", "recon": "constants selected by the sensitivity study"}
"""The families of the paper's experiments the report judges, with their labels: the archive's
own constants (data/<experiment> at seed 0, data/paper/ at other seeds) and the sensitivity
study's selection (data/recon/, experiments recon-<name>)."""


def family_experiment(exp: str, family: str = "paper") -> str:
    """The registry's name of the paper's experiment ``exp`` (main, control, ...) in ``family``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    return exp if family == "paper" else f"{family}-{exp}"


READS = ("main", "control", "long", *[e for e in SWEEP.values() if e != "main"])
"""The paper's experiments the report reads at a seed: the claims' rules (each declares its own,
``rules.RULES``) and Tables 1-2."""

def run_folder(exp: str, seed: int = 0, family: str = "paper") -> str | None:
    """The folder under data/ of the paper's experiment ``exp`` at ``seed`` in ``family``; None if
    the registry holds no such experiment."""
    name = family_experiment(exp, family)
    return RegistryRun(name, seed).folder if name in EXPERIMENTS else None


def planned_seeds(exp: str, family: str = "paper") -> frozenset[int]:
    """The seeds at which the plans run the paper's experiment ``exp`` (main, control, long, ...) in
    ``family``: the registry's seeds of the experiment, and for the archive's constants also the
    archive-seeds plan's (main and sweep-nd0 at seeds 1-2)."""
    name = family_experiment(exp, family)
    if name not in EXPERIMENTS:
        return frozenset()
    return frozenset(EXPERIMENTS[name].seeds) | {r.seed for r in plan("archive-seeds") if r.experiment == name}


def selection_seeds() -> list[int]:
    """The recon family's seeds whose runs are the sensitivity study's own, and so selected its
    constants (Experiment.shared); empty before the selection, or if it selected no point."""
    return sorted({s for e in EXPERIMENTS.values() if e.family == "recon" for s, _ in e.shared
                   if RegistryRun(e.name, s).folder.startswith("sensitivity/")})


SHORT = {
    "M1": "rewards climb, sag, climb again; attackers gain from about 70k",
    "M2": "T peaks early, then stays within 12,000-22,500",
    "M3": "Ta peaks early; about a tenth of T at 29k-35k",
    "M4": "Tr about 1,000 per block at 29k-35k",
    "M5": "Tr well above Ta from about 70k",
    "M6": "Tr highest in the last block (16,040)",
    "M7": "in a test episode, deceivers pull defenders away",
    "C1": "control: defenders' reward climbs from about 65k",
    "C2": "control: Ta/T above main's; Ta past 10,000 near 70k",
    "C3": "control: Tr grows linearly, below main's",
    "C4": "control: Ta above Tr",
    "C5": "control: attackers hemmed in, deceivers stay away",
    "L1": "long: T and Ta climb after 81k",
    "L2": "long: Tr goes down after about 90k",
    "L3": "long: about 80k episodes suit attackers best",
    "S1": "sweep: Ta/T falls with each added deceiver",
    "S2": "sweep: test Ta falls with each added deceiver",
    "S3": "sweep: Tr grows with each deceiver up to N_d = 3",
    "S4": "protocol: 81,000 training, 1,000 test episodes",
}
"""Each claim in a few words (the full statements: paper/claims.md)."""
