"""Figures and report: block sums, verdict rules, and the whole build on tiny trainings.

The end-to-end tests use the quick plan's runs (every experiment at reduced length, trained once
per test session: tests/conftest.py). In the fast tier they run ``python -m replication.report``
on them (seconds) and check that every table appears, that the report covers every claim, and that
its numbers are the data's. In the slow tier the same checks run again on the report of the whole
build, ``python -m replication.figures`` (every notebook executed, about two minutes), whose
figures, executed notebooks and animations are checked as well.
"""

import base64
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replication import compute
from replication import plotting as P
from replication import stats as analysis_stats
from replication.dataview import load_run
from replication.paper import statements as paper_statements
from replication.report import build as R
from replication.runfiles import TEST_STATS
from replication.studies.claims import design as claims_design
from replication.studies.claims import rules as AC
from replication.studies.claims import tables as analysis_tables

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
FIGURES = ["headroom_arms", "headroom_sweeps", "headroom_defenders",
           "fig02_main_episode", "fig03_main_rewards", "fig04_main_T", "fig05_main_Ta", "fig06_main_Tr",
           "fig07_control_episode", "fig08_control_rewards", "fig09_control_T", "fig10_control_Ta", "fig11_control_Tr",
           "fig12_long_rewards", "fig13_long_T", "fig14_long_Ta", "fig15_long_Tr", "sweep_vs_nd", "sensitivity_screen", "sensitivity_stage2", "sensitivity_stage2_curves", "sensitivity_ablation",  # noqa: E501
           "seeds_paper_main", "seeds_paper_control", "seeds_paper_long", "seeds_paper_sweep"]
TABLES = ["claims", "readings", "table1_train_last_block", "table2_test", "compute", "overlap"]
NOTEBOOKS = ["main_run", "control_run", "long_run", "deceiver_sweep", "episodes", "sensitivity", "seeds", "headroom"]


def run(*args, timeout=600):
    return subprocess.run([sys.executable, *args], cwd=REPO, env=ENV, capture_output=True, text=True, timeout=timeout)


# --- helpers, on synthetic logs --------------------------------------------------------------------

def synthetic_log(n=25, n_deceivers=1):
    ep = np.arange(n)
    cols = {"episode": ep, "T": ep % 3, "Ta": ep % 2, "Tr": np.ones(n, int), "lured": np.full(n, 0.5)}
    for a in ["commander_0", "guardian_0", "guardian_1", "attacker_0", "attacker_1",
              *[f"deceiver_{i}" for i in range(n_deceivers)]]:
        cols[f"return/{a}"] = np.full(n, 1.0)
    return pd.DataFrame(cols).sample(frac=1.0, random_state=0)  # rows in any order


def test_block_sums_cover_whole_blocks_indexed_by_block_end():
    log = synthetic_log(25)
    b = P.block_sums(log, ["T", "Tr"], block=10)
    assert list(b.index) == [0.01, 0.02]  # the incomplete third block is dropped
    assert b.index.name == P.X_LABEL
    assert b.loc[0.01, "T"] == sum(e % 3 for e in range(10))
    assert b.loc[0.02, "T"] == sum(e % 3 for e in range(10, 20))
    assert (b["Tr"] == 10).all()


def test_role_returns_sum_agents_per_role_and_omit_missing_roles():
    r = P.role_returns(synthetic_log(5, n_deceivers=2))
    assert (r["guardians"] == 2).all() and (r["attackers"] == 2).all() and (r["deceivers"] == 2).all()
    assert (r["defenders"] == 3).all() and (r["attacking team"] == 4).all()
    assert "deceivers" not in P.role_returns(synthetic_log(5, n_deceivers=0))


def test_markdown_table_keeps_int_columns_int_beside_float_columns():
    df = pd.DataFrame({"runs": [3, 12], "core-hours": [0.25, 1234.5]}, index=pd.Index(["a", "total"], name="group"))
    assert P.as_markdown(df, "{:,.1f}").splitlines() == [
        "| group | runs | core-hours |", "|---|---|---|", "| a | 3 | 0.2 |", "| total | 12 | 1,234.5 |"]
    missing = pd.DataFrame({"x": ["a|b"], "y": [float("nan")]})
    assert P.as_markdown(missing).splitlines()[2] == "| a\\|b |  |"


