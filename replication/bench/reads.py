"""How often one report build reads each file: ``python -m replication.bench reads [--data DIR]``.

Builds REPORT.md and its tables (``replication.report.generate``) into a temporary folder while
counting every opening of a file below the data folder and below paper/ (``builtins.open`` and
``io.open``, through which pandas, gzip, json and ``Path.read_*`` all open files). Prints the build
time, the distinct files and the openings per folder, and the files opened more than once, most
opened first; ``--json FILE`` writes the same figures. A file read through one cached
``replication.dataview.DataView`` is opened once however often the report asks for it.

What it cannot see: reads that bypass Python's ``open`` (``os.open``, memory maps, C extensions
opening a path themselves). None of the report's readers does that today.
"""

from __future__ import annotations

import argparse
import builtins
import io
import json
import tempfile
import time
from collections import Counter
from pathlib import Path

from replication.paper import PAPER_DIR  # imports no registry: paper/'s decisions are still unread


def count_reads(data_dir: Path, paper_dir: Path, build) -> tuple[Counter, float]:
    """Run ``build()`` while counting openings of files below ``data_dir`` and ``paper_dir``
    (resolved paths); return (path -> openings, seconds)."""
    roots = (Path(data_dir).resolve(), Path(paper_dir).resolve())
    counts: Counter[str] = Counter()
    real_open, real_io_open = builtins.open, io.open

    def note(file):
        if isinstance(file, (str, Path)):
            p = Path(file).resolve()
            if any(p.is_relative_to(r) for r in roots):
                counts[str(p)] += 1

    def counting_open(file, *args, **kwargs):
        note(file)
        return real_open(file, *args, **kwargs)

    def counting_io_open(file, *args, **kwargs):
        note(file)
        return real_io_open(file, *args, **kwargs)

    builtins.open, io.open = counting_open, counting_io_open
    t0 = time.perf_counter()
    try:
        build()
    finally:
        builtins.open, io.open = real_open, real_io_open
    return counts, time.perf_counter() - t0


def measure(data_dir: Path) -> dict:
    """Build the report from ``data_dir`` into a temporary folder, counting reads. The report's
    modules are imported inside the count (the registry reads paper/'s decisions when it is
    imported), so run it in a fresh process: ``python -m replication.bench reads``."""

    def build(tmp: Path) -> None:
        from replication.report.build import generate

        generate(data_dir, tmp)

    with tempfile.TemporaryDirectory() as tmp:
        counts, seconds = count_reads(data_dir, PAPER_DIR, lambda: build(Path(tmp)))
    data_root, paper_root = str(Path(data_dir).resolve()), str(PAPER_DIR.resolve())

    def part(root: str) -> dict:
        mine = {p: n for p, n in counts.items() if p.startswith(root + "/")}
        return {"files": len(mine), "openings": sum(mine.values()), "opened": sorted(p[len(root) + 1:] for p in mine),
                "read_twice_or_more": dict(sorted(((p[len(root) + 1:], n) for p, n in mine.items() if n > 1),
                                                  key=lambda pn: (-pn[1], pn[0])))}

    return {"benchmark": "reads", "seconds": seconds, "data": part(data_root), "paper": part(paper_root)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication.bench reads", description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data", type=Path, help="the data folder (default data/)")
    p.add_argument("--json", type=Path, help="also write the figures to this file")
    args = p.parse_args(argv)
    r = measure(args.data)
    print(f"report build, imports included: {r['seconds']:.1f} s")
    for name in ("data", "paper"):
        part = r[name]
        twice = part["read_twice_or_more"]
        print(f"{name}/: {part['files']} distinct files, {part['openings']} openings, {len(twice)} opened more than once")
        for path, n in list(twice.items())[:10]:
            print(f"  {n:>4} x {path}")
    print(f"paper/ files read: {', '.join(sorted(r['paper']['opened']))}")
    if args.json:
        args.json.write_text(json.dumps(r, indent=1) + "\n")
    return 0
