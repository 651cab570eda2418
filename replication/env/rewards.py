"""Rewards (paper eqs. 5-7), contact counts (T, Ta, Tr) and behaviour measures.

Each reward term is computed on its own, as an (E, N) array that is zero for agents the term does
not apply to; an agent's reward is the sum of its terms. "Contact" between two discs means centre
distance below the sum of radii (MPE's is_collision). Counts are per pair per step.

Term names (role/term):
    defender/distance        a * min_j d(i, j) over attacking agents j               eq. 5, r_i1
    defender/contact         c * (number of defender-attacking contact pairs, team)   eq. 5, r_i2
    attacker/target_distance b * min_k d(j, target k)                                 eq. 6, r_j1
    attacker/target_reached  c' * (number of targets touched; radius: target_contact)  eq. 6, r_j2
    attacker/sync_std        b' * std_j(min_k d(j, k))  (population std)              eq. 6, r_j3
    attacker/intercepted     c'' * (number of defenders in contact)                   eq. 6, r_j4
    attacker/defender_distance b'' * min_i d(i, j)                                    eq. 6, r_j5
    deceiver/gauss_quadratic sum_i h1 exp(-alpha1 (d - f1)^2) + alpha2 (h2 - (d - f2)^2)  eq. 7, r_j'1
    deceiver/intercepted     c''' * (number of defenders in contact)                  eq. 7, r_j'2
    deceiver/attacker_distance b''' * min_j d(j', attacker j)                         eq. 7, r_j'3
    deceiver/evade_distance  b_evade * min_i d(i, j')       (controlled run only)
    (deceiver_reward "none": no deceiver term at all, only the boundary term)
    attacking/boundary       -boundary_coef * sum_axes bound(|x|)   (MPE; not in the paper)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .world import BattlefieldEnv

TERMS = (
    "defender/distance",
    "defender/contact",
    "attacker/target_distance",
    "attacker/target_reached",
    "attacker/sync_std",
    "attacker/intercepted",
    "attacker/defender_distance",
    "deceiver/gauss_quadratic",
    "deceiver/intercepted",
    "deceiver/attacker_distance",
    "deceiver/evade_distance",
    "attacking/boundary",
)


def bound(x: np.ndarray) -> np.ndarray:
    """MPE's boundary penalty shape for |coordinate| x: 0 below 0.9, linear to 1, then exp, capped at 10."""
    # exp's argument is capped at 3 (e^3 > 10) so large x cannot overflow; the cap at 10 is exact.
    return np.where(x < 0.9, 0.0, np.where(x < 1.0, (x - 0.9) * 10, np.minimum(np.exp(np.minimum(2 * x - 2, 3.0)), 10.0)))


def evaluate(env: "BattlefieldEnv", geom=None) -> dict:
    """Rewards, their terms, contacts and metrics for the current state of every world.

    Returns a dict with
        reward     (E, N) total reward per agent
        terms      {name: (E, N)} see module docstring
        contacts   (E, N) interceptions per agent: attacking agents in contact for a defender,
                   defenders in contact for an attacking agent
        T, Ta, Tr  (E,) defender-attacking contacts, those with attackers, attacker-target contacts
        deceiver_nearest_defender   (E, n_deceivers) distance of each deceiver to its nearest defender
        lured      (E, n_defenders) whether a defender's nearest attacking agent is a deceiver
        t          (E,) steps taken in the episode
    """
    c, s = env.cfg, env.state
    E, N, D, nA, nDec = env.n_worlds, env.n_agents, env.n_def, env.n_att, env.n_dec
    dist = (env.geometry() if geom is None else geom).dist  # (E, N, N + L)
    team = s.agent_pos[:, D:]

    d_dt = dist[:, :D, D:N]  # (E, D, A): defenders to attacking agents
    contact_dt = d_dt < c.defender_size + c.attacker_size
    d_at = dist[:, D : D + nA, N + env.sl_target.start : N + env.sl_target.stop]  # (E, nA, K)
    contact_at = d_at < (c.attacker_size if c.target_contact == "attacker" else c.defender_size) + c.target_size

    term_array = np.zeros((len(TERMS), E, N))
    terms = dict(zip(TERMS, term_array))
    n_contacts = contact_dt.sum(axis=(1, 2))  # (E,)
    # eq. 5
    terms["defender/distance"][:, :D] = c.a * d_dt.min(axis=2)
    terms["defender/contact"][:, :D] = (c.c * n_contacts)[:, None]
    # eq. 6
    att = slice(D, D + nA)
    nearest_target = d_at.min(axis=2)  # (E, nA)
    terms["attacker/target_distance"][:, att] = c.b * nearest_target
    terms["attacker/target_reached"][:, att] = c.c_prime * contact_at.sum(axis=2)
    terms["attacker/sync_std"][:, att] = (c.b_prime * nearest_target.std(axis=1))[:, None]
    terms["attacker/intercepted"][:, att] = c.c_dprime * contact_dt[:, :, :nA].sum(axis=1)
    terms["attacker/defender_distance"][:, att] = c.b_dprime * d_dt[:, :, :nA].min(axis=1)
    # eq. 7
    dec = slice(D + nA, N)
    if nDec:
        d_dd = d_dt[:, :, nA:]  # (E, D, nDec)
        if c.deceiver_reward != "none":
            terms["deceiver/intercepted"][:, dec] = c.c_tprime * contact_dt[:, :, nA:].sum(axis=1)
        if c.deceiver_reward == "deception":
            gq = c.h1 * np.exp(-c.alpha1 * np.square(d_dd - c.f1)) + c.alpha2 * (c.h2 - np.square(d_dd - c.f2))
            terms["deceiver/gauss_quadratic"][:, dec] = gq.sum(axis=1)
            terms["deceiver/attacker_distance"][:, dec] = c.b_tprime * dist[:, D + nA : N, D : D + nA].min(axis=2)
        elif c.deceiver_reward == "evade":
            terms["deceiver/evade_distance"][:, dec] = c.b_evade * d_dd.min(axis=1)
    terms["attacking/boundary"][:, D:] = -c.boundary_coef * bound(np.abs(team)).sum(axis=-1)

    reward = term_array.sum(axis=0)
    contacts = np.concatenate([contact_dt.sum(axis=2), contact_dt.sum(axis=1)], axis=1)
    nearest_is_deceiver = d_dt.argmin(axis=2) >= nA if nDec else np.zeros((E, D), dtype=bool)
    return {
        "reward": reward,
        "terms": terms,
        "contacts": contacts,
        "T": n_contacts,
        "Ta": contact_dt[:, :, :nA].sum(axis=(1, 2)),
        "Tr": contact_at.sum(axis=(1, 2)),
        "deceiver_nearest_defender": d_dt[:, :, nA:].min(axis=1) if nDec else np.zeros((E, 0)),
        "lured": nearest_is_deceiver,
        "t": s.t.copy(),
    }
