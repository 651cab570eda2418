"""Pins that hold on every numeric platform (pytest-regressions; fixtures in tests/test_portable/).

Three layers of the computation, each pinned to a tolerance measured across kernel settings on an
Intel Xeon with AVX-512 (default kernels; ATEN_CPU_CAPABILITY=avx2 with MKL_CBWR=AVX2;
MKL_CBWR=COMPATIBLE with ATEN_CPU_CAPABILITY=default; MKL_CBWR=AVX2 alone; the fixtures were made
with the default kernels):

1. **The environment under scripted actions**, in float64: positions, velocities and contact
   counts after 25 steps of fixed random actions in 4 worlds. Exact: the physics uses only +, -,
   x, / and sqrt, which IEEE 754 rounds the same everywhere. Rewards, which also use exp, to
   rtol 1e-12 (measured: identical).
2. **Warm-up episodes** (before the first update): 60 episodes of the main experiment played by the
   untrained float32 policies with exploration noise. Counts exact (measured: identical);
   per-episode returns to two units of the log's last digit, rtol 2e-5 with atol 1e-5 (the log
   keeps 6 significant digits, so one unit is at most 1e-5 relative; measured: 8.3e-6 relative at
   most, one unit).
3. **One MADDPG update on a fixed batch**: the losses, the norm of every gradient and of every
   parameter after one Adam step, to rtol 1e-5 (measured: 2.1e-7 relative at most). The update's float32
   matmuls are where kernels differ; a wrong term moves these by percents.

Learning amplifies rounding from the first update on, so whole training curves are pinned per
platform instead (tests/test_regression.py).
"""

import numpy as np
import pandas as pd
import pytest
import torch

from replication.bench.update import synthetic_batch
from replication.env.config import ScenarioConfig
from replication.env.world import BattlefieldEnv
from replication.experiments import resolve
from replication.maddpg import MADDPG, MADDPGConfig
from replication.runfiles import LOG
from replication.train import prepare_run_dir

OBS_DIMS = [40, 40, 40, 38, 38, 38, 38, 38]


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def scripted_rollout() -> pd.DataFrame:
    env = BattlefieldEnv(ScenarioConfig(), n_worlds=4, seed=11)
    env.reset()
    act = np.random.default_rng(5)
    rew_sum = np.zeros((4, env.n_agents))
    counts = np.zeros((3, 4), dtype=np.int64)
    for _ in range(25):
        _, rew, info = env.step(act.uniform(-1, 1, (4, env.n_agents, 2)))
        rew_sum += rew
        counts += np.stack([info["T"], info["Ta"], info["Tr"]])
    s = env.state
    rows = []
    for w in range(4):
        for i, name in enumerate(env.names):
            rows.append({"world": w, "agent": name, "x": s.agent_pos[w, i, 0], "y": s.agent_pos[w, i, 1],
                         "vx": s.agent_vel[w, i, 0], "vy": s.agent_vel[w, i, 1], "return": rew_sum[w, i],
                         "T": counts[0, w], "Ta": counts[1, w], "Tr": counts[2, w]})
    return pd.DataFrame(rows)


def warmup_log(tmp_path) -> pd.DataFrame:
    cfg = resolve("main", 0, 60, {"n_worlds": 20, "learning_starts": 2000, "batch_size": 64, "buffer_size": 5000, "checkpoint_every": 10**6})  # noqa: E501
    trainer = prepare_run_dir(cfg, tmp_path / "run", resume=False)
    trainer.train(progress=False)
    assert trainer.learner.updates == 0
    log = pd.read_csv(tmp_path / "run" / LOG)
    return log[["episode", "T", "Ta", "Tr", *[c for c in log.columns if c.startswith("return/")]]]


def one_update() -> dict[str, float]:
    cfg = MADDPGConfig(batch_size=64)
    model = MADDPG(OBS_DIMS, 5, cfg, seed=3)
    gen = torch.Generator().manual_seed(7)
    batch = synthetic_batch(OBS_DIMS, 5, 64, gen)
    batch.done[:, ::7] = 1.0
    noise = torch.rand((len(OBS_DIMS) + 1, len(OBS_DIMS), 64, 5), generator=gen)
    grads: dict[str, float] = {}
    apply = model._apply

    def record(params, gs, net):
        for k, g in enumerate(gs):
            grads[f"grad_norm/{net}/{k}"] = float(g.double().norm())
        return apply(params, gs, net)

    model._apply = record
    out = model.update(batch, None, noise_u=noise)
    values = {"q_loss": out["q_loss"], "p_loss": out["p_loss"], **grads}
    for net in ("actor", "critic", "target_actor", "target_critic"):
        for k, p in enumerate(getattr(model, net)):
            values[f"param_norm/{net}/{k}"] = float(p.double().norm())
    return values


def test_scripted_environment_rollout_is_exact(dataframe_regression):
    table = scripted_rollout()
    tol = {c: {"rtol": 0.0, "atol": 0.0} for c in ("x", "y", "vx", "vy", "T", "Ta", "Tr")}
    tol["return"] = {"rtol": 1e-12, "atol": 1e-12}
    dataframe_regression.check(table, tolerances=tol)


def test_warm_up_episodes_agree_to_the_logs_last_digit(tmp_path, dataframe_regression):
    log = warmup_log(tmp_path)
    assert log["T"].sum() > 0 and log["Tr"].sum() > 0  # the pin is not vacuous
    tol = {c: {"rtol": 0.0, "atol": 0.0} for c in ("episode", "T", "Ta", "Tr")}
    tol.update({c: {"rtol": 2e-5, "atol": 1e-5} for c in log.columns if c.startswith("return/")})
    dataframe_regression.check(log, tolerances=tol)


def test_one_maddpg_update_on_a_fixed_batch(num_regression):
    values = one_update()
    num_regression.check({k: np.array([v]) for k, v in values.items()}, default_tolerance={"rtol": 1e-5, "atol": 1e-7})
