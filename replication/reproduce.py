"""Rerun a published run on this machine and compare it with data/: ``python -m replication
reproduce RUN [--episodes N | --quick]``.

The rule is paper/aggregation.md, "Amendment, 2026-12-18: the reproduction check". In short:

- The full form trains the run's own configuration (its config.json) for its whole length, plays
  as many test episodes as the published run did, and compares every output with the published
  file by sha256. The quick form (``--quick``: the first ``QUICK_EPISODES``; ``--episodes N``)
  trains only the first N episodes, plays no test episodes, and compares the first N rows of the
  published training log (or the 100-episode blocks that cover them) line for line with the
  rerun's. A run's first N episodes do not depend on how many episodes follow (a batch of
  ``n_worlds`` episodes draws its start states from the run's one stream), so N must be a whole
  number of batches and of blocks.
- The full form sets the rerun's statistics beside those of every seed of the run's experiment in
  data/ (``seeds_of``) and judges each with the 95% Student t prediction interval of the seeds'
  values (``prediction_interval``, ``judge``), printing the smallest shift that interval detects.
  On the published run's own numeric platform with certified code, a byte difference fails.
- The quick form (amendment of 2026-12-21) scores the rerun's curve statistics (every 1,000-episode
  window after the first: Tr, T, each role's return, Ta/T where there are deceivers;
  replication.ensemble) against the experiment's reference ensemble in data/ (16 seeds on each of
  two numeric platforms, the ``ensemble`` family), or, without one, against the full-length seeds'
  first N episodes, and prints which faults of the power panel (replication.bench.power) a check
  of this length caught.

Every run read as a reference is verified against its manifest first.

Units: Tr is attacker-target contacts (pair-steps) per 1,000 episodes; Ta/T is the share of
defender-attacking contacts made on attackers (a number in [0, 1]); episode numbers start at 0.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, TextIO

from replication import ensemble as E
from replication import rundir, runfiles
from replication.counts import test_counts, window_counts
from replication.ensemble import ROUNDING, family_of, summaries
from replication.env.config import ConfigError
from replication.evaluate import test_run
from replication.experiments import EXPERIMENTS
from replication.faults import caught_line
from replication.learner import THREADS
from replication.metrics import blocks, frame_csv_bytes, gzip_bytes
from replication.numerics import describe, platform_id
from replication.provenance import code_version, equivalent_versions, sha256_file
from replication.references import curve_of, ensemble_of, ensemble_runs, verified
from replication.runconfig import RunConfig
from replication.rundir import RunError, RunFileError
from replication.runfiles import FAULTS
from replication.train import Interrupted, prepare_run_dir

QUICK_EPISODES = 10_000
"""Training episodes of ``--quick``."""
WINDOW = 1_000
"""Training episodes at the end of the trained length over which Tr and Ta/T are taken (fewer if
the trained length is shorter)."""
LEVEL = 0.95
"""Coverage of the prediction interval."""
STEP = 100
"""The trained length must be a multiple of this (the published block size, replication.metrics.BLOCK)."""
DATA_PLATFORM = "the runs in data/ were made on Intel Xeon CPUs with AVX-512"
"""What is known of the numeric platform of a published run whose manifest does not record it."""

EXIT_AGREES, EXIT_OUTSIDE = 0, 1


# ----------------------------------------------------------------- the interval rule
@dataclass(frozen=True)
class Interval:
    """The 95% prediction interval for one new value, from ``n`` seeds' values with mean ``mean``
    and sample standard deviation ``sd`` (denominator n - 1), in the statistic's own unit."""

    n: int
    mean: float
    sd: float
    lo: float
    hi: float


def prediction_interval(values, level: float = LEVEL) -> Interval:
    """mean +- t_{(1+level)/2, n-1} * sd * sqrt(1 + 1/n) of ``values`` (n >= 2, all finite): the
    Student t prediction interval for one more draw from the distribution the values were drawn
    from, assumed normal. ValueError for fewer than two values."""
    from scipy.stats import t

    xs = [float(v) for v in values]
    n = len(xs)
    if n < 2:
        raise ValueError(f"a prediction interval needs at least 2 values, got {n}")
    mean = math.fsum(xs) / n
    sd = math.sqrt(math.fsum((x - mean) ** 2 for x in xs) / (n - 1))
    half = float(t.ppf((1 + level) / 2, n - 1)) * sd * math.sqrt(1 + 1 / n)
    return Interval(n, mean, sd, mean - half, mean + half)