def test_block_size_and_paper_scale():
    assert P.block_size_for(81_000) == 1000
    assert P.block_size_for(300) == 30
    full = P.PaperScale(81_000, 81_000, 1000)
    assert full.full and full.x(70_000) == 70.0 and full.y(16_040) == 16_040 and full.note() == ""
    short = P.PaperScale(300, 81_000, 30)
    assert not short.full and short.x(81_000) == pytest.approx(0.3) and short.y(1000) == 30
    assert "reduced-length" in short.note()


def test_bootstrap_interval_is_reproducible_and_brackets_the_estimate():
    rng = np.random.default_rng(1)
    log = pd.DataFrame({"T": rng.integers(0, 5, 500), "Ta": rng.integers(0, 3, 500), "Tr": rng.integers(0, 2, 500),
                        "lured": rng.random(500)})
    a, b = analysis_stats.bootstrap_ci(log, analysis_stats.ratio_stat), analysis_stats.bootstrap_ci(log, analysis_stats.ratio_stat)
    assert a == b
    assert a[0] < analysis_stats.ratio(log) < a[1]
    lo, hi = analysis_stats.bootstrap_ci(log, analysis_stats.per_1000("Tr"))
    assert lo < log["Tr"].sum() * 1000 / 500 < hi


def test_verdict_follows_the_parts():
    o = lambda *parts, **kw: AC.Outcome([(str(i), p) for i, p in enumerate(parts)], "", **kw).verdict
    assert o(True, True) == "reproduced"
    assert o(True, False) == "partly"
    assert o(False, False) == "not reproduced"
    assert o(True, None) == "not testable"
    assert o(False, True, protocol=True) == "not testable"


def test_every_claim_has_a_rule_and_a_statement():
    statements = paper_statements()
    assert set(statements) == set(AC.RULES)
    assert len(AC.RULES) == 19


def test_reported_data_match_the_shared_paper_numbers():
    tables = pd.read_csv(REPO / "paper" / "reported_tables.csv")
    assert len(tables) == 10
    row = tables[(tables["split"] == "train_last_1000") & (tables["n_deceivers"] == 3)].iloc[0]
    assert (row["T"], row["Ta"], row["Tr"]) == (13_512, 5_271, 16_040)
    figs = pd.read_csv(REPO / "paper" / "reported_figures.csv")
    assert list(figs.columns) == ["claim_id", "quantity", "value", "episodes", "source"]
    assert set(figs["claim_id"]) <= set(AC.RULES)
    assert 14_724 in figs["value"].values and 5_946 in figs["value"].values


def test_savefig_outside_a_kernel_writes_files_and_shows_nothing(tmp_path, capsys):
    import matplotlib.pyplot as plt

    assert not P.in_kernel()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    paths = P.savefig(fig, tmp_path, "line")
    assert paths == [tmp_path / "figures" / "line.png", tmp_path / "figures" / "line.svg"]
    assert all(p.stat().st_size > 0 for p in paths)
    assert capsys.readouterr().out == ""


# --- the whole build on tiny trainings -----------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_data(quick_seeds_data):
    """The quick plan's runs, with main and sweep-nd0 also at seeds 1 and 2 (tests/conftest.py)."""
    return quick_seeds_data


@pytest.fixture(scope="module")
def full_build(tiny_data, tmp_path_factory):
    """RESULTS of ``python -m replication.figures`` on the tiny data: every notebook, then the report."""
    results = tmp_path_factory.mktemp("results")
    proc = run("-m", "replication.figures", "--data", str(tiny_data), "--results", str(results))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return results


@pytest.fixture(scope="module", params=["report", pytest.param("build", marks=pytest.mark.slow)])
def built(request, tiny_data, tmp_path_factory):
    """RESULTS holding REPORT.md and tables/: written by ``python -m replication.report`` alone
    (fast tier) or by the whole build (slow tier)."""
    if request.param == "build":
        return request.getfixturevalue("full_build")
    results = tmp_path_factory.mktemp("report")
    proc = run("-m", "replication.report", "--data", str(tiny_data), "--results", str(results))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return results


