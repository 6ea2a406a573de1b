"""Tests of hrc_core.agents: masks, targets, gradients, reproducibility, saving,
learning (the config is tested in tests/test_dqn_config.py, the replay memory in
tests/test_replay.py)."""
from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from hrc_core.agents import (Batch, DQNAgent, DQNConfig, ReplayMemory,
                             configure_blas_threads, configure_torch_threads)

DIM, N_ACTIONS = 12, 6


def small_config(**changes) -> DQNConfig:
    values = dict(hidden=(8, 8), batch_size=10, memory_size=30, learning_starts=10,
                  target_sync=7)
    values.update(changes)
    return DQNConfig(**values)


def random_transitions(n: int, seed: int, dim: int = DIM, n_actions: int = N_ACTIONS):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        mask = rng.random(n_actions) < 0.5
        mask[rng.integers(n_actions)] = True
        out.append((rng.random(dim, dtype=np.float32), int(rng.integers(n_actions)),
                    float(rng.normal(0, 5)), rng.random(dim, dtype=np.float32), mask,
                    i % 9 == 8))
    return out


def train(agent: DQNAgent, transitions) -> None:
    for t in transitions:
        agent.remember(*t)
        agent.maybe_update()


def rng_like(agent: DQNAgent) -> np.random.Generator:
    """A generator in the same state as the agent's own (through the public state_dict)."""
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = agent.state_dict()["rng"]
    return rng


def set_constant_q(agent: DQNAgent, values, network: str = "prediction") -> None:
    """Make ``network`` output ``values`` for every state: last layer zero, bias = values."""
    sd = agent.state_dict()
    last = 2 * len(agent.config.hidden)
    sd[network][f"{last}.weight"].zero_()
    sd[network][f"{last}.bias"].copy_(torch.tensor(values, dtype=torch.float32))
    agent.load_state_dict(sd)


def torch_loss(agent: DQNAgent, net: torch.nn.Module, batch: Batch) -> torch.Tensor:
    """The DQN loss written independently with torch, masked targets from the target net."""
    target_net = agent.to_torch("target")
    with torch.no_grad():
        q_next = target_net(batch.next_states).masked_fill(~batch.next_masks, -torch.inf)
        best = q_next.max(dim=1).values
        live = batch.next_masks.any(dim=1) & ~batch.dones
        y = batch.rewards + agent.config.gamma * torch.where(live, best, torch.zeros_like(best))
    q = net(batch.states).gather(1, batch.actions[:, None]).squeeze(1)
    if agent.config.loss == "huber":
        return torch.nn.functional.smooth_l1_loss(q, y)
    return torch.nn.functional.mse_loss(q, y)


# -- the module's names and the constructor ----------------------------------

def test_the_config_and_the_replay_memory_are_importable_from_agents():
    import hrc_core.agents as agents
    import hrc_core.dqn_config as dqn_config
    import hrc_core.replay as replay
    assert agents.DQNConfig is dqn_config.DQNConfig
    assert agents.ReplayMemory is replay.ReplayMemory and agents.Batch is replay.Batch
    assert {"Batch", "DQNConfig", "ReplayMemory"} <= set(agents.__all__)


def test_agent_constructor_validates():
    with pytest.raises(ValueError, match="state_dim"):
        DQNAgent(0, 3)
    with pytest.raises(ValueError, match="n_actions"):
        DQNAgent(3, 0)
    with pytest.raises(ValueError, match="seed"):
        DQNAgent(3, 3, seed=-1)
    with pytest.raises(ValueError, match="config"):
        DQNAgent(3, 3, config={"gamma": 0.1})  # type: ignore[arg-type]


# -- acting ------------------------------------------------------------------

def test_act_never_returns_a_masked_action():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=3)
    rng = np.random.default_rng(0)
    for _ in range(300):
        s = rng.normal(size=DIM).astype(np.float32)
        q = agent.q_values(s)
        mask = rng.random(N_ACTIONS) < 0.4
        mask[int(np.argmax(q))] = False      # the unmasked best is never allowed
        if not mask.any():
            mask[int(np.argmin(q))] = True
        a = agent.act(s, mask)
        assert mask[a]
        assert a == int(np.flatnonzero(mask)[np.argmax(q[mask])])