def within(y: float, iv: Interval) -> bool:
    """Whether ``y`` lies in the interval, with ``ROUNDING`` of allowance at each end."""
    eps = ROUNDING * max(1.0, abs(iv.mean))
    return iv.lo - eps <= y <= iv.hi + eps


def judge(y: float, seeds: dict[int, float]) -> tuple[Interval | None, bool]:
    """(interval, within?) of the rerun's value ``y`` against the seeds' values (seed -> value).

    An undefined value (NaN: Ta/T with T = 0) is within only if the rerun's and every seed's are
    undefined; otherwise the interval is made from the seeds where the value is defined (at least
    two are needed, else it is None and the value is outside), and an undefined ``y`` is outside."""
    defined = [v for v in seeds.values() if math.isfinite(v)]
    if not math.isfinite(y) and not defined:
        return None, True
    iv = prediction_interval(defined) if len(defined) >= 2 else None
    return iv, bool(iv is not None and math.isfinite(y) and within(y, iv))


# ----------------------------------------------------------------- the published run and its seeds
def published_run(run: Path) -> tuple[RunConfig, dict]:
    """(configuration, manifest) of the published run in ``run``, after checking that it is one:
    a finished, tested run whose files all match its manifest (RunError / RunFileError otherwise)."""

    d = Path(run)
    if not d.is_dir():
        raise RunFileError(f"{d}: no such run folder")
    if not rundir.is_finished(d):
        raise RunFileError(f"{d}: not a published run (no {runfiles.MANIFEST}, or training unfinished)")
    missing = [n for n in (runfiles.CONFIG, runfiles.POLICY, runfiles.TEST_LOG, runfiles.TEST_STATS) if not (d / n).exists()]
    if not (d / runfiles.LOG).exists() and not (d / runfiles.BLOCKS).exists():
        missing.append(f"{runfiles.LOG} or {runfiles.BLOCKS}")
    if missing:
        raise RunFileError(f"{d}: not a published run (no {', '.join(missing)})")
    problems = rundir.manifest_problems(d)
    if problems:
        raise RunFileError(f"{d}: disagrees with its manifest: " + "; ".join(problems[:3])
                           + (f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""))
    cfg = rundir.read_config(d)
    if cfg.experiment not in EXPERIMENTS:
        raise ConfigError(f"{d}: its experiment {cfg.experiment!r} is not in the registry; this code cannot train it")
    return cfg, rundir.read_json(d / runfiles.MANIFEST, "manifest")


def _setting_key(cfg: dict) -> str:
    """The configuration without its experiment name and seed, canonically."""
    return json.dumps({k: v for k, v in cfg.items() if k not in ("experiment", "seed")}, sort_keys=True)


def _normal_config(path: Path) -> dict | None:
    """A config.json rebuilt through RunConfig (defaults filled in), or None if unreadable."""
    try:
        return RunConfig.from_dict(json.loads(path.read_text())).to_dict()
    except (OSError, ValueError, ConfigError):
        return None


