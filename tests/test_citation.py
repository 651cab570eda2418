"""Citation metadata: CITATION.cff validates against CFF 1.2.0, .zenodo.json is made from it; the code is
MIT-licensed, data/ and results/ CC BY 4.0."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAPER_TITLE = "A Deep Reinforcement Learning Method based on Deterministic Policy Gradient for Multi-Agent Cooperative Competition"
TITLE = "Replication of Zuo: MADDPG deception tactics in a multi-agent particle world"


def cffconvert() -> str:
    """cffconvert from build/tools (where `make test` installs it), the environment, or PATH."""
    for local in (REPO / "build" / "tools" / "bin" / "cffconvert", Path(sys.executable).parent / "cffconvert"):
        if local.exists():
            return str(local)
    found = shutil.which("cffconvert")
    if not found:
        pytest.fail("cffconvert is not installed: `make test` installs it into build/tools (see the Makefile)")
    return found


def test_citation_cff_validates():
    proc = subprocess.run([cffconvert(), "--validate", "-i", str(REPO / "CITATION.cff")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = (proc.stdout + proc.stderr).lower()
    assert "are valid according to schema" in out and "invalid" not in out, out


def test_citation_cff_names_the_archive_and_the_paper():
    text = (REPO / "CITATION.cff").read_text()
    for needle in (TITLE, PAPER_TITLE, "Control Engineering and Applied Informatics", "family-names: Zuo",
                   "given-names: Xuan", "version: 1.0.0", 'date-released: "2026-12-14"', "license: MIT",
                   "type: article", 'name: "The replication archive authors"'):
        assert needle in text, needle


def test_zenodo_json_is_made_from_the_cff():
    """.zenodo.json is `cffconvert -f zenodo`'s output (`make zenodo`), never kept by hand."""
    proc = subprocess.run([cffconvert(), "-f", "zenodo", "-i", str(REPO / "CITATION.cff")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((REPO / ".zenodo.json").read_text()) == json.loads(proc.stdout), "run `make zenodo`"
    meta = json.loads(proc.stdout)
    assert meta["title"] == TITLE and meta["version"] == "1.0.0"


def test_license_is_mit_for_the_code_and_cc_by_for_the_data():
    text = (REPO / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 The replication archive authors" in text
    data = (REPO / "LICENSE-data").read_text()
    assert "CC-BY-4.0" in data and "data/" in data and "results/" in data
