"""`make replicate`'s pipeline at reduced length, and the published data/ against its manifests."""

import json
import os
from pathlib import Path

import pandas as pd
import pytest
from conftest import replicate_quick

from replication.experiments import PLANS, plan
from replication.replicate import DEFAULT_PLANS, QUICK, plan_eta, status, verify
from replication.rundir import manifest_problems
from replication.runfiles import CONFIG, LOG, MANIFEST, POLICY, PUBLISHED, TEST_STATS
from replication.store import run_folders

PAPER = {r.experiment: r for r in plan("paper")}

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def replicate(cwd, *args):
    return replicate_quick(cwd, *args)


@pytest.fixture(scope="module")
def quick(quick_plan):
    return quick_plan


def test_quick_pipeline_runs_every_experiment_end_to_end(quick):
    cwd, proc = quick
    data = cwd / "scratch" / "quick" / "data"
    for exp in PAPER:
        assert sorted(p.name for p in (data / exp).iterdir()) == sorted(PUBLISHED["full"]), exp
        log = pd.read_csv(data / exp / LOG)
        n = QUICK["long_episodes"] if exp == "long" else QUICK["episodes"]
        assert list(log["episode"]) == list(range(n))
        stats = json.loads((data / exp / TEST_STATS).read_text())
        assert stats["episodes"] == QUICK["test_episodes"]
    assert "verified 49 files in 7 run(s) under scratch/quick/data/: OK" in proc.stdout


def test_second_call_finds_everything_current_and_trains_nothing(quick):
    cwd, _ = quick
    proc = replicate(cwd)
    assert proc.returncode == 0 and "every run of paper in scratch/quick/data/ is current" in proc.stdout


def test_stale_run_is_detected(quick, tmp_path):
    import shutil

    cwd, _ = quick
    data = tmp_path / "data"
    shutil.copytree(cwd / "scratch" / "quick" / "data", data)
    main, control = PAPER["main"], PAPER["control"]
    assert status(main, data, quick=True) == "current"
    m = json.loads((data / "main" / MANIFEST).read_text())
    m["config_digest"] = "0" * 64
    (data / "main" / MANIFEST).write_text(json.dumps(m))
    assert status(main, data, quick=True) == "stale: configuration changed"
    (data / "control" / TEST_STATS).unlink()
    assert status(control, data, quick=True).startswith("stale: missing")
    assert status(main, tmp_path / "nowhere", quick=True) == "missing"


def test_verify_reports_a_changed_file(quick, tmp_path, capsys):
    import shutil

    cwd, _ = quick
    data = tmp_path / "data"
    shutil.copytree(cwd / "scratch" / "quick" / "data", data)
    assert verify(data) == 0
    with open(data / "main" / TEST_STATS, "a") as f:
        f.write(" ")
    assert verify(data) == 1
    assert "main/test_stats.json: sha256 does not match" in capsys.readouterr().out


# ----------------------------------------------------------------------------- published data
DATA = REPO / "data"
MANIFEST_KEYS = ("experiment", "seed", "config", "config_digest", "code_version", "git", "command", "reproduce",
                 "threads", "environment", "train_wall_seconds", "outputs")


def published_runs():
    return run_folders(DATA)[0] if DATA.exists() else []


def test_every_run_of_the_default_plans_is_published():
    """`make replicate` (the default plans) finds every run in data/, so it trains nothing."""
    missing = [r.id for name in DEFAULT_PLANS for r in plan(name) if not (DATA / r.id / MANIFEST).exists()]
    assert not missing, f"data/ lacks {missing}: run `make replicate`"


def test_published_data_is_current_for_the_committed_code_and_configs():
    """data/ is what the code of this commit makes (or certified to make the same bytes): a change
    to a result module or to an experiment's settings must come with its rerun (`make replicate`).
    Runs of a plan still in progress may be missing, never stale."""
    runs = [r for name in PLANS for r in plan(name)]
    stale = {r.id: s for r in runs if (s := status(r, DATA, quick=False)) not in ("current", "missing")}
    assert not stale, f"data/ is not current: {stale}; run `make replicate`"
    from replication.bench.power import panel
    from replication.faults import run_id

    known = {r.id for r in runs} | {run_id(*p) for p in panel()}  # and the fault panel's runs (data/power)
    assert not [str(d.relative_to(DATA)) for d in published_runs() if str(d.relative_to(DATA)) not in known]


@pytest.mark.parametrize("run", published_runs(), ids=lambda p: str(p.relative_to(DATA)))
def test_published_manifest_is_complete_and_hashes_match(run):
    m = json.loads((run / MANIFEST).read_text())
    for key in MANIFEST_KEYS:
        assert key in m, key
    assert m["git"]["commit"] and m["threads"] == 1
    assert set(m["outputs"]) == {p.name for p in run.iterdir() if p.name != MANIFEST}
    assert {CONFIG, POLICY, TEST_STATS} <= set(m["outputs"])
    assert json.loads((run / CONFIG).read_text()) == m["config"]
    assert manifest_problems(run) == []


def test_published_data_stays_small():
    total = sum(p.stat().st_size for p in DATA.rglob("*") if p.is_file()) if DATA.exists() else 0
    assert total < 300 * 2**20, f"data/ is {total / 2**20:.0f} MiB"


@pytest.mark.slow
def test_finished_but_stale_work_folder_is_trained_again(quick, tmp_path):
    """A working folder that finished under other settings is not resumed: it is trained anew."""
    import shutil

    cwd, _ = quick
    work = tmp_path / "scratch" / "quick"
    shutil.copytree(cwd / "scratch" / "quick", work)
    m = json.loads((work / "data" / "sweep-nd0" / MANIFEST).read_text())
    m["code_version"] = "0" * 64
    for folder in ("data", "runs"):
        (work / folder / "sweep-nd0" / MANIFEST).write_text(json.dumps(m))
    proc = replicate(tmp_path, "--only", "sweep-nd0")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "stale: code changed" in proc.stdout
    assert status(PAPER["sweep-nd0"], work / "data", quick=True) == "current"


@pytest.mark.parametrize("exp", ["main", "control"])
def test_pilot_table_in_paper_matches_the_published_pilot_runs(exp):
    """paper/pilot.md's test figures are those of data/pilot-<exp>-s1000-20k, as printed there."""
    stats = json.loads((DATA / f"pilot-{exp}-s1000-20k" / TEST_STATS).read_text())
    row = next(line for line in (REPO / "paper" / "pilot.md").read_text().splitlines()
               if line.startswith(f"| {exp}, seed 1000 |"))
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    expected = [f"{stats['T']:,}", f"{stats['Ta']:,}", f"{stats['Ta_over_T']:.2f}", f"{stats['Tr']:,}",
                f"{stats['lured']:.2f}", f"{stats['deceiver_distance']:.2f}"]
    assert cells == expected


def test_plan_eta_weighs_episodes_by_their_cost_and_leaves_resumed_work_out_of_the_rate():
    total, weight = {"a": 1000, "b": 1000}, {"a": 2.0, "b": 1.0}  # an episode of a costs two of b
    # 100 s for 100 episodes of a (200 work units): 2 units/s; left: 1,800 of a's and 1,000 of b's
    assert plan_eta({"a": 100}, {}, total, weight, 100.0) == pytest.approx(1400.0)
    # a was resumed at 500: only the 100 episodes since count in the rate, not the 600 done
    assert plan_eta({"a": 600}, {"a": 500}, total, weight, 100.0) == pytest.approx(900.0)
    assert plan_eta({"a": 500}, {"a": 500}, total, weight, 100.0) is None  # nothing measured yet
