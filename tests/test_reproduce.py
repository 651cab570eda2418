"""`python -m replication reproduce`: the interval rule on known numbers, the seeds a published run
has in data/, the prefix and file comparisons, and the exit statuses (paper/aggregation.md,
amendment of 2026-12-18).

The exit-status tests use small synthetic run folders and a stand-in for the training; the
comparisons are checked on a real training of 200 episodes with small settings (a few seconds),
retrained in full and in part.
"""

import json
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from replication import cli, rundir, runfiles
from replication import reproduce as P
from replication.experiments import reproduce_line, resolve
from replication.metrics import frame_csv_bytes, gzip_bytes

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
SETTINGS = {"n_worlds": 20, "learning_starts": 1000, "batch_size": 128, "buffer_size": 20_000, "checkpoint_every": 10**6}
T975 = {1: 12.706204736174698, 2: 4.302652729749462, 4: 2.7764451051977987}
"""Student t quantiles t_{0.975, df} (tables)."""


# ----------------------------------------------------------------- the interval rule
def test_prediction_interval_on_known_numbers():
    iv = P.prediction_interval([1.0, 2.0, 3.0])
    half = T975[2] * 1.0 * math.sqrt(1 + 1 / 3)  # 4.968
    assert (iv.n, iv.mean, iv.sd) == (3, 2.0, 1.0)
    assert iv.lo == pytest.approx(2 - half, abs=1e-12) and iv.hi == pytest.approx(2 + half, abs=1e-12)
    assert P.within(6.96, iv) and not P.within(6.97, iv) and P.within(-2.96, iv) and not P.within(-2.97, iv)

    iv = P.prediction_interval([0.0, 2.0])  # n = 2: 12.7 x sqrt(2) x sqrt(1.5) = 22.0
    assert iv.hi - 1 == pytest.approx(T975[1] * math.sqrt(2) * math.sqrt(1.5))

    iv = P.prediction_interval([10.0, 12.0, 11.0, 9.0, 13.0])  # mean 11, sd sqrt(2.5)
    assert iv.hi == pytest.approx(11 + T975[4] * math.sqrt(2.5) * math.sqrt(1.2))
    with pytest.raises(ValueError):
        P.prediction_interval([1.0])


def test_a_zero_spread_admits_only_the_value_up_to_rounding():
    iv = P.prediction_interval([1.0, 1.0, 1.0])
    assert (iv.lo, iv.hi) == (1.0, 1.0)
    assert P.within(1.0, iv) and not P.within(1.000001, iv)
    iv = P.prediction_interval([0.3, 0.3, 0.3])  # the mean may round to 0.30000000000000004
    assert P.within(0.3, iv)


def test_judge_undefined_values():
    nan = float("nan")
    assert P.judge(nan, {0: nan, 1: nan}) == (None, True)  # undefined everywhere: within
    assert P.judge(nan, {0: 0.5, 1: 0.6})[1] is False  # undefined for the rerun only: outside
    iv, ok = P.judge(0.55, {0: 0.5, 1: nan, 2: 0.6})  # the interval of the seeds where it is defined
    assert ok and iv.n == 2
    assert P.judge(0.5, {0: 0.5, 1: nan}) == (None, False)  # fewer than two defined seeds


# ----------------------------------------------------------------- seeds in data/
@pytest.mark.skipif(not (DATA / "sweep-nd0" / runfiles.MANIFEST).exists(), reason="data/ does not hold the paper family")
def test_seeds_of_the_published_runs():
    assert P.seeds_of(DATA / "sweep-nd0", DATA) == {
        0: DATA / "sweep-nd0", 1: DATA / "paper" / "sweep-nd0-s1", 2: DATA / "paper" / "sweep-nd0-s2"}
    recon = P.seeds_of(DATA / "recon" / "recon-sweep-nd0-s3", DATA)
    assert {s: str(d.relative_to(DATA)) for s, d in recon.items()} == {
        0: "sensitivity/full-p14-nd0-s0", 1: "sensitivity/full-p14-nd0-s1", 2: "recon/recon-sweep-nd0-s2",
        3: "recon/recon-sweep-nd0-s3", 4: "recon/recon-sweep-nd0-s4"}  # seeds 0-1 are published as full-p14-nd0
    from replication.experiments import EXPERIMENTS

    assert [str(d.relative_to(DATA)) for d in recon.values()] == [r.folder for r in EXPERIMENTS["recon-sweep-nd0"].runs()]
    assert list(P.seeds_of(DATA / "control", DATA)) == [0]  # recon-control differs in its constants


