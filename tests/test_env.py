"""The battlefield's definitions (paper eqs. 5-7, section 4; MPE physics), on hand-built states."""

import math

import numpy as np
import pytest

from replication.env import (
    BattlefieldEnv,
    ConfigError,
    ScenarioConfig,
    WorldState,
    bound,
    make_config,
    obs_layout,
    parallel_env,
    relaxed_to_u,
    render_frame,
    save_animation,
)

FAR = 50.0  # a coordinate far from everything


def env_with(cfg=None, agents=None, landmarks=None, vel=None):
    """One world with agents/landmarks placed by hand; unplaced entities are parked far apart."""
    cfg = cfg or ScenarioConfig()
    env = BattlefieldEnv(cfg, n_worlds=1, seed=0)
    env.reset()
    N, L = env.n_agents, cfg.n_landmarks
    ap = np.array([[FAR + 10 * i, FAR] for i in range(N)], dtype=float)
    lp = np.array([[-FAR - 10 * k, -FAR] for k in range(L)], dtype=float)
    for i, p in (agents or {}).items():
        ap[i] = p
    for k, p in (landmarks or {}).items():
        lp[k] = p
    v = np.zeros((N, 2)) if vel is None else vel
    env.set_state(WorldState(ap[None], v[None].astype(float), lp[None], np.zeros(1, dtype=np.int64)))
    return env


def evaluate(env):
    from replication.env.rewards import evaluate as ev
    return ev(env)


# Default scene: agents 0 commander, 1-2 guardians, 3-4 attackers, 5-7 deceivers.
# Landmarks: 0 obstacle, 1-2 targets, 3-4 forests.

def test_agent_order_and_counts():
    env = BattlefieldEnv(ScenarioConfig(), 1)
    assert env.roles == ["commander", "guardian", "guardian", "attacker", "attacker", "deceiver", "deceiver", "deceiver"]
    assert env.names[0] == "commander_0" and env.names[-1] == "deceiver_2"


def test_observation_layout_table():
    """The documented layout (docs/observations in paper/environment.md) for the paper's scene."""
    cfg = ScenarioConfig()
    assert obs_layout(cfg, "guardian") == [
        ("self_vel", 2), ("self_pos", 2), ("landmark_rel_pos", 10), ("other_rel_pos", 14),
        ("attacking_vel", 10), ("in_forest", 2)]
    assert obs_layout(cfg, "deceiver") == [
        ("self_vel", 2), ("self_pos", 2), ("landmark_rel_pos", 10), ("other_rel_pos", 14),
        ("in_forest", 2), ("other_attacking_vel", 8)]
    env = BattlefieldEnv(cfg, 1)
    assert env.obs_dims == [40, 40, 40, 38, 38, 38, 38, 38]


def test_observation_entries_on_a_hand_built_state():
    vel = np.zeros((8, 2))
    vel[3] = [0.1, -0.2]
    env = env_with(agents={1: (0.0, 0.0), 3: (0.5, 0.0)}, landmarks={0: (0.0, 0.4)}, vel=vel)
    obs = env.observe()[0]
    g = obs[1]
    assert np.allclose(g[0:4], [0, 0, 0, 0])
    assert np.allclose(g[4:6], [0.0, 0.4])  # obstacle relative position
    others = g[14:28].reshape(7, 2)  # agents 0, 2, 3, ...: attacker_0 is the third "other"
    assert np.allclose(others[2], [0.5, 0.0])
    team_vel = g[28:38].reshape(5, 2)
    assert np.allclose(team_vel[0], [0.1, -0.2])
    assert np.allclose(g[38:40], [-1, -1])  # in no forest
    a = obs[3]
    assert np.allclose(a[0:2], [0.1, -0.2]) and np.allclose(a[2:4], [0.5, 0.0])
    assert np.allclose(a[28:30], [-1, -1]) and a.shape[0] == 40 and np.all(a[38:] == 0)  # padding


