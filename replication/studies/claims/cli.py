"""``python -m replication study claims verdicts [--data DIR]``: the claims' verdicts at seed 0 and
across seeds, as the summary's table gives them, printed from data/."""

from __future__ import annotations

import argparse

from replication.dataview import DataView
from replication.studies.claims.read import families
from replication.studies.claims.report import brief, claim_table


def verdicts(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication study claims verdicts", description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data", help="folder of finished runs (default data/)")
    args = p.parse_args(argv)
    view = DataView(args.data)
    print("\n".join(brief(view) + claim_table(families(view))))
    return 0


COMMANDS = {"verdicts": verdicts}
"""command -> function(argv) -> exit status."""
