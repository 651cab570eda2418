"""The battlefield: E independent particle worlds stepped at once with numpy.

Agent order is fixed: commander (if any), guardians, attackers, deceivers. Defenders are the first
``n_defenders`` agents, the attacking team the rest. Landmark order: obstacles, targets, forests
(MPE's ``world.landmarks``). Every array has a leading world axis E.

Per step (MPE core, DESIGN section 1):
    F_i = u_i * accel_i + sum_j k * (p_i - p_j) / d_ij * m * softplus(-(d_ij - s_ij) / m)
    "mpe"  order: v <- (1 - damping) v + F dt; clip |v|; p <- p + v dt   (openai MPE)
    "mpe2" order: p <- p + v dt; v <- (1 - damping) v + F dt; clip |v|   (Farama MPE2)
Masses are 1. Contact forces act between colliding entities (agents and obstacles), never on
fixed ones. Targets and forests do not collide.

Observation of agent i (MPE simple_world_comm without communication), as blocks of floats:
    defenders:        vel 2 | pos 2 | landmarks 2L | others 2(N-1) | attacking-team vels 2A | in-forest F
    attacking agents: vel 2 | pos 2 | landmarks 2L | others 2(N-1) | in-forest F | other attacking vels 2(A-1)
Landmark and other-agent entries are positions relative to i; in-forest flags are +1/-1. An agent j
is hidden from i (zeros) unless both are in one same forest, or neither is in any forest; the
commander sees everyone. Observations are returned zero-padded to a common width ``obs_pad`` in
an array (E, N, obs_pad); ``obs_dims[i]`` is agent i's true width.

Scene options (paper/headroom.md): with ``defender_view`` "nearest_first" each defender's entries of
the attacking team (its "others" positions and its attacking-team velocities) are listed nearest
first, agents it cannot see last; with ``deceiver_motion`` "still" deceivers' commands give no force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ScenarioConfig
from . import rewards as R

ROLES = ("commander", "guardian", "attacker", "deceiver")


@dataclass
class Geometry:
    """Offsets and distances from each agent to every entity (agents first, then landmarks)."""

    dx: np.ndarray  # (E, N, N + L): x_k - x_i
    dy: np.ndarray  # (E, N, N + L): y_k - y_i
    dist: np.ndarray  # (E, N, N + L)


@dataclass
class WorldState:
    """State of E worlds. Shapes: E worlds, N agents, L landmarks."""

    agent_pos: np.ndarray  # (E, N, 2) float64
    agent_vel: np.ndarray  # (E, N, 2) float64
    landmark_pos: np.ndarray  # (E, L, 2) float64; obstacles, targets, forests
    t: np.ndarray  # (E,) int64: steps taken in the current episode

    def copy(self) -> "WorldState":
        return WorldState(self.agent_pos.copy(), self.agent_vel.copy(), self.landmark_pos.copy(), self.t.copy())


def agent_roles(cfg: ScenarioConfig) -> list[str]:
    """Role of each agent in the fixed agent order."""
    return (
        ["commander"] * cfg.n_commanders
        + ["guardian"] * cfg.n_guardians
        + ["attacker"] * cfg.n_attackers
        + ["deceiver"] * cfg.n_deceivers
    )


def agent_names(cfg: ScenarioConfig) -> list[str]:
    """Names like ``commander_0``, ``guardian_1``, ``attacker_0``, ``deceiver_2``."""
    counts: dict[str, int] = {}
    names = []
    for role in agent_roles(cfg):
        names.append(f"{role}_{counts.get(role, 0)}")
        counts[role] = counts.get(role, 0) + 1
    return names


def obs_layout(cfg: ScenarioConfig, role: str) -> list[tuple[str, int]]:
    """The observation blocks of an agent of ``role``: (name, width) in order."""
    L, N, A, F = cfg.n_landmarks, cfg.n_agents, cfg.n_attacking, cfg.n_forests
    head = [("self_vel", 2), ("self_pos", 2), ("landmark_rel_pos", 2 * L), ("other_rel_pos", 2 * (N - 1))]
    if role in ("commander", "guardian"):
        return head + [("attacking_vel", 2 * A), ("in_forest", F)]
    return head + [("in_forest", F), ("other_attacking_vel", 2 * (A - 1))]


class BattlefieldEnv:
    """E independent worlds of one scene, stepped together.

    >>> env = BattlefieldEnv(ScenarioConfig(), n_worlds=64, seed=0)
    >>> obs = env.reset()                      # (64, 8, 40) float64
    >>> obs, rew, info = env.step(u)           # u: (64, 8, 2) movement in [-1, 1] per axis

    Randomness (start states only) comes from the environment's own ``np.random.Generator``.
    """

    def __init__(self, cfg: ScenarioConfig, n_worlds: int = 1, seed: int | None = 0):
        if not isinstance(n_worlds, int) or n_worlds < 1:
            raise ValueError(f"n_worlds must be a positive integer, got {n_worlds!r}")
        self.cfg = cfg
        self.n_worlds = n_worlds
        self.rng = np.random.default_rng(seed)
        c = cfg
        self.roles = agent_roles(c)
        self.names = agent_names(c)
        self.n_agents = N = c.n_agents
        self.n_def = D = c.n_defenders
        self.n_att = c.n_attackers
        self.n_dec = c.n_deceivers
        self.n_team = c.n_attacking
        self.obs_dims = [sum(w for _, w in obs_layout(c, r)) for r in self.roles]
        self.obs_pad = max(self.obs_dims)
        self.act_dim = 5

        is_def = np.arange(N) < D
        self.size = np.where(is_def, c.defender_size, c.attacker_size)  # (N,)
        self.accel = np.where(is_def, c.defender_accel, c.attacker_accel)
        self.max_speed = np.where(is_def, c.defender_max_speed, c.attacker_max_speed)
        self.landmark_size = np.concatenate(
            [np.full(c.n_obstacles, c.obstacle_size), np.full(c.n_targets, c.target_size), np.full(c.n_forests, c.forest_size)]
        )
        self.sl_obstacle = slice(0, c.n_obstacles)
        self.sl_target = slice(c.n_obstacles, c.n_obstacles + c.n_targets)
        self.sl_forest = slice(c.n_obstacles + c.n_targets, c.n_landmarks)
        # colliders: all agents, then obstacles; only agents move
        collider_size = np.concatenate([self.size, self.landmark_size[self.sl_obstacle]])
        self._coll_min = self.size[:, None] + collider_size[None, :]  # (N, C): contact distances
        self._self_inf = np.where(np.eye(N, len(collider_size), dtype=bool), np.inf, 0.0)
        self._forest_cols = np.arange(N, N + c.n_landmarks)[self.sl_forest]
        self._forest_touch = self.size[:, None] + self.landmark_size[self.sl_forest][None, :]  # (N, F)
        self.is_commander = np.array([r == "commander" for r in self.roles])
        self._obs_index = self._build_obs_index()
        self.state: WorldState | None = None

    # ------------------------------------------------------------------ reset
    def reset(self, worlds: np.ndarray | None = None, seed: int | None = None,
              rng: np.random.Generator | None = None) -> np.ndarray:
        """Draw new start states for all worlds (or only ``worlds``, an index array); returns obs.

        Agents uniform in [-agent_spawn, agent_spawn]^2, landmarks in [-landmark_spawn,
        landmark_spawn]^2, velocities zero (MPE reset_world); with defender_spawn "near_targets" the
        defenders are then moved near their targets (one more draw). ``seed`` reseeds the env's own
        generator; ``rng`` draws this reset from the caller's generator instead (a training run's
        single start-state stream, shared by its batches of any size).
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        gen = self.rng if rng is None else rng
        c, E = self.cfg, self.n_worlds
        if self.state is None:
            worlds = None
        n = E if worlds is None else len(worlds)
        ap = gen.uniform(-c.agent_spawn, c.agent_spawn, size=(n, self.n_agents, 2))
        lp = gen.uniform(-c.landmark_spawn, c.landmark_spawn, size=(n, c.n_landmarks, 2))
        if c.defender_spawn == "near_targets":
            k = self.sl_target.start + np.arange(self.n_def) % c.n_targets  # defender i guards target i mod K
            s = c.near_target_spread
            ap[:, : self.n_def] = lp[:, k] + gen.uniform(-s, s, size=(n, self.n_def, 2))
        if worlds is None:
            self.state = WorldState(ap, np.zeros_like(ap), lp, np.zeros(E, dtype=np.int64))
        else:
            s = self.state
            s.agent_pos[worlds], s.agent_vel[worlds], s.landmark_pos[worlds], s.t[worlds] = ap, 0.0, lp, 0
        return self.observe()

    def set_state(self, state: WorldState) -> None:
        """Replace the state (used by tests that copy a reference simulator's state in)."""
        if state.agent_pos.shape != (self.n_worlds, self.n_agents, 2):
            raise ValueError(f"agent_pos must have shape {(self.n_worlds, self.n_agents, 2)}, got {state.agent_pos.shape}")
        self.state = state

    # ------------------------------------------------------------------ geometry
    def geometry(self) -> "Geometry":
        """Offsets and distances from every agent to every agent and landmark, current state."""
        s = self.state
        ents = np.concatenate([s.agent_pos, s.landmark_pos], axis=1)  # (E, N + L, 2)
        dx = ents[:, None, :, 0] - s.agent_pos[:, :, 0, None]
        dy = ents[:, None, :, 1] - s.agent_pos[:, :, 1, None]
        return Geometry(dx, dy, np.sqrt(np.square(dx) + np.square(dy)))

    # ------------------------------------------------------------------ physics
    def contact_forces(self, geom: "Geometry | None" = None) -> np.ndarray:
        """Contact forces on agents from agents and obstacles (MPE get_collision_force), (E, N, 2)."""
        c, N = self.cfg, self.n_agents
        geom = self.geometry() if geom is None else geom
        cols = N + c.n_obstacles  # colliders: agents, then obstacles (first landmarks)
        # self-pairs get an infinite distance, so their force is exactly zero
        dist = geom.dist[:, :, :cols] + self._self_inf
        k = c.contact_margin
        # softplus(x) = log(1 + e^x). Clipping x below at -50 changes a force by < 1e-23 but keeps
        # exp out of its slow underflow path; above, x < 700 holds for any physical overlap.
        x = np.clip((self._coll_min - dist) / k, -50.0, 700.0)
        pen = np.log1p(np.exp(x)) * k
        # force on i from k is along p_i - p_k = -(dx, dy)
        w = -c.contact_force * pen / dist
        return np.stack([(geom.dx[:, :, :cols] * w).sum(axis=2), (geom.dy[:, :, :cols] * w).sum(axis=2)], axis=-1)

    def step(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Advance every world one step.

        u: (E, N, 2) movement command per agent (the force is u * accel). Returns
        obs (E, N, obs_pad), rewards (E, N) and info (see ``rewards.evaluate``): reward terms per
        agent, contacts, T/Ta/Tr counts and behaviour measures, all for the new state.
        Episodes are not reset automatically: ``info["t"]`` counts steps, reset when it reaches
        ``episode_len``.
        """
        s, c = self.state, self.cfg
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self.n_worlds, self.n_agents, 2):
            raise ValueError(f"u must have shape {(self.n_worlds, self.n_agents, 2)}, got {u.shape}")
        if c.deceiver_motion == "still":  # inert deceivers: no movement of their own
            u = u.copy()
            u[:, self.n_def + self.n_att:] = 0.0
        force = u * self.accel[None, :, None] + self.contact_forces()
        if c.integrator == "mpe2":
            s.agent_pos = s.agent_pos + s.agent_vel * c.dt
        vel = s.agent_vel * (1 - c.damping) + force * c.dt
        speed = np.sqrt(np.square(vel[..., 0]) + np.square(vel[..., 1]))
        over = speed > self.max_speed[None, :]
        if over.any():
            with np.errstate(invalid="ignore", divide="ignore"):
                clipped = vel / speed[..., None] * self.max_speed[None, :, None]
            vel = np.where(over[..., None], clipped, vel)
        s.agent_vel = vel
        if c.integrator == "mpe":
            s.agent_pos = s.agent_pos + s.agent_vel * c.dt
        s.t = s.t + 1
        geom = self.geometry()
        info = R.evaluate(self, geom)
        return self.observe(geom), info.pop("reward"), info

    # ------------------------------------------------------------------ observation
    def in_forest(self, geom: "Geometry | None" = None) -> np.ndarray:
        """(E, N, F) bool: agent disc overlaps forest disc (MPE is_collision)."""
        geom = self.geometry() if geom is None else geom
        return geom.dist[:, :, self._forest_cols] < self._forest_touch

    def visibility(self, inf: np.ndarray | None = None) -> np.ndarray:
        """(E, N, N) bool: vis[e, i, j] is True when agent i sees agent j."""
        inf = self.in_forest() if inf is None else inf
        f = inf.astype(np.float64)
        same_forest = np.matmul(f, f.transpose(0, 2, 1)) > 0  # share at least one forest
        outside = ~inf.any(axis=-1)
        vis = same_forest | (outside[:, :, None] & outside[:, None, :])
        return vis | self.is_commander[None, :, None]

    def observe(self, geom: "Geometry | None" = None) -> np.ndarray:
        """Observations of every agent, (E, N, obs_pad) float64, zero padded (module docstring).

        All blocks are laid side by side in one source row per world, and one precomputed index
        table (``_obs_index``) gathers each agent's entries in its layout order.
        """
        s, E, N = self.state, self.n_worlds, self.n_agents
        geom = self.geometry() if geom is None else geom
        inf = self.in_forest(geom)
        vis = self.visibility(inf).astype(np.float64)  # (E, N, N)
        vel = s.agent_vel
        src = np.concatenate(
            [
                vel.reshape(E, -1),
                s.agent_pos.reshape(E, -1),
                geom.dx[:, :, N:].reshape(E, -1),  # landmarks relative to each agent
                geom.dy[:, :, N:].reshape(E, -1),
                (geom.dx[:, :, :N] * vis).reshape(E, -1),  # other agents, hidden -> 0
                (geom.dy[:, :, :N] * vis).reshape(E, -1),
                (vel[:, None, :, 0] * vis).reshape(E, -1),  # velocities as seen by each agent
                (vel[:, None, :, 1] * vis).reshape(E, -1),
                np.where(inf, 1.0, -1.0).reshape(E, -1),
                np.zeros((E, 1)),
            ],
            axis=1,
        )
        obs = np.take(src, self._obs_index, axis=1).reshape(E, N, self.obs_pad)
        if self.cfg.defender_view == "nearest_first":
            self._sort_attacking_entries(obs, geom, vis)
        return obs

    def _sort_attacking_entries(self, obs: np.ndarray, geom: "Geometry", vis: np.ndarray) -> None:
        """Hidden roles, in place: in each defender's observation, the attacking agents' relative
        positions and velocities in order of distance to that defender, nearest first, agents it
        cannot see last (their entries are zeros); one permutation for both blocks."""
        D, N, A, L = self.n_def, self.n_agents, self.n_team, self.cfg.n_landmarks
        pos0 = 4 + 2 * L + 2 * (D - 1)  # defenders' layout: ... | others: defenders, then the team | team vels
        vel0 = 4 + 2 * L + 2 * (N - 1)
        key = np.where(vis[:, :D, D:] > 0, geom.dist[:, :D, D:N], np.inf)  # (E, D, A)
        order = np.argsort(key, axis=-1, kind="stable")
        for start in (pos0, vel0):
            block = obs[:, :D, start:start + 2 * A].reshape(-1, D, A, 2)
            obs[:, :D, start:start + 2 * A] = np.take_along_axis(block, order[..., None], axis=2).reshape(-1, D, 2 * A)

    def _build_obs_index(self) -> np.ndarray:
        """Index table (N, obs_pad) into the source row built by ``observe``."""
        N, L, F, D = self.n_agents, self.cfg.n_landmarks, self.cfg.n_forests, self.n_def
        off = {}
        o = 0
        for name, width in (("vel", 2 * N), ("pos", 2 * N), ("lm", 2 * N * L), ("rel", 2 * N * N), ("svel", 2 * N * N), ("flag", N * F), ("zero", 1)):  # noqa: E501
            off[name] = o
            o += width
        # x and y of the pairwise blocks are stored as two planes: entry (i, k, axis)
        lm = lambda i, k, x: off["lm"] + x * N * L + i * L + k  # noqa: E731
        rel = lambda i, j, x: off["rel"] + x * N * N + i * N + j  # noqa: E731
        svel = lambda i, j, x: off["svel"] + x * N * N + i * N + j  # noqa: E731
        table = np.full((N, self.obs_pad), off["zero"], dtype=np.int64)
        team = list(range(D, N))
        for i, role in enumerate(self.roles):
            blocks = {
                "self_vel": [off["vel"] + 2 * i, off["vel"] + 2 * i + 1],
                "self_pos": [off["pos"] + 2 * i, off["pos"] + 2 * i + 1],
                "landmark_rel_pos": [lm(i, k, x) for k in range(L) for x in (0, 1)],
                "other_rel_pos": [rel(i, j, x) for j in range(N) if j != i for x in (0, 1)],
                "attacking_vel": [svel(i, j, x) for j in team for x in (0, 1)],
                "other_attacking_vel": [svel(i, j, x) for j in team if j != i for x in (0, 1)],
                "in_forest": [off["flag"] + i * F + f for f in range(F)],
            }
            entries = [idx for name, _ in obs_layout(self.cfg, role) for idx in blocks[name]]
            table[i, : len(entries)] = entries
        return table.reshape(-1)

    def agent_obs(self, obs: np.ndarray, i: int) -> np.ndarray:
        """Agent i's unpadded observation from a padded array (..., N, obs_pad)."""
        return obs[..., i, : self.obs_dims[i]]


def snapshot(env, world: int = 0) -> dict:
    """The drawable state of one world of a BattlefieldEnv: ``landmarks``, a list of
    [kind, [x, y], radius] in drawing order (forests underneath), and ``agents``, a list of
    [role, [x, y], radius]; positions and radii in world units."""
    s = env.state
    lm, ls = s.landmark_pos[world], env.landmark_size
    kinds = [("obstacle", env.sl_obstacle), ("target", env.sl_target), ("forest", env.sl_forest)]
    landmarks = [[kind, [float(p[0]), float(p[1])], float(r)]
                 for kind, sl in sorted(kinds, key=lambda k: k[0] != "forest") for p, r in zip(lm[sl], ls[sl])]
    agents = [[role, [float(p[0]), float(p[1])], float(r)] for role, p, r in zip(env.roles, s.agent_pos[world], env.size)]
    return {"landmarks": landmarks, "agents": agents}


def relaxed_to_u(action: np.ndarray) -> np.ndarray:
    """Movement command from a 5-way action vector (..., 5): u = (a1 - a2, a3 - a4).

    This is openai MPE's convention (environment.py, discrete_action_space): entry 0 is no-op,
    1/2 push +x/-x, 3/4 push +y/-y.
    """
    a = np.asarray(action)
    return np.stack([a[..., 1] - a[..., 2], a[..., 3] - a[..., 4]], axis=-1)