@pytest.mark.parametrize(
    "viewer_in, other_in, visible",
    [
        (None, None, True),  # neither in a forest
        (0, 0, True),  # both in the same forest
        (0, None, False),  # viewer inside, other outside
        (None, 0, False),  # viewer outside, other inside
        (0, 1, False),  # different forests
    ],
)
def test_forest_visibility_truth_table(viewer_in, other_in, visible):
    forests = {3: (-0.6, 0.0), 4: (0.6, 0.0)}
    spot = {None: (0.0, 0.8), 0: (-0.6, 0.0), 1: (0.6, 0.0)}
    spot_other = {None: (0.0, -0.8), 0: (-0.55, 0.05), 1: (0.65, 0.05)}
    # guardian 1 views attacker 3; the commander (0) views both from outside any forest
    env = env_with(agents={0: (0.0, 0.5), 1: spot[viewer_in], 3: spot_other[other_in]}, landmarks=forests)
    vis = env.visibility()[0]
    assert vis[1, 3] == visible
    assert vis[0, 3] and vis[0, 1], "the commander sees everyone"
    obs = env.observe()[0]
    rel = obs[1, 14:28].reshape(7, 2)[2]
    assert np.any(rel != 0) == visible  # hidden agents read as zeros
    flags = obs[1, 38:40]
    expected = [1.0 if viewer_in == k else -1.0 for k in (0, 1)]
    assert np.allclose(flags, expected)


def test_in_forest_means_discs_overlap():
    cfg = ScenarioConfig()
    edge = cfg.forest_size + cfg.defender_size
    env = env_with(agents={1: (edge - 1e-6, 0.0), 2: (edge + 1e-6, 0.0)}, landmarks={3: (0.0, 0.0)})
    inf = env.in_forest()[0]
    assert inf[1, 0] and not inf[2, 0]


def test_defender_reward_eq5():
    cfg = ScenarioConfig()
    touch = cfg.defender_size + cfg.attacker_size - 0.01
    # guardian 1 touches attacker 3 and deceiver 5; commander is 0.5 from deceiver 6
    env = env_with(agents={1: (0, 0), 3: (touch, 0), 5: (0, touch), 0: (5, 5), 6: (5.5, 5)})
    info = evaluate(env)
    t = info["terms"]
    assert info["T"][0] == 2 and info["Ta"][0] == 1
    assert t["defender/contact"][0, 0] == t["defender/contact"][0, 1] == t["defender/contact"][0, 2] == 2 * cfg.c
    assert math.isclose(t["defender/distance"][0, 1], cfg.a * touch)
    assert math.isclose(t["defender/distance"][0, 0], cfg.a * 0.5)
    assert np.all(t["defender/contact"][0, 3:] == 0)


def test_attacker_reward_eq6():
    cfg = ScenarioConfig()
    # attacker 3 sits on target 1; attacker 4 is 0.3 from target 2 and in contact with guardian 1
    env = env_with(agents={3: (0.0, 0.0), 4: (1.0, 0.0), 1: (1.0, 0.1), 2: (0.0, 0.6)},
                   landmarks={1: (0.0, 0.0), 2: (1.3, 0.0)})
    info = evaluate(env)
    t = info["terms"]
    assert info["Tr"][0] == 1
    assert t["attacker/target_reached"][0, 3] == cfg.c_prime and t["attacker/target_reached"][0, 4] == 0
    assert math.isclose(t["attacker/target_distance"][0, 4], cfg.b * 0.3)
    assert t["attacker/target_distance"][0, 3] == 0.0
    # std over attackers of nearest-target distance {0, 0.3}: population std 0.15
    assert np.allclose(t["attacker/sync_std"][0, 3:5], cfg.b_prime * 0.15)
    assert t["attacker/intercepted"][0, 4] == cfg.c_dprime and t["attacker/intercepted"][0, 3] == 0
    assert math.isclose(t["attacker/defender_distance"][0, 3], cfg.b_dprime * 0.6)
    assert math.isclose(t["attacker/defender_distance"][0, 4], cfg.b_dprime * 0.1)