def seeds_of(run: Path, data_dir: Path = Path("data")) -> dict[int, Path]:
    """Seed -> folder of every published run in ``data_dir`` whose configuration equals that of
    ``run`` in every setting but the seed and the experiment's name (a run published under another
    experiment's name, replication.experiments.Experiment.shared, trains the same episodes), one
    folder per seed; ``run`` itself is one of them, wherever it is. For a registered experiment
    these are the registry's ``Run.folder`` of its seeds, and any other seed data/ holds (the
    paper family's sweep-nd0 at seeds 1-2, from the archive-seeds plan)."""
    run = Path(run)
    own = _normal_config(run / runfiles.CONFIG)
    if own is None:
        raise RunFileError(f"{run / runfiles.CONFIG}: missing or not a valid run configuration")
    key = _setting_key(own)
    found = {own["seed"]: run}
    mine = run.resolve()
    data_dir = Path(data_dir)
    if data_dir.is_dir():
        for cfg_path in sorted(data_dir.rglob(runfiles.CONFIG)):
            d = cfg_path.parent
            if d.relative_to(data_dir).parts[:1] == (FAULTS,):  # trained with a fault on purpose
                continue
            if d.resolve() == mine or not (d / runfiles.MANIFEST).exists() or not (d / runfiles.TEST_STATS).exists():
                continue
            if not ((d / runfiles.BLOCKS).exists() or (d / runfiles.LOG).exists()):
                continue
            cfg = _normal_config(cfg_path)
            if cfg is not None and _setting_key(cfg) == key:
                found.setdefault(cfg["seed"], d)
    return dict(sorted(found.items()))


# ----------------------------------------------------------------- statistics
def window_of(episodes: int) -> tuple[int, int]:
    """(first, last) episode of the statistics' training window in a log of ``episodes`` episodes:
    the last ``WINDOW`` of them (all, if fewer)."""
    w = min(WINDOW, episodes)
    return episodes - w, episodes - 1


def log_blocks(run: Path):
    """The training log of a run folder in 100-episode blocks (replication.metrics.blocks)."""
    import pandas as pd


    d = Path(run)
    return pd.read_csv(d / runfiles.BLOCKS) if (d / runfiles.BLOCKS).exists() else blocks(pd.read_csv(d / runfiles.LOG))


def statistics(run: Path, episodes: int, test: bool, compact=None) -> dict[str, float]:
    """The reported statistics of a run folder: Tr per 1,000 episodes and Ta/T over the training
    window of the first ``episodes`` episodes (``window_of``), and with ``test`` the same two over
    its test episodes (test_stats.json). ``compact``: its block log, if already read."""

    compact = log_blocks(run) if compact is None else compact
    a, b = window_of(episodes)
    c = window_counts(compact[compact["first_episode"] < episodes], b - a + 1, episodes)
    out = {}
    if test:
        tc = test_counts(json.loads((Path(run) / runfiles.TEST_STATS).read_text()))
        out["test Tr per 1,000 episodes"] = tc.Tr
        out["test Ta/T"] = tc.ta_over_t
    out[f"Tr per 1,000 episodes, training episodes {a:,}-{b:,}"] = c.Tr
    out[f"Ta/T, training episodes {a:,}-{b:,}"] = c.ta_over_t
    return out


# ----------------------------------------------------------------- byte comparison
def _lines(data: bytes) -> list[str]:
    return data.decode().splitlines()


def _blocks_bytes(run: Path) -> bytes:
    """The compact log of a run folder's full log, in the byte form replication.rundir.publish writes."""
    import pandas as pd


    return gzip_bytes(frame_csv_bytes(blocks(pd.read_csv(Path(run) / runfiles.LOG))))


def compare_files(published: Path, rerun: Path, manifest: dict) -> list[tuple[str, bool]]:
    """(file, identical?) for every output the published manifest lists, by sha256: the rerun's
    own file, or for blocks.csv.gz the blocks of its full log; and for a run kept in blocks, its
    full log against the sha256 the manifest records for it."""
    import hashlib


    rerun = Path(rerun)
    out = []
    for name, rec in sorted(manifest["outputs"].items()):
        if name == runfiles.BLOCKS:
            mine = hashlib.sha256(_blocks_bytes(rerun)).hexdigest()
        else:
            mine = sha256_file(rerun / name) if (rerun / name).exists() else None
        out.append((name, mine == rec.get("sha256")))
    full = (manifest.get("log") or {}).get("full", {}).get(runfiles.LOG)
    if full:
        out.append((f"{runfiles.LOG} (full log; sha256 in the manifest)", sha256_file(rerun / runfiles.LOG) == full.get("sha256")))
    return out


