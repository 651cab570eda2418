"""The fault panel of the reproduction check (replication/bench/power.py): each fault does what its
name says, installed with pytest's monkeypatch so that it is undone after the test. The panel's
runs and tables are in data/power and results/tables (slow tier: a no-learning rerun is flagged)."""


import numpy as np
import pytest
import torch

from replication import faults as PW
from replication import maddpg
from replication.bench.update import synthetic_batch
from replication.env.config import make_config
from replication.env.world import BattlefieldEnv

OBS_DIMS, A, B = [12, 12, 10, 10], 5, 32


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def model():
    return maddpg.MADDPG(OBS_DIMS, A, maddpg.MADDPGConfig(batch_size=B), seed=0)


def test_the_panel_is_the_preregistered_one():
    assert list(PW.PANEL) == ["no-learning", "ddpg", "no-target-reward", "gamma-0.5", "target-radius-x2",
                               "no-deceiver-reward", "shuffled"]
    assert PW.PANEL["no-deceiver-reward"].experiments == ("main",)
    from replication.bench.power import panel

    assert len(panel()) == 4 * 13 and PW.FAULT_SEEDS == (300, 301, 302, 303)


def test_no_learning_leaves_the_actor_and_critic_where_they_started(monkeypatch):
    batch = synthetic_batch(OBS_DIMS, A, B, torch.Generator().manual_seed(1))
    honest = model()
    before = [p.clone() for p in honest.actor]
    honest.update(batch, torch.Generator().manual_seed(2))
    assert any(not torch.equal(a, b) for a, b in zip(before, honest.actor))
    PW.PANEL["no-learning"].apply(monkeypatch.setattr)
    broken = model()
    start = [p.clone() for p in broken.actor + broken.critic]
    broken.update(batch, torch.Generator().manual_seed(2))
    assert all(torch.equal(a, b) for a, b in zip(start, broken.actor + broken.critic))


def test_gamma_half(monkeypatch):
    PW.PANEL["gamma-0.5"].apply(monkeypatch.setattr)
    m = model()
    assert m.cfg.gamma == 0.5 and m.cfg.lr == maddpg.MADDPGConfig().lr


def test_ddpg_critics_ignore_the_other_agents(monkeypatch):
    m = model()
    n, d = len(OBS_DIMS), max(OBS_DIMS)
    gen = torch.Generator().manual_seed(3)
    xo, xa = torch.randn(n, B, n * d, generator=gen), torch.rand(n, B, n * A, generator=gen)
    other_o, other_a = xo.clone(), xa.clone()
    other_o[0, :, d:] += 1.0  # critic 0: every other agent's observation and action changed
    other_a[0, :, A:] += 1.0
    honest = maddpg.critic_forward(m.critic, xo, xa)[2][0]
    assert not torch.allclose(honest, maddpg.critic_forward(m.critic, other_o, other_a)[2][0])
    PW.PANEL["ddpg"].apply(monkeypatch.setattr)
    assert torch.equal(maddpg.critic_forward(m.critic, xo, xa)[2][0], maddpg.critic_forward(m.critic, other_o, other_a)[2][0])
    own_o = xo.clone()
    own_o[0, :, :d] += 1.0  # its own observation still counts
    assert not torch.equal(maddpg.critic_forward(m.critic, xo, xa)[2][0], maddpg.critic_forward(m.critic, own_o, xa)[2][0])


def play(env_steps=40, n_deceivers=3, seed=0):
    """Infos of a few random steps of 16 worlds (the same steps each call)."""
    env = BattlefieldEnv(make_config(n_deceivers=n_deceivers), n_worlds=16, seed=seed)
    env.reset()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(env_steps):
        u = rng.uniform(-1, 1, size=(16, env.n_agents, 2))
        obs, rew, info = env.step(u)
        out.append((obs, rew, info))
    return env, out


@pytest.mark.parametrize("fault, terms", [
    ("no-target-reward", ("attacker/target_reached",)),
    ("no-deceiver-reward", ("deceiver/intercepted", "deceiver/gauss_quadratic", "deceiver/attacker_distance")),
])
def test_a_switched_off_reward_term_is_gone_from_the_reward(monkeypatch, fault, terms):
    _, honest = play()
    assert any(np.abs(i["terms"][t]).sum() > 0 for _, _, i in honest for t in terms)
    PW.PANEL[fault].apply(monkeypatch.setattr)
    _, broken = play()
    for (_, r0, i0), (_, r1, i1) in zip(honest, broken):
        lost = sum(i0["terms"][t] for t in terms)
        np.testing.assert_allclose(r1, r0 - lost, atol=1e-12)
        assert all(not i1["terms"][t].any() for t in terms)


