"""Write .zenodo.json, the metadata Zenodo reads for a release, from CITATION.cff (``make zenodo``).

cffconvert (``-f zenodo``) maps what the two formats share: creators, description (the abstract),
keywords, licence, publication date, title and version. Two things it cannot say are added here:

- Zenodo takes a single licence id, but the archive has two licences: the code is under the one
  CITATION.cff names (MIT), data/ and results/ under the one LICENSE-data gives as its SPDX
  identifier (CC-BY-4.0). The licence id stays the code's, written as the plain id string Zenodo's
  deposit metadata documents, and ``notes`` says which licence covers what.
- The paper the archive replicates (CITATION.cff's references) goes to ``references`` as one line
  of text, with the reference's own notes, which say what the archive does not know about it.

Usage: python scripts/zenodo_json.py [--cff CITATION.cff] [--data-licence LICENSE-data]
[--cffconvert PATH] [--out FILE]; without --out the JSON goes to stdout. The file is written only
after every step has succeeded, so a failed run leaves the previous .zenodo.json as it was.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
SPDX = re.compile(r"SPDX-License-Identifier:\s*([A-Za-z0-9.+-]+)")


def data_licence(path: Path) -> str:
    """The SPDX id that the data licence file states (``SPDX-License-Identifier: ...``)."""
    m = SPDX.search(path.read_text())
    if not m:
        raise SystemExit(f"{path}: states no SPDX-License-Identifier, so the data licence cannot be named")
    return m.group(1)


def reference_text(ref: dict) -> str:
    """One reference of CITATION.cff as a line of text: authors, title, journal, then whichever of
    year, volume, issue, pages and DOI it has, then its notes."""
    authors = "; ".join(", ".join(p for p in (a.get("family-names"), a.get("given-names")) if p) or a.get("name", "")
                        for a in ref.get("authors", []))
    parts = [authors, ref.get("title"), ref.get("journal")]
    pages = "-".join(str(ref[k]) for k in ("start", "end") if k in ref)
    parts += [f"{k} {ref[k]}" for k in ("year", "volume", "issue") if k in ref]
    parts += [f"pages {pages}" if pages else None, f"doi:{ref['doi']}" if "doi" in ref else None]
    text = ". ".join(str(p).rstrip(".") for p in parts if p) + "."
    return text + (f" {ref['notes']}" if ref.get("notes") else "")


def zenodo(cff_path: Path, licence_path: Path, cffconvert: str) -> dict:
    """The .zenodo.json object for ``cff_path``: cffconvert's, with the licences and references added."""
    proc = subprocess.run([cffconvert, "-f", "zenodo", "-i", str(cff_path)], capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        raise SystemExit(f"cffconvert -f zenodo failed on {cff_path}:\n{proc.stdout}{proc.stderr}")
    meta = json.loads(proc.stdout)
    cff = yaml.safe_load(cff_path.read_text())
    code = cff["license"]
    data = data_licence(licence_path)
    meta["license"] = code
    meta["notes"] = (f"Two licences: the code is under {code} (file LICENSE); the runs in data/ and the figures, tables "
                     f"and reports in results/ are under {data} (file LICENSE-data). The licence field names the "
                     "code's licence only.")
    refs = [reference_text(r) for r in cff.get("references", [])]
    if refs:
        meta["references"] = refs
    return meta


def text_of(meta: dict) -> str:
    """The file's text, in cffconvert's own layout (sorted keys, two-space indent, UTF-8)."""
    return json.dumps(meta, sort_keys=True, indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python scripts/zenodo_json.py", description=__doc__.splitlines()[0])
    p.add_argument("--cff", type=Path, default=ROOT / "CITATION.cff")
    p.add_argument("--data-licence", type=Path, default=ROOT / "LICENSE-data")
    p.add_argument("--cffconvert", default=str(ROOT / "build" / "tools" / "bin" / "cffconvert"))
    p.add_argument("--out", type=Path, help="file to write (default: stdout)")
    args = p.parse_args(argv)
    text = text_of(zenodo(args.cff, args.data_licence, args.cffconvert))
    if args.out is None:
        sys.stdout.write(text)
        return 0
    args.out.write_text(text)  # only now: every step before it has succeeded
    return 0


if __name__ == "__main__":
    sys.exit(main())