def compare_prefix(published: Path, rerun: Path, episodes: int) -> tuple[bool, str]:
    """Whether the rerun's log of its first ``episodes`` episodes equals the published log's first
    rows line for line: the per-episode rows (episodes.csv.gz), or for a run kept in blocks the
    blocks that cover them (blocks.csv.gz; ``episodes`` a multiple of 100). Returns (identical,
    what was compared, or where the first difference is)."""
    published, rerun = Path(published), Path(rerun)
    if (published / runfiles.LOG).exists():
        rows, what = episodes, f"the first {episodes:,} rows of {runfiles.LOG}"
        mine = _lines(gzip.decompress((rerun / runfiles.LOG).read_bytes()))
        theirs = _lines(gzip.decompress((published / runfiles.LOG).read_bytes()))
        label = lambda i: f"the row of episode {i:,}"
    else:
        if episodes % STEP:
            raise ConfigError(f"--episodes must be a multiple of {STEP} to compare blocks, got {episodes}")
        rows = episodes // STEP
        what = f"the first {rows:,} blocks of {runfiles.BLOCKS} (episodes 0-{episodes - 1:,})"
        mine = _lines(gzip.decompress(_blocks_bytes(rerun)))
        theirs = _lines(gzip.decompress((published / runfiles.BLOCKS).read_bytes()))
        label = lambda i: f"the block of episodes {i * STEP:,}-{i * STEP + STEP - 1:,}"
    if len(mine) != rows + 1:
        raise RunError(f"{rerun}: its log holds {len(mine) - 1:,} rows, not {rows:,}")
    if len(theirs) < rows + 1:
        return False, f"{published} holds only {len(theirs) - 1:,} rows"
    if mine[0] != theirs[0]:
        return False, "the logs' columns differ"
    for i in range(1, rows + 1):
        if mine[i] != theirs[i]:
            return False, f"first difference in {label(i - 1)} ({what})"
    return True, what


# ----------------------------------------------------------------- training
def train_rerun(cfg: RunConfig, out: Path, test_episodes: int, progress: bool) -> float:
    """Train ``cfg`` into the new or empty folder ``out`` and, if ``test_episodes``, play that many
    test episodes; returns the training wall time in seconds."""

    trainer = prepare_run_dir(cfg, out, resume=False)
    try:
        trainer.train(progress=progress)
    except Interrupted:  # nothing to resume: the rerun's folder is scratch (RP19: see reproduce)
        raise KeyboardInterrupt from None
    if test_episodes:
        test_run(out, test_episodes)
    return trainer.wall_seconds


# ----------------------------------------------------------------- the command
@dataclass
class Row:
    statistic: str
    rerun: float
    seeds: dict[int, float]
    interval: Interval | None
    within: bool


def _fmt(name: str, v: float) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.3f}" if "Ta/T" in name else f"{v:,.1f}"


def _platform_line(manifest: dict) -> tuple[str | None, str]:
    rec = manifest.get("numeric_platform")
    if isinstance(rec, dict) and rec.get("id"):
        return rec["id"], rec["id"] + (" (inferred from its manifest's environment)" if rec.get("inferred") else "")
    cpu = (manifest.get("environment") or {}).get("cpu")
    return None, f"not recorded in its manifest ({DATA_PLATFORM}{f'; its CPU: {cpu}' if cpu else ''})"


def format_table(rows: list[Row]) -> list[str]:
    """The statistics as an aligned text table: statistic | rerun | seeds' values | interval | within?"""
    body = [["statistic", "rerun", "seeds' values", "interval (95% prediction)", "within?"]]
    for r in rows:
        seeds = ", ".join(f"s{s} {_fmt(r.statistic, v)}" for s, v in r.seeds.items())
        iv = "n/a" if r.interval is None else f"[{_fmt(r.statistic, r.interval.lo)}, {_fmt(r.statistic, r.interval.hi)}]"
        body.append([r.statistic, _fmt(r.statistic, r.rerun), seeds, iv, "yes" if r.within else "no"])
    widths = [max(len(row[k]) for row in body) for k in range(5)]
    lines = [" | ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in body]
    lines.insert(1, "-+-".join("-" * w for w in widths))
    return lines


def _seed_span(seeds: list[int]) -> str:
    seeds = sorted(seeds)
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds))


