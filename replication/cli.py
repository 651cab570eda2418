"""Command line: ``python -m replication {train,test,render,add-test-outputs,replicate,verify,certify,reproduce,list}``.

Bad input (unknown experiment, bad ``--set``, a corrupt or foreign checkpoint, a folder holding a
finished run) prints one clear line and exits with status 2; nothing is overwritten. So does an
operating-system error (a read-only or full disk, a permission), naming the path. Ctrl-C or
SIGTERM stops any command with status 130 (training saves a checkpoint first).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from replication.env.config import ConfigError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _parse_sets(pairs: list[str]) -> dict[str, str]:
    out = {}
    for p in pairs or []:
        if "=" not in p:
            raise ConfigError(f"--set expects key=value, got {p!r}")
        k, v = p.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def cmd_train(args) -> int:
    from replication.experiments import resolve
    from replication.train import prepare_run_dir

    if args.test_episodes < 0:
        raise ConfigError(f"--test-episodes must be >= 0, got {args.test_episodes}")
    from replication import rundir

    cfg = resolve(args.experiment, args.seed, args.episodes, _parse_sets(args.set))
    out = Path(args.out) if args.out else Path("runs") / f"{args.experiment}-seed{args.seed}"
    if (data := rundir.data_folder_of(out)) is not None:  # symbolic links resolved (CL09)
        raise ConfigError(f"--out {out} lies in the data folder {data}: runs train in a work folder and reach data/ "
                          "only by `replicate` publishing them; choose another --out")
    if args.resume and rundir.is_finished(out) and not rundir.is_tested(out) and args.test_episodes \
            and rundir.read_config(out).to_dict() == cfg.to_dict():
        from replication.evaluate import test_run  # stopped after training, before its test episodes

        print(f"the training in {out} is finished; playing its {args.test_episodes:,} test episodes", file=sys.stderr)
        signal.signal(signal.SIGTERM, _interrupt)
        try:
            stats = test_run(out, args.test_episodes)
        except KeyboardInterrupt:
            print(f"stopped during the test episodes; the training in {out} is kept: the same command resumes",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
        print(_format_test(stats), file=sys.stderr)
        return 0
    trainer = prepare_run_dir(cfg, out, args.resume)
    if trainer.episode:
        print(f"resuming {out} at episode {trainer.episode:,} of {cfg.episodes:,}", file=sys.stderr)
    try:
        trainer.train(progress=not args.no_progress)
    except OSError as err:
        from replication.rundir import RunError, has_checkpoint
        from replication.runfiles import CONFIG

        if has_checkpoint(out):
            kept = f"{out} keeps its last checkpoint: once fixed, continue with the same command and --resume"
        elif (out / CONFIG).exists():
            kept = "once fixed, run the same command with --resume (it starts again from episode 0)"
        else:
            kept = "nothing of the run was kept: once fixed, run the same command again"
        raise RunError(f"{os_error(err)}; {kept}") from None
    print(f"finished: {out} ({trainer.wall_seconds:.0f} s training)", file=sys.stderr)
    if trainer.stop_requested:  # asked during the last batch or the finish: the training is kept, the stop honoured
        print("stopped after the training finished; the same command with --resume plays its test episodes",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    note = no_learning_note(cfg)
    if note:
        print(note, file=sys.stderr)
    if args.test_episodes:
        from replication.evaluate import test_run

        signal.signal(signal.SIGTERM, _interrupt)  # nothing to save: the trained run is complete on disk
        try:
            stats = test_run(out, args.test_episodes)
        except KeyboardInterrupt:
            print(f"stopped during the test episodes; the training in {out} is finished and kept: "
                  f"play them with `python -m replication test {out}` (replicate does so itself)", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(_format_test(stats), file=sys.stderr)
    return 0


def no_learning_note(cfg) -> str | None:
    """A warning when a run ends before its first update (learning_starts transitions; one
    transition per episode step), or None."""
    transitions = cfg.episodes * cfg.scenario.episode_len
    if transitions >= cfg.maddpg.learning_starts:
        return None
    need = -(-cfg.maddpg.learning_starts // cfg.scenario.episode_len)
    return (f"note: learning starts after {cfg.maddpg.learning_starts:,} transitions ({need:,} episodes); these "
            f"{cfg.episodes:,} episodes end before it, so the policies stay untrained (give --episodes {need + 100:,} "
            "or more, or --set learning_starts=N)")


def _format_test(stats: dict) -> str:
    ratio = "n/a" if stats["Ta_over_T"] is None else f"{stats['Ta_over_T']:.2f}"
    return f"test over {stats['episodes']:,} episodes: T {stats['T']:,}  Ta {stats['Ta']:,}  Ta/T {ratio}  Tr {stats['Tr']:,}"


def cmd_test(args) -> int:
    from replication.evaluate import test_run

    print(_format_test(test_run(Path(args.run_dir), args.episodes, Path(args.out) if args.out else None)))
    return 0


def cmd_render(args) -> int:
    from replication.evaluate import render_run

    for p in render_run(Path(args.run_dir), Path(args.out) if args.out else None, worlds=args.episodes, episode_seed=args.first):
        print(p)
    return 0


def cmd_add_test_outputs(args) -> int:
    from tqdm import tqdm

    from replication.evaluate import add_test_outputs
    from replication.runfiles import MANIFEST
    from replication.store import INDEX, run_folders, update_index

    target = Path(args.target)
    if (target / MANIFEST).exists():
        runs, root = [target], target.parent if (target.parent / INDEX).exists() else None
    else:
        runs, root = run_folders(target)[0], target
    if not runs:
        raise ConfigError(f"{target}: no run folders")
    done = {"added": 0, "present": 0}
    for run in tqdm(runs, desc="test-phase outputs", unit="run", disable=args.no_progress):
        what = add_test_outputs(run)
        done[what] += 1
        if what == "added" and root is not None and (root / INDEX).exists():
            update_index(root, str(run.relative_to(root)))
    print(f"test-phase outputs added to {done['added']} run(s), already present in {done['present']}")
    return 0


def cmd_replicate(args) -> int:
    from replication.replicate import replicate

    return replicate(jobs=args.jobs, quick=args.quick, data_dir=Path(args.data), only=args.only, dry_run=args.dry_run,
                     plans=tuple(args.plan) if args.plan else None, scheduler=args.scheduler,
                     work_root=args.work_dir)


def cmd_verify(args) -> int:
    from replication.store import verify

    return verify(Path(args.data))


def cmd_certify(args) -> int:
    from replication.fingerprint import certify

    return certify(reset=args.reset, baseline_commit=args.baseline_commit)


def cmd_reproduce(args) -> int:
    from replication.reproduce import reproduce

    return reproduce(Path(args.run_dir), episodes=args.episodes, quick=args.quick, data_dir=Path(args.data),
                     out=Path(args.out) if args.out else None, progress=not args.no_progress)


def _spans(seeds) -> list[str]:
    """Seeds as runs of consecutive numbers: (0, 1, 2, 5) -> ["0-2", "5"]."""
    out: list[list[int]] = []
    for s in seeds:
        if out and s == out[-1][-1] + 1:
            out[-1].append(s)
        else:
            out.append([s])
    return [f"{r[0]}-{r[-1]}" if len(r) > 2 else ",".join(map(str, r)) for r in out]


def cmd_study(args) -> int:
    """``python -m replication study NAME COMMAND [ARGS]``: a command of one study of the wing."""
    from replication.studies.catalog import COMMANDS

    study = COMMANDS.get(args.study)
    if study is None:
        raise ConfigError(f"unknown study {args.study!r}; known: {', '.join(COMMANDS)}")
    if args.what not in study:
        raise ConfigError(f"study {args.study} has no command {args.what!r}; its commands: {', '.join(study)}")
    return study[args.what](args.args)


def cmd_list(args) -> int:
    from replication.experiments import EXPERIMENTS, PLANS, plan

    families = sorted({e.family for e in EXPERIMENTS.values()})
    if args.family and args.family not in families:  # CL12
        raise ConfigError(f"unknown family {args.family!r}; known: {', '.join(families)}")
    for e in EXPERIMENTS.values():
        if args.family and e.family != args.family:
            continue
        alias = f" (same as {e.same_as})" if e.same_as else ""
        if e.shared:
            by_name: dict[str, list[str]] = {}
            for s, x in e.shared:
                by_name.setdefault(x, []).append(str(s))
            alias += " (published as " + ", ".join(
                f"{x} at seed{'s' if len(ss) > 1 else ''} {', '.join(ss)}" for x, ss in by_name.items()) + ")"
        seeds = ",".join(_spans(e.seeds))
        print(f"{e.name:<20} {e.episodes:>8,} episodes  seeds {seeds:<5} {e.description}{alias}  [{e.paper}]")
    for name in PLANS:
        print(f"plan {name}: {len(plan(name))} runs")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m replication", description="Replication of Zuo's MADDPG deception experiments.")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train one experiment")
    t.add_argument("experiment", help="main, control, long, sweep-nd0 ... sweep-nd4 (see `list`)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--episodes", type=int, default=None, help="training episodes (default: the experiment's)")
    t.add_argument("--out", default=None, help="run folder (default runs/EXPERIMENT-seedS)")
    t.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene, MADDPG or run setting")
    t.add_argument("--resume", action="store_true", help="continue a stopped run in --out from its checkpoint")
    t.add_argument("--test-episodes", type=int, default=0, help="after training, play this many test episodes")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    s = sub.add_parser("test", help="play a finished run's policies without learning (Table 2 protocol)")
    s.add_argument("run_dir")
    s.add_argument("--episodes", type=int, default=1000)
    s.add_argument("--out", default=None, help="write the test log and statistics here (required for a run already tested)")
    s.set_defaults(func=cmd_test)

    r = sub.add_parser("render", help="GIF and MP4 of test episodes of a finished run (Figs 2 and 7)")
    r.add_argument("run_dir")
    r.add_argument("--out", default=None, help="folder for the animations (default scratch/render/RUN)")
    r.add_argument("--episodes", type=int, default=1, help="how many episodes")
    r.add_argument("--first", type=int, default=0, help="index of the first episode (selects start states)")
    r.set_defaults(func=cmd_render)

    a = sub.add_parser("add-test-outputs", help="add test_reach.csv.gz and test_trajectories.json to published runs "
                       "that predate them (only where a replay reproduces the test log byte for byte)")
    a.add_argument("target", nargs="?", default="data", help="a data folder or one run folder (default data/)")
    a.add_argument("--no-progress", action="store_true", help="no progress bar")
    a.set_defaults(func=cmd_add_test_outputs)

    rep = sub.add_parser("replicate", help="run every experiment that data/ lacks or holds stale")
    rep.add_argument("--jobs", type=int, default=1, help="experiments run at once (one core each)")
    rep.add_argument("--quick", action="store_true", help="reduced length, into scratch/quick (a few minutes)")
    rep.add_argument("--data", default="data", help="where finished runs are kept (default data/)")
    rep.add_argument("--plan", action="append", default=None, help="paper, pilot, sensitivity, archive-seeds, recon, mechanism or ensemble "
                     "(repeatable; default: every plan but ensemble; with --quick paper)")
    rep.add_argument("--only", nargs="*", default=None, help="restrict to these experiments or run ids")
    rep.add_argument("--dry-run", action="store_true", help="only say what would run")
    rep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="run on Dask: a scheduler address (tcp://host:8786), local:N, slurm:N or pbs:N")
    rep.add_argument("--work-dir", default=None, help="with --scheduler: a work folder every worker shares "
                     "(tasks then resume from checkpoints); default: a temporary folder on each worker")
    rep.set_defaults(func=cmd_replicate)

    v = sub.add_parser("verify", help="check data/ (or one run folder) against the manifests' sha256")
    v.add_argument("data", nargs="?", default="data")
    v.set_defaults(func=cmd_verify)

    c = sub.add_parser("certify", help="fingerprint this code; if it reproduces the certified runs, certify it")
    c.add_argument("--reset", action="store_true", help="start a new certificate when fingerprints changed (data/ goes stale)")
    c.add_argument("--baseline-commit", default=None, help="also certify this commit's code version, if its recipes agree")
    c.set_defaults(func=cmd_certify)

    rp = sub.add_parser("reproduce", help="train a published run's configuration on this machine and compare it with "
                        "data/: byte identity, and its statistics against the spread of the experiment's seeds "
                        "(paper/aggregation.md, amendment of 2026-12-18); exit 0 agrees, 1 outside, 2 bad input")
    rp.add_argument("run_dir", help="a published run folder, e.g. data/sweep-nd0")
    length = rp.add_mutually_exclusive_group()
    length.add_argument("--episodes", type=int, default=None, metavar="N",
                        help="train only the first N episodes (a multiple of 100), no test episodes")
    length.add_argument("--quick", action="store_true", help="train only the first 10,000 episodes, no test episodes")
    rp.add_argument("--data", default="data", help="where the experiment's seeds are looked up (default data/)")
    rp.add_argument("--out", default=None, help="keep the rerun in this new or empty folder (default: a temporary folder)")
    rp.add_argument("--no-progress", action="store_true", help="no progress bar")
    rp.set_defaults(func=cmd_reproduce)

    st = sub.add_parser("study", help="a command of a study of the studies wing (e.g. `study headroom behaviour`)")
    st.add_argument("study", help="the study (replication.studies.catalog.COMMANDS)")
    st.add_argument("what", help="its command")
    st.add_argument("args", nargs=argparse.REMAINDER, help="the command's own arguments")
    st.set_defaults(func=cmd_study)
    ls = sub.add_parser("list", help="the experiment registry and its plans")
    ls.add_argument("--family", default=None, help="only this family (paper, sensitivity, recon)")
    ls.set_defaults(func=cmd_list)
    return p


def os_error(err: OSError) -> str:
    """One line for an OSError: the path(s) it names and the system's reason."""
    paths = " -> ".join(str(f) for f in (err.filename, err.filename2) if f is not None)
    reason = err.strerror or str(err)
    return f"{paths}: {reason}" if paths else reason


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:  # SIGTERM stops a command as Ctrl-C does (training installs its own handlers meanwhile)
        previous = signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:  # not the main thread
        previous = None
    try:
        from replication.rundir import RunError
        from replication.train import Interrupted

        try:
            return args.func(args)
        except (ConfigError, RunError) as err:
            print(f"error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except OSError as err:
            print(f"error: {os_error(err)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except Interrupted as err:
            print(f"{err}; continue with the same command and --resume", file=sys.stderr)
            return EXIT_INTERRUPTED
        except MemoryError:  # RF07, CL15: e.g. a replay buffer or a number of episodes past the memory limit
            print(f"error: not enough memory for `{args.command}` with these settings (a smaller --set buffer_size, "
                  "--episodes or batch needs less); nothing was written", file=sys.stderr)
            return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
