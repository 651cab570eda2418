"""EpisodeReplayBuffer: only written transitions are sampled, uniformly; FIFO eviction by episode;
next_obs is the following slot; exact state round trip."""

import numpy as np
import pytest

from replication.buffer import EpisodeReplayBuffer

T, N, D, A = 5, 3, 4, 2


def code(ep: int, t: int) -> float:
    """Every stored value of episode `ep` at step `t` encodes (ep, t)."""
    return ep * 100.0 + t


def write_episodes(buf: EpisodeReplayBuffer, first_ep: int, e: int, steps: int = T) -> None:
    eps = np.arange(first_ep, first_ep + e, dtype=np.float32)
    obs0 = np.broadcast_to(code(eps, 0)[:, None, None], (e, N, D)).copy()
    buf.start_episodes(obs0)
    for t in range(steps):
        act = np.broadcast_to(code(eps, t)[:, None, None], (e, N, A)).copy()
        rew = code(eps, t)[:, None] + np.arange(N) * 0.01  # agent j's reward carries j
        nxt = np.broadcast_to(code(eps, t + 1)[:, None, None], (e, N, D)).copy()
        buf.add_step(t, act, rew.astype(np.float32), nxt, np.zeros(e, np.float32))


def decode(batch):
    """(episode, t) of every sampled transition, checking all fields agree."""
    obs, act, nxt, rew = (x.numpy() for x in (batch.obs, batch.act, batch.next_obs, batch.rew))
    val = obs[..., 0, 0]
    assert np.all(obs == val[..., None, None]) and np.all(act == val[..., None, None])
    assert np.allclose(nxt, val[..., None, None] + 1.0)          # next_obs is the following step
    n_agents = rew.shape[0]
    assert np.allclose(rew, val + np.arange(n_agents)[:, None] * 0.01)  # agent i's own reward
    ep, t = np.divmod(np.rint(val).astype(int), 100)
    return ep, t


def test_len_and_only_written_transitions():
    buf = EpisodeReplayBuffer(capacity_transitions=10 * T, episode_len=T, n_agents=N, obs_pad=D, act_dim=A)
    rng = np.random.default_rng(0)
    write_episodes(buf, 0, 3)
    write_episodes(buf, 3, 3, steps=2)  # current episodes, 2 of 5 steps written
    assert len(buf) == 3 * T + 3 * 2
    ep, t = decode(buf.sample(rng, 2000, N))
    assert set(np.unique(ep)) == set(range(6))
    assert np.all(t[ep >= 3] < 2) and np.all(t < T)


def test_sampling_uniform_over_valid():
    buf = EpisodeReplayBuffer(10 * T, T, N, D, A)
    write_episodes(buf, 0, 4)
    write_episodes(buf, 4, 2, steps=3)
    n_valid = len(buf)
    ep, t = decode(buf.sample(np.random.default_rng(1), 30000, 2))
    counts = np.zeros((6, T))
    np.add.at(counts, (ep.ravel(), t.ravel()), 1)
    valid = np.zeros((6, T), bool)
    valid[:4] = True
    valid[4:, :3] = True
    assert valid.sum() == n_valid
    assert counts[~valid].sum() == 0
    expected = 60000 / n_valid
    # binomial standard deviation ~ sqrt(expected); 5 sigma bounds
    assert np.all(np.abs(counts[valid] - expected) < 5 * np.sqrt(expected))


def test_each_agent_samples_independently():
    buf = EpisodeReplayBuffer(10 * T, T, N, D, A)
    write_episodes(buf, 0, 4)
    batch = buf.sample(np.random.default_rng(2), 256, N)
    ep, t = decode(batch)
    assert not np.array_equal(ep[0] * T + t[0], ep[1] * T + t[1])


def test_fifo_eviction_by_episode():
    buf = EpisodeReplayBuffer(7 * T, T, N, D, A)  # 7 rows
    for k in range(5):                            # 15 episodes, 3 parallel
        write_episodes(buf, 3 * k, 3)
    # ring: the 3 current rows (12..14) plus the 4 newest complete ones (8..11)
    assert len(buf) == 7 * T
    ep, _ = decode(buf.sample(np.random.default_rng(3), 5000, N))
    assert set(np.unique(ep)) == set(range(8, 15))
    write_episodes(buf, 15, 3, steps=1)
    ep, t = decode(buf.sample(np.random.default_rng(4), 5000, N))
    assert set(np.unique(ep)) == set(range(11, 18))  # rows of 8..10 evicted for 15..17
    assert np.all(t[ep >= 15] == 0)


def test_incomplete_episode_rejected():
    buf = EpisodeReplayBuffer(10 * T, T, N, D, A)
    write_episodes(buf, 0, 2, steps=3)
    with pytest.raises(ValueError):
        write_episodes(buf, 2, 2)
    with pytest.raises(ValueError):
        buf.add_step(4, np.zeros((2, N, A)), np.zeros((2, N)), np.zeros((2, N, D)), np.zeros(2))


def test_state_round_trip_exact():
    buf = EpisodeReplayBuffer(7 * T, T, N, D, A)
    for k in range(3):
        write_episodes(buf, 3 * k, 3)
    write_episodes(buf, 9, 3, steps=2)
    sd = buf.state_dict()
    assert sd["obs"].shape[0] == buf.high_water <= 7
    other = EpisodeReplayBuffer(7 * T, T, N, D, A)
    other.load_state_dict(sd)
    assert len(other) == len(buf)
    for b in (buf, other):  # finish the current episodes, then one more
        eps = np.arange(9, 12, dtype=np.float32)
        for t in range(2, T):
            b.add_step(t, np.broadcast_to(code(eps, t)[:, None, None], (3, N, A)).copy(),
                       (code(eps, t)[:, None] + np.arange(N) * 0.01).astype(np.float32),
                       np.broadcast_to(code(eps, t + 1)[:, None, None], (3, N, D)).copy(), np.zeros(3, np.float32))
        write_episodes(b, 12, 3)
    s1 = buf.sample(np.random.default_rng(5), 512, N)
    s2 = other.sample(np.random.default_rng(5), 512, N)
    for f in ("obs", "act", "rew", "next_obs", "done"):
        assert np.array_equal(getattr(s1, f).numpy(), getattr(s2, f).numpy())
    assert all(np.array_equal(buf.state_dict()[k], other.state_dict()[k]) for k in sd)
