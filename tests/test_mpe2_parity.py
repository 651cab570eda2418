"""Differential test against Farama's MPE2 (the `mpe2` package), step by step.

Following JaxMARL's tests/mpe/test_mpe.py: before every step the reference state is copied into our
world, both take the same actions, and positions, velocities, rewards and observations must agree.
Our `simple_world_comm` preset with the MPE2 integrator order is the scene compared. MPE2 returns
float32 observations, so ours are compared after the same cast; adversaries' four communication
entries (which our scene does not have) are dropped from MPE2's observations.
"""

import numpy as np
import pytest

from replication.env import BattlefieldEnv, WorldState, make_config

simple_world_comm_v3 = pytest.importorskip("mpe2.simple_world_comm_v3")

N_EPISODES = 40
TOL = 1e-9


def mpe2_state(world):
    ap = np.array([a.state.p_pos for a in world.agents])
    av = np.array([a.state.p_vel for a in world.agents])
    lp = np.array([lm.state.p_pos for lm in world.landmarks])
    return ap, av, lp


def test_simple_world_comm_matches_mpe2_step_by_step():
    cfg = make_config(preset="simple_world_comm", integrator="mpe2")
    refs = []
    for ep in range(N_EPISODES):
        ref = simple_world_comm_v3.parallel_env(continuous_actions=True, max_cycles=cfg.episode_len)
        ref.reset(seed=ep)
        refs.append(ref)
    names = refs[0].possible_agents
    ours = BattlefieldEnv(cfg, n_worlds=N_EPISODES, seed=0)
    assert len(names) == ours.n_agents == 6
    ours.reset()
    rng = np.random.default_rng(123)
    worst = {"pos": 0.0, "vel": 0.0, "rew": 0.0, "obs": 0.0}
    for t in range(cfg.episode_len):
        states = [mpe2_state(r.unwrapped.world) for r in refs]
        ours.set_state(WorldState(
            np.stack([s[0] for s in states]), np.stack([s[1] for s in states]),
            np.stack([s[2] for s in states]), np.full(N_EPISODES, t, dtype=np.int64),
        ))
        acts = [{n: rng.uniform(0, 1, r.action_space(n).shape).astype(np.float32) for n in names} for r in refs]
        # MPE2 continuous actions: u = (a2 - a1, a4 - a3), computed in float32, then * accel
        u = np.array([[[a[n][2] - a[n][1], a[n][4] - a[n][3]] for n in names] for a in acts], dtype=np.float32)
        obs, rew, _ = ours.step(u.astype(np.float64))
        for e, (r, a) in enumerate(zip(refs, acts)):
            ref_obs, ref_rew, *_ = r.step(a)
            ap, av, _ = mpe2_state(r.unwrapped.world)
            worst["pos"] = max(worst["pos"], np.abs(ap - ours.state.agent_pos[e]).max())
            worst["vel"] = max(worst["vel"], np.abs(av - ours.state.agent_vel[e]).max())
            for i, n in enumerate(names):
                worst["rew"] = max(worst["rew"], abs(ref_rew[n] - rew[e, i]))
                mine = ours.agent_obs(obs[e], i).astype(np.float32)
                comm = 4 if "adversary" in n else 0  # MPE2's adversaries end with 4 communication entries
                assert ref_obs[n].shape[0] == mine.shape[0] + comm, (n, ref_obs[n].shape, mine.shape)
                theirs = ref_obs[n][: mine.shape[0]]
                worst["obs"] = max(worst["obs"], float(np.abs(theirs.astype(np.float64) - mine).max()))
    print(worst)
    assert all(v <= TOL for v in worst.values()), worst


def test_mpe_and_mpe2_integrators_differ_only_in_order():
    """The default (openai MPE) order moves with the new velocity, MPE2's with the old one."""
    results = {}
    for order in ("mpe", "mpe2"):
        env = BattlefieldEnv(make_config(integrator=order), n_worlds=1, seed=5)
        env.reset()
        env.state.agent_vel[:] = 0.5
        p0 = env.state.agent_pos.copy()
        env.step(np.zeros((1, env.n_agents, 2)))
        results[order] = (env.state.agent_pos - p0, env.state.agent_vel.copy())
    # same velocity update, position moved by v_new * dt (mpe) or v_old * dt (mpe2)
    np.testing.assert_allclose(results["mpe"][1], results["mpe2"][1])
    np.testing.assert_allclose(results["mpe2"][0], 0.5 * 0.1, atol=1e-3)  # far from contacts: ~v_old dt
    np.testing.assert_allclose(results["mpe"][0], results["mpe"][1] * 0.1)
