"""MADDPG: the batched update equals the plain per-agent reference (ReferenceMADDPG, nn.Linear at the
true unpadded sizes, autograd, per-agent optimizers); init, noise order, determinism, exact resume."""

import math

import pytest
import torch
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

from replication.bench.update import synthetic_batch, update_flops
from replication.maddpg import MADDPG, MADDPGConfig, ReferenceMADDPG, critic_forward

OBS_DIMS = [40, 40, 40, 38, 38, 38, 38, 38]
A, B = 5, 64


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def _reference_weights(ref: ReferenceMADDPG, model: MADDPG):
    """The reference's weights, re-padded to the batched layout, per network."""
    out = {}
    rows = model._critic_rows[0, :, 0].bool()
    for net, mods in (("actor", ref.actors), ("critic", ref.critics),
                      ("target_actor", ref.target_actors), ("target_critic", ref.target_critics)):
        stacked = [torch.zeros_like(p) for p in getattr(model, net)]
        for i, m in enumerate(mods):
            for k, lin in enumerate((m[0], m[2], m[4])):
                w = lin.weight.detach().T
                if k == 0 and net.endswith("actor"):
                    stacked[0][i, : w.shape[0]] = w
                elif k == 0:
                    stacked[0][i, rows] = w
                else:
                    stacked[2 * k][i] = w
                stacked[2 * k + 1][i, 0] = lin.bias.detach()
        out[net] = stacked
    return out


@pytest.mark.parametrize("action_type", ["gumbel", "gaussian"])
def test_batched_matches_reference(action_type):
    """Four rounds, 8 agents, batch 64, same batches and noise: losses and all four networks agree.

    Tolerance rtol = atol = 1e-4. Both sides compute the same float32 arithmetic in a different
    order (batched matmuls over padded inputs vs nn.Linear at true sizes, hand-written vs autograd
    backward), which leaves gradients equal to ~1e-6 relative. Adam divides by sqrt(v), so in
    elements whose gradient is small the relative error passes into the step, whose size is lr = 1e-2;
    after 4 rounds the largest weight difference seen is ~3e-5, i.e. 0.3% of one Adam step.
    A wrong index or a missing term moves weights by ~lr = 1e-2 and losses by percents."""
    a_dim = A if action_type == "gumbel" else 2
    cfg = MADDPGConfig(batch_size=B, action_type=action_type)
    model = MADDPG(OBS_DIMS, a_dim, cfg, seed=3)
    ref = ReferenceMADDPG(model)
    gen = torch.Generator().manual_seed(7)
    n = len(OBS_DIMS)
    for _ in range(4):
        batch = synthetic_batch(OBS_DIMS, a_dim, B, gen)
        batch.done[:, ::7] = 1.0  # exercise (1 - done) in eq. 4
        noise = torch.rand((n + 1, n, B, a_dim), generator=gen)
        out_b = model.update(batch, None, noise_u=noise)
        out_r = ref.update(batch, noise)
        for key in out_r:
            assert out_b[key] == pytest.approx(out_r[key], rel=1e-4, abs=1e-4), key
    ref_w = _reference_weights(ref, model)
    for net, params in ref_w.items():
        for p_b, p_r in zip(getattr(model, net), params):
            torch.testing.assert_close(p_b, p_r, rtol=1e-4, atol=1e-4)
    # the update moved every network (so the comparison is not vacuous)
    fresh = MADDPG(OBS_DIMS, a_dim, cfg, seed=3)
    for net in ("actor", "critic", "target_actor", "target_critic"):
        assert (getattr(model, net)[0] - getattr(fresh, net)[0]).abs().max() > 1e-3


