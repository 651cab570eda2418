"""MADDPG (Lowe et al. 2017) as used by the paper (Zuo, section 3.2, eqs. 1-4), batched over agents.

Every agent i has an actor mu_i(o_i) and a centralized critic Q_i(x, a_1..a_N), both 2 hidden
layers of 64 ReLU units (paper section 3.3), plus target copies mu_i', Q_i'. What the paper leaves
open follows openai/maddpg (maddpg/trainer/maddpg.py, maddpg/common/{tf_util,distributions}.py):

1. Actions are relaxed one-hot samples of a 5-way categorical: softmax(logits + Gumbel noise),
   temperature 1 (SoftCategoricalPd.sample). Acting without exploration uses softmax(logits).
2. Critic input x = all agents' observations then all agents' actions (q_input = concat(obs_n +
   act_n)). Observations are zero-padded to obs_pad = max(obs_dims); padded input rows of the first
   layers have zero weights and zero gradients, so each agent's networks equal unpadded networks of
   its true sizes (tests/test_maddpg.py loads them into unpadded nn.Linear layers).
3. Init: Glorot-uniform weights using the true fan-in, zero biases (tf.contrib.layers defaults).
   Target networks get their own Glorot draw and are not copied from the online networks: openai's
   train.py runs U.initialize() and never hard-copies (option ``target_init="copy"`` does copy).
4. One update round trains all agents; agent i uses its own minibatch (openai: make_index per
   agent). Per agent, in openai's order:
   a. eq. 4: y = r_i + gamma * (1 - done) * Q_i'(x', a_1'..a_N'), a_j' sampled (with Gumbel noise)
      from target actor j on agent j's next observation in agent i's minibatch (target_act).
   b. eq. 3: critic loss mean((Q_i(x, a) - y)^2); Adam step.
   c. eq. 2: actor loss -mean(Q_i(x, a_1..a_i^new..a_N)) + actor_reg * mean(logits_i^2), where
      a_i^new is a fresh Gumbel-softmax sample of the current actor and Q_i is the critic *after*
      step b (openai runs p_train after q_train); other agents' actions come from the buffer.
      Only actor parameters receive gradients.
   d. eq. 1: soft target update theta' <- tau * theta + (1 - tau) * theta'.
   Each gradient is clipped per agent and per parameter tensor to norm grad_clip (openai's
   minimize_and_clip, tf.clip_by_norm: g * c / max(|g|, c)), then Adam (TF1 AdamOptimizer's
   formula: lr_t = lr * sqrt(1 - b2^t) / (1 - b1^t), theta -= lr_t * m / (sqrt(v) + eps)).

Deviation from openai (documented choice): openai updates agents one after another, so agent i's
target actions for agents j < i already come from soft-updated targets of this round. Here all
agents are updated simultaneously and every target is soft-updated once at the end of the round.
The difference per round is of order tau * |theta - theta'| in the targets of earlier agents.

Noise order (so a reference can reproduce an update): one draw
    u = torch.rand((N + 1, N, B, act_dim), generator=noise_gen)
per update; u[j, i] is the Gumbel uniform of target actor j on agent i's minibatch (step a) and
u[N, i] the one of agent i's fresh action in step c. The Gumbel noise is -log(-log(u)).
With action_type="gaussian" (option only: tanh actions, DDPG-style deterministic targets) the
update draws no noise.

Layout: all agents' weights are stacked along a leading agent axis so each layer of all agents is
one torch.bmm; the update has no Python loop over agents, and its gradients are written out by
hand (checked against ReferenceMADDPG, which uses autograd, in tests/test_maddpg.py).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from replication.buffer import Batch

LAYER_NAMES = ("W1", "b1", "W2", "b2", "W3", "b3")
NETS = ("actor", "critic", "target_actor", "target_critic")


@dataclass(frozen=True)
class MADDPGConfig:
    """Hyperparameters. Defaults: openai/maddpg (experiments/train.py parse_args, trainer/maddpg.py)
    unless the paper states the value."""

    lr: float = 1e-2
    """Adam learning rate, actor and critic (openai --lr 1e-2; the paper names Adam, eq. 2-3)."""
    gamma: float = 0.95
    """Discount factor gamma of eq. 4 (openai --gamma 0.95)."""
    tau: float = 0.01
    """Soft target update rate tau of eq. 1 (openai make_update_exp: polyak = 1 - 1e-2)."""
    batch_size: int = 1024
    """Minibatch size per agent (paper section 3.2: 1024 samples; openai --batch-size 1024)."""
    buffer_size: int = 1_000_000
    """Replay buffer D capacity in transitions (openai ReplayBuffer(1e6))."""
    hidden: int = 64
    """Units in each of the 2 hidden ReLU layers, actor and critic (paper section 3.3; openai --num-units 64)."""
    grad_clip: float = 0.5
    """Clip norm applied to each parameter tensor's gradient, per agent (openai minimize_and_clip, grad_norm_clipping=0.5)."""
    actor_reg: float = 1e-3
    """Weight of mean(logits^2) added to the actor loss (openai p_train: loss = pg_loss + p_reg * 1e-3)."""
    learning_starts: int = 1024 * 25
    """Transitions in the buffer before the first update (openai max_replay_buffer_len = batch_size * max_episode_len)."""
    update_every: int = 100
    """One update round of all agents per this many environment steps (openai: train_step % 100 == 0)."""
    action_type: str = "gumbel"
    """"gumbel": 5 logits, Gumbel-softmax sample, temperature 1 (openai SoftCategoricalPd); "gaussian": 2-D tanh action plus Gaussian exploration noise (option only)."""
    gaussian_std: float = 0.1
    """Std of the exploration noise added to tanh actions when action_type == "gaussian" (option only)."""
    adam_beta1: float = 0.9
    """Adam beta1 (tf.train.AdamOptimizer default)."""
    adam_beta2: float = 0.999
    """Adam beta2 (tf.train.AdamOptimizer default)."""
    adam_eps: float = 1e-8
    """Adam epsilon, added to sqrt(v) as in TF1's formula (tf.train.AdamOptimizer default)."""
    target_init: str = "independent"
    """"independent": targets get their own Glorot draw, as openai (U.initialize(), no hard copy); "copy": targets start equal to the online networks."""

    def __post_init__(self) -> None:
        if self.action_type not in ("gumbel", "gaussian"):
            raise ValueError(f"action_type must be 'gumbel' or 'gaussian', got {self.action_type!r}")
        if self.target_init not in ("independent", "copy"):
            raise ValueError(f"target_init must be 'independent' or 'copy', got {self.target_init!r}")