def test_act_breaks_ties_by_lowest_index():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=0)
    set_constant_q(agent, [1.0, 3.0, 2.0, 3.0, 3.0, 0.0])
    s = np.ones(DIM, np.float32)
    assert agent.act(s, np.ones(N_ACTIONS, bool)) == 1
    assert agent.act(s, np.array([1, 0, 1, 1, 1, 1], bool)) == 3
    set_constant_q(agent, [0.0] * N_ACTIONS)
    assert agent.act(s, np.array([0, 0, 1, 0, 1, 1], bool)) == 2


def test_act_with_very_negative_q_still_respects_mask():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=0)
    set_constant_q(agent, [5.0, -1e30, -1e30, 0.0, 0.0, 0.0])
    assert agent.act(np.zeros(DIM), np.array([0, 1, 1, 0, 0, 0], bool)) == 1


def test_act_rejects_empty_or_misshaped_mask():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=0)
    with pytest.raises(ValueError, match="no action"):
        agent.act(np.zeros(DIM), np.zeros(N_ACTIONS, bool))
    with pytest.raises(ValueError, match="mask"):
        agent.act(np.zeros(DIM), np.ones(N_ACTIONS + 1, bool))
    with pytest.raises(ValueError, match="state"):
        agent.q_values(np.zeros(DIM + 1))
    with pytest.raises(ValueError, match="network"):
        agent.q_values(np.zeros(DIM), network="targt")  # type: ignore[arg-type]


def test_q_values_single_and_batched_agree_with_torch():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(hidden=(5, 7, 3)), seed=4)
    states = np.random.default_rng(0).normal(size=(9, DIM)).astype(np.float32)
    batched = agent.q_values(states)
    assert batched.shape == (9, N_ACTIONS) and batched.dtype == np.float32
    singles = np.stack([agent.q_values(s) for s in states])
    np.testing.assert_allclose(singles, batched, rtol=1e-5, atol=1e-6)
    with torch.no_grad():
        ref = agent.to_torch()(torch.from_numpy(states)).numpy()
    np.testing.assert_allclose(batched, ref, rtol=1e-5, atol=1e-6)


# -- targets and gradients -------------------------------------------------------

def test_target_uses_max_over_allowed_next_actions_only():
    cfg = small_config(gamma=0.5)
    agent = DQNAgent(DIM, N_ACTIONS, cfg, seed=0)
    target_q = [0.0, 5.0, 1.0, 3.0, -2.0, 4.0]
    set_constant_q(agent, target_q, network="target")
    set_constant_q(agent, [100.0] * N_ACTIONS, network="prediction")  # must not be used
    next_masks = torch.tensor([
        [0, 0, 1, 1, 0, 0],   # allowed {2, 3}: max 3, the unmasked max would be 5
        [1, 1, 1, 1, 1, 1],   # all allowed: 5
        [0, 0, 0, 0, 1, 0],   # only a negative value: -2, not 0
        [0, 0, 1, 1, 0, 0],   # done: no bootstrap
        [0, 0, 0, 0, 0, 0],   # nothing allowed: treated as done
    ], dtype=torch.bool)
    batch = Batch(states=torch.zeros(5, DIM), actions=torch.zeros(5, dtype=torch.long),
                  rewards=torch.tensor([1.0, 1.0, 1.0, 2.0, 3.0]),
                  next_states=torch.randn(5, DIM, generator=torch.Generator().manual_seed(0)),
                  next_masks=next_masks,
                  dones=torch.tensor([False, False, False, True, False]))
    y = agent.targets(batch)
    np.testing.assert_allclose(y, [1 + 0.5 * 3, 1 + 0.5 * 5, 1 - 0.5 * 2, 2.0, 3.0], rtol=1e-6)
    assert np.isfinite(y).all()


@pytest.mark.parametrize("loss", ["huber", "mse"])
@pytest.mark.parametrize("hidden", [(8, 8), (5,), (6, 4, 3)])
def test_gradient_matches_torch_autograd(loss, hidden):
    agent = DQNAgent(DIM, N_ACTIONS, small_config(hidden=hidden, loss=loss, gamma=0.7), seed=5)
    train(agent, random_transitions(40, seed=1))   # weights move, target differs from pred
    batch = agent.memory.sample(10, np.random.default_rng(3))
    net = agent.to_torch()
    torch_loss(agent, net, batch).backward()
    ours = agent.gradients(batch)
    for name, p in net.named_parameters():
        torch.testing.assert_close(ours[name], p.grad, rtol=1e-4, atol=1e-6, msg=name)
    assert agent.last_loss == pytest.approx(torch_loss(agent, net, batch).item(), rel=1e-5)