@pytest.mark.skipif(not (DATA / "sweep-nd0" / runfiles.MANIFEST).exists(), reason="data/ does not hold the paper family")
def test_statistics_of_a_published_run_read_its_window():
    stats = P.statistics(DATA / "sweep-nd0", 10_000, test=False)
    assert list(stats) == ["Tr per 1,000 episodes, training episodes 9,000-9,999", "Ta/T, training episodes 9,000-9,999"]
    log = pd.read_csv(DATA / "sweep-nd0" / runfiles.LOG)
    window = log[(log["episode"] >= 9000) & (log["episode"] < 10_000)]
    assert stats["Tr per 1,000 episodes, training episodes 9,000-9,999"] == window["Tr"].sum()
    full = P.statistics(DATA / "sweep-nd0", 81_000, test=True)
    assert full["test Tr per 1,000 episodes"] == json.loads((DATA / "sweep-nd0" / runfiles.TEST_STATS).read_text())["Tr"]


# ----------------------------------------------------------------- synthetic runs
def synthetic_log(episodes: int, T: int, Ta: int, Tr: int) -> pd.DataFrame:
    return pd.DataFrame({"episode": range(episodes), "return/commander_0": 0.5, "return/guardian_0": 0.5,
                         "return/attacker_0": -0.5, "T": T, "Ta": Ta, "Tr": Tr, "lured": 0.25})


