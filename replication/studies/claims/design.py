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