@pytest.mark.parametrize("max_grad_norm", [None, 0.05])
def test_update_matches_torch_adam(max_grad_norm):
    cfg = small_config(lr=3e-3, max_grad_norm=max_grad_norm, target_sync=1000)
    agent = DQNAgent(DIM, N_ACTIONS, cfg, seed=6)
    for t in random_transitions(30, seed=2):
        agent.remember(*t)
    net = agent.to_torch()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    for _ in range(4):
        batch = agent.memory.sample(cfg.batch_size, rng_like(agent))
        opt.zero_grad()
        torch_loss(agent, net, batch).backward()
        if max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(net.parameters(), max_grad_norm)
        opt.step()
        agent.update()
        mine = agent.to_torch().state_dict()
        for name, p in net.state_dict().items():
            torch.testing.assert_close(mine[name], p, rtol=1e-4, atol=1e-6, msg=name)


def test_update_raises_before_enough_transitions():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=0)
    for t in random_transitions(5, seed=0):
        agent.remember(*t)
    with pytest.raises(ValueError, match="batch_size"):
        agent.update()


def test_maybe_update_schedule():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(learning_starts=12, train_every=3), seed=0)
    ran = []
    for i, t in enumerate(random_transitions(30, seed=0), start=1):
        agent.remember(*t)
        if agent.maybe_update():
            ran.append(i)
        assert not agent.maybe_update()  # no second update without a new transition
    assert ran == [12, 15, 18, 21, 24, 27, 30]
    assert agent.n_updates == 7 and agent.n_stored == 30


def test_target_sync_every_n_updates():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(target_sync=5), seed=0)
    for t in random_transitions(20, seed=0):
        agent.remember(*t)
    s = np.ones(DIM, np.float32)
    for k in range(1, 11):
        agent.update()
        same = np.array_equal(agent.q_values(s), agent.q_values(s, network="target"))
        assert same == (k % 5 == 0), k


# -- reproducibility and saving ---------------------------------------------

def test_two_trainings_with_one_seed_are_bit_identical():
    data = random_transitions(200, seed=11)
    a = DQNAgent(DIM, N_ACTIONS, small_config(), seed=42)
    b = DQNAgent(DIM, N_ACTIONS, small_config(), seed=42)
    torch.manual_seed(123)   # global state must not matter
    train(a, data)
    torch.manual_seed(999)
    np.random.seed(5)
    train(b, data)
    assert a.n_updates == b.n_updates > 150
    for net in ("prediction", "target"):
        sa, sb = a.state_dict()[net], b.state_dict()[net]
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    states = np.random.default_rng(0).random((20, DIM), dtype=np.float32)
    assert np.array_equal(a.q_values(states), b.q_values(states))
    c = DQNAgent(DIM, N_ACTIONS, small_config(), seed=43)
    train(c, data)
    assert not np.array_equal(a.q_values(states), c.q_values(states))


def test_global_random_state_is_untouched():
    torch_state, np_state = torch.get_rng_state(), np.random.get_state()
    py_state = random.getstate()
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=1)
    train(agent, random_transitions(40, seed=0))
    agent.act(np.zeros(DIM), np.ones(N_ACTIONS, bool))
    agent.to_torch()
    DQNAgent.from_state_dict(agent.state_dict())
    assert torch.equal(torch.get_rng_state(), torch_state)
    after = np.random.get_state()
    assert after[0] == np_state[0] and np.array_equal(after[1], np_state[1])
    assert random.getstate() == py_state


def test_state_dict_round_trip_through_torch_save(tmp_path):
    agent = DQNAgent(DIM, N_ACTIONS, small_config(hidden=(8, 4)), seed=8)
    data = random_transitions(120, seed=4)
    train(agent, data[:60])
    path = tmp_path / "agent.pt"
    torch.save(agent.state_dict(), path)
    restored = DQNAgent.from_state_dict(torch.load(path, weights_only=True))
    states = np.random.default_rng(1).random((15, DIM), dtype=np.float32)
    for net in ("prediction", "target"):
        assert np.array_equal(agent.q_values(states, net), restored.q_values(states, net))
    assert restored.config == agent.config
    assert (restored.n_stored, restored.n_updates) == (agent.n_stored, agent.n_updates)
    # Resuming is exact: memory, Adam moments, counters and RNG came along.
    train(agent, data[60:])
    train(restored, data[60:])
    assert np.array_equal(agent.q_values(states), restored.q_values(states))


