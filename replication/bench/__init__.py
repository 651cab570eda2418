"""Benchmarks: ``python -m replication.bench env``, ``... train``, ``... checkpoint`` and ``... kernels``;
``... power``, the power panel of the reproduction check (replication.bench.power); and
``... mutants``, the mutation panel of certification (replication.bench.mutants); ``... reads``, how
often one report build reads each file (replication.bench.reads).

The environment's is here; the others are modules of this package: ``update`` (one MADDPG update
round, batched against a per-agent loop), ``training`` (update round and end-to-end training),
``checkpoint`` (a checkpoint of a full replay buffer) and ``kernels`` (CPU kernel settings).

Both run on one thread and print a table; ``--json FILE`` writes the same figures. Timings are
medians over repeats, and every ratio is against a baseline measured in the same process.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np


def _median_rate(fn, work: float, repeats: int) -> float:
    """Median of work / seconds over repeats of fn()."""
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        rates.append(work / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench_env(steps: int = 200, repeats: int = 5) -> dict:
    """Agent-steps per second of our vectorized env (E = 1, 64, 1024) and of mpe2, random actions."""
    from replication.env import BattlefieldEnv, make_config

    rows = []
    for preset in ("paper", "simple_world_comm"):
        cfg = make_config(preset=preset)
        for E in (1, 64, 1024):
            env = BattlefieldEnv(cfg, n_worlds=E, seed=0)
            env.reset()
            rng = np.random.default_rng(0)
            n = max(steps // max(E // 64, 1), 10)
            acts = rng.uniform(-1, 1, (n, E, env.n_agents, 2))

            def run():
                for t in range(n):
                    env.step(acts[t])
                    if (t + 1) % cfg.episode_len == 0:
                        env.reset()

            rate = _median_rate(run, n * E * env.n_agents, repeats)
            rows.append({"impl": "ours", "preset": preset, "worlds": E, "agents": env.n_agents, "agent_steps_per_s": rate})

    from mpe2 import simple_world_comm_v3

    ref = simple_world_comm_v3.parallel_env(max_cycles=25)
    ref.reset(seed=0)
    for a in ref.possible_agents:
        ref.action_space(a).seed(0)
    n = steps

    def run_ref():
        for t in range(n):
            if not ref.agents:
                ref.reset()
            ref.step({a: ref.action_space(a).sample() for a in ref.agents})

    rate = _median_rate(run_ref, n * len(ref.possible_agents), repeats)
    rows.append({"impl": "mpe2", "preset": "simple_world_comm", "worlds": 1, "agents": len(ref.possible_agents), "agent_steps_per_s": rate})
    for r in rows:
        r["vs_mpe2"] = r["agent_steps_per_s"] / rate
    return {"benchmark": "env", "rows": rows, "machine": _machine()}


def _machine() -> dict:
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "threads": 1, "python": sys.version.split()[0], "numpy": np.__version__}


def print_env(res: dict) -> None:
    print(f"environment steps, random actions, one thread ({res['machine']['cpu']})")
    print(f"{'impl':<6} {'preset':<18} {'worlds':>6} {'agents':>6} {'agent-steps/s':>14} {'x mpe2':>8}")
    for r in res["rows"]:
        print(f"{r['impl']:<6} {r['preset']:<18} {r['worlds']:>6} {r['agents']:>6} {r['agent_steps_per_s']:>14,.0f} {r['vs_mpe2']:>8.1f}")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["mutants"]:  # the mutation panel of certification
        from replication.bench.mutants import main as mutants

        return mutants(argv[1:])
    if argv[:1] == ["reads"]:  # how often one report build reads each file of data/ and paper/
        from replication.bench.reads import main as reads

        return reads(argv[1:])
    if argv[:1] == ["power"]:  # the reproduction check's power panel has commands of its own
        from replication.bench.power import main as power

        return power(argv[1:])
    p = argparse.ArgumentParser(prog="python -m replication.bench", description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["env", "train", "checkpoint", "kernels"])
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run, noisier)")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    if args.what == "env":
        res = bench_env(steps=50 if args.quick else 200, repeats=2 if args.quick else 5)
        print_env(res)
    elif args.what == "kernels":
        from replication.bench.kernels import bench_kernels, print_kernels

        res = bench_kernels(rounds=2 if args.quick else 5, repeats=5 if args.quick else 20)
        print_kernels(res)
    elif args.what == "checkpoint":
        from replication.bench.checkpoint import bench_checkpoint, print_checkpoint

        res = bench_checkpoint(repeats=1 if args.quick else 3, small=args.quick)
        print_checkpoint(res)
    else:
        from replication.bench.training import bench_train as run
        from replication.bench.training import print_train

        res = run(quick=args.quick)
        print_train(res)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0