def test_deceiver_reward_eq7_and_controlled_variant():
    cfg = ScenarioConfig()
    # deceiver 5 at distance f1 from guardian 1, others defenders far; attacker 3 at 0.7
    env = env_with(agents={1: (0.0, 0.0), 5: (cfg.f1, 0.0), 3: (cfg.f1, 0.7)})
    t = evaluate(env)["terms"]
    d_far = [np.hypot(FAR - cfg.f1, FAR), np.hypot(FAR + 20 - cfg.f1, FAR)]  # commander (50,50), guardian 2 (70,50)

    def gq(d):
        return cfg.h1 * np.exp(-cfg.alpha1 * (d - cfg.f1) ** 2) + cfg.alpha2 * (cfg.h2 - (d - cfg.f2) ** 2)

    assert math.isclose(t["deceiver/gauss_quadratic"][0, 5], gq(cfg.f1) + gq(d_far[0]) + gq(d_far[1]), rel_tol=1e-12)
    assert math.isclose(gq(cfg.f1), cfg.h1 + cfg.alpha2 * cfg.h2)  # the peak of the bump at d = f1 = f2
    assert math.isclose(t["deceiver/attacker_distance"][0, 5], cfg.b_tprime * 0.7)
    assert t["deceiver/intercepted"][0, 5] == 0 and t["deceiver/evade_distance"][0, 5] == 0
    env = env_with(cfg.replace(deceiver_reward="evade"), agents={1: (0.0, 0.0), 5: (0.1, 0.0), 3: (0.1, 0.7)})
    t = evaluate(env)["terms"]
    assert t["deceiver/intercepted"][0, 5] == cfg.c_tprime
    assert math.isclose(t["deceiver/evade_distance"][0, 5], cfg.b_evade * 0.1)
    assert t["deceiver/gauss_quadratic"][0, 5] == 0 and t["deceiver/attacker_distance"][0, 5] == 0


def test_reward_is_sum_of_terms_and_boundary_penalty():
    env = BattlefieldEnv(ScenarioConfig(), n_worlds=16, seed=3)
    env.reset()
    env.state.agent_pos *= 1.5  # push some agents past the boundary
    info = evaluate(env)
    np.testing.assert_allclose(info["reward"], sum(info["terms"].values()))
    assert np.all(info["terms"]["attacking/boundary"][:, :3] == 0)
    assert bound(np.array(0.5)) == 0 and math.isclose(bound(np.array(0.95)), 0.5)
    assert math.isclose(bound(np.array(1.2)), math.exp(0.4)) and bound(np.array(5.0)) == 10.0


def test_contacts_count_pairs_per_step():
    cfg = ScenarioConfig()
    touch = cfg.defender_size + cfg.attacker_size - 0.01
    # all three defenders on attacker 3: three pairs
    env = env_with(agents={0: (touch, 0), 1: (-touch, 0), 2: (0, touch), 3: (0, 0)})
    info = evaluate(env)
    assert info["T"][0] == 3 and info["Ta"][0] == 3
    assert info["contacts"][0, 3] == 3 and list(info["contacts"][0, :3]) == [1, 1, 1]


def test_obstacle_stops_an_agent():
    """An agent driven straight at the obstacle never gets through it."""
    cfg = ScenarioConfig()
    env = env_with(agents={3: (-0.6, 0.0)}, landmarks={0: (0.0, 0.0)})
    u = np.zeros((1, 8, 2))
    u[0, 3] = [1.0, 0.0]
    closest = np.inf
    for _ in range(60):
        env.step(u)
        closest = min(closest, abs(env.state.agent_pos[0, 3, 0]))
    contact = cfg.obstacle_size + cfg.attacker_size
    assert env.state.agent_pos[0, 3, 0] < 0, "it must stay on its side"
    # MPE's contact is soft: the push (force ~ k * depth) balances the drive (accel) at a depth of
    # accel / k = 0.04, after a transient overshoot (measured: to 0.46 of the contact distance)
    assert closest > 0.4 * contact
    assert abs(abs(env.state.agent_pos[0, 3, 0]) - (contact - cfg.attacker_accel / cfg.contact_force)) < 0.01


