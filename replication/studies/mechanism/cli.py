"""The mechanism study's command: ``python -m replication study mechanism record-step1`` writes
paper/mechanism-step1.json once its step-1 runs are in data/ (replication.decision)."""

from __future__ import annotations

import argparse
from pathlib import Path

from replication.studies.mechanism import design as mechanism_design
from replication.studies.mechanism.read import step1_record
from replication.studies.mechanism.report import section


def record_step1(data_dir: Path = Path("data"), repo_dir: Path | None = None) -> int:
    """Write paper/mechanism-step1.json once (``replication.decision.Decision``): 0 when written or
    already recording the same outcome, 1 while step 1 is incomplete, 2 (``EXIT_REFUSED``) when the
    recorded outcome differs from what the runs now give."""
    from datetime import date

    try:
        rec = step1_record(data_dir)
    except ValueError as err:
        print(f"record-step1: {err}")
        return 1
    status = mechanism_design.STEP1.at(repo_dir).record({**rec, "date": date.today().isoformat()})
    if status == 0:
        print(f"step 1: mechanism {rec['verdict']}; step 3 sweeps {', '.join(rec['sweep_points']) or 'no point'}")
    return status


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication study mechanism",
                                description="The mechanism study (paper/mechanism.md): print its report section, "
                                            "or record step 1's outcome once its runs are in data/.")
    p.add_argument("command", choices=("section", "record-step1"))
    p.add_argument("--data", default="data")
    args = p.parse_args(argv)
    if args.command == "record-step1":
        return record_step1(Path(args.data))
    print("\n".join(section(Path(args.data))))
    return 0


COMMANDS = {name: (lambda argv, name=name: main([name, *argv])) for name in ("section", "record-step1")}
"""``python -m replication study mechanism COMMAND [--data DIR]``."""