def test_state_dict_keys_load_into_torch_sequential():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(hidden=(8, 4)), seed=8)
    net = torch.nn.Sequential(torch.nn.Linear(DIM, 8), torch.nn.ReLU(), torch.nn.Linear(8, 4),
                              torch.nn.ReLU(), torch.nn.Linear(4, N_ACTIONS))
    net.load_state_dict(agent.state_dict()["prediction"])
    s = np.random.default_rng(0).random((3, DIM), dtype=np.float32)
    with torch.no_grad():
        np.testing.assert_allclose(net(torch.from_numpy(s)).numpy(), agent.q_values(s),
                                   rtol=1e-5, atol=1e-6)


def test_load_state_dict_refuses_a_mismatched_agent():
    sd = DQNAgent(DIM, N_ACTIONS, small_config(), seed=0).state_dict()
    with pytest.raises(ValueError, match="state_dim"):
        DQNAgent(DIM + 1, N_ACTIONS, small_config()).load_state_dict(sd)
    with pytest.raises(ValueError, match="n_actions"):
        DQNAgent(DIM, N_ACTIONS + 1, small_config()).load_state_dict(sd)
    with pytest.raises(ValueError, match="hidden"):
        DQNAgent(DIM, N_ACTIONS, small_config(hidden=(4,))).load_state_dict(sd)
    with pytest.raises(ValueError, match="format"):
        DQNAgent(DIM, N_ACTIONS, small_config()).load_state_dict({"format": "x"})


# -- learning ----------------------------------------------------------------

@pytest.mark.parametrize("config", [DQNConfig(), DQNConfig.thesis()], ids=["default", "thesis"])
def test_agent_learns_a_bandit(config):
    """Reward 1 for action 2, 0 otherwise, episodes of one step: act() must pick 2."""
    dim, n_actions = 8, 5
    agent = DQNAgent(dim, n_actions, config, seed=0)
    rng = np.random.default_rng(0)
    all_allowed = np.ones(n_actions, bool)
    while agent.n_updates < 400:
        s = rng.random(dim, dtype=np.float32)
        a = int(rng.integers(n_actions))
        agent.remember(s, a, float(a == 2), s, all_allowed, True)
        agent.maybe_update()
    states = rng.random((20, dim), dtype=np.float32)
    assert [agent.act(s, all_allowed) for s in states] == [2] * 20
    q = agent.q_values(states)
    assert q[:, 2].mean() == pytest.approx(1.0, abs=0.15)
    assert np.delete(q, 2, axis=1).mean() == pytest.approx(0.0, abs=0.15)
    # With 2 masked out, it still picks an allowed action.
    no_two = all_allowed.copy()
    no_two[2] = False
    assert all(agent.act(s, no_two) != 2 for s in states)


def test_agent_learns_discounted_two_step_values():
    """s0 -a0-> s1 (r=0), s1 -a1-> end (r=1): Q(s0, a0) -> gamma, with s1's mask {1}."""
    cfg = DQNConfig(hidden=(16, 16), gamma=0.5, lr=3e-3, target_sync=20)
    agent = DQNAgent(2, 2, cfg, seed=1)
    s0, s1 = np.array([1, 0], np.float32), np.array([0, 1], np.float32)
    only0, only1 = np.array([True, False]), np.array([False, True])
    while agent.n_updates < 1500:
        agent.remember(s0, 0, 0.0, s1, only1, False)
        agent.maybe_update()
        agent.remember(s1, 1, 1.0, s1, only0, True)
        agent.maybe_update()
    assert agent.q_values(s0)[0] == pytest.approx(0.5, abs=0.1)
    assert agent.q_values(s1)[1] == pytest.approx(1.0, abs=0.1)


# -- threads -------------------------------------------------------------------

def test_configure_torch_threads():
    before = torch.get_num_threads()
    try:
        configure_torch_threads(1)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    with pytest.raises(ValueError, match="n"):
        configure_torch_threads(0)