def test_a_report_build_reads_each_file_of_data_once(tiny_data, tmp_path):
    """One DataView serves the whole build: no file below data/ is opened twice (the count of
    ``python -m replication.bench reads``)."""
    from replication.bench.reads import count_reads
    from replication.paper import PAPER_DIR

    counts, _ = count_reads(tiny_data, PAPER_DIR, lambda: R.generate(tiny_data, tmp_path))
    root = str(tiny_data.resolve()) + "/"
    data = {p[len(root):]: n for p, n in counts.items() if p.startswith(root)}
    assert len(data) > 50 and any(p.endswith("/blocks.csv.gz") or p.endswith("/episodes.csv.gz") for p in data)
    assert {p: n for p, n in data.items() if n > 1} == {}


def test_report_writes_every_table(built):
    for name in TABLES:
        for ext in ("csv", "md"):
            assert (built / "tables" / f"{name}.{ext}").exists(), name


@pytest.mark.slow
def test_build_writes_every_figure_notebook_and_animation(full_build):
    for name in FIGURES:
        for ext in ("png", "svg"):
            path = full_build / "figures" / f"{name}.{ext}"
            assert path.exists() and path.stat().st_size > 1000, path
    for name in NOTEBOOKS:
        nb = json.loads((full_build / "notebooks" / f"{name}.ipynb").read_text())
        outputs = [o for c in nb["cells"] if c["cell_type"] == "code" for o in c.get("outputs", [])]
        assert not any(o.get("output_type") == "error" for o in outputs), name
        shown = [o["data"]["image/png"] for o in outputs if "image/png" in o.get("data", {})]
        assert shown, f"{name} shows no figure"
        pngs = {p.read_bytes() for p in (full_build / "figures").glob("*.png")}
        assert all(base64.b64decode(b) in pngs for b in shown), f"{name} shows an image that is not a figure file"
        assert not any("PosixPath" in "".join(o.get("data", {}).get("text/plain", "")) for o in outputs), f"{name} prints paths"
    for exp in ("main", "control"):
        for ext in ("gif", "mp4"):
            assert (full_build / "episodes" / f"{exp}_episode0.{ext}").exists()
    report = (full_build / "REPORT.md").read_text()
    assert all(f"- [{name}](figures/{name}.png)" in report for name in FIGURES)


def test_report_covers_every_claim_with_rule_and_verdict(built):
    text = (built / "REPORT.md").read_text()
    claims = pd.read_csv(built / "tables" / "claims.csv")
    assert list(claims["claim_id"]) == list(AC.RULES)
    for cid in AC.RULES:
        assert f"### {cid}" in text
    assert set(claims["verdict"]) <= set(AC.VERDICTS)
    assert (claims["data"] == "reduced length").all()
    assert "Reduced-length data" in text
    assert text.count("**Rule.**") == len(AC.RULES)
    assert "Where our setup differs from the paper" in text
    assert "## Which constants decide the headline claims" in text and "Stage 1 (screen)" in text
    assert "## Verdicts across seeds" in text


def test_report_tables_hold_the_data_numbers(built, tiny_data):
    t2 = pd.read_csv(built / "tables" / "table2_test.csv").set_index("N_d")
    for k, exp in claims_design.SWEEP.items():
        stats = json.loads((tiny_data / exp / TEST_STATS).read_text())
        assert t2.loc[k, "experiment"] == exp
        for col in ("T", "Ta", "Tr"):
            assert t2.loc[k, col] == round(stats[col] * 1000 / stats["episodes"])
        assert t2.loc[k, "paper Tr"] == pd.read_csv(REPO / "paper" / "reported_tables.csv").query(
            "split == 'test_1000' and n_deceivers == @k")["Tr"].iloc[0]
    log, _, _ = load_run(tiny_data, "main")
    n = len(log)
    block = P.block_size_for(n)
    last = log[log["episode"] >= n - block]
    t1 = pd.read_csv(built / "tables" / "table1_train_last_block.csv").set_index("N_d")
    assert t1.loc[3, "episodes"] == f"{n - block + 1}-{n}"
    assert t1.loc[3, "Tr"] == round(last["Tr"].sum() * 1000 / block)


