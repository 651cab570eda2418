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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ScenarioConfig
from . import rewards as R

ROLES = ("commander", "guardian", "attacker", "deceiver")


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
        self.n_team = A = c.n_attacking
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
        self.collider_size = np.concatenate([self.size, self.landmark_size[self.sl_obstacle]])
        Cn = N + c.n_obstacles
        self._coll_min = self.collider_size[:, None] + self.collider_size[None, :]  # (C, C)
        self._offdiag = ~np.eye(Cn, dtype=bool)
        # index tables for the observation
        self._others = np.array([[j for j in range(N) if j != i] for i in range(N)], dtype=np.int64).reshape(N, N - 1)
        self._team_others = np.array(
            [[D + j for j in range(A) if j != i] for i in range(A)], dtype=np.int64
        ).reshape(A, max(A - 1, 0))
        self.is_commander = np.array([r == "commander" for r in self.roles])
        self.state: WorldState | None = None

    # ------------------------------------------------------------------ reset
    def reset(self, worlds: np.ndarray | None = None, seed: int | None = None) -> np.ndarray:
        """Draw new start states for all worlds (or only ``worlds``, an index array); returns obs.

        Agents uniform in [-agent_spawn, agent_spawn]^2, landmarks in [-landmark_spawn,
        landmark_spawn]^2, velocities zero (MPE reset_world). ``seed`` reseeds the generator.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        c, E = self.cfg, self.n_worlds
        if self.state is None:
            worlds = None
        n = E if worlds is None else len(worlds)
        ap = self.rng.uniform(-c.agent_spawn, c.agent_spawn, size=(n, self.n_agents, 2))
        lp = self.rng.uniform(-c.landmark_spawn, c.landmark_spawn, size=(n, c.n_landmarks, 2))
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

    # ------------------------------------------------------------------ physics
    def contact_forces(self) -> np.ndarray:
        """Contact forces on agents, (E, N, 2)."""
        s, c = self.state, self.cfg
        pos = np.concatenate([s.agent_pos, s.landmark_pos[:, self.sl_obstacle]], axis=1)  # (E, C, 2)
        delta = pos[:, :, None, :] - pos[:, None, :, :]  # (E, C, C, 2): p_i - p_j
        dist = np.sqrt(np.sum(np.square(delta), axis=-1))
        k = c.contact_margin
        pen = np.logaddexp(0.0, -(dist - self._coll_min) / k) * k
        with np.errstate(invalid="ignore", divide="ignore"):
            f = c.contact_force * delta / dist[..., None] * pen[..., None]
        f = np.where(self._offdiag[None, :, :, None], f, 0.0)
        return f[:, : self.n_agents].sum(axis=2)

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
        force = u * self.accel[None, :, None] + self.contact_forces()
        if c.integrator == "mpe2":
            s.agent_pos = s.agent_pos + s.agent_vel * c.dt
        vel = s.agent_vel * (1 - c.damping) + force * c.dt
        speed = np.sqrt(np.square(vel[..., 0]) + np.square(vel[..., 1]))
        over = speed > self.max_speed[None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            clipped = vel / speed[..., None] * self.max_speed[None, :, None]
        s.agent_vel = np.where(over[..., None], clipped, vel)
        if c.integrator == "mpe":
            s.agent_pos = s.agent_pos + s.agent_vel * c.dt
        s.t = s.t + 1
        info = R.evaluate(self)
        return self.observe(), info.pop("reward"), info

    # ------------------------------------------------------------------ observation
    def in_forest(self) -> np.ndarray:
        """(E, N, F) bool: agent disc overlaps forest disc (MPE is_collision)."""
        s = self.state
        fp = s.landmark_pos[:, self.sl_forest]  # (E, F, 2)
        d = np.sqrt(np.sum(np.square(s.agent_pos[:, :, None] - fp[:, None]), axis=-1))
        return d < self.size[None, :, None] + self.landmark_size[self.sl_forest][None, None, :]

    def visibility(self, inf: np.ndarray | None = None) -> np.ndarray:
        """(E, N, N) bool: vis[e, i, j] is True when agent i sees agent j."""
        inf = self.in_forest() if inf is None else inf
        same_forest = np.any(inf[:, :, None, :] & inf[:, None, :, :], axis=-1)
        outside = ~np.any(inf, axis=-1)
        vis = same_forest | (outside[:, :, None] & outside[:, None, :])
        return vis | self.is_commander[None, :, None]

    def observe(self) -> np.ndarray:
        """Observations of every agent, (E, N, obs_pad) float64, zero padded (module docstring)."""
        s, E, N, D, A = self.state, self.n_worlds, self.n_agents, self.n_def, self.n_team
        pos, vel = s.agent_pos, s.agent_vel
        inf = self.in_forest()
        vis = self.visibility(inf)[..., None]  # (E, N, N, 1)
        rel_lm = (s.landmark_pos[:, None] - pos[:, :, None]).reshape(E, N, -1)
        rel = (pos[:, None, :, :] - pos[:, :, None, :]) * vis  # rel[e, i, j] = p_j - p_i if visible
        ar = np.arange(N)[:, None]
        others = rel[:, ar, self._others].reshape(E, N, -1)
        seen_vel = vel[:, None, :, :] * vis  # (E, N, N, 2)
        flags = np.where(inf, 1.0, -1.0)
        obs = np.zeros((E, N, self.obs_pad))
        head = np.concatenate([vel, pos, rel_lm, others], axis=-1)
        h = head.shape[-1]
        obs[..., :h] = head
        F = flags.shape[-1]
        if D:
            team_vel = seen_vel[:, :D, D:].reshape(E, D, -1)  # (E, D, 2A)
            obs[:, :D, h : h + 2 * A] = team_vel
            obs[:, :D, h + 2 * A : h + 2 * A + F] = flags[:, :D]
        obs[:, D:, h : h + F] = flags[:, D:]
        if A > 1:
            ai = np.arange(D, N)[:, None]
            tv = seen_vel[:, ai, self._team_others].reshape(E, A, -1)  # (E, A, 2(A-1))
            obs[:, D:, h + F : h + F + tv.shape[-1]] = tv
        return obs

    def agent_obs(self, obs: np.ndarray, i: int) -> np.ndarray:
        """Agent i's unpadded observation from a padded array (..., N, obs_pad)."""
        return obs[..., i, : self.obs_dims[i]]


def relaxed_to_u(action: np.ndarray) -> np.ndarray:
    """Movement command from a 5-way action vector (..., 5): u = (a1 - a2, a3 - a4).

    This is openai MPE's convention (environment.py, discrete_action_space): entry 0 is no-op,
    1/2 push +x/-x, 3/4 push +y/-y.
    """
    a = np.asarray(action)
    return np.stack([a[..., 1] - a[..., 2], a[..., 3] - a[..., 4]], axis=-1)
