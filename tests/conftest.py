"""Fixtures shared by the whole test run."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def replicate_quick(cwd, *args, timeout=900):
    """``python -m replication replicate --quick`` in ``cwd`` (its data go to cwd/scratch/quick)."""
    return subprocess.run([sys.executable, "-m", "replication", "replicate", "--quick", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def quick_plan(tmp_path_factory):
    """The quick plan (every paper experiment at reduced length), trained once for the whole test
    run: (working directory, completed process). Its data are in cwd/scratch/quick/data."""
    cwd = tmp_path_factory.mktemp("quick")
    proc = replicate_quick(cwd, "--jobs", "2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return cwd, proc


@pytest.fixture(scope="session")
def quick_data(quick_plan):
    return quick_plan[0] / "scratch" / "quick" / "data"


@pytest.fixture(scope="session")
def quick_seeds_data(quick_data, tmp_path_factory):
    """The quick plan's runs plus main and sweep-nd0 at seeds 1 and 2 (the archive-seeds plan at
    reduced length), in a copy: the data of the figures and the report across seeds."""
    import shutil

    cwd = tmp_path_factory.mktemp("quick-seeds")
    data = cwd / "scratch" / "quick" / "data"
    shutil.copytree(quick_data, data)
    proc = replicate_quick(cwd, "--plan", "archive-seeds", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return data


QUICK_FIXTURES = {"quick_plan", "quick_data", "quick_seeds_data", "tiny_data"}


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test`` runs two workers, ``--dist loadgroup``), every test that
    reads the quick plan's runs goes to one worker, so that the plan is trained once per test run."""
    for item in items:
        if QUICK_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.xdist_group("quick-data"))
