"""The headroom study's scene options (paper/headroom.md): still deceivers (part 2) and hidden roles
(part 3), and that the default scene is untouched by them."""

import numpy as np
import pytest

from replication.env import BattlefieldEnv, ConfigError, ScenarioConfig, WorldState, make_config, obs_layout

HIDDEN = ScenarioConfig().replace(defender_view="nearest_first")


def random_env(cfg, seed=0, worlds=64):
    env = BattlefieldEnv(cfg, n_worlds=worlds, seed=seed)
    env.reset()
    rng = np.random.default_rng(seed + 1)
    env.state.agent_vel = rng.uniform(-1, 1, env.state.agent_vel.shape)  # distinct velocities to follow
    return env


def team_blocks(env, obs):
    """Each defender's entries of the attacking agents, (E, D, A, 2) positions and velocities."""
    D, A = env.n_def, env.n_team
    spans = {}
    o = 0
    for name, width in obs_layout(env.cfg, "guardian"):
        spans[name] = (o, o + width)
        o += width
    p0 = spans["other_rel_pos"][0] + 2 * (D - 1)
    v0 = spans["attacking_vel"][0]
    E = obs.shape[0]
    return obs[:, :D, p0:p0 + 2 * A].reshape(E, D, A, 2), obs[:, :D, v0:v0 + 2 * A].reshape(E, D, A, 2)


def test_the_options_are_checked_and_default_to_the_published_scene():
    cfg = ScenarioConfig()
    assert (cfg.deceiver_motion, cfg.defender_view) == ("learned", "by_role")
    assert "deceiver_motion" not in cfg.to_dict() and "defender_view" not in cfg.to_dict()  # digests of data/ unchanged
    assert HIDDEN.to_dict()["defender_view"] == "nearest_first"
    with pytest.raises(ConfigError, match="defender_view must be one of"):
        make_config(defender_view="sorted")
    with pytest.raises(ConfigError, match="deceiver_motion must be one of"):
        make_config(deceiver_motion="random")


def test_hidden_roles_list_the_attacking_agents_nearest_first_with_unseen_ones_last():
    env = random_env(HIDDEN)
    geom = env.geometry()
    vis = env.visibility()
    pos, _ = team_blocks(env, env.observe())
    D = env.n_def
    dist = np.hypot(pos[..., 0], pos[..., 1])  # (E, D, A)
    seen = vis[:, :D, D:].sum(axis=-1)  # (E, D)
    for e in range(env.n_worlds):
        for i in range(D):
            k = seen[e, i]
            assert np.all(np.diff(dist[e, i, :k]) >= 0)
            assert np.all(pos[e, i, k:] == 0)
            expected = np.sort(geom.dist[e, i, D:env.n_agents][vis[e, i, D:]])
            np.testing.assert_allclose(dist[e, i, :k], expected, rtol=0, atol=1e-12)
    assert (seen < env.n_team).any() and (seen == env.n_team).any()  # both cases were exercised


def test_hidden_roles_keep_each_agents_velocity_beside_its_position():
    by_role, hidden = random_env(ScenarioConfig()), random_env(HIDDEN)
    pos_r, vel_r = team_blocks(by_role, by_role.observe())
    pos_h, vel_h = team_blocks(hidden, hidden.observe())
    for e in range(by_role.n_worlds):
        for i in range(by_role.n_def):
            pairs_r = sorted(map(tuple, np.concatenate([pos_r[e, i], vel_r[e, i]], axis=1).round(12)))
            pairs_h = sorted(map(tuple, np.concatenate([pos_h[e, i], vel_h[e, i]], axis=1).round(12)))
            assert pairs_r == pairs_h  # the same (position, velocity) pairs, only reordered


def test_no_feature_of_a_defenders_observation_tells_a_deceiver_from_an_attacker():
    """Swap an attacker and a deceiver (positions and velocities): with hidden roles the defenders'
    observations do not change; with roles visible they do."""
    for cfg, same in ((HIDDEN, True), (ScenarioConfig(), False)):
        env = random_env(cfg, worlds=16)
        D, a, d = env.n_def, env.n_def, env.n_def + env.n_att  # first attacker, first deceiver
        before = env.observe()[:, :D].copy()
        s = env.state
        swapped = WorldState(s.agent_pos.copy(), s.agent_vel.copy(), s.landmark_pos.copy(), s.t.copy())
        for arr in (swapped.agent_pos, swapped.agent_vel):
            arr[:, [a, d]] = arr[:, [d, a]]
        env.set_state(swapped)
        after = env.observe()[:, :D]
        assert np.array_equal(before, after) == same


def test_hidden_roles_change_only_the_defenders_attacking_entries():
    by_role, hidden = random_env(ScenarioConfig()), random_env(HIDDEN)
    o_r, o_h = by_role.observe(), hidden.observe()
    D = by_role.n_def
    assert np.array_equal(o_r[:, D:], o_h[:, D:])  # the attacking team sees as before
    pos_r, vel_r = team_blocks(by_role, o_r)
    mask = np.ones(o_r.shape[2], dtype=bool)
    span = pos_r.shape[2] * 2
    layout = dict(obs_layout(by_role.cfg, "guardian"))
    p0 = 4 + layout["landmark_rel_pos"] + 2 * (D - 1)
    v0 = 4 + layout["landmark_rel_pos"] + layout["other_rel_pos"]
    mask[p0:p0 + span] = mask[v0:v0 + span] = False
    assert np.array_equal(o_r[:, :D][..., mask], o_h[:, :D][..., mask])


def test_still_deceivers_move_only_as_pushed_whatever_their_actions():
    """Still deceivers given any command step exactly as learned deceivers given none."""
    still = BattlefieldEnv(ScenarioConfig().replace(deceiver_motion="still"), n_worlds=8, seed=3)
    learned = BattlefieldEnv(ScenarioConfig(), n_worlds=8, seed=3)
    still.reset(), learned.reset()
    u = np.random.default_rng(0).uniform(-1, 1, (8, still.n_agents, 2))
    dec = slice(still.n_def + still.n_att, still.n_agents)
    quiet = u.copy()
    quiet[:, dec] = 0
    for _ in range(5):
        o_s, r_s, _ = still.step(u)
        o_l, r_l, _ = learned.step(quiet)
        assert np.array_equal(o_s, o_l) and np.array_equal(r_s, r_l)
    assert np.array_equal(still.state.agent_pos, learned.state.agent_pos)
    moved = learned.state.agent_pos.copy()
    learned.step(u)  # and a learned deceiver does follow its command
    assert np.linalg.norm(learned.state.agent_pos[:, dec] - moved[:, dec], axis=-1).min() > 1e-3