def test_padded_rows_stay_zero():
    model = MADDPG(OBS_DIMS, A, MADDPGConfig(batch_size=B), seed=0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(2):
        batch = synthetic_batch(OBS_DIMS, A, B, gen)
        batch.obs[:, :, 3:, 38:] = 1.0  # even nonzero padding must not leak in
        model.update(batch, gen)
    for i, d in enumerate(OBS_DIMS):
        assert torch.all(model.actor[0][i, d:] == 0)
        for net in (model.critic, model.target_critic):
            assert torch.all(net[0][:, i * 40 + d: (i + 1) * 40] == 0)


def test_init_glorot_true_fan_in():
    cfg = MADDPGConfig()
    model = MADDPG(OBS_DIMS, A, cfg, seed=0)
    for i, d in enumerate(OBS_DIMS):
        w = model.actor[0][i, :d]
        limit = math.sqrt(6 / (d + 64))
        assert w.abs().max() <= limit and w.abs().max() > 0.9 * limit
    c_in = sum(OBS_DIMS) + len(OBS_DIMS) * A
    assert model.critic[0].abs().max() <= math.sqrt(6 / (c_in + 64))
    assert all(torch.all(b == 0) for b in model.actor[1::2] + model.critic[1::2])
    # openai: targets are their own draw; "copy" starts them equal
    assert not torch.equal(model.actor[0], model.target_actor[0])
    copied = MADDPG(OBS_DIMS, A, MADDPGConfig(target_init="copy"), seed=0)
    assert all(torch.equal(p, q) for p, q in zip(copied.critic, copied.target_critic))


def test_bellman_target_with_done():
    """eq. 4 with done = 1 everywhere: y = r, so the critic loss is mean((Q - r)^2) before the step."""
    model = MADDPG(OBS_DIMS, A, MADDPGConfig(batch_size=B), seed=1)
    batch = synthetic_batch(OBS_DIMS, A, B, torch.Generator().manual_seed(1))
    batch.done.fill_(1.0)
    n, d = len(OBS_DIMS), 40
    q = critic_forward(model.critic, batch.obs.reshape(n, B, n * d), batch.act.reshape(n, B, n * A))[2]
    expected = ((q - batch.rew) ** 2).mean(dim=1)
    out = model.update(batch, torch.Generator().manual_seed(0))
    for i in range(n):
        assert out[f"q_loss_{i}"] == pytest.approx(expected[i].item(), rel=1e-5)


def test_noise_order_documented():
    """update(noise_gen) draws u = torch.rand((N + 1, N, B, A), generator=noise_gen) once."""
    cfg = MADDPGConfig(batch_size=B)
    m1, m2 = MADDPG(OBS_DIMS, A, cfg, 5), MADDPG(OBS_DIMS, A, cfg, 5)
    batch = synthetic_batch(OBS_DIMS, A, B, torch.Generator().manual_seed(2))
    m1.update(batch, torch.Generator().manual_seed(11))
    u = torch.rand((len(OBS_DIMS) + 1, len(OBS_DIMS), B, A), generator=torch.Generator().manual_seed(11))
    m2.update(batch, None, noise_u=u)
    assert all(torch.equal(m1.state_dict()[k], m2.state_dict()[k]) for k in m1.state_dict())


def test_act():
    model = MADDPG(OBS_DIMS, A, MADDPGConfig(), seed=0)
    obs = torch.randn(len(OBS_DIMS), 6, 40)
    greedy = model.act(obs, explore=False, noise_gen=None)
    assert greedy.shape == (8, 6, 5)
    torch.testing.assert_close(greedy.sum(-1), torch.ones(8, 6))
    s1 = model.act(obs, True, torch.Generator().manual_seed(4))
    s2 = model.act(obs, True, torch.Generator().manual_seed(4))
    assert torch.equal(s1, s2) and not torch.allclose(s1, greedy)
    # openai SoftCategoricalPd.sample: softmax(logits - log(-log(u)))
    u = torch.rand((8, 6, 5), generator=torch.Generator().manual_seed(4))
    lg = torch.log(greedy)  # log softmax = logits up to a per-row constant
    torch.testing.assert_close(s1, torch.softmax(lg - torch.log(-torch.log(u)), -1))


def _run(seed, rounds=3):
    cfg = MADDPGConfig(batch_size=B)
    model = MADDPG(OBS_DIMS, A, cfg, seed)
    gen = torch.Generator().manual_seed(100)
    noise = torch.Generator().manual_seed(seed + 1)
    for _ in range(rounds):
        model.update(synthetic_batch(OBS_DIMS, A, B, gen), noise)
    return model


def test_deterministic_per_seed():
    a, b, c = _run(0), _run(0), _run(1)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not torch.equal(sa["actor.W1"], sc["actor.W1"])


def test_state_dict_exact_resume_via_safetensors():
    cfg = MADDPGConfig(batch_size=B)
    gen = torch.Generator().manual_seed(9)
    batches = [synthetic_batch(OBS_DIMS, A, B, gen) for _ in range(4)]
    n = len(OBS_DIMS)
    noises = [torch.rand((n + 1, n, B, A), generator=gen) for _ in range(4)]
    straight = MADDPG(OBS_DIMS, A, cfg, 0)
    for bt, u in zip(batches, noises):
        straight.update(bt, None, u)
    first = MADDPG(OBS_DIMS, A, cfg, 0)
    for bt, u in zip(batches[:2], noises[:2]):
        first.update(bt, None, u)
    blob = st_save(first.state_dict())  # flat tensors only, as the checkpoint stores them
    resumed = MADDPG(OBS_DIMS, A, cfg, 123)
    resumed.load_state_dict(st_load(blob))
    for bt, u in zip(batches[2:], noises[2:]):
        resumed.update(bt, None, u)
    s1, s2 = straight.state_dict(), resumed.state_dict()
    assert set(s1) == set(s2) and any(k.startswith("adam.") for k in s1)
    assert all(torch.equal(s1[k], s2[k]) for k in s1)
    actors = straight.actor_state_dict()
    assert set(actors) == {f"actor.{k}" for k in ("W1", "b1", "W2", "b2", "W3", "b3")}
    assert actors["actor.W1"].shape == (8, 40, 64)


def test_update_flops_matches_design_estimate():
    """DESIGN section 7 / the benchmark: about 2.9-3.2 GFLOP per round at batch 1024 (3.14 with
    the padded observation size of 40)."""
    assert 2.8e9 < update_flops(OBS_DIMS, A, 1024) < 3.3e9