def test_compute_table_sums_every_manifest_in_the_index(built, tiny_data):
    index = json.loads((tiny_data / "index.json").read_text())
    mans = [json.loads((tiny_data / rid / "manifest.json").read_text()) for rid in index]
    comp = pd.read_csv(built / "tables" / "compute.csv").set_index("group")
    assert comp.loc["total", "runs"] == len(index) == comp["runs"].drop("total").sum()
    assert comp.loc["total", "episodes"] == sum(m["config"]["episodes"] for m in mans)
    hours = sum(m["train_wall_seconds"] for m in mans) / 3600
    assert comp.loc["total", "core-hours"] == pytest.approx(hours, rel=1e-5)
    assert comp.loc["paper family, other seeds", "runs"] == 4  # main and sweep-nd0 at seeds 1, 2
    assert "## Compute" in (built / "REPORT.md").read_text()


def test_report_lists_the_runs_that_trained_the_same_episodes(built):
    """The quick main run is the start of the quick long run, and the report says they agree."""
    text = (built / "REPORT.md").read_text()
    section = text.split("## Runs that trained the same episodes", 1)[1].split("\n## ", 1)[0]
    assert "| main | long | episodes | 300 | yes |" in section and "pairs made on one numeric platform agree byte for byte" in section


def test_compute_groups_follow_the_registry():
    assert compute.compute_group("main", "main", 0) == "paper family, seed 0"
    assert compute.compute_group("paper/main-s1", "main", 1) == "paper family, other seeds"
    assert compute.compute_group("pilot-main-s1000-20k", "main", 1000) == "pilot"
    assert compute.compute_group("sensitivity/screen-p01-nd0-s1", "screen-p01-nd0", 1) == "sensitivity screen"
    assert compute.compute_group("sensitivity/ablate-p12-none-s0", "ablate-p12-none", 0) == "sensitivity ablation"
    assert compute.compute_group("ensemble/ensemble-main-s100", "ensemble-main", 100) == "reference ensembles"
    assert compute.compute_group("power/no-learning/main-s300", "main", 300) == "reproduction-check faults"


def test_report_judges_the_seeds_and_tables_them_with_intervals_over_seeds(built, tiny_data):
    text = (built / "REPORT.md").read_text()
    section = text.split("## Verdicts across seeds: constants fixed before any data")[1].split("\n## ")[0]
    assert "Seeds 0, 1, 2;" in section
    claims = pd.read_csv(built / "tables" / "claims.csv").set_index("claim_id")["verdict"]
    c1 = claims["C1"]
    assert f"| C1 | not testable | {c1} | its runs are planned at seed 0 only of these |" in section  # control at seed 0 only
    rows = [line for line in section.splitlines() if line.startswith("| M4 |")]
    assert len(rows) == 1 and rows[0].split("|")[3].strip() == claims["M4"]
    assert rows[0].split("|")[7].strip().endswith("/3")
    first_rows = [line.split("|") for line in section.splitlines()
                  if line.startswith("| ") and line.split("|")[1].strip() in claims.index]
    changed = [f[1].strip() for f in first_rows if not f[4].strip().startswith(("runs missing", "its runs are planned"))
               and f[2].strip().split(" (")[0] != f[3].strip()]
    assert all(f[3].strip() == claims[f[1].strip()] for f in first_rows)
    summary = [line for line in section.splitlines() if line.startswith("Of the ")]
    assert len(summary) == 1
    assert all(f"{c} ({claims[c]} -> " in summary[0] for c in changed)
    assert ("none differs" in summary[0]) == (not changed)
    t = analysis_tables.seeds_table(tiny_data, "test")
    assert list(t["seeds"]) == [3, 1, 1, 3, 1]
    tr = [json.loads((tiny_data / d / TEST_STATS).read_text()) for d in ("sweep-nd0", "paper/sweep-nd0-s1", "paper/sweep-nd0-s2")]
    assert t.loc[0, "Tr"] == pytest.approx(np.mean([x["Tr"] * 1000 / x["episodes"] for x in tr]))
    assert t.loc[0, "Tr lo"] <= t.loc[0, "Tr"] <= t.loc[0, "Tr hi"]
    assert "## Verdicts across seeds: constants selected by the sensitivity study" in text


