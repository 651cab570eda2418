"""The benchmark commands run and report what they promise (numbers are not checked: they
depend on the machine)."""

import json

import pytest
import torch
from torch.profiler import ProfilerActivity, profile

from replication import bench
from replication.bench.update import bench_update, synthetic_batch, update_matmuls
from replication.maddpg import MADDPG, MADDPGConfig


def test_update_benchmark_reports_all_figures_on_a_small_problem():
    res = bench_update(repeats=3, obs_dims=(6, 5, 4), batch_size=32, retain_memory=False)
    for key in ("batched_ms", "reference_ms", "batched_fresh_ms", "matmul_floor_ms", "matmul_floor_cold_ms",
                "matmul_2048_gflops"):
        assert 0 < res[key] < 1e5, key  # a time in ms (or a rate) that was measured, not a placeholder
    assert res["speedup"] == pytest.approx(res["reference_ms"] / res["batched_ms"])
    flops = sum(2 * n * r * k * o for n, r, k, o in update_matmuls((6, 5, 4), 5, 32))
    assert res["update_gflop"] == pytest.approx(flops / 1e9)
    shares = res["op_shares"]
    assert set(shares) == {"matmul", "random", "other"}
    assert abs(sum(shares.values()) - 1.0) < 1e-9 and shares["matmul"] > 0


def test_env_benchmark_cli_writes_its_table_as_json(tmp_path, capsys):
    out = tmp_path / "env.json"
    assert bench.main(["env", "--quick", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert {r["impl"] for r in rows} == {"ours", "mpe2"}
    assert {r["worlds"] for r in rows if r["impl"] == "ours"} == {1, 64, 1024}
    mpe2 = next(r["agent_steps_per_s"] for r in rows if r["impl"] == "mpe2")
    for r in rows:  # each rate is measured, and the ratio column is computed from the rates
        assert 0 < r["agent_steps_per_s"] < 1e9
        assert r["vs_mpe2"] == pytest.approx(r["agent_steps_per_s"] / mpe2), r
    assert "x mpe2" in capsys.readouterr().out


def test_benchmark_counts_exactly_the_matmuls_that_the_update_runs():
    """update_matmuls (the FLOP count and the matmul floor of the benchmark) lists the batched
    matmuls of MADDPG.update, shape for shape, as the profiler records them."""
    dims, act, b = (6, 5, 4), 5, 32
    model = MADDPG(dims, act, MADDPGConfig(batch_size=b), seed=0)
    batch = synthetic_batch(dims, act, b, torch.Generator().manual_seed(0))
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        model.update(batch, torch.Generator().manual_seed(1))
    seen = []
    for ev in prof.events():
        if ev.name == "aten::bmm":
            x, w = ev.input_shapes[:2]
        elif ev.name == "aten::baddbmm_":
            x, w = ev.input_shapes[1:3]
        else:
            continue
        seen.append((x[0], x[1], x[2], w[2]))
    assert sorted(seen) == sorted(update_matmuls(dims, act, b))


def test_checkpoint_benchmark_times_each_kind_of_checkpoint():
    from replication.bench.checkpoint import bench_checkpoint

    res = bench_checkpoint(repeats=1, small=True)
    assert set(res["seconds"]) == {"whole_format1", "whole", "periodic", "stop"}
    assert all(0 < v < 60 for v in res["seconds"].values())
    assert res["buffer_rows"] == 2000 and res["buffer_mb"] > 50
