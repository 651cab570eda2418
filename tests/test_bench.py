"""The benchmark commands run and report what they promise (numbers are not checked: they
depend on the machine)."""

import json

from replication import bench
from replication.maddpg_bench import bench_update


def test_update_benchmark_reports_all_figures_on_a_small_problem():
    res = bench_update(repeats=3, obs_dims=(6, 5, 4), batch_size=32, retain_memory=False)
    for key in ("batched_ms", "reference_ms", "batched_fresh_ms", "speedup", "update_gflop", "matmul_2048_gflops"):
        assert res[key] > 0, key
    shares = res["op_shares"]
    assert set(shares) == {"matmul", "random", "other"}
    assert abs(sum(shares.values()) - 1.0) < 1e-9 and shares["matmul"] > 0


def test_env_benchmark_cli_writes_its_table_as_json(tmp_path, capsys):
    out = tmp_path / "env.json"
    assert bench.main(["env", "--quick", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert {r["impl"] for r in rows} == {"ours", "mpe2"}
    assert {r["worlds"] for r in rows if r["impl"] == "ours"} == {1, 64, 1024}
    assert all(r["agent_steps_per_s"] > 0 for r in rows)
    assert "x mpe2" in capsys.readouterr().out