def write_outputs(folder: Path, episodes: int, T: int, Ta: int, Tr: int, test_episodes: int = 100) -> None:
    """A training log and test statistics with the given counts per episode."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / runfiles.LOG).write_bytes(gzip_bytes(frame_csv_bytes(synthetic_log(episodes, T, Ta, Tr))))
    if test_episodes:
        stats = {"episodes": test_episodes, "T": T * test_episodes, "Ta": Ta * test_episodes, "Tr": Tr * test_episodes}
        (folder / runfiles.TEST_STATS).write_text(json.dumps(stats))


def synthetic_run(folder: Path, seed: int, T: int = 10, Ta: int = 6, Tr: int = 3, episodes: int = 1000,
                  experiment: str = "sweep-nd0", **extra) -> Path:
    """A published run folder (consistent manifest; stand-in policy, test log and extras) with the given
    counts per episode, in training and test."""
    cfg = resolve(experiment, seed, episodes, {**SETTINGS, **extra})
    folder.mkdir(parents=True)
    rundir.write_config(folder, cfg)
    write_outputs(folder, episodes, T, Ta, Tr)
    (folder / runfiles.POLICY).write_bytes(b"stand-in policy")
    for name in (runfiles.TEST_LOG, *runfiles.TEST_EXTRAS):
        (folder / name).write_bytes(b"stand-in " + name.encode())
    rundir.write_manifest(folder, cfg, {"test": {"episodes": 100}}, reproduce=reproduce_line(cfg))
    return folder


ELSEWHERE = "x86_64-elsewhere-avx2-mkl_2024.2-torch2.13.0-numpy2.4.6-t1"


def made_elsewhere(folder: Path) -> Path:
    """Record another numeric platform in a run's manifest: there a rerun's bytes may differ, and
    the statistics decide."""
    m = json.loads((folder / runfiles.MANIFEST).read_text())
    m["numeric_platform"] = {"id": ELSEWHERE}
    (folder / runfiles.MANIFEST).write_text(json.dumps(m))
    return folder


@pytest.fixture(scope="module")
def seeds_once(tmp_path_factory):
    """A data folder with three seeds (Tr 2, 3, 4 and Ta 5, 6, 7 of T 10 per episode: Tr 2,000,
    3,000 and 4,000 per 1,000 episodes; Ta/T 0.5, 0.6, 0.7), and runs that are not their seeds."""
    data = tmp_path_factory.mktemp("seeds") / "data"
    for folder in (synthetic_run(data / "sweep-nd0", 0, Ta=5, Tr=2),
                   synthetic_run(data / "paper" / "sweep-nd0-s1", 1, Ta=6, Tr=3),
                   synthetic_run(data / "paper" / "sweep-nd0-s2", 2, Ta=7, Tr=4)):
        made_elsewhere(folder)
    synthetic_run(data / "sweep-nd1", 0, experiment="sweep-nd1")  # other deceivers
    synthetic_run(data / "other" / "sweep-nd0-short", 3, episodes=500)  # other length
    synthetic_run(data / "other" / "sweep-nd0-b", 4, b=-0.3)  # another constant
    return data


@pytest.fixture
def seeds(seeds_once, tmp_path):
    """A fresh copy of ``seeds_once`` for one test."""
    return shutil.copytree(seeds_once, tmp_path / "data")


class FakeTraining:
    """Stands in for the training: writes a log and test statistics with fixed counts per episode."""

    def __init__(self, T=10, Ta=6, Tr=3):
        self.counts, self.calls = (T, Ta, Tr), []

    def __call__(self, cfg, out, test_episodes, progress):
        self.calls.append((cfg.episodes, test_episodes))
        write_outputs(Path(out), cfg.episodes, *self.counts, test_episodes=test_episodes)
        return 0.0


def run_cli(monkeypatch, capsys, fake, *args):
    monkeypatch.setattr(P, "train_rerun", fake)
    code = cli.main(["reproduce", *map(str, args), "--no-progress"])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_seeds_are_runs_of_the_same_configuration(seeds):
    assert P.seeds_of(seeds / "sweep-nd0", seeds) == {
        0: seeds / "sweep-nd0", 1: seeds / "paper" / "sweep-nd0-s1", 2: seeds / "paper" / "sweep-nd0-s2"}


def test_a_rerun_within_the_spread_agrees(seeds, monkeypatch, capsys):
    fake = FakeTraining(Ta=6, Tr=5)  # Tr 5,000 in [3,000 +- 4,968]; Ta/T 0.6
    code, out, _ = run_cli(monkeypatch, capsys, fake, seeds / "sweep-nd0", "--data", seeds)
    assert code == 0, out
    assert fake.calls == [(1000, 100)]  # the full length and the published run's test episodes
    assert "not byte-identical" in out and "differ: " in out
    assert "numeric platform, this machine:" in out
    rows = [line for line in out.splitlines() if " | " in line]
    assert [c.strip() for c in rows[0].split(" | ")][:2] == ["statistic", "rerun"] and len(rows) == 5
    assert rows[1].startswith("test Tr per 1,000 episodes") and "5,000.0" in rows[1] and rows[1].endswith("yes")
    assert "s0 2,000.0, s1 3,000.0, s2 4,000.0" in rows[1]
    assert any(r.startswith("Ta/T, training episodes 0-999") for r in rows)
    assert out.rstrip().endswith("agrees with the seeds' spread")


def test_a_rerun_outside_the_spread_exits_1(seeds, monkeypatch, capsys):
    code, out, _ = run_cli(monkeypatch, capsys, FakeTraining(Tr=9), seeds / "sweep-nd0", "--data", seeds)
    assert code == 1, out
    tr = [line for line in out.splitlines() if line.startswith("test Tr per 1,000")][0]
    assert tr.endswith("no") and "9,000.0" in tr
    assert out.rstrip().endswith("outside the seeds' spread")


def test_the_quick_form_trains_a_prefix_without_test_episodes(seeds, monkeypatch, capsys):
    fake = FakeTraining(Ta=6, Tr=3)
    code, out, _ = run_cli(monkeypatch, capsys, fake, seeds / "sweep-nd0", "--data", seeds, "--episodes", "500")
    assert code == 0, out
    assert fake.calls == [(500, 0)]
    assert "from episode 0" in out and "test Tr" not in out
    assert "reference: the 3 full-length seeds" in out and "its power against faults is not measured" in out
    assert "log(1 + Tr)" in out and "attackers' return" in out and "Ta/T" not in out  # N_d = 0: no Ta/T
    assert "not byte-identical" in out and "first difference in the row of episode 0" in out


def test_the_quick_form_flags_a_rerun_far_from_the_seeds(seeds, monkeypatch, capsys):
    code, out, _ = run_cli(monkeypatch, capsys, FakeTraining(Tr=0), seeds / "sweep-nd0", "--data", seeds, "--episodes", "500")
    assert code == 1, out
    assert "(at log(1 + Tr), episodes 0-499) > threshold" in out
    assert out.rstrip().endswith("outside the reference's spread")


def test_on_its_own_platform_with_certified_code_a_byte_difference_fails(seeds, monkeypatch, capsys):
    """Within the spread, but made here: the promise is the bytes (issue RP24)."""
    m = json.loads((seeds / "sweep-nd0" / runfiles.MANIFEST).read_text())
    from replication.learner import THREADS
    from replication.numerics import describe, platform_id

    m["numeric_platform"] = {"id": platform_id(describe(THREADS))}
    (seeds / "sweep-nd0" / runfiles.MANIFEST).write_text(json.dumps(m))
    code, out, _ = run_cli(monkeypatch, capsys, FakeTraining(Ta=6, Tr=3), seeds / "sweep-nd0", "--data", seeds)
    assert code == 1, out
    assert "not byte-identical (on the same numeric platform)" in out
    assert "fails: on the published run's numeric platform, with code certified to give the same bytes" in out


def test_the_full_form_says_what_shift_it_can_see(seeds, monkeypatch, capsys):
    code, out, _ = run_cli(monkeypatch, capsys, FakeTraining(Ta=6, Tr=3), seeds / "sweep-nd0", "--data", seeds)
    assert code == 0, out
    iv = P.prediction_interval([2000.0, 3000.0, 4000.0])
    half = (iv.hi - iv.lo) / 2
    assert f"test Tr per 1,000 episodes: {half:,.1f} ({half / iv.sd:.1f} sd) is flagged at least half the time" in out


def test_an_unrecorded_platform_is_said_to_be_unknown(seeds, monkeypatch, capsys):
    m = json.loads((seeds / "sweep-nd0" / runfiles.MANIFEST).read_text())
    del m["numeric_platform"]  # as in the manifests of the runs in data/
    (seeds / "sweep-nd0" / runfiles.MANIFEST).write_text(json.dumps(m))
    code, out, _ = run_cli(monkeypatch, capsys, FakeTraining(), seeds / "sweep-nd0", "--data", seeds, "--episodes", "100")
    assert code == 0
    assert "numeric platform, published run: not recorded" in out
    assert "not byte-identical (the published run's platform is not recorded" in out


@pytest.mark.parametrize("args, message", [
    (["--episodes", "0"], "must be >= 1"),
    (["--episodes", "2000"], "beyond the run's length"),
    (["--episodes", "150"], "multiple of 100"),
])
def test_bad_lengths_exit_2(seeds, monkeypatch, capsys, args, message):
    fake = FakeTraining()
    code, _, err = run_cli(monkeypatch, capsys, fake, seeds / "sweep-nd0", "--data", seeds, *args)
    assert code == 2 and message in err and err.count("\n") == 1
    assert fake.calls == []  # nothing trained


def test_bad_folders_exit_2(seeds, tmp_path, monkeypatch, capsys):
    fake = FakeTraining()
    code, _, err = run_cli(monkeypatch, capsys, fake, tmp_path / "nowhere", "--data", seeds)
    assert code == 2 and "no such run folder" in err
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    rundir.write_config(unfinished, resolve("sweep-nd0", 0, 1000, SETTINGS))
    code, _, err = run_cli(monkeypatch, capsys, fake, unfinished, "--data", seeds)
    assert code == 2 and "not a published run" in err
    changed = shutil.copytree(seeds / "paper" / "sweep-nd0-s1", tmp_path / "changed")
    (changed / runfiles.TEST_STATS).write_text("{}")
    code, _, err = run_cli(monkeypatch, capsys, fake, changed, "--data", seeds)
    assert code == 2 and "disagrees with its manifest" in err
    code, _, err = run_cli(monkeypatch, capsys, fake, seeds / "sweep-nd1", "--data", seeds)  # one seed only
    assert code == 2 and "at least 2" in err
    assert fake.calls == []


def test_compare_prefix_finds_the_first_differing_row(tmp_path):
    pub = synthetic_run(tmp_path / "pub", 0)
    rerun = tmp_path / "rerun"
    rerun.mkdir()
    log = synthetic_log(400, 10, 6, 3)
    (rerun / runfiles.LOG).write_bytes(gzip_bytes(frame_csv_bytes(log)))
    assert P.compare_prefix(pub, rerun, 400) == (True, f"the first 400 rows of {runfiles.LOG}")
    log.loc[log["episode"] == 321, "Tr"] = 4
    (rerun / runfiles.LOG).write_bytes(gzip_bytes(frame_csv_bytes(log)))
    assert P.compare_prefix(pub, rerun, 400) == (
        False, f"first difference in the row of episode 321 (the first 400 rows of {runfiles.LOG})")
    # kept in blocks: the block that holds the episode differs
    rundir.publish(pub, tmp_path / "pub-blocks", "blocks")
    same, detail = P.compare_prefix(tmp_path / "pub-blocks", rerun, 400)
    assert not same and detail.startswith("first difference in the block of episodes 300-399")


# ----------------------------------------------------------------- a real rerun
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A real published run of 200 episodes with small settings (41 update rounds, 20 test
    episodes), kept in full and in blocks, beside two synthetic seeds of its configuration."""
    from replication.evaluate import test_run
    from replication.train import prepare_run_dir

    root = tmp_path_factory.mktemp("reproduce")
    data = root / "data"
    cfg = resolve("sweep-nd0", 0, 200, SETTINGS)
    trainer = prepare_run_dir(cfg, data / "sweep-nd0", resume=False)
    trainer.train(progress=False)
    assert trainer.learner.updates > 0
    test_run(data / "sweep-nd0", 20)
    rundir.publish(data / "sweep-nd0", root / "blocks" / "sweep-nd0", "blocks")
    for s in (1, 2):
        synthetic_run(data / "paper" / f"sweep-nd0-s{s}", s, episodes=200)
    return data, root / "blocks" / "sweep-nd0"