def test_failing_notebook_fails_the_build_by_name(tmp_path):
    src = tmp_path / "nb"
    src.mkdir()
    (src / "broken.py").write_text("# %%\nx = 1\n\n# %%\nraise RuntimeError('no such figure')\n")
    proc = run("-m", "replication.figures", "--data", str(tmp_path / "data"), "--results", str(tmp_path / "out"),
               "--notebooks", str(src), "--no-report")
    assert proc.returncode == 1
    assert "broken.py" in proc.stderr and "RuntimeError" in proc.stderr and "no such figure" in proc.stderr
    assert (tmp_path / "out" / "notebooks" / "broken.failed.ipynb").exists()


def test_figures_refuse_a_data_copy_with_a_swapped_file(tmp_path):
    """TT06: a trajectory file swapped for another run's is refused before any notebook runs."""
    import shutil

    data = tmp_path / "data"
    for name in ("main", "control"):
        shutil.copytree(REPO / "data" / name, data / name)
    shutil.copy2(REPO / "data" / "control" / "test_trajectories.json", data / "main" / "test_trajectories.json")
    src = tmp_path / "nb"
    src.mkdir()
    (src / "note.py").write_text("# %%\nprint('drawn')\n")
    proc = run("-m", "replication.figures", "--data", str(data), "--results", str(tmp_path / "out"),
               "--notebooks", str(src), "--no-report")
    assert proc.returncode == 1
    assert "nothing is drawn from it" in proc.stderr and "main/test_trajectories.json: sha256 does not match" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_figures_into_an_unwritable_folder_fail_in_one_line(tmp_path):
    """HT04: no traceback (a path below a file stands in for a read-only folder, which root could write)."""
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "out"
    src = tmp_path / "nb"
    src.mkdir()
    (src / "note.py").write_text("# %%\nprint('x')\n")
    proc = run("-m", "replication.figures", "--data", str(tmp_path / "data"), "--results", str(out),
               "--notebooks", str(src), "--no-report")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr and "cannot write the figures" in proc.stderr


def test_a_notebook_rebuilt_alone_gets_its_html_page_again(tmp_path):
    src = tmp_path / "nb"
    src.mkdir()
    out = tmp_path / "out"
    for text in ("first", "second"):
        (src / "note.py").write_text(f"# %%\nprint('{text} build')\n")
        proc = run("-m", "replication.figures", "--data", str(tmp_path / "data"), "--results", str(out),
                   "--notebooks", str(src), "--only", "note", "--no-report")
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert f"{text} build" in (out / "html" / "note.html").read_text()


def test_seed_band_is_the_mean_over_seeds_with_an_interval_around_it():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = pd.Index([1.0, 2.0, 3.0])
    curves = {s: pd.Series([10.0 + s, 20.0 + 2 * s, 30.0], index=idx) for s in range(5)}
    band = P.seed_band(curves)
    assert list(band["mean"]) == [12.0, 24.0, 30.0]
    assert (band["lo"] <= band["mean"]).all() and (band["mean"] <= band["hi"]).all()
    assert band.loc[3.0, "lo"] == band.loc[3.0, "hi"] == 30.0  # the seeds agree: no width
    fig, ax = plt.subplots()
    P.plot_seeds(ax, curves, "C0", "Tr")
    assert len(ax.lines) == 6 and "mean of 5 seeds" in ax.lines[-1].get_label()
    plt.close(fig)


def test_the_claims_command_prints_the_seed_zero_verdicts_and_the_table_across_seeds(built, tiny_data):
    """``python -m replication study claims verdicts``: the verdict table REPORT.md carries at seed 0,
    then the summary's table across seeds, from the same data."""
    proc = run("-m", "replication", "study", "claims", "verdicts", "--data", str(tiny_data))
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = (built / "REPORT.md").read_text()
    seed0 = [line for line in proc.stdout.splitlines() if line.startswith("| [")]
    assert len(seed0) == len(AC.RULES) and all(line in report for line in seed0)
    assert "| claim | the paper says |" in proc.stdout
