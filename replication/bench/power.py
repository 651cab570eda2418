"""What the quick reproduction check can see: ``python -m replication.bench power COMMAND``
(paper/aggregation.md, amendment of 2026-12-21).

- ``run``: train the fault panel. Each fault is a monkeypatch applied in a process of its own (no
  file of the package is edited) to an otherwise honest run of the quick length (10,000 episodes,
  seeds 300-303); the runs are published into data/power/<fault>/<experiment>-s<seed>/, their
  manifests naming the fault and the command that makes them again. Resumable: a run already in
  data/ is skipped.
- ``reproduce FAULT ARGS``: ``python -m replication reproduce ARGS`` with the fault injected, to see
  the check flag it.
- ``tables``: judge every fault run and every ensemble run by the rule of replication.ensemble,
  against the reference replication.reproduce would use, and write into results/tables/:
  ``power.md`` (per fault and experiment: seeds flagged and the statistic that flagged each),
  ``false_alarms.md`` (honest reruns flagged: leave-one-out within each platform, each platform
  against the other, pooled) and ``platform_equivalence.md`` (the equivalence test per summary).

Every run read is verified against its manifest first.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from replication import ensemble as E
from replication import runfiles
from replication.cli import main as cli
from replication.dataview import view_of
from replication.faults import EPISODES, FAULT_SEEDS, PANEL, TEST_EPISODES, command, curves, power_rows, run_id
from replication.provenance import atomic_write_bytes, atomic_write_json


# ----------------------------------------------------------------- training one fault run
def train_one(fault: str, experiment: str, seed: int, data_dir: Path, work_dir: Path, progress: bool = False) -> Path:
    """Apply ``fault`` in this process, train ``experiment`` at ``seed`` for the quick length,
    play its test episodes and publish it into ``data_dir``; returns the published folder. Call it
    in a process of its own (``run`` does)."""
    import shutil

    from replication import rundir
    from replication.evaluate import test_run
    from replication.experiments import resolve
    from replication.store import update_index
    from replication.train import prepare_run_dir

    f = PANEL[fault]
    f.apply()
    cfg = resolve(experiment, seed, EPISODES)
    work = Path(work_dir) / run_id(fault, experiment, seed)
    shutil.rmtree(work, ignore_errors=True)  # a fault run is short: an interrupted one starts again
    work.parent.mkdir(parents=True, exist_ok=True)
    trainer = prepare_run_dir(cfg, work, resume=False)
    trainer.train(progress=progress)
    test_run(work, TEST_EPISODES)
    m = rundir.read_json(work / runfiles.MANIFEST, "manifest")
    m["fault"] = {"name": fault, "description": f.description, "module": __name__}
    m["command"], m["reproduce"] = command(fault, experiment, seed), " ".join(command(fault, experiment, seed))
    atomic_write_json(work / runfiles.MANIFEST, m)
    dest = Path(data_dir) / run_id(fault, experiment, seed)
    dest.parent.mkdir(parents=True, exist_ok=True)
    rundir.publish(work, dest, log="blocks")
    update_index(Path(data_dir), run_id(fault, experiment, seed))
    shutil.rmtree(work, ignore_errors=True)
    return dest


def panel() -> list[tuple[str, str, int]]:
    return [(f.name, e, s) for s in FAULT_SEEDS for f in PANEL.values() for e in f.experiments]


def run(data_dir: Path, work_dir: Path, only: list[str] | None = None, experiments: list[str] | None = None) -> int:
    """Train every fault run of the panel that ``data_dir`` lacks (``only`` these faults, on
    ``experiments``), one process each."""
    from replication import rundir

    todo = [(f, e, s) for f, e, s in panel() if (not only or f in only) and (not experiments or e in experiments)
            and not rundir.is_finished(Path(data_dir) / run_id(f, e, s))]
    print(f"power: {len(todo)} fault run(s) to train", flush=True)
    for i, (f, e, s) in enumerate(todo, 1):
        print(f"power: [{i}/{len(todo)}] {run_id(f, e, s)}", flush=True)
        proc = subprocess.run([sys.executable, "-m", "replication.bench", "power", "train", f, e, str(s),
                               "--data", str(data_dir), "--work-dir", str(work_dir)])
        if proc.returncode:
            print(f"power: {run_id(f, e, s)} failed (exit {proc.returncode})", file=sys.stderr)
            return proc.returncode
    return 0


# ----------------------------------------------------------------- tables
def _fmt_rate(r) -> str:
    return f"{r.flagged}/{r.n} ({100 * r.rate:.0f}%; 95% interval {100 * r.lo:.0f}-{100 * r.hi:.0f}%)"


def _short(stat: str) -> str:
    return stat.replace("episodes ", "")


def reproduction_check_section(data, results: Path) -> list[str]:
    """REPORT.md's section on the quick reproduction check: the three tables (written by
    ``write_tables``), or a line saying what data/ still lacks. ``data``: a data folder or a
    replication.dataview.DataView."""
    from replication.experiments import ENSEMBLE_OF
    from replication.references import ensemble_runs

    data_dir = view_of(data)

    out = ["## What the quick reproduction check can see", "",
           "`python -m replication reproduce RUN --quick` trains a published run's first 10,000 episodes again and scores "
           "its whole curve against the experiment's reference ensemble (the rule: `paper/aggregation.md`, amendment of "
           "2026-12-21). Below: how often it flags honest reruns, whether the two platforms' ensembles are "
           "equivalent, and which injected faults it catches (`python -m replication.bench power tables`).", ""]
    if not any(ensemble_runs(n, data_dir) for n in ENSEMBLE_OF.values()):
        return out + ["data/ holds no reference ensemble yet (`make replicate PLAN=ensemble`).", ""]
    for path in write_tables(data_dir, results):
        lines = path.read_text().splitlines()
        out += [("##" + lines[0]) if lines and lines[0].startswith("# ") else lines[0], *lines[1:], ""]
    return out


def write_tables(data, results: Path) -> list[Path]:
    """Write false_alarms.md, platform_equivalence.md and power.md into ``results``/tables, from
    ``data`` (a data folder or a replication.dataview.DataView)."""
    from replication.experiments import ENSEMBLE_OF, ENSEMBLE_P14, EXPERIMENTS
    from replication.references import ensemble_runs

    view = view_of(data)
    out_dir = Path(results) / "tables"
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    names = [n for n in [*ENSEMBLE_OF.values(), *ENSEMBLE_P14.values()] if n in EXPERIMENTS]
    fa = ["# False alarms of the quick reproduction check", "",
          "Honest reruns flagged by the rule of paper/aggregation.md (amendment of 2026-12-21): the reference "
          "ensembles' own runs, each judged against the others (leave-one-out, the threshold made from the others "
          "alone), against the other platform's ensemble, and against the pooled ensemble. The target within a "
          "platform is at most 5%. Where the ensemble is smaller than 19 runs, the leave-one-out quantile is the largest "
          "of the ensemble's scores, so an honest run is flagged with probability about 1/(n + 1) by construction: 6% "
          "when 15 runs judge it (the leave-one-out column), 3% when 31 do (pooled).", "",
          "| ensemble | platform | n | leave-one-out | judged against the other platform | pooled leave-one-out |",
          "|---|---|---|---|---|---|"]
    eq = ["# Platform equivalence of the reference ensembles", "",
          "Per summary (the mean over windows 1-9 of one statistic family): the difference of the two platforms' "
          "means and its 90% Welch interval in units of the pooled between-seed standard deviation s_p; equivalent "
          "if the interval lies inside (-1, +1) (two one-sided tests at 5%, margin 1.0 s_p, stated before the runs).",
          "", "| ensemble | summary | difference | s_p | 90% interval / s_p | equivalent |", "|---|---|---|---|---|---|"]
    for name in names:
        groups = {p: curves([d for _, d in runs], view) for p, runs in ensemble_runs(name, view).items()}
        groups = {p: g for p, g in groups.items() if len(g) >= 3}
        if not groups:
            continue
        plats = sorted(groups)
        pooled = [r for p in plats for r in groups[p]]
        pool_rate = E.rate(E.nested_loo(pooled)) if len(plats) > 1 else None
        for p in plats:
            others = [q for q in plats if q != p]
            cross = E.rate(E.across(groups[p], groups[others[0]])) if others else None
            fa.append(f"| {name} | {p} | {len(groups[p])} | {_fmt_rate(E.rate(E.nested_loo(groups[p])))} | "
                      f"{_fmt_rate(cross) if cross else 'n/a'} | {_fmt_rate(pool_rate) if pool_rate else 'n/a'} |")
        if len(plats) == 2:
            for e in E.platform_equivalence(groups[plats[0]], groups[plats[1]]):
                eq.append(f"| {name} | {e.summary} | {e.diff:+.4g} | {e.sd:.4g} | [{e.lo:+.2f}, {e.hi:+.2f}] | "
                          f"{'yes' if e.equivalent else 'no'} |")
    if len(eq) > 6:
        eq += ["", f"Platforms: {', '.join(sorted({p for n in names for p in ensemble_runs(n, view)}))}."]

    pw = ["# Power of the quick reproduction check", "",
          f"Each fault injected by monkeypatching (replication/faults.py) into runs of {EPISODES:,} episodes at "
          f"seeds {FAULT_SEEDS[0]}-{FAULT_SEEDS[-1]}, judged against the experiment's reference ensemble as `reproduce --quick` "
          "judges a rerun (the score against the platform ensemble it comes nearest to passing, and that ensemble's "
          "threshold). Required by paper/aggregation.md: the first four flagged at 3 or more of 4 seeds. The returns "
          "are the logged rewards, so a fault in a reward term shows in them directly.", "",
          "| fault | experiment | seeds flagged | score / threshold per seed | statistic that gave each score |",
          "|---|---|---|---|---|"]
    rows = power_rows(view)
    for r in rows:
        pw.append(f"| {PANEL[r.fault].description} | {r.experiment} | {sum(r.flagged)}/{len(r.flagged)} | "
                  + ", ".join(f"{s:.1f}" for s in r.scores) + f" / {r.threshold:.2f} | "
                  + "; ".join(_short(b) for b in r.by) + " |")
    unseen = [r for r in rows if 4 * sum(r.flagged) < 3 * len(r.flagged)]
    if unseen:
        pw += ["", "Not caught at this length (flagged at fewer than 3 of 4 seeds): " + "; ".join(
            f"{PANEL[r.fault].description} on {r.experiment}, {sum(r.flagged)} of {len(r.flagged)} seeds, the scores "
            f"{min(r.scores) / r.threshold:.0%}-{max(r.scores) / r.threshold:.0%} of the threshold" for r in unseen)
            + f". Whether a longer check sees it is not measured: the quick check reads only the first {EPISODES:,} "
            "episodes, and the full-length check compares with the full-length seeds' spread (its smallest detectable "
            "shift is printed by `reproduce`)."]
    for fname, lines in (("false_alarms.md", fa), ("platform_equivalence.md", eq), ("power.md", pw)):
        path = out_dir / fname
        atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())
        written.append(path)
    return written


# ----------------------------------------------------------------- command line
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication.bench power", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="train the fault runs data/ lacks (one process each)")
    r.add_argument("--only", nargs="*", choices=list(PANEL), help="these faults only")
    r.add_argument("--experiments", nargs="*", choices=["sweep-nd0", "main"], help="on these experiments only")
    t = sub.add_parser("train", help="one fault run, in this process (as `run` calls it)")
    t.add_argument("fault", choices=list(PANEL))
    t.add_argument("experiment")
    t.add_argument("seed", type=int)
    rp = sub.add_parser("reproduce", help="`python -m replication reproduce ARGS` with FAULT injected (a rerun the check must flag)")
    rp.add_argument("fault", choices=list(PANEL))
    rp.add_argument("args", nargs=argparse.REMAINDER, help="reproduce's own arguments, e.g. data/sweep-nd0 --quick")
    tb = sub.add_parser("tables", help="write power.md, false_alarms.md, platform_equivalence.md into RESULTS/tables")
    tb.add_argument("--results", default="results")
    for q in (r, t, tb):
        q.add_argument("--data", default="data")  # reproduce takes its own --data among its arguments
    for q in (r, t):
        q.add_argument("--work-dir", default="runs")
    args = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.cmd == "train":
        if args.experiment not in PANEL[args.fault].experiments:
            p.error(f"the panel runs {args.fault} on {', '.join(PANEL[args.fault].experiments)} only")
        print(train_one(args.fault, args.experiment, args.seed, Path(args.data), Path(args.work_dir)))
        return 0
    if args.cmd == "reproduce":

        PANEL[args.fault].apply()
        return cli(["reproduce", *args.args])
    if args.cmd == "run":
        return run(Path(args.data), Path(args.work_dir), args.only, args.experiments)
    for path in write_tables(Path(args.data), Path(args.results)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
