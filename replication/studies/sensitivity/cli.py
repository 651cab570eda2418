"""The sensitivity study's commands: ``python -m replication study sensitivity screen|select|choose``
(paper/sensitivity.md): print the screen's responses, record the stage-2 points, record the
selected constants. Each decision is recorded once (replication.decision)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from replication.decision import Decision
from replication.paper import reference_counts as paper_reference
from replication.provenance import REPO_DIR
from replication.studies.sensitivity.design import (
    ARCHIVE_POINT,
    CHOSEN,
    POINT,
    POINTS,
    SELECTION,
    read_selection,
)
from replication.studies.sensitivity.read import screen_manifests_sha256, screen_table, stage2_table
from replication.studies.sensitivity.rules import choose, screen_results, select, stage2_verdicts


def main(argv: list[str] | None = None) -> int:
    from datetime import date

    ap = argparse.ArgumentParser(prog="python -m replication study sensitivity",
                                 description="The sensitivity study's stage-1 responses and selection (paper/sensitivity.md).")
    ap.add_argument("command", choices=("screen", "select", "choose"),
                    help="screen: print the responses; select: record the stage-2 points; "
                         "choose: apply the stage-2 criterion and record the selected constants")
    ap.add_argument("--data", default="data")
    args = ap.parse_args(argv)
    data = Path(args.data)
    if args.command == "choose":
        return _choose(data)
    table = screen_table(data)
    results = screen_results(table) if len(table) else []
    for r in results:
        print(f"{r.point}  Tr0 {r.tr0:8.0f}  Tr3 {r.tr3:8.0f}  Ta/T3 {r.ta_t3:5.2f}  lured3 {r.lured3_test:5.2f}  "
              f"score {r.score:+.2f}  {'(i)' if r.low_tr0 else '   '} {'(ii)' if r.luring else ''}")
    print(f"{len(results)} of {len(POINTS)} points complete")
    if args.command == "screen":
        return 0
    if len(results) < len(POINTS):
        print("select: the screen is not complete; run `make sensitivity` first", file=sys.stderr)
        return 2
    chosen = select(results)
    used = screen_manifests_sha256(data)
    record = {"stage2": chosen, "best": chosen[0], "date": date.today().isoformat(),
              "rule": "paper/sensitivity.md, Stage 1 decision", "screen_manifests_sha256": used}
    print(f"stage 2: {', '.join(chosen)} (and {ARCHIVE_POINT}); best point {chosen[0]}")
    recorded = SELECTION.at(REPO_DIR).read().get("screen_manifests_sha256")
    if recorded:
        differ = sum(recorded.get(k) != v for k, v in used.items()) + len(set(recorded) - set(used))
        if differ:
            print(f"{differ} of the {len(used)} screen manifests differ from those the recorded decision lists; the "
                  "points are compared, not the manifests (paper/sensitivity.md, amendment of 2026-12-21 (b))")
    return _record(SELECTION, record, ("stage2", "best"))


def _record(decision: Decision, record: dict, same: tuple[str, ...]) -> int:
    """Write one of the study's decisions (design.SELECTION, design.CHOSEN) into the checkout at
    ``REPO_DIR`` once: a second call with the same result (the keys ``same``) leaves the file as it
    is, its date included; a different result is refused (exit status 2), since a recorded decision
    is never changed (paper/sensitivity.md)."""
    return decision.at(REPO_DIR).record(record, same)


def _choose(data: Path) -> int:
    from datetime import date

    sel = read_selection()
    if not sel.get("stage2"):
        print("choose: no stage-2 points recorded yet (run `select` after the screen)", file=sys.stderr)
        return 2
    points = [ARCHIVE_POINT, *sel["stage2"]]
    verdicts = stage2_verdicts(stage2_table(data, points), paper_reference())
    missing = [p for p in points if p not in verdicts]
    if missing:
        print(f"choose: stage 2 is not complete at {', '.join(missing)}", file=sys.stderr)
        return 2
    for pid, v in verdicts.items():
        print(f"{pid}  criterion {'holds' if v['criterion'] else 'fails'}  D {v['distance']:.3f}")
    best = choose(verdicts)
    record = {"point": best, "scenario": POINT[best].scenario if best else {}, "date": date.today().isoformat(),
              "rule": "paper/sensitivity.md, Selection", "stage2": verdicts}
    print(f"selected: {best} ({POINT[best].label})" if best else
          "the stage-2 criterion holds at no stage-2 point: the seeds study uses the archive's constants")
    return _record(CHOSEN, record, ("point", "scenario", "stage2"))


COMMANDS = {name: (lambda argv, name=name: main([name, *argv])) for name in ("screen", "select", "choose")}
"""``python -m replication study sensitivity COMMAND [--data DIR]``."""
