"""``python -m replication.bench train``: the update round and end-to-end training, one thread.

Prints the per-update time of the per-agent reference loop (written like openai/maddpg's) and of
the batched update for the main setting (8 agents, batch 1024), their ratio, the batched update's
achieved GFLOP/s against a 2048^3 matmul on the same core, the update on fresh minibatches (as in
training) with its time shares by kind of operator and the time of its matmuls alone (operands
in cache and out of it), the peak memory of a process holding a full 1e6-transition buffer, and
end-to-end training throughput in episodes per second.
"""

from __future__ import annotations

import statistics
import time

import torch

from replication.bench.update import bench_buffer_memory, bench_update
from replication.experiments import resolve


def bench_end_to_end(episodes: int = 1200, repeats: int = 1) -> dict:
    """Episodes per second of the main setting with learning from the 101st episode on
    (learning_starts = 100 episodes), so the figure is the steady-state rate of a full run."""
    from replication.learner import Learner

    rates = []
    for _ in range(repeats):
        cfg = resolve("main", 0, episodes, {"learning_starts": 2500, "checkpoint_every": 10**9})
        learner = Learner(cfg)
        # time only the batches after learning started
        learner.run_batch()
        t0 = time.perf_counter()
        n0 = learner.episode
        while not learner.done:
            learner.run_batch()
        rates.append((learner.episode - n0) / (time.perf_counter() - t0))
        updates_per_episode = learner.updates / max(learner.episode - n0, 1)
    rate = statistics.median(rates)
    # a full run: 1,024 episodes before learning starts (about 8x faster), then learning throughout
    return {"episodes_per_s": rate, "updates_per_episode": updates_per_episode,
            "projected_81k_minutes": 81_000 / rate / 60}


def bench_train(quick: bool = False) -> dict:
    torch.set_num_threads(1)
    memory = bench_buffer_memory()
    e2e = bench_end_to_end(episodes=300 if quick else 1200)
    update = bench_update(repeats=6 if quick else 21)  # last: it changes malloc settings process-wide
    return {"benchmark": "train", "update": update, "end_to_end": e2e, "memory": memory}


def print_train(res: dict) -> None:
    u, e, m = res["update"], res["end_to_end"], res["memory"]
    print(f"MADDPG update round, {u['n_agents']} agents, batch {u['batch_size']}, {u['threads']} thread (medians of {u['repeats']})")
    print(f"  per-agent reference loop   {u['reference_ms']:8.1f} ms")
    print(f"  batched update             {u['batched_ms']:8.1f} ms   ({u['speedup']:.2f}x the reference)")
    print(f"  batched, fresh minibatches {u['batched_fresh_ms']:8.1f} ms   (a minibatch not in cache, as in training)")
    if "batched_retained_ms" in u:
        print(f"  with freed memory retained {u['batched_retained_ms']:8.1f} ms   ({u['speedup_retained']:.2f}x the reference)")
        print(f"    and fresh minibatches    {u['batched_fresh_retained_ms']:8.1f} ms   (the training setting)")
    sh = u["op_shares"]
    print(f"  time shares (profiler)     matmuls {sh['matmul']:.0%}, random draws {sh['random']:.0%}, "
          f"other ops {sh['other']:.0%} (bias adds, ReLUs, softmax, clipping, Adam)")
    print(f"  its matmuls alone          {u['matmul_floor_ms']:8.1f} ms   (each timed by itself at its shape, summed)")
    print(f"    with operands out of cache {u['matmul_floor_cold_ms']:6.1f} ms   (as a round's tens of MB of minibatch and activations are)")  # noqa: E501
    print(f"  work per update            {u['update_gflop']:8.2f} GFLOP -> {u['batched_gflops']:.0f} GFLOP/s "
          f"(2048^3 matmul on this core: {u['matmul_2048_gflops']:.0f} GFLOP/s)")
    print(f"end to end (main setting, learning throughout): {e['episodes_per_s']:.1f} episodes/s, "
          f"{e['updates_per_episode']:.2f} update rounds per episode; 81,000 episodes ~ {e['projected_81k_minutes']:.1f} min")
    print(f"memory: full 1e6-transition buffer + an update: peak RSS {m['peak_rss_mb']:.0f} MiB "
          f"(buffer arrays {m['buffer_array_mb']:.0f} MiB)")
