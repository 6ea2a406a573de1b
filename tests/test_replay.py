"""Tests of hrc_core.replay: the circular replay memory and its minibatches (moved from
tests/test_agents.py with the classes)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from hrc_core.replay import Batch, ReplayMemory


def fill(memory: ReplayMemory, n: int) -> None:
    for i in range(n):
        mask = np.zeros(memory.n_actions, bool)
        mask[i % memory.n_actions] = True
        memory.add(np.full(memory.state_dim, i, np.float32), i % memory.n_actions, float(i),
                   np.full(memory.state_dim, i + 1, np.float32), mask, i % 2 == 0)


def test_memory_wraps_around():
    memory = ReplayMemory(5, 3, 4)
    fill(memory, 7)
    assert len(memory) == 5
    # 5 and 6 overwrote the two oldest (0 and 1); the order in the arrays is circular.
    assert memory.states[:, 0].tolist() == [5, 6, 2, 3, 4]
    assert memory.rewards.tolist() == [5, 6, 2, 3, 4]
    assert memory.next_states[:, 0].tolist() == [6, 7, 3, 4, 5]
    assert memory.dones.tolist() == [False, True, True, False, True]
    assert memory.next_masks[0].tolist() == [False, True, False, False]  # 5 % 4 == 1
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(50):
        seen |= set(memory.sample(5, rng).rewards.tolist())
    assert seen == {2.0, 3.0, 4.0, 5.0, 6.0}


def test_memory_samples_only_filled_entries_without_replacement():
    memory = ReplayMemory(10, 3, 4)
    fill(memory, 3)
    rng = np.random.default_rng(1)
    for _ in range(100):
        batch = memory.sample(3, rng)
        assert sorted(batch.rewards.tolist()) == [0.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="batch_size"):
        memory.sample(4, rng)


def test_batch_types_and_consistency():
    memory = ReplayMemory(10, 3, 4)
    fill(memory, 8)
    batch = memory.sample(6, np.random.default_rng(2))
    assert isinstance(batch, Batch) and all(torch.is_tensor(t) for t in batch)
    assert batch.states.shape == (6, 3) and batch.states.dtype == torch.float32
    assert batch.actions.shape == (6,) and batch.actions.dtype == torch.int64
    assert batch.rewards.dtype == torch.float32 and batch.next_states.shape == (6, 3)
    assert batch.next_masks.shape == (6, 4) and batch.next_masks.dtype == torch.bool
    assert batch.dones.dtype == torch.bool
    # Rows stay together: each row's fields belong to the same transition.
    i = batch.rewards.long()
    assert torch.equal(batch.states[:, 0].long(), i)
    assert torch.equal(batch.next_states[:, 0].long(), i + 1)
    assert torch.equal(batch.actions, i % 4)
    assert torch.equal(batch.dones, i % 2 == 0)


def test_memory_rejects_bad_action():
    memory = ReplayMemory(4, 2, 3)
    with pytest.raises(ValueError, match="action"):
        memory.add(np.zeros(2), 3, 0.0, np.zeros(2), np.ones(3, bool), False)


def test_sampling_is_reproducible_with_a_seed():
    memory = ReplayMemory(50, 3, 4)
    fill(memory, 40)
    a = [memory.sample(10, np.random.default_rng(7)) for _ in range(2)]
    assert all(torch.equal(x, y) for x, y in zip(*a))
    rng1, rng2 = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(5):
        assert torch.equal(memory.sample(10, rng1).rewards, memory.sample(10, rng2).rewards)
    other = memory.sample(10, np.random.default_rng(8))
    assert not torch.equal(a[0].rewards, other.rewards)
