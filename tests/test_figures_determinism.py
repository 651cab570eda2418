"""Rebuilding results from the same data changes no byte (figures, tables, executed notebook)."""

import base64
import filecmp
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_two_builds_of_the_sweep_notebook_are_byte_identical(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    out, first = tmp_path / "results", tmp_path / "first"
    for k in (1, 2):  # the same output folder both times
        subprocess.run([sys.executable, "-m", "replication.figures", "--data", str(REPO / "data"), "--results", str(out),
                        "--only", "deceiver_sweep", "--no-report"], cwd=REPO, env=env, check=True, capture_output=True, timeout=600)
        if k == 1:
            shutil.copytree(out, first)
    outs = [first, out]
    files = sorted(p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file())
    assert any(f.suffix == ".png" for f in files) and any(f.suffix == ".ipynb" for f in files)
    assert files == sorted(p.relative_to(outs[1]) for p in outs[1].rglob("*") if p.is_file())
    different = [str(f) for f in files if not filecmp.cmp(outs[0] / f, outs[1] / f, shallow=False)]
    assert not different, different
    nb = json.loads((out / "notebooks" / "deceiver_sweep.ipynb").read_text())  # the figure inline, as the file's bytes
    shown = [o["data"]["image/png"] for c in nb["cells"] for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert [base64.b64decode(b) for b in shown] == [(out / "figures" / "sweep_vs_nd.png").read_bytes()]
