"""What a kernel setting costs: one MADDPG update round (the main scene's 8 agents, batch 1024) timed
under each setting of ``SETTINGS``, each in its own process (the settings are read when torch
loads), the processes interleaved over ``rounds`` so that a busy machine slows every setting alike;
medians over rounds. The portable setting, ``MKL_CBWR=COMPATIBLE`` with
``ATEN_CPU_CAPABILITY=default``, rounds the same on every x86-64 CPU, at a price this measures.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

SETTINGS = {
    "native": {},
    "avx2 (ATEN_CPU_CAPABILITY=avx2 MKL_CBWR=AVX2)": {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "AVX2"},
    "portable (MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=default)": {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"},
}
_CHILD = """
import json, time, torch
torch.set_num_threads(1)
from replication.maddpg import MADDPG, MADDPGConfig
from replication.bench.update import DEFAULT_OBS_DIMS, synthetic_batch
from replication.numerics import platform_id
cfg = MADDPGConfig(batch_size=1024)
model = MADDPG(list(DEFAULT_OBS_DIMS), 5, cfg, seed=0)
gen = torch.Generator().manual_seed(0)
batch = synthetic_batch(DEFAULT_OBS_DIMS, 5, 1024, gen)
for _ in range(3):
    model.update(batch, gen)
times = []
for _ in range(REPEATS):
    t = time.perf_counter(); model.update(batch, gen); times.append(time.perf_counter() - t)
times.sort()
print(json.dumps({"ms": 1000 * times[len(times) // 2], "platform": platform_id()}))
"""


def bench_kernels(rounds: int = 5, repeats: int = 20) -> dict:
    """Median ms per update round for each setting, and each setting's ratio to the native one."""
    ms: dict[str, list[float]] = {k: [] for k in SETTINGS}
    platforms = {}
    for _ in range(rounds):
        for name, extra in SETTINGS.items():
            env = {k: v for k, v in os.environ.items() if k not in ("ATEN_CPU_CAPABILITY", "MKL_CBWR")}
            env.update({"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **extra})
            out = subprocess.run([sys.executable, "-c", _CHILD.replace("REPEATS", str(repeats))], env=env,
                                 capture_output=True, text=True, check=True).stdout
            res = json.loads(out.strip().splitlines()[-1])
            ms[name].append(res["ms"])
            platforms[name] = res["platform"]
    med = {k: statistics.median(v) for k, v in ms.items()}
    base = med["native"]
    return {"rounds": rounds, "repeats": repeats,
            "rows": [{"setting": k, "platform": platforms[k], "ms_per_update": med[k], "vs_native": med[k] / base}
                     for k in SETTINGS]}


def print_kernels(res: dict) -> None:
    print(f"one MADDPG update round (8 agents, batch 1024, one thread); medians over {res['rounds']} interleaved rounds")
    for r in res["rows"]:
        print(f"  {r['setting']:<62} {r['ms_per_update']:7.1f} ms  x{r['vs_native']:.2f}  ({r['platform']})")