def format_curve_table(mine: dict[str, float], reference: list[dict[str, float]], distances: dict[str, float]) -> list[str]:
    """Per statistic family: the rerun's mean over its windows, the reference runs' mean and range of
    that, and the largest standardised distance of a window with its window."""

    ours = summaries(mine)
    refs = [summaries(r) for r in reference]
    body = [["statistic (mean over windows)", "rerun", "reference mean [min, max]", "largest distance (window)"]]
    for fam, y in ours.items():
        vals = [r[fam] for r in refs]
        worst = max((k for k in mine if family_of(k) == fam), key=lambda k: abs(distances[k]))
        body.append([fam, f"{y:.3f}", f"{sum(vals) / len(vals):.3f} [{min(vals):.3f}, {max(vals):.3f}]",
                     f"{distances[worst]:+.2f} ({worst.rsplit(', ', 1)[1]})"])
    widths = [max(len(row[k]) for row in body) for k in range(4)]
    lines = [" | ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in body]
    lines.insert(1, "-+-".join("-" * w for w in widths))
    return lines


def detectable_shift(iv: Interval) -> tuple[float, float]:
    """(the shift flagged at least half the time, the one flagged four times in five) of a rerun's
    expected value under the n-seed prediction interval: its half-width, and that plus 0.84 s."""
    half = (iv.hi - iv.lo) / 2
    return half, half + 0.8416212335729143 * iv.sd


def reproduce(run: Path, episodes: int | None = None, quick: bool = False, data_dir: Path = Path("data"),
              out: Path | None = None, progress: bool = True, stream: TextIO | None = None,
              train: Callable[[RunConfig, Path, int, bool], float] | None = None) -> int:
    """Rerun the published run in ``run`` and report (module docstring); returns the exit status:
    ``EXIT_AGREES`` (0) if it agrees, ``EXIT_OUTSIDE`` (1) otherwise. Bad input (and a reference
    run that disagrees with its manifest) raises ConfigError or RunError before anything is trained.

    ``episodes``/``quick``: the quick form, trained for ``episodes`` (or ``QUICK_EPISODES``)
    episodes; ``data_dir``: where the seeds and ensembles are looked up; ``out``: keep the rerun
    there (a new or empty folder; default a temporary folder, removed after); ``train``: the
    training function (default ``train_rerun``); ``stream``: where the report goes (default
    standard output)."""

    run = Path(run)
    cfg, manifest = published_run(run)
    if out is not None and (data := rundir.data_folder_of(out)) is not None:  # CL10
        raise ConfigError(f"--out {out} lies in the data folder {data}: a rerun is scratch, never published; "
                          "choose another --out")
    length = cfg.episodes
    partial = quick or episodes is not None
    n = (QUICK_EPISODES if episodes is None else episodes) if partial else length
    flag = "--quick" if episodes is None else "--episodes"
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--episodes must be >= 1, got {n}")
    if n > length:
        raise ConfigError(f"{flag}: {n:,} episodes is beyond the run's length ({length:,} episodes)")
    step = math.lcm(STEP, cfg.run.n_worlds)
    if partial and n % step:
        raise ConfigError(f"{flag} must be a multiple of {step} (whole blocks of {STEP} and batches of "
                          f"{cfg.run.n_worlds} episodes), got {n:,}")

    # the reference: the experiment's ensemble (quick length), else the full-length seeds
    ensemble = ensemble_of(cfg) if partial and n == QUICK_EPISODES else None
    groups = ensemble_runs(ensemble, data_dir) if ensemble else {}
    groups = {p: runs for p, runs in groups.items() if len(runs) >= 2}
    if not groups:
        ensemble = None
        seeds = seeds_of(run, data_dir)
        if len(seeds) < 2:
            raise RunError(f"{run}: {data_dir} holds {len(seeds)} seed(s) of this run's configuration "
                           f"({', '.join(str(p) for p in seeds.values())}); the spread needs at least 2")
        for d in seeds.values():
            if Path(d).resolve() != run.resolve():
                verified(Path(d))
    test_episodes = 0 if partial else int((manifest.get("test") or {}).get("episodes")
                                          or json.loads((run / runfiles.TEST_STATS).read_text())["episodes"])
    rcfg = dataclasses.replace(cfg, episodes=n) if partial else cfg
    if partial:
        reference = ({p: [curve_of(d, n) for _, d in runs] for p, runs in groups.items()} if ensemble else
                     {"full-length seeds": [curve_of(d, n) for d in seeds.values()]})
    else:
        seed_values = {s: statistics(d, n, test=True) for s, d in seeds.items()}

    here = platform_id(describe(THREADS))
    theirs, theirs_text = _platform_line(manifest)
    train = train or train_rerun
    what = (f"the first {n:,} of its {length:,} training episodes, no test episodes" if partial
            else f"all {length:,} training episodes and {test_episodes:,} test episodes")
    print(f"reproduce: training {cfg.experiment} seed {cfg.seed} ({what}) on this machine ...", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory(prefix="replication-reproduce-") as tmp:
        dest = Path(out) if out is not None else Path(tmp) / "rerun"
        t0 = time.time()
        try:
            seconds = train(rcfg, dest, test_episodes, progress)
        except KeyboardInterrupt:
            if out is not None:  # RP19: no --resume to advise; what to do with the folder instead
                print(f"stopped; reproduce does not resume a rerun: {dest} holds the stopped one; remove it, and the "
                      "same command starts again (--out needs a new or empty folder)", file=sys.stderr)
            raise
        wall = time.time() - t0
        if partial:
            same, detail = compare_prefix(run, dest, n)
            mine = curve_of(dest, n)
        else:
            files = compare_files(run, dest, manifest)
            same = all(ok for _, ok in files)
            differ = [f for f, ok in files if not ok]
            detail = (f"{len(files)} files compared by sha256" if same
                      else f"differ: {', '.join(differ)}; identical: {', '.join(f for f, ok in files if ok) or 'none'}")
            mine = statistics(dest, n, test=True)

    cv_theirs, cv_mine = manifest.get("code_version"), code_version()
    certified = cv_theirs == cv_mine or cv_theirs in equivalent_versions(cv_mine)
    if cv_theirs == cv_mine:
        code = f"the same ({cv_mine[:12]})"
    elif certified:
        code = f"published {str(cv_theirs)[:12]}, this checkout {cv_mine[:12]} (certified to give the same bytes)"
    else:
        code = f"published {str(cv_theirs)[:12]}, this checkout {cv_mine[:12]} (not certified equivalent: bytes may differ)"
    same_platform = theirs is not None and theirs == here
    if same:
        verdict = f"byte-identical: {detail}"
    elif theirs is None:
        verdict = f"not byte-identical (the published run's platform is not recorded; this machine: {here}): {detail}"
    elif not same_platform:
        verdict = f"not byte-identical (platform differs: published {theirs}, this machine {here}): {detail}"
    else:
        verdict = f"not byte-identical (on the same numeric platform): {detail}"
    bytes_promised = same_platform and certified

    stream = stream or sys.stdout
    p = lambda s="": print(s, file=stream)
    p(f"run: {run} ({cfg.experiment}, seed {cfg.seed}, {length:,} episodes)")
    p(f"rerun: {what}; {seconds:,.0f} s training, {wall:,.0f} s in all" + (f"; kept in {out}" if out is not None else ""))
    p(f"numeric platform, published run: {theirs_text}")
    p(f"numeric platform, this machine:  {here}")
    p(f"code version: {code}")
    p(verdict)
    p()
    if partial:
        agrees = _report_quick(p, mine, reference, ensemble, groups, seeds if not ensemble else None, data_dir, n, cfg)
        spread_ok = agrees
    else:
        rows = []
        for name, y in mine.items():
            vals = {s: v[name] for s, v in seed_values.items()}
            iv, ok = judge(y, vals)
            rows.append(Row(name, y, vals, iv, ok))
        spread_ok = all(r.within for r in rows)
        p(f"seeds in {data_dir}: " + ", ".join(f"s{s} {d}" for s, d in seeds.items()))
        for line in format_table(rows):
            p(line)
        p()
        p(f"what this check can see with {len(seeds)} seeds: a shift of the rerun's expected value by")
        for r in rows:
            if r.interval is not None and r.interval.sd > 0:
                half, eighty = detectable_shift(r.interval)
                p(f"  {r.statistic}: {_fmt(r.statistic, half)} ({half / r.interval.sd:.1f} sd) is flagged at least half "
                  f"the time, {_fmt(r.statistic, eighty)} ({eighty / r.interval.sd:.1f} sd) four times in five")
        p()
    if same:
        p("agrees: byte-identical to the published run" + ("" if spread_ok else " (though outside the spread)"))
        return EXIT_AGREES
    if bytes_promised:
        p("fails: on the published run's numeric platform, with code certified to give the same bytes, the bytes "
          "differ" + (" (the statistics are within the spread, but here the promise is the bytes)" if spread_ok else ""))
        return EXIT_OUTSIDE
    if partial:
        p("agrees with the reference's spread" if spread_ok else "outside the reference's spread")
    else:
        p("agrees with the seeds' spread" if spread_ok else "outside the seeds' spread")
    return EXIT_AGREES if spread_ok else EXIT_OUTSIDE


def _report_quick(p, mine: dict[str, float], reference: dict[str, list[dict[str, float]]], ensemble: str | None,
                  groups: dict, seeds: dict | None, data_dir: Path, n: int, cfg: RunConfig) -> bool:
    """Print the quick form's reference, statistics, score and power line; returns whether it agrees."""

    wins = E.windows(n)
    if ensemble:
        parts = [f"{len(runs)} runs on {plat} ({_seed_span([s for s, _ in runs])})" for plat, runs in sorted(groups.items())]
        p(f"reference: the ensemble {ensemble} in {data_dir}: " + "; ".join(parts))
    else:
        p(f"reference: the {len(seeds)} full-length seeds in {data_dir} (their first {n:,} episodes): "
          + ", ".join(f"s{s} {d}" for s, d in seeds.items()))
        p("  (a small reference: its power against faults is not measured; the ensembles exist for the quick length, "
          f"{QUICK_EPISODES:,} episodes, of main, control and sweep-nd0)")
    j = E.judge_ensembles(mine, reference)
    p(f"statistics: {len(mine)} ({len(wins)} window(s) of {wins[0][1] - wins[0][0] + 1:,} episodes from episode "
      f"{wins[0][0]:,}; log(1 + Tr), log(1 + T), each role's return" + (", Ta/T" if any(k.startswith("Ta/T") for k in mine) else "")
      + ")")
    if len(reference) > 1 or ensemble:
        p("platforms pooled: they are equivalent on every summary" if j.pooled else
          ("judged against each platform's ensemble (not every summary is equivalent across platforms); it agrees if "
           "it agrees with either" if len(reference) > 1 else "one platform's ensemble"))
    for name, flagged, sc, th in j.against:
        ref = reference[name] if name in reference else [r for runs in reference.values() for r in runs]
        p()
        p(f"against {name}: n = {th.n}")
        for line in format_curve_table(mine, ref, sc.distances):
            p(line)
        loo = "n/a" if th.loo is None else f"{th.loo:.2f}"
        p(f"score {sc.value:.2f} (at {sc.statistic}) {'>' if flagged else '<='} threshold {th.value:.2f} "
          f"(Bonferroni t {th.bonferroni:.2f}, leave-one-out {loo}; k = {th.k}): {'outside' if flagged else 'within'}")
    p()
    line = power_line(cfg, data_dir, n)
    if line:
        p(line)
    return j.agrees


def power_line(cfg: RunConfig, data_dir: Path, n: int) -> str | None:
    """One line from the power panel (replication.bench.power) for this run's experiment at this
    length, or None where the panel has no runs for it."""

    return caught_line(cfg, data_dir, n)
