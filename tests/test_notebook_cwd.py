"""A notebook runs where a reader opens it: JupyterLab starts its kernel in notebooks/, with no
REPLICATION_* variables. The defaults then resolve below the repository's root, and nothing is
written beside the notebook."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"


def test_a_notebook_runs_with_notebooks_as_its_working_folder(tmp_path, monkeypatch):
    import jupytext
    from nbconvert.preprocessors import ExecutePreprocessor

    monkeypatch.delenv("REPLICATION_DATA", raising=False)
    monkeypatch.setenv("REPLICATION_RESULTS", str(tmp_path / "results"))  # the reader's results/ stays untouched
    monkeypatch.setenv("MPLBACKEND", "Agg")
    before = sorted(p.name for p in NOTEBOOKS.iterdir())
    nb = jupytext.read(NOTEBOOKS / "control_run.py")
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    ExecutePreprocessor(timeout=600, kernel_name="python3").preprocess(nb, {"metadata": {"path": str(NOTEBOOKS)}})
    assert sorted(p.name for p in NOTEBOOKS.iterdir()) == before  # no notebooks/results/, nothing else
    assert any((tmp_path / "results" / "figures").glob("*.png"))


def test_params_default_below_the_repository_root(tmp_path, monkeypatch):
    from replication import plotting as P

    monkeypatch.delenv("REPLICATION_DATA", raising=False)
    monkeypatch.setenv("REPLICATION_RESULTS", str(tmp_path / "r"))
    monkeypatch.chdir(NOTEBOOKS)
    data, results = P.params()
    assert data == REPO / "data" and results == tmp_path / "r"
    assert not (NOTEBOOKS / "results").exists()


def test_a_missing_run_says_where_it_looked(tmp_path):
    from replication.dataview import load_run

    with pytest.raises(FileNotFoundError, match=f"{tmp_path / 'nowhere'}.*does not exist: set REPLICATION_DATA"):
        load_run(tmp_path / "nowhere", "sweep-nd0")
    os.makedirs(tmp_path / "data")
    with pytest.raises(FileNotFoundError, match="is this the data folder you meant"):
        load_run(tmp_path / "data", "sweep-nd0")