# --------------------------------------------------------------------------------------- helpers
# Networks of all agents are stacked: W (N, in, out), b (N, 1, out); inputs (N, R, in). Each layer
# of all N agents is one batched matmul (bmm, then the bias added in place: faster on CPU than
# baddbmm, which first copies the broadcast bias). Forward passes return the hidden activations that the
# hand-written backward passes below need.
class Workspace:
    """Scratch tensors kept from one update to the next: on CPU a fresh multi-MB tensor is mapped
    anew by the allocator and page-faults on first touch, which costs as much as the matmul that
    fills it. ws(name, shape) returns the same storage on every call with that name and shape."""

    def __init__(self) -> None:
        self.bufs: dict[str, torch.Tensor] = {}

    def __call__(self, name: str, *shape: int) -> torch.Tensor:
        t = self.bufs.get(name)
        if t is None or tuple(t.shape) != shape:
            t = self.bufs[name] = torch.empty(shape)
        return t


def linear(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor, out: torch.Tensor | None) -> torch.Tensor:
    """x @ w + b for stacked agents, into `out` when given."""
    return torch.bmm(x, w, out=out).add_(b)


def actor_forward(p: Sequence[torch.Tensor], x: torch.Tensor, ws: Workspace | None = None,
                  tag: str = "") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Actors mu_i: x (N, R, obs_pad) -> (h1, h2, logits (N, R, A)). p = (W1, b1, W2, b2, W3, b3).
    With ws, the outputs live in workspace tensors named tag + "h1", ...."""
    w1, b1, w2, b2, w3, b3 = p
    n, r, hid, a = x.shape[0], x.shape[1], w1.shape[2], w3.shape[2]
    buf = (lambda name, k: ws(tag + name, n, r, k)) if ws is not None else (lambda name, k: None)
    h1 = linear(x, w1, b1, buf("h1", hid)).relu_()
    h2 = linear(h1, w2, b2, buf("h2", hid)).relu_()
    return h1, h2, linear(h2, w3, b3, buf("logits", a))


def critic_forward(p: Sequence[torch.Tensor], xo: torch.Tensor, xa: torch.Tensor, ws: Workspace | None = None,
                   tag: str = "") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Centralized critics Q_i(x, a): xo (N, B, N*obs_pad), xa (N, B, N*A) -> (h1, h2, q (N, B)).
    W1 (N, N*obs_pad + N*A, H) is applied as two matmuls (observation rows, action rows): the same
    as W1 applied to concat(xo, xa), without building the concatenation."""
    w1, b1, w2, b2, w3, b3 = p
    n, r, hid, n_obs = xo.shape[0], xo.shape[1], w1.shape[2], xo.shape[2]
    buf = (lambda name, k: ws(tag + name, n, r, k)) if ws is not None else (lambda name, k: None)
    h1 = torch.bmm(xo, w1[:, :n_obs], out=buf("h1", hid)).baddbmm_(xa, w1[:, n_obs:]).add_(b1).relu_()
    h2 = linear(h1, w2, b2, buf("h2", hid)).relu_()
    return h1, h2, linear(h2, w3, b3, buf("q", 1)).squeeze(-1)