def test_max_speed_and_damping():
    cfg = ScenarioConfig()
    env = env_with()
    u = np.zeros((1, 8, 2))
    u[0, :, 0] = 1.0
    for _ in range(30):
        env.step(u)
    speed = np.linalg.norm(env.state.agent_vel[0], axis=-1)
    np.testing.assert_allclose(speed[:3], cfg.defender_max_speed)
    np.testing.assert_allclose(speed[3:], cfg.attacker_max_speed)
    env = env_with(vel=np.full((8, 2), 0.2))
    env.step(np.zeros((1, 8, 2)))
    np.testing.assert_allclose(env.state.agent_vel, 0.2 * (1 - cfg.damping))


def rollout(seed, n_worlds=4, steps=25):
    env = BattlefieldEnv(ScenarioConfig(), n_worlds=n_worlds, seed=seed)
    out = [env.reset()]
    act = np.random.default_rng(99)
    for _ in range(steps):
        obs, rew, _ = env.step(act.uniform(-1, 1, (n_worlds, env.n_agents, 2)))
        out += [obs, rew]
    return out


def test_same_seed_same_rollout_different_seed_differs():
    a, b, c = rollout(1), rollout(1), rollout(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_vectorized_step_equals_separate_worlds():
    E = 7
    vec = BattlefieldEnv(ScenarioConfig(), n_worlds=E, seed=4)
    vec.reset()
    singles = []
    for e in range(E):
        s = BattlefieldEnv(ScenarioConfig(), n_worlds=1, seed=None)
        s.reset()
        st = vec.state
        s.set_state(WorldState(st.agent_pos[e:e + 1].copy(), st.agent_vel[e:e + 1].copy(),
                               st.landmark_pos[e:e + 1].copy(), st.t[e:e + 1].copy()))
        singles.append(s)
    act = np.random.default_rng(0).uniform(-1, 1, (30, E, 8, 2))
    for t in range(30):
        obs, rew, info = vec.step(act[t])
        for e, s in enumerate(singles):
            o1, r1, i1 = s.step(act[t, e:e + 1])
            np.testing.assert_allclose(o1[0], obs[e], rtol=0, atol=1e-12)
            np.testing.assert_allclose(r1[0], rew[e], rtol=0, atol=1e-12)
            assert i1["T"][0] == info["T"][e] and i1["Tr"][0] == info["Tr"][e]


def test_reset_selected_worlds_only():
    env = BattlefieldEnv(ScenarioConfig(), n_worlds=3, seed=0)
    env.reset()
    env.step(np.ones((3, 8, 2)))
    before = env.state.copy()
    env.reset(worlds=np.array([1]))
    assert np.array_equal(env.state.agent_pos[[0, 2]], before.agent_pos[[0, 2]])
    assert not np.array_equal(env.state.agent_pos[1], before.agent_pos[1])
    assert env.state.t.tolist() == [1, 0, 1] and np.all(env.state.agent_vel[1] == 0)


def test_start_state_ranges():
    env = BattlefieldEnv(ScenarioConfig(), n_worlds=500, seed=0)
    env.reset()
    assert np.abs(env.state.agent_pos).max() <= 1.0 and np.abs(env.state.landmark_pos).max() <= 0.9
    assert np.all(env.state.agent_vel == 0)


def test_relaxed_action_convention():
    assert np.allclose(relaxed_to_u(np.array([0, 1, 0, 0, 0.5])), [1.0, -0.5])


@pytest.mark.parametrize(
    "overrides, message",
    [
        (dict(n_guardians=-1), "n_guardians must be >= 0"),
        (dict(n_deceivers=5), "n_deceivers must be in [0, max_deceivers=4]"),
        (dict(n_attackers=0), "n_attackers must be >= 1"),
        (dict(n_commanders=0, n_guardians=0), "at least one defender"),
        (dict(n_targets=0), "n_targets must be >= 1"),
        (dict(b=float("nan")), "b must be a finite number"),
        (dict(defender_size=0.0), "defender_size must be > 0"),
        (dict(n_deceiver=2), "unknown scenario config key(s) ['n_deceiver']"),
        (dict(deceiver_reward="lure"), "deceiver_reward must be one of"),
        (dict(n_deceivers=2.5), "n_deceivers must be an integer"),
        (dict(preset="tag"), "preset must be one of"),
    ],
)
def test_bad_config_is_rejected_with_a_clear_message(overrides, message):
    with pytest.raises(ConfigError) as err:
        make_config(**overrides)
    assert message in str(err.value)


def test_simple_world_comm_preset():
    cfg = make_config(preset="simple_world_comm")
    env = BattlefieldEnv(cfg, 1)
    assert env.roles == ["commander"] + ["guardian"] * 3 + ["attacker"] * 2
    assert (cfg.b, cfg.c_prime, cfg.b_prime, cfg.b_dprime) == (-0.05, 2.0, 0.0, 0.0)
    assert env.obs_dims == [30, 30, 30, 30, 28, 28]  # MPE2's 34 and 28, less 4 communication entries


def test_pettingzoo_parallel_api():
    from pettingzoo.test import parallel_api_test
    parallel_api_test(parallel_env(), num_cycles=60)
    parallel_api_test(parallel_env(preset="simple_world_comm", n_deceivers=0), num_cycles=30)
    parallel_api_test(parallel_env(n_deceivers=2, deceiver_reward="evade"), num_cycles=30)


def test_pettingzoo_episode_truncates_after_episode_len():
    env = parallel_env()
    obs, _ = env.reset(seed=3)
    assert obs["deceiver_0"].shape == (38,) and obs["commander_0"].dtype == np.float32
    steps = 0
    while env.agents:
        _, _, _, trunc, _ = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    assert steps == 25 and all(trunc.values())
    again, _ = env.reset(seed=3)
    assert all(np.array_equal(obs[k], again[k]) for k in obs)


def test_render_frame_and_animation(tmp_path):
    env = BattlefieldEnv(ScenarioConfig(), n_worlds=2, seed=0)
    env.reset()
    frame = render_frame(env, world=1)
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    # the commander's dark red appears where the commander is
    x, y = env.state.agent_pos[1, 0]
    px, py = int((x + 1.3) / 2.6 * 600), int((1.3 - y) / 2.6 * 600)
    assert tuple(frame[py, px]) == (153, 30, 30)
    path = save_animation([frame, frame], tmp_path / "ep.gif")
    assert path.stat().st_size > 0
    with pytest.raises(ValueError, match=".gif or .mp4"):
        save_animation([frame], tmp_path / "ep.avi")


def test_documented_observation_table_matches_the_code():
    """paper/environment.md's layout table is the code's layout."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "paper" / "environment.md").read_text()
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\| (commander, guardian|attacker, deceiver) \| (.+) \| (\d+) \|", line)
        if m:
            rows[m.group(1)] = ([(n, int(w)) for n, w in re.findall(r"(\w+) \((\d+)\)", m.group(2))], int(m.group(3)))
    cfg = ScenarioConfig()
    for key, role in (("commander, guardian", "guardian"), ("attacker, deceiver", "attacker")):
        blocks, total = rows[key]
        assert blocks == obs_layout(cfg, role) and total == sum(w for _, w in blocks)