def test_the_doubled_target_radius_counts_more_contacts_with_the_same_bodies(monkeypatch):
    _, honest = play(200)
    PW.PANEL["target-radius-x2"].apply(monkeypatch.setattr)
    env, broken = play(200)
    assert env.cfg == make_config(n_deceivers=3)  # the scene itself is unchanged
    tr0 = sum(i["Tr"].sum() for _, _, i in honest)
    tr1 = sum(i["Tr"].sum() for _, _, i in broken)
    assert tr1 > tr0
    for (o0, _, _), (o1, _, _) in zip(honest, broken):
        np.testing.assert_array_equal(o0, o1)  # physics unchanged: the same states


def test_shuffled_observations_permute_the_other_agents(monkeypatch):
    env, honest = play(3)
    PW.PANEL["shuffled"].apply(monkeypatch.setattr)
    _, broken = play(3)
    N, start = env.n_agents, 4 + 2 * env.cfg.n_landmarks
    width = 2 * (N - 1)
    moved = False
    for (o0, _, _), (o1, _, _) in zip(honest, broken):
        a = o0[:, :, start:start + width].reshape(16, N, N - 1, 2)
        b = o1[:, :, start:start + width].reshape(16, N, N - 1, 2)
        key = lambda x: np.sort(x[..., 0] * 1e3 + x[..., 1], axis=2)
        np.testing.assert_allclose(key(a), key(b))  # the same entries, in another order
        moved |= not np.array_equal(a, b)
        np.testing.assert_array_equal(o0[:, :, :start], o1[:, :, :start])
        np.testing.assert_array_equal(o0[:, :, start + width:], o1[:, :, start + width:])
    assert moved


def test_train_refuses_a_fault_off_the_panel(capsys):
    from replication.bench import power

    with pytest.raises(SystemExit):
        power.main(["train", "no-deceiver-reward", "sweep-nd0", "300"])
    assert "no-deceiver-reward on main only" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("run", ["sweep-nd0", "main"])
def test_a_rerun_that_learns_nothing_is_flagged(run):
    """The check has power where it matters most: with every Adam step size times 0, a quick rerun
    of a published run exits 1 (the fault injected in a process of its own)."""
    import subprocess
    import sys
    from pathlib import Path

    from replication.experiments import ENSEMBLE_OF
    from replication.references import ensemble_runs

    data = Path(__file__).resolve().parents[1] / "data"
    if sum(len(v) for v in ensemble_runs(ENSEMBLE_OF[run], data).values()) < 16:
        pytest.fail(f"data/ lacks the reference ensemble of {run} (`make replicate PLAN=ensemble`)")
    proc = subprocess.run([sys.executable, "-m", "replication.bench", "power", "reproduce", "no-learning",
                           str(data / run), "--quick", "--no-progress", "--data", str(data)],
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 1, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "outside the reference's spread" in proc.stdout


def test_the_tables_are_built_from_the_ensembles_in_data(tmp_path):
    """The three tables of the quick check, from data/ as committed (each run verified first)."""
    from pathlib import Path

    from replication.bench.power import write_tables
    from replication.experiments import ENSEMBLE_OF
    from replication.references import ensemble_runs

    data = Path(__file__).resolve().parents[1] / "data"
    paths = write_tables(data, tmp_path)
    assert [p.name for p in paths] == ["false_alarms.md", "platform_equivalence.md", "power.md"]
    present = [n for n in ENSEMBLE_OF.values() if sum(len(v) for v in ensemble_runs(n, data).values()) >= 6]
    text = paths[0].read_text()
    assert all(f"| {n} |" in text for n in present)
    rows = [line for line in paths[1].read_text().splitlines() if line.startswith("| ensemble-")]
    equivalent = sum(line.endswith("| yes |") for line in rows)
    readme = (Path(__file__).resolve().parents[1] / "docs" / "reproducibility.md").read_text()
    assert f"on {equivalent} of {len(rows)} curve summaries over the five reference ensembles" in readme, (
        "docs/reproducibility.md must state the equivalence result of results/tables/platform_equivalence.md")
    by_fault: dict[str, list[str]] = {}
    for line in paths[2].read_text().splitlines():
        if line.startswith("| ") and "/4 |" in line:
            by_fault.setdefault(line.split(" | ")[0], []).append(line)
    caught = sum(all("| 4/4 |" in line for line in rows) for rows in by_fault.values())
    assert f"of the fault panel's {len(by_fault)} faults, injected into quick runs at 4 seeds each, {caught} are caught at 4 of 4" \
        in readme, "docs/reproducibility.md must state the power table's result"