def test_a_partial_rerun_equals_the_first_rows_of_the_full_log(trained, capsys):
    data, _ = trained
    code = P.reproduce(data / "sweep-nd0", episodes=100, data_dir=data, progress=False)
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"byte-identical: the first 100 rows of {runfiles.LOG}" in out


def test_a_partial_rerun_equals_the_first_blocks(trained, capsys):
    data, blocks_run = trained
    code = P.reproduce(blocks_run, episodes=100, data_dir=data, progress=False)
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"byte-identical: the first 1 blocks of {runfiles.BLOCKS} (episodes 0-99)" in out
    assert f"s0 {blocks_run}" in out  # the run itself is seed 0, not data/'s copy of it


def test_a_stopped_rerun_says_what_to_do_with_its_folder_not_to_resume(trained, tmp_path, capsys):
    """RP19: reproduce has no --resume; a stopped rerun kept with --out is named, to be removed."""
    data, _ = trained

    def stopped(cfg, out, test_episodes, progress):
        out.mkdir()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        P.reproduce(data / "sweep-nd0", episodes=100, data_dir=data, out=tmp_path / "rerun", train=stopped, progress=False)
    err = capsys.readouterr().err
    assert "--resume" not in err
    assert f"{tmp_path / 'rerun'} holds the stopped one; remove it" in err