def relu_grad(dh: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """dLoss/dz for h = relu(z): dh where h > 0, else 0 (one fused kernel)."""
    return torch.ops.aten.threshold_backward(dh, h, 0.0)


def critic_param_grads(p: Sequence[torch.Tensor], xo: torch.Tensor, xa: torch.Tensor, h1: torch.Tensor,
                       h2: torch.Tensor, dq: torch.Tensor) -> list[torch.Tensor]:
    """Gradients of sum_i L_i w.r.t. (W1, b1, W2, b2, W3, b3) of the critics, given dq = dL_i/dq (N, B)."""
    w1, _, w2, _, w3, _ = p
    n, hid = h2.shape[0], h2.shape[2]
    g_w3 = torch.bmm(dq.unsqueeze(1), h2).view(n, hid, 1)            # h2^T dq
    g_b3 = dq.sum(dim=1).view(n, 1, 1)
    dz2 = relu_grad(dq.unsqueeze(-1) * w3.view(n, 1, hid), h2)
    g_w2, g_b2 = torch.bmm(h1.transpose(1, 2), dz2), dz2.sum(dim=1, keepdim=True)
    dz1 = relu_grad(torch.bmm(dz2, w2.transpose(1, 2)), h1)
    g_w1 = torch.cat([torch.bmm(xo.transpose(1, 2), dz1), torch.bmm(xa.transpose(1, 2), dz1)], dim=1)
    return [g_w1, dz1.sum(dim=1, keepdim=True), g_w2, g_b2, g_w3, g_b3]


def critic_action_grad(p: Sequence[torch.Tensor], h1: torch.Tensor, h2: torch.Tensor, w1a_own: torch.Tensor,
                       dq: float) -> torch.Tensor:
    """dLoss/da_i (N, B, A) of agent i's own action in its critic, for a constant dLoss/dq = dq;
    w1a_own (N, A, H) are the first-layer rows of agent i's action in critic i."""
    _, _, w2, _, w3, _ = p
    n, hid = h2.shape[0], h2.shape[2]
    dz2 = relu_grad((dq * w3).view(n, 1, hid).expand_as(h2), h2)
    dz1 = relu_grad(torch.bmm(dz2, w2.transpose(1, 2)), h1)
    return torch.bmm(dz1, w1a_own.transpose(1, 2))


def actor_param_grads(p: Sequence[torch.Tensor], x: torch.Tensor, h1: torch.Tensor, h2: torch.Tensor,
                      dlogits: torch.Tensor) -> list[torch.Tensor]:
    """Gradients w.r.t. (W1, b1, W2, b2, W3, b3) of the actors, given dLoss/dlogits (N, B, A)."""
    _, _, w2, _, w3, _ = p
    g_w3, g_b3 = torch.bmm(h2.transpose(1, 2), dlogits), dlogits.sum(dim=1, keepdim=True)
    dz2 = relu_grad(torch.bmm(dlogits, w3.transpose(1, 2)), h2)
    g_w2, g_b2 = torch.bmm(h1.transpose(1, 2), dz2), dz2.sum(dim=1, keepdim=True)
    dz1 = relu_grad(torch.bmm(dz2, w2.transpose(1, 2)), h1)
    return [torch.bmm(x.transpose(1, 2), dz1), dz1.sum(dim=1, keepdim=True), g_w2, g_b2, g_w3, g_b3]


def softmax_last(z: torch.Tensor) -> torch.Tensor:
    """softmax over the last (size 5) axis; written out because torch's kernel is slow for so
    short a last axis on CPU."""
    e = (z - z.amax(dim=-1, keepdim=True)).exp_()
    return e.div_(e.sum(dim=-1, keepdim=True))


def gumbel(u: torch.Tensor) -> torch.Tensor:
    """Gumbel(0, 1) noise from uniforms u in [0, 1): -log(-log(u)) (openai SoftCategoricalPd.sample)."""
    return torch.log(torch.log(u).neg_()).neg_()


def retain_freed_memory(bytes_: int = 1 << 30) -> bool:
    """Ask glibc malloc to keep freed blocks below `bytes_` in the process instead of returning them
    to the OS (mallopt M_MMAP_THRESHOLD and M_TRIM_THRESHOLD). The update allocates tens of MB of
    temporaries; by default each is mapped afresh and page-faults on first touch, which costs about
    a fifth of an update. Process-wide, results unchanged; returns False where glibc is absent."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        m_trim_threshold, m_mmap_threshold = -1, -3  # glibc malloc.h
        return bool(libc.mallopt(m_mmap_threshold, int(bytes_)) and libc.mallopt(m_trim_threshold, int(bytes_)))
    except (OSError, AttributeError):
        return False


def clip_per_agent_(grads: Sequence[torch.Tensor], max_norm: float) -> None:
    """In place: g_i <- g_i * c / max(|g_i|, c) for each tensor and each agent slice i
    (tf.clip_by_norm applied to every variable, as openai minimize_and_clip)."""
    for g in grads:
        norm = torch.linalg.vector_norm(g.reshape(g.shape[0], -1), dim=1)
        scale = max_norm / torch.clamp(norm, min=max_norm)
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))


# ------------------------------------------------------------------------------------- algorithm
class MADDPG:
    """N MADDPG agents with stacked weights. See the module docstring for the update."""

    def __init__(self, obs_dims: Sequence[int], act_dim: int, cfg: MADDPGConfig, seed: int):
        self.cfg = cfg
        self.obs_dims = [int(d) for d in obs_dims]
        self.n = n = len(self.obs_dims)
        self.obs_pad = d = max(self.obs_dims)
        self.act_dim = a = int(act_dim)
        h = cfg.hidden
        gen = torch.Generator().manual_seed(int(seed))
        # Masks of the real (unpadded) input rows of the first layers.
        actor_rows = torch.zeros(n, d, 1)
        for i, di in enumerate(self.obs_dims):
            actor_rows[i, :di] = 1.0
        critic_rows = torch.ones(n, n * d + n * a, 1)
        critic_rows[:, : n * d] = actor_rows.reshape(1, n * d, 1)
        self._actor_rows, self._critic_rows = actor_rows, critic_rows
        # Init order: actor (all agents, layer by layer), critic, target actor, target critic.
        self.actor = self._init_net(gen, actor_rows, (h, h, a))
        self.critic = self._init_net(gen, critic_rows, (h, h, 1))
        if cfg.target_init == "copy":
            self.target_actor = [p.clone() for p in self.actor]
            self.target_critic = [p.clone() for p in self.critic]
        else:
            self.target_actor = self._init_net(gen, actor_rows, (h, h, a))
            self.target_critic = self._init_net(gen, critic_rows, (h, h, 1))
        # Adam moments m, v for actor and critic; one step counter (both nets step every round).
        self.adam = {f"{net}.{mv}": [torch.zeros_like(p) for p in getattr(self, net)]
                     for net in ("actor", "critic") for mv in ("m", "v")}
        self.adam_step = 0
        self._ws = Workspace()

    def _init_net(self, gen: torch.Generator, rows: torch.Tensor, outs: tuple[int, int, int]) -> list[torch.Tensor]:
        """Glorot-uniform weights (limit sqrt(6 / (fan_in + fan_out)), fan_in = true input size),
        zero biases; padded rows zero. Draw order: layer, then agent."""
        n = rows.shape[0]
        params: list[torch.Tensor] = []
        for layer, fan_out in enumerate(outs):
            fan_in_rows = rows if layer == 0 else torch.ones(n, params[-2].shape[2], 1)
            w = torch.zeros(n, fan_in_rows.shape[1], fan_out)
            for i in range(n):
                real = fan_in_rows[i, :, 0].nonzero().squeeze(1)
                limit = math.sqrt(6.0 / (len(real) + fan_out))
                draw = torch.rand((len(real), fan_out), generator=gen) * (2 * limit) - limit
                w[i, real] = draw
            params += [w, torch.zeros(n, 1, fan_out)]
        return params

    # ----------------------------------------------------------------------------------- acting
    @torch.no_grad()
    def act(self, obs: torch.Tensor, explore: bool, noise_gen: torch.Generator | None) -> torch.Tensor:
        """obs (N, E, obs_pad) float32 -> actions (N, E, act_dim). explore: a Gumbel-softmax sample
        with u = torch.rand((N, E, act_dim), generator=noise_gen); gaussian option: tanh(out) +
        gaussian_std * torch.randn((N, E, act_dim), generator=noise_gen), clipped to [-1, 1].
        explore=False: softmax(logits) (or tanh(out))."""
        logits = actor_forward(self.actor, obs)[2]
        if self.cfg.action_type == "gaussian":
            a = torch.tanh(logits)
            if explore:
                a = (a + self.cfg.gaussian_std * torch.randn(a.shape, generator=noise_gen)).clamp_(-1.0, 1.0)
            return a
        if explore:
            logits = logits + gumbel(torch.rand(logits.shape, generator=noise_gen))
        return softmax_last(logits)

    # ----------------------------------------------------------------------------------- update
    @torch.no_grad()
    def update(self, batch: Batch, noise_gen: torch.Generator | None, noise_u: torch.Tensor | None = None) -> dict[str, float]:
        """One round: every agent's critic step, actor step, then all soft target updates.
        batch: per-agent minibatches (see replication.buffer.Batch). noise_u: optional explicit
        uniforms (N + 1, N, B, act_dim) used instead of drawing from noise_gen (module docstring).
        Returns mean losses over agents plus each agent's, keys q_loss, p_loss, q_loss_i, p_loss_i.

        Gradients are written out by hand (3-layer MLPs, checked against autograd in
        tests/test_maddpg.py): it lets every matmul take its fastest layout and skips the critic's
        weight gradients in the actor step. Shapes: N agents, B batch, D obs_pad, A act_dim, H hidden."""
        cfg, n, d, a = self.cfg, self.n, self.obs_pad, self.act_dim
        b = batch.obs.shape[1]
        gumbel_mode = cfg.action_type == "gumbel"
        if gumbel_mode:
            if noise_u is None:
                noise_u = torch.rand((n + 1, n, b, a), generator=noise_gen)
            g = gumbel(noise_u)                            # [j, i]: target actor j on sample i; [N, i]: actor i
        xo = batch.obs.reshape(n, b, n * d)                # x of agent i's sample (all observations)
        xa = batch.act.reshape(n, b, n * a)                # a_1..a_N from the buffer

        # eq. 4: Bellman target y = r_i + gamma (1 - done) Q_i'(x', a_1'..a_N'), a_j' ~ mu_j'(o_j')
        next_own = batch.next_obs.permute(2, 0, 1, 3).reshape(n, n * b, d)   # (N_j, N_i*B, D), a view
        _, _, logits_next = actor_forward(self.target_actor, next_own, self._ws, "target_actor.")       # (N_j, N_i*B, A)
        a_next = self._policy(logits_next, g[:n].reshape(n, n * b, a) if gumbel_mode else None)
        a_next = a_next.view(n, n, b, a).permute(1, 2, 0, 3).reshape(n, b, n * a)  # (N_i, B, N_j*A)
        _, _, q_next = critic_forward(self.target_critic, batch.next_obs.reshape(n, b, n * d), a_next, self._ws, "target_critic.")
        y = batch.rew + cfg.gamma * (1.0 - batch.done) * q_next             # (N, B)

        # eq. 3: critic loss L_i = mean_b (Q_i(x, a) - y)^2 and its gradient w.r.t. the critic
        c = self.critic
        h1, h2, q = critic_forward(c, xo, xa, self._ws, "critic.")
        q_loss = (q - y).square().mean(dim=1)                                # (N,)
        dq = (q - y).mul_(2.0 / b)                                           # dL_i/dq, (N, B)
        grads = critic_param_grads(c, xo, xa, h1, h2, dq)
        grads[0].mul_(self._critic_rows)               # padded input rows stay exactly zero
        self._apply(self.critic, grads, "critic")

        # eq. 2: actor loss -mean Q_i(x, a_1..mu_i(o_i)..a_N) + actor_reg mean(logits^2), with the
        # critic just updated; gradients flow through the critic to agent i's action only.
        p = self.actor
        own_obs = torch.diagonal(batch.obs, 0, 0, 2).permute(2, 0, 1)       # o_i in sample i, (N, B, D) view
        ah1, ah2, logits = actor_forward(p, own_obs, self._ws, "actor.")                         # (N, B, A)
        a_new = self._policy(logits, g[n] if gumbel_mode else None)
        act_pi = batch.act.clone()
        torch.diagonal(act_pi, 0, 0, 2).copy_(a_new.permute(1, 2, 0))        # a_i <- mu_i(o_i) in sample i
        ch1, ch2, q_pi = critic_forward(c, xo, act_pi.reshape(n, b, n * a), self._ws, "critic_pi.")
        p_loss = -q_pi.mean(dim=1) + cfg.actor_reg * logits.square().mean(dim=(1, 2))
        # dLoss/da_i through the critic (dLoss/dq = -1/B), then through the action to the logits
        w1a_own = torch.diagonal(c[0][:, n * d:].view(n, n, a, -1), 0, 0, 1).permute(2, 0, 1)  # (N, A, H)
        da = critic_action_grad(c, ch1, ch2, w1a_own, -1.0 / b)              # (N, B, A)
        dlogits = self._policy_backward(logits, a_new, da)
        dlogits.add_(logits, alpha=2.0 * cfg.actor_reg / (b * a))            # d(actor_reg mean(logits^2))
        grads = actor_param_grads(p, own_obs, ah1, ah2, dlogits)
        grads[0].mul_(self._actor_rows)
        self._apply(self.actor, grads, "actor")
        self.adam_step += 1

        # eq. 1: soft target update theta' <- tau theta + (1 - tau) theta', all agents at once
        torch._foreach_lerp_(self.target_actor, self.actor, cfg.tau)
        torch._foreach_lerp_(self.target_critic, self.critic, cfg.tau)

        ql, pl = q_loss.tolist(), p_loss.tolist()
        out = {"q_loss": sum(ql) / n, "p_loss": sum(pl) / n}
        out.update({f"q_loss_{i}": v for i, v in enumerate(ql)})
        out.update({f"p_loss_{i}": v for i, v in enumerate(pl)})
        return out

    def _policy(self, logits: torch.Tensor, g: torch.Tensor | None) -> torch.Tensor:
        """Action of the update: softmax(logits + g) (Gumbel-softmax sample), or tanh(logits) for the
        gaussian option (deterministic, as DDPG's targets and policy gradient)."""
        if self.cfg.action_type == "gaussian":
            return torch.tanh(logits)
        return softmax_last(logits.add(g))

    def _policy_backward(self, logits: torch.Tensor, act: torch.Tensor, dact: torch.Tensor) -> torch.Tensor:
        """dLoss/dlogits from dLoss/daction for _policy (the Gumbel noise is a constant)."""
        if self.cfg.action_type == "gaussian":
            return dact * (1.0 - act * act)
        return act * (dact - (act * dact).sum(dim=-1, keepdim=True))      # softmax Jacobian

    @torch.no_grad()
    def _apply(self, params: list[torch.Tensor], grads: list[torch.Tensor], net: str) -> None:
        """Per-agent, per-tensor clipping, then one TF1-formula Adam step on all tensors."""
        cfg = self.cfg
        clip_per_agent_(grads, cfg.grad_clip)
        t = self.adam_step + 1
        lr_t = cfg.lr * math.sqrt(1.0 - cfg.adam_beta2 ** t) / (1.0 - cfg.adam_beta1 ** t)
        m, v = self.adam[f"{net}.m"], self.adam[f"{net}.v"]
        torch._foreach_lerp_(m, grads, 1.0 - cfg.adam_beta1)                  # m += (g - m)(1 - b1)
        torch._foreach_lerp_(v, torch._foreach_mul(grads, grads), 1.0 - cfg.adam_beta2)
        denom = torch._foreach_sqrt(v)
        torch._foreach_add_(denom, cfg.adam_eps)
        torch._foreach_addcdiv_(params, m, denom, value=-lr_t)                # theta -= lr_t m / (sqrt(v) + eps)

    # --------------------------------------------------------------------------------- state
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Flat dict of tensors (safetensors-storable): all four networks, Adam moments and step."""
        sd: dict[str, torch.Tensor] = {}
        for net in NETS:
            for name, p in zip(LAYER_NAMES, getattr(self, net)):
                sd[f"{net}.{name}"] = p.clone()
        for key, tensors in self.adam.items():
            for name, p in zip(LAYER_NAMES, tensors):
                sd[f"adam.{key}.{name}"] = p.clone()
        sd["adam.step"] = torch.tensor([self.adam_step], dtype=torch.int64)
        return sd

    def load_state_dict(self, sd: dict[str, torch.Tensor]) -> None:
        for net in NETS:
            for name, p in zip(LAYER_NAMES, getattr(self, net)):
                p.copy_(sd[f"{net}.{name}"])
        for key, tensors in self.adam.items():
            for name, p in zip(LAYER_NAMES, tensors):
                p.copy_(sd[f"adam.{key}.{name}"])
        self.adam_step = int(sd["adam.step"].reshape(-1)[0])

    def actor_state_dict(self) -> dict[str, torch.Tensor]:
        """The online actors only (the final policies): actor.W1 (N, obs_pad, H) ... actor.b3 (N, 1, A)."""
        return {f"actor.{name}": p.clone() for name, p in zip(LAYER_NAMES, self.actor)}


# ------------------------------------------------------------------------- per-agent reference
class TFAdam(torch.optim.Optimizer):
    """tf.train.AdamOptimizer's update, one tensor at a time (used by ReferenceMADDPG)."""

    def __init__(self, params, lr: float, betas: tuple[float, float], eps: float):
        super().__init__(params, dict(lr=lr, betas=betas, eps=eps))

    @torch.no_grad()
    def step(self, closure=None):
        for group in self.param_groups:
            b1, b2 = group["betas"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                st = self.state[p]
                if not st:
                    st["t"], st["m"], st["v"] = 0, torch.zeros_like(p), torch.zeros_like(p)
                st["t"] += 1
                t = st["t"]
                lr_t = group["lr"] * math.sqrt(1.0 - b2 ** t) / (1.0 - b1 ** t)
                st["m"].add_((p.grad - st["m"]) * (1.0 - b1))
                st["v"].add_((p.grad * p.grad - st["v"]) * (1.0 - b2))
                p.sub_(lr_t * st["m"] / (st["v"].sqrt() + group["eps"]))


def _mlp(sizes: Sequence[int]) -> torch.nn.Sequential:
    return torch.nn.Sequential(
        torch.nn.Linear(sizes[0], sizes[1]), torch.nn.ReLU(),
        torch.nn.Linear(sizes[1], sizes[2]), torch.nn.ReLU(),
        torch.nn.Linear(sizes[2], sizes[3]),
    )


class ReferenceMADDPG:
    """Plain per-agent MADDPG with the structure of openai/maddpg: one nn.Linear actor and critic
    per agent at its true (unpadded) sizes, a Python loop over agents, .backward() and a per-agent
    optimizer. It exists to check MADDPG and to time it against; it copies weights from a MADDPG
    and, fed the same batch and noise, must produce the same losses and weights."""

    def __init__(self, model: MADDPG):
        cfg = self.cfg = model.cfg
        self.obs_dims, self.n, self.act_dim, self.obs_pad = model.obs_dims, model.n, model.act_dim, model.obs_pad
        n, h, a = self.n, cfg.hidden, self.act_dim
        critic_in = sum(self.obs_dims) + n * a
        self.actors = [_mlp((di, h, h, a)) for di in self.obs_dims]
        self.critics = [_mlp((critic_in, h, h, 1)) for _ in range(n)]
        self.target_actors = [_mlp((di, h, h, a)) for di in self.obs_dims]
        self.target_critics = [_mlp((critic_in, h, h, 1)) for _ in range(n)]
        self.load_from(model)
        betas = (cfg.adam_beta1, cfg.adam_beta2)
        self.actor_opts = [TFAdam(m.parameters(), cfg.lr, betas, cfg.adam_eps) for m in self.actors]
        self.critic_opts = [TFAdam(m.parameters(), cfg.lr, betas, cfg.adam_eps) for m in self.critics]

    @torch.no_grad()
    def load_from(self, model: MADDPG) -> None:
        """Copy the stacked weights, dropping the padded input rows."""
        critic_rows = model._critic_rows[0, :, 0].bool()
        for i in range(self.n):
            for mods, stacked in ((self.actors, model.actor), (self.target_actors, model.target_actor),
                                  (self.critics, model.critic), (self.target_critics, model.target_critic)):
                linears = [mods[i][0], mods[i][2], mods[i][4]]
                for k, lin in enumerate(linears):
                    w, bias = stacked[2 * k][i], stacked[2 * k + 1][i]
                    if k == 0:
                        w = w[: self.obs_dims[i]] if mods in (self.actors, self.target_actors) else w[critic_rows]
                    lin.weight.copy_(w.T)
                    lin.bias.copy_(bias[0])

    def _action(self, logits: torch.Tensor, u: torch.Tensor | None) -> torch.Tensor:
        if self.cfg.action_type == "gaussian":
            return torch.tanh(logits)
        return torch.softmax(logits - torch.log(-torch.log(u)), dim=-1)

    def _clip(self, module: torch.nn.Module) -> None:
        for p in module.parameters():
            norm = p.grad.norm()
            p.grad.mul_(self.cfg.grad_clip / torch.clamp(norm, min=self.cfg.grad_clip))

    def update(self, batch: Batch, noise_u: torch.Tensor | None) -> dict[str, float]:
        cfg, n = self.cfg, self.n
        out: dict[str, float] = {}
        for i in range(n):
            obs_n = [batch.obs[i, :, j, : self.obs_dims[j]] for j in range(n)]
            next_n = [batch.next_obs[i, :, j, : self.obs_dims[j]] for j in range(n)]
            act_n = [batch.act[i, :, j] for j in range(n)]
            with torch.no_grad():  # eq. 4
                u = [noise_u[j, i] if noise_u is not None else None for j in range(n)]
                target_act = [self._action(self.target_actors[j](next_n[j]), u[j]) for j in range(n)]
                q_next = self.target_critics[i](torch.cat(next_n + target_act, 1))[:, 0]
                y = batch.rew[i] + cfg.gamma * (1.0 - batch.done[i]) * q_next
            q = self.critics[i](torch.cat(obs_n + act_n, 1))[:, 0]  # eq. 3
            q_loss = ((q - y) ** 2).mean()
            self.critic_opts[i].zero_grad()
            q_loss.backward()
            self._clip(self.critics[i])
            self.critic_opts[i].step()
            logits = self.actors[i](obs_n[i])  # eq. 2
            act_in = list(act_n)
            act_in[i] = self._action(logits, noise_u[n, i] if noise_u is not None else None)
            q_pi = self.critics[i](torch.cat(obs_n + act_in, 1))[:, 0]
            p_loss = -q_pi.mean() + cfg.actor_reg * (logits ** 2).mean()
            self.actor_opts[i].zero_grad()
            p_loss.backward()
            self._clip(self.actors[i])
            self.actor_opts[i].step()
            out[f"q_loss_{i}"], out[f"p_loss_{i}"] = q_loss.item(), p_loss.item()
        with torch.no_grad():  # eq. 1, after all agents (as MADDPG.update)
            for online, target in zip(self.actors + self.critics, self.target_actors + self.target_critics):
                for p, pt in zip(online.parameters(), target.parameters()):
                    pt.mul_(1.0 - cfg.tau).add_(cfg.tau * p)
        out["q_loss"] = sum(out[f"q_loss_{i}"] for i in range(n)) / n
        out["p_loss"] = sum(out[f"p_loss_{i}"] for i in range(n)) / n
        return out