def test_configure_blas_threads_limits_numpys_blas():
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    with threadpool_limits(limits=2, user_api="blas"):   # put back as it was afterwards
        assert blas_threads() == {2}
        configure_blas_threads(1)
        assert blas_threads() == {1}
    with pytest.raises(ValueError, match="n"):
        configure_blas_threads(0)


def test_an_all_terminal_batch_never_reads_the_next_states():
    """The look-ahead stores terminal transitions only: the update must not copy what it never reads."""
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=1)
    twin = DQNAgent(DIM, N_ACTIONS, small_config(), seed=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = rng.random(DIM, dtype=np.float32)
        a, r = int(rng.integers(N_ACTIONS)), float(rng.normal())
        agent.remember(s, a, r, s, np.zeros(N_ACTIONS, bool), True)
        twin.remember(s, a, r, s, np.zeros(N_ACTIONS, bool), True)
    class Unread:
        def __getitem__(self, index):
            raise AssertionError("read (copied) although every transition of the batch is terminal")

    agent.memory.next_states = agent.memory.next_masks = agent.memory.next_priors = Unread()
    for _ in range(5):
        agent.update()
        twin.update()
    assert np.array_equal(agent.snapshot()[0], twin.snapshot()[0])
    assert np.isfinite(agent.snapshot()[0]).all()


def test_adam_flushes_subnormal_moments_to_zero():
    """Rows that stop getting gradient decay their moments into subnormals, whose arithmetic is
    slow; they are flushed to zero and the weights still move as torch's Adam moves them."""
    agent = DQNAgent(DIM, N_ACTIONS, small_config(), seed=0)
    for t in random_transitions(30, seed=3):
        agent.remember(*t)
    agent.update()
    tiny = np.finfo(np.float32).tiny
    agent._adam_m[:5] = tiny / 4                    # subnormal
    agent._adam_v[:5] = tiny / 8
    agent.update()
    m, v = agent._adam_m, agent._adam_v
    assert not ((m != 0) & (np.abs(m) < tiny)).any() and not ((v != 0) & (v < tiny)).any()


def test_prior_is_added_when_acting_and_in_the_target_max():
    agent = DQNAgent(DIM, N_ACTIONS, small_config(gamma=0.5), seed=0)
    set_constant_q(agent, [1.0, 2.0, 3.0, 0.0][:N_ACTIONS] + [0.0] * (N_ACTIONS - 4), "prediction")
    set_constant_q(agent, [1.0, 2.0, 3.0, 0.0][:N_ACTIONS] + [0.0] * (N_ACTIONS - 4), "target")
    s = np.zeros(DIM, np.float32)
    mask = np.zeros(N_ACTIONS, bool)
    mask[:3] = True
    assert agent.act(s, mask) == 2
    prior = np.zeros(N_ACTIONS, np.float32)
    prior[0] = 5.0
    assert agent.act(s, mask, prior) == 0            # 1 + 5 beats 3
    memory = ReplayMemory(5, DIM, N_ACTIONS)
    memory.add(s, 1, 1.0, s, mask, False, prior)
    memory.add(s, 1, 1.0, s, mask, False)
    batch = memory.sample(2, np.random.default_rng(0))
    y = sorted(agent.targets(batch).tolist())
    assert y == pytest.approx([1.0 + 0.5 * 3.0, 1.0 + 0.5 * 6.0])   # max(Q) = 3; max(Q + prior) = 6


def test_snapshot_and_restore_put_the_weights_back():
    agent = DQNAgent(6, 3, DQNConfig(batch_size=4, memory_size=8, learning_starts=4), seed=3)
    x = np.ones(6, np.float32)
    before = agent.q_values(x).copy()
    before_target = agent.q_values(x, "target").copy()
    snap = agent.snapshot()
    rng = np.random.default_rng(0)
    for _ in range(12):
        s = rng.random(6).astype(np.float32)
        agent.remember(s, 1, 5.0, s, np.ones(3, bool), True)
        agent.maybe_update()
    assert not np.allclose(agent.q_values(x), before)
    agent.restore(snap)
    assert np.array_equal(agent.q_values(x), before)
    assert np.array_equal(agent.q_values(x, "target"), before_target)
    with pytest.raises(ValueError, match="snapshot"):
        agent.restore((np.zeros(2, np.float32), np.zeros(2, np.float32)))
