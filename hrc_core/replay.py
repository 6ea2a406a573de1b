"""The replay memory of the DQN agents (:mod:`hrc_core.agents`): a circular buffer of transitions on
preallocated numpy arrays, and :class:`Batch`, a minibatch drawn from it as torch tensors.

A transition is ``(state, action, reward, next_state, next_mask, done, next_prior)``: float32 state
vectors, the index of the action taken, the boolean mask of the actions allowed in the next state, and
an optional known part of the next state's action values. Like the agents, it knows tensors, not
disassembly, and imports nothing else of the project; torch is imported where it is used.

Both names are re-exported by :mod:`hrc_core.agents`, their usual import path.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:  # torch is imported where it is used, so importing this module does not wait for it
    import torch

__all__ = ["Batch", "ReplayMemory"]


class Batch(NamedTuple):
    """A minibatch of transitions, one row per transition (torch tensors)."""

    states: torch.Tensor
    """float32, (B, state_dim)."""
    actions: torch.Tensor
    """int64, (B,)."""
    rewards: torch.Tensor
    """float32, (B,)."""
    next_states: torch.Tensor
    """float32, (B, state_dim)."""
    next_masks: torch.Tensor
    """bool, (B, n_actions): the actions allowed in the next state."""
    dones: torch.Tensor
    """bool, (B,)."""
    next_priors: torch.Tensor | None = None
    """float32, (B, n_actions): a known part of the next state's action values (see
    :meth:`hrc_core.agents.DQNAgent.act`); zeros, or None, when the agent has no prior."""


class ReplayMemory:
    """A circular replay memory on preallocated numpy arrays.

    Holds the last ``capacity`` transitions ``(state, action, reward,
    next_state, next_mask, done)``; once full, each new transition overwrites
    the oldest.
    """

    def __init__(self, capacity: int, state_dim: int, n_actions: int):
        for name, value in (("capacity", capacity), ("state_dim", state_dim),
                            ("n_actions", n_actions)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
        self.capacity = int(capacity)
        self.state_dim = int(state_dim)
        self.n_actions = int(n_actions)
        self.states = np.zeros((capacity, state_dim), np.float32)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.next_states = np.zeros((capacity, state_dim), np.float32)
        self.next_masks = np.zeros((capacity, n_actions), np.bool_)
        self.dones = np.zeros(capacity, np.bool_)
        self.next_priors = np.zeros((capacity, n_actions), np.float32)
        self._size = 0
        self._pos = 0  # where the next transition goes

    def __len__(self) -> int:
        return self._size

    def add(self, state, action: int, reward: float, next_state, next_mask, done: bool,
            next_prior=None) -> None:
        """Store one transition, overwriting the oldest when full."""
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action: expected 0 <= action < {self.n_actions}, got {action!r}")
        for name, value, shape in (("state", state, (self.state_dim,)),
                                   ("next_state", next_state, (self.state_dim,)),
                                   ("next_mask", next_mask, (self.n_actions,))):
            if np.shape(value) != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {np.shape(value)}")
        i = self._pos
        self.states[i] = state
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_states[i] = next_state
        self.next_masks[i] = next_mask
        self.dones[i] = done
        if next_prior is None:
            self.next_priors[i] = 0.0
        else:
            if np.shape(next_prior) != (self.n_actions,):
                raise ValueError(f"next_prior: expected shape ({self.n_actions},), got {np.shape(next_prior)}")
            self.next_priors[i] = next_prior
        self._pos = i + 1 if i + 1 < self.capacity else 0
        if self._size < self.capacity:
            self._size += 1

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        """``batch_size`` distinct indices of filled entries, drawn with ``rng``."""
        if not 1 <= batch_size <= self._size:
            raise ValueError(
                f"batch_size: expected 1 to {self._size} (transitions stored), got {batch_size!r}")
        return rng.choice(self._size, batch_size, replace=False)

    def sample_arrays(self, batch_size: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
        """As :meth:`sample`, as numpy arrays (copies), in :class:`Batch` order."""
        idx = self.sample_indices(batch_size, rng)
        return (self.states[idx], self.actions[idx], self.rewards[idx],
                self.next_states[idx], self.next_masks[idx], self.dones[idx], self.next_priors[idx])

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """``batch_size`` distinct stored transitions, uniformly at random.

        The draw uses only ``rng``, so a caller that seeds it gets the same
        batches again.
        """
        import torch
        return Batch(*(torch.from_numpy(a) for a in self.sample_arrays(batch_size, rng)))

    def state_dict(self) -> dict[str, Any]:
        """The filled part of the memory as tensors, plus its position."""
        import torch
        return {
            "capacity": self.capacity, "size": self._size, "pos": self._pos,
            "states": torch.from_numpy(self.states.copy()),
            "actions": torch.from_numpy(self.actions.copy()),
            "rewards": torch.from_numpy(self.rewards.copy()),
            "next_states": torch.from_numpy(self.next_states.copy()),
            "next_masks": torch.from_numpy(self.next_masks.copy()),
            "dones": torch.from_numpy(self.dones.copy()),
            "next_priors": torch.from_numpy(self.next_priors.copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` gave (same capacity and shapes)."""
        import torch
        if state["capacity"] != self.capacity:
            raise ValueError(f"capacity: saved {state['capacity']}, this memory {self.capacity}")
        for name in ("states", "actions", "rewards", "next_states", "next_masks", "dones", "next_priors"):
            if name not in state:
                continue
            mine = getattr(self, name)
            value = np.asarray(state[name].numpy() if torch.is_tensor(state[name]) else state[name])
            if value.shape != mine.shape:
                raise ValueError(f"{name}: saved shape {value.shape}, expected {mine.shape}")
            mine[...] = value
        self._size = int(state["size"])
        self._pos = int(state["pos"])
