"""Benchmark of one MADDPG update round: batched (replication.maddpg.MADDPG) against the per-agent
reference loop (ReferenceMADDPG), timed in the same process on one thread, plus where the
update's time goes (operator shares; its matmuls timed alone), the machine's single-thread matmul
rate and the peak memory of a full replay buffer.

``bench_update`` is called by the benchmark CLI; every number it returns is a median over repeats.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence

import torch

from replication.buffer import Batch
from replication.maddpg import (
    MADDPG,
    MADDPGConfig,
    ReferenceMADDPG,
    retain_freed_memory,
)

#: Observation sizes of the main scene's 8 agents (3 defenders, 2 attackers, 3 deceivers) used by the benchmark.
DEFAULT_OBS_DIMS = (40, 40, 40, 38, 38, 38, 38, 38)


def update_matmuls(obs_dims: Sequence[int], act_dim: int, batch_size: int,
                   hidden: int = 64) -> list[tuple[int, int, int, int]]:
    """The batched matmuls of one MADDPG.update round, in order, as (agents, rows, inner, cols):
    each is torch.bmm of (agents, rows, inner) by (agents, inner, cols), at the padded sizes."""
    n, d, a, b, h = len(obs_dims), max(obs_dims), act_dim, batch_size, hidden

    def actor_fwd(rows: int) -> list[tuple[int, int, int, int]]:
        return [(n, rows, d, h), (n, rows, h, h), (n, rows, h, a)]

    critic_fwd = [(n, b, n * d, h), (n, b, n * a, h), (n, b, h, h), (n, b, h, 1)]
    return (
        actor_fwd(n * b)                                  # eq. 4: target actors j on every minibatch i
        + critic_fwd                                      # target critics
        + critic_fwd                                      # eq. 3: critic forward
        + [(n, 1, b, h), (n, h, b, h), (n, b, h, h),      # critic gradients: W3, W2, back through W2,
           (n, n * d, b, h), (n, n * a, b, h)]            # W1 (observation and action rows)
        + actor_fwd(b)                                    # eq. 2: actor forward
        + critic_fwd                                      # critic forward with the new action
        + [(n, b, h, h), (n, b, h, a)]                    # back through the critic to the own action
        + [(n, h, b, a), (n, b, a, h), (n, h, b, h), (n, b, h, h), (n, d, b, h)]  # actor gradients
    )


def update_flops(obs_dims: Sequence[int], act_dim: int, batch_size: int, hidden: int = 64) -> int:
    """Multiply-add FLOPs (2 per multiply-add) of the matmuls in one MADDPG.update round
    (update_matmuls). Elementwise work (softmax, Adam, ...) is not counted."""
    return sum(2 * k * r * i * c for k, r, i, c in update_matmuls(obs_dims, act_dim, batch_size, hidden))


def matmul_floor_ms(obs_dims: Sequence[int], act_dim: int, batch_size: int, hidden: int = 64,
                    repeats: int = 7, cold: bool = False) -> float:
    """Sum over update_matmuls of each matmul's median time alone on contiguous inputs (ms): what
    the matmuls of a round cost at this machine's speed for their shapes, before any other work.

    cold=False: every repeat multiplies the same tensors, which then sit in the core's cache.
    cold=True: the repeats cycle through enough distinct copies of the inputs and output (at least
    COLD_BYTES in all) that each call finds them out of cache, as in an update round, whose
    minibatch and activations (tens of MB) do not fit in a core's cache."""
    total = 0.0
    for k, r, i, c in update_matmuls(obs_dims, act_dim, batch_size, hidden):
        copies = 1
        if cold:
            copies = max(2, min(256, -(-COLD_BYTES // (4 * k * (r * i + i * c + r * c)))))
        sets = [(torch.randn(k, r, i), torch.randn(k, i, c), torch.empty(k, r, c)) for _ in range(copies)]
        cycle = itertools.cycle(sets)

        def one(cycle: itertools.cycle = cycle) -> None:
            x, w, out = next(cycle)
            torch.bmm(x, w, out=out)

        total += statistics.median(_times_ms(one, repeats, warmup=max(2, copies)))
    return total


#: Bytes of distinct matmul operands cycled through by matmul_floor_ms(cold=True): several times a
#: core's L2 cache, as an update round's working set is.
COLD_BYTES = 64 << 20


def synthetic_batch(obs_dims: Sequence[int], act_dim: int, batch_size: int, gen: torch.Generator) -> Batch:
    """A random Batch with zero padding, shaped as EpisodeReplayBuffer.sample returns it."""
    n, d, b = len(obs_dims), max(obs_dims), batch_size
    obs = torch.randn(n, b, n, d, generator=gen)
    next_obs = torch.randn(n, b, n, d, generator=gen)
    for j, dj in enumerate(obs_dims):
        obs[:, :, j, dj:] = 0.0
        next_obs[:, :, j, dj:] = 0.0
    act = torch.softmax(torch.randn(n, b, n, act_dim, generator=gen), dim=-1)
    rew = torch.randn(n, b, generator=gen)
    return Batch(obs=obs, act=act, rew=rew, next_obs=next_obs, done=torch.zeros(n, b))


def _times_ms(fn, repeats: int, warmup: int = 2) -> list[float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - t0))
    return times


def matmul_gflops(size: int = 2048, repeats: int = 5) -> float:
    """Single-thread float32 size^3 matmul rate, GFLOP/s (median)."""
    x, y = torch.randn(size, size), torch.randn(size, size)
    ms = statistics.median(_times_ms(lambda: torch.mm(x, y), repeats, warmup=1))
    return 2 * size ** 3 / (ms * 1e-3) / 1e9


def bench_update(repeats: int = 21, obs_dims: Sequence[int] = DEFAULT_OBS_DIMS, act_dim: int = 5,
                 batch_size: int = 1024, seed: int = 0, threads: int = 1, retain_memory: bool = True) -> dict:
    """Median ms per update round, batched vs reference (same process, same batch), their ratio,
    analytic FLOPs, achieved GFLOP/s, and the 2048^3 matmul GFLOP/s on the same thread count; also
    the batched update cycling through FRESH_BATCHES distinct minibatches (batched_fresh_ms, the
    case of training, where no minibatch is in cache) and op_shares() of the fresh case.

    Batched and reference are timed in alternating blocks (3 blocks of repeats // 3) so that drift
    in machine load hits both alike; each figure is the median over all repeats. With
    retain_memory, both are timed again after retain_freed_memory() (process-wide, cannot be
    undone: call this last in a process): keys *_retained_ms."""
    torch.set_num_threads(threads)
    cfg = MADDPGConfig(batch_size=batch_size)
    model = MADDPG(obs_dims, act_dim, cfg, seed)
    ref = ReferenceMADDPG(model)
    gen = torch.Generator().manual_seed(seed)
    batch = synthetic_batch(obs_dims, act_dim, batch_size, gen)
    n = len(obs_dims)
    noise = torch.rand((n + 1, n, batch_size, act_dim), generator=gen)
    noise_gen = torch.Generator().manual_seed(seed + 1)
    per_block = max(1, repeats // 3)

    # As in training, every update can also get a minibatch it has not seen (cold caches).
    fresh = [synthetic_batch(obs_dims, act_dim, batch_size, gen) for _ in range(FRESH_BATCHES)]
    next_fresh = itertools.cycle(fresh)

    def update_fresh() -> None:
        model.update(next(next_fresh), noise_gen)

    def timed() -> tuple[float, float, float]:
        batched, reference, batched_fresh = [], [], []
        for _ in range(3):
            batched += _times_ms(lambda: model.update(batch, noise_gen), per_block)
            reference += _times_ms(lambda: ref.update(batch, noise), per_block, warmup=1)
            batched_fresh += _times_ms(update_fresh, per_block)
        return statistics.median(batched), statistics.median(reference), statistics.median(batched_fresh)

    ms_b, ms_r, ms_f = timed()
    flops = update_flops(obs_dims, act_dim, batch_size, cfg.hidden)
    out = {
        "threads": threads,
        "n_agents": n,
        "batch_size": batch_size,
        "repeats": 3 * per_block,
        "batched_ms": ms_b,
        "reference_ms": ms_r,
        "speedup": ms_r / ms_b,
        "batched_fresh_ms": ms_f,
        "matmul_floor_ms": matmul_floor_ms(obs_dims, act_dim, batch_size, cfg.hidden),
        "matmul_floor_cold_ms": matmul_floor_ms(obs_dims, act_dim, batch_size, cfg.hidden, cold=True),
        "update_gflop": flops / 1e9,
        "batched_gflops": flops / (ms_b * 1e-3) / 1e9,
        "matmul_2048_gflops": matmul_gflops(),
    }
    if retain_memory and retain_freed_memory():
        ms_b2, ms_r2, ms_f2 = timed()
        out.update({"batched_retained_ms": ms_b2, "reference_retained_ms": ms_r2, "batched_fresh_retained_ms": ms_f2,
                    "speedup_retained": ms_r2 / ms_b2, "batched_retained_gflops": flops / (ms_b2 * 1e-3) / 1e9})
    out["op_shares"] = op_shares(model, fresh)
    return out


#: Distinct minibatches cycled through when timing the update "as in training" (about 21 MB each).
FRESH_BATCHES = 8


@contextlib.contextmanager
def _quiet_stderr():
    """Silence file descriptor 2 (the profiler's C++ library logs its start and stop there)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def op_shares(model: MADDPG, batches: Sequence[Batch], rounds: int = 8) -> dict[str, float]:
    """Where an update's time goes: the share of operator self-time (torch.profiler, which adds
    its own overhead, so only shares are reported) in matmuls (bmm, baddbmm), in random draws
    and in everything else (bias adds, ReLUs and their gradients, softmax, clipping, Adam)."""
    from torch.profiler import ProfilerActivity, profile

    gen = torch.Generator().manual_seed(0)
    with _quiet_stderr(), profile(activities=[ProfilerActivity.CPU]) as prof:
        for k in range(rounds):
            model.update(batches[k % len(batches)], gen)
    groups = {"matmul": 0.0, "random": 0.0, "other": 0.0}
    for ev in prof.key_averages():
        if not ev.key.startswith("aten::"):
            continue
        name = ev.key[len("aten::"):]
        group = "matmul" if name in ("bmm", "baddbmm", "baddbmm_") else "random" if name == "uniform_" else "other"
        groups[group] += ev.self_cpu_time_total
    total = sum(groups.values()) or 1.0
    return {k: v / total for k, v in groups.items()}


_BUFFER_SCRIPT = r"""
import json, resource, sys
import numpy as np, torch
torch.set_num_threads(1)
from replication.buffer import EpisodeReplayBuffer
from replication.maddpg import MADDPG, MADDPGConfig
n, d, a, cap, T, E = (int(x) for x in sys.argv[1:7])
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
buf = EpisodeReplayBuffer(cap, T, n, d, a)
model = MADDPG([d] * n, a, MADDPGConfig(), 0)
rng = np.random.default_rng(0)
obs = rng.standard_normal((E, n, d), dtype=np.float32)
act = rng.random((E, n, a), dtype=np.float32)
rew = rng.standard_normal((E, n), dtype=np.float32)
done = np.zeros(E, np.float32)
for _ in range(buf.n_rows // E + 1):
    buf.start_episodes(obs)
    for t in range(T):
        buf.add_step(t, act, rew, obs, done)
batch = buf.sample(rng, 1024, n)
model.update(batch, torch.Generator().manual_seed(0))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"transitions": len(buf), "baseline_rss_mb": before / 1024, "peak_rss_mb": peak / 1024,
                  "buffer_array_mb": (buf.obs.nbytes + buf.act.nbytes + buf.rew.nbytes + buf.done.nbytes) / 2**20}))
"""


def bench_buffer_memory(n_agents: int = 8, obs_pad: int = 40, act_dim: int = 5,
                        capacity: int = 1_000_000, episode_len: int = 25, n_envs: int = 100) -> dict:
    """Peak RSS (ru_maxrss, MiB) of a fresh process holding a filled buffer and doing one sample and
    one update: the memory floor of a training run."""
    args = [str(x) for x in (n_agents, obs_pad, act_dim, capacity, episode_len, n_envs)]
    out = subprocess.run([sys.executable, "-c", _BUFFER_SCRIPT, *args], check=True,
                         capture_output=True, text=True, env=None)
    return json.loads(out.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    print(json.dumps(bench_buffer_memory(), indent=1))
    print(json.dumps(bench_update(), indent=1))