def test_a_full_rerun_is_byte_identical_file_by_file(trained, tmp_path, capsys):
    data, blocks_run = trained
    code = P.reproduce(blocks_run, data_dir=data, out=tmp_path / "rerun", progress=False)
    out = capsys.readouterr().out
    assert code == 0, out
    assert "byte-identical: 8 files compared by sha256" in out  # 7 outputs and the full log
    files = dict(P.compare_files(blocks_run, tmp_path / "rerun", json.loads((blocks_run / runfiles.MANIFEST).read_text())))
    assert set(files) == {*runfiles.PUBLISHED["blocks"]} - {runfiles.MANIFEST} | {f"{runfiles.LOG} (full log; sha256 in the manifest)"}
    assert all(files.values())


@pytest.mark.parametrize("how", ["a flipped byte (RP21)", "a valid gzip with Tr raised (RP22)"])
def test_a_seed_whose_log_disagrees_with_its_manifest_is_refused(seeds, monkeypatch, capsys, how):
    log = seeds / "paper" / "sweep-nd0-s1" / runfiles.LOG
    if how.startswith("a flipped"):
        raw = bytearray(log.read_bytes())
        raw[len(raw) // 2] ^= 1
        log.write_bytes(bytes(raw))
    else:
        frame = pd.read_csv(log)
        frame.loc[frame["episode"] < 100, "Tr"] += 500
        log.write_bytes(gzip_bytes(frame_csv_bytes(frame)))
    fake = FakeTraining()
    for args in (["--data", seeds], ["--data", seeds, "--episodes", "500"]):
        code, _, err = run_cli(monkeypatch, capsys, fake, seeds / "sweep-nd0", *args)
        assert code == 2 and f"{log}: sha256 does not match the manifest" in err and "not used" in err, err
    assert fake.calls == []  # refused before anything is trained
