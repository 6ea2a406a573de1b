"""The settings of one DQN agent (:class:`DQNConfig`), checked when it is made.

The defaults are the project's; :meth:`DQNConfig.thesis` gives the thesis's (§7.6). Each field's
docstring gives its reason (the figures behind them are in ``docs/training.md``). The values become
plain Python numbers, so that :meth:`hrc_core.agents.DQNAgent.state_dict` (which holds the config as a
dict) stays loadable with ``torch.load(..., weights_only=True)``. Like the agents, it imports nothing
else of the project.

:class:`DQNConfig` is re-exported by :mod:`hrc_core.agents`, its usual import path.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

__all__ = ["DQNConfig"]


@dataclass(frozen=True)
class DQNConfig:
    """Settings of one DQN agent. The defaults are the project's.

    :meth:`thesis` gives the values of the thesis (§7.6) where it states them.
    """

    hidden: tuple[int, ...] = (8, 8)
    """Widths of the hidden layers of the MLP, input to output, ReLU between;
    ``()`` gives a linear Q-function.

    ``(8, 8)`` is the thesis's "two layers of eight", and it stays the
    default: on the synthetic masked task of ``benchmarks/agents_speed.py
    --quality`` wider layers plan no better after 300 episodes (figures in
    ``docs/training.md``)."""

    gamma: float = 0.1
    """Discount factor in [0, 1] (thesis 0.1)."""

    lr: float = 3e-3
    """Adam learning rate. The thesis's alpha = 0.2 is a tabular rate, not an
    optimiser's. On the quality benchmark 3e-3 ends ahead of Adam's usual
    1e-3 and of 1e-2 after 300 episodes with (8, 8) (figures in
    ``docs/training.md``). Adam's betas and eps are torch's defaults."""

    batch_size: int = 50
    """Transitions per gradient step, drawn without replacement (thesis 50)."""

    memory_size: int = 100
    """Capacity of the circular replay memory (thesis 100)."""

    target_sync: int = 50
    """Copy the prediction network into the target network every this many
    updates (thesis 50)."""

    train_every: int = 1
    """One gradient update every this many transitions stored, once
    ``learning_starts`` is reached. 1 is the thesis's one update per decision.
    On the quality benchmark 2 and 4 learn worse, so speed is not bought with
    learning (figures in ``docs/training.md``)."""

    learning_starts: int = 50
    """Transitions stored before the first update; at least ``batch_size``
    because minibatches are drawn without replacement."""

    loss: Literal["huber", "mse"] = "huber"
    """``"huber"`` (smooth L1 with delta 1, as Stable-Baselines3) or ``"mse"``
    (squared error, as CleanRL). Huber bounds each transition's pull, which
    suits rewards of -20 to +25; the quality benchmark finds the two alike."""

    max_grad_norm: float | None = 10.0
    """Clip the gradient to this global L2 norm before the Adam step
    (as ``torch.nn.utils.clip_grad_norm_``); ``None`` for no clipping. A
    guard against a rare large step: with the Huber loss it did not bind in
    the quality benchmark."""
    zero_output: bool = False
    """Start the output layer at zero, so that the network's Q-values start at 0
    everywhere. With an action prior (see :meth:`hrc_core.agents.DQNAgent.act`) the agent then
    starts as the prior's greedy policy and learns only what the prior misses."""

    def __post_init__(self) -> None:
        def fail(field: str, expected: str) -> None:
            raise ValueError(
                f"DQNConfig.{field}: expected {expected}, got {getattr(self, field)!r}")

        def is_int(v: Any) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))

        def is_real(v: Any) -> bool:
            return (isinstance(v, (int, float, np.integer, np.floating))
                    and not isinstance(v, (bool, np.bool_)) and math.isfinite(v))

        hidden = tuple(self.hidden) if isinstance(self.hidden, list) else self.hidden
        if not isinstance(hidden, tuple) or not all(is_int(h) and h >= 1 for h in hidden):
            fail("hidden", "a tuple of integers >= 1, e.g. (8, 8)")
        object.__setattr__(self, "hidden", tuple(int(h) for h in hidden))
        if not is_real(self.gamma) or not 0.0 <= self.gamma <= 1.0:
            fail("gamma", "a number in [0, 1]")
        if not is_real(self.lr) or self.lr <= 0:
            fail("lr", "a number > 0")
        for field in ("batch_size", "memory_size", "target_sync", "train_every",
                      "learning_starts"):
            value = getattr(self, field)
            if not is_int(value) or value < 1:
                fail(field, "an integer >= 1")
        if self.batch_size > self.memory_size:
            fail("batch_size", f"at most memory_size ({self.memory_size})")
        if self.learning_starts < self.batch_size:
            fail("learning_starts", f"at least batch_size ({self.batch_size})")
        if self.loss not in ("huber", "mse"):
            fail("loss", "'huber' or 'mse'")
        if self.max_grad_norm is not None and (
                not is_real(self.max_grad_norm) or self.max_grad_norm <= 0):
            fail("max_grad_norm", "a number > 0 or None")
        # Plain Python numbers, so that state_dict() stays loadable with weights_only.
        for field in ("gamma", "lr") + (("max_grad_norm",) if self.max_grad_norm is not None
                                        else ()):
            object.__setattr__(self, field, float(getattr(self, field)))
        for field in ("batch_size", "memory_size", "target_sync", "train_every",
                      "learning_starts"):
            object.__setattr__(self, field, int(getattr(self, field)))
        object.__setattr__(self, "loss", str(self.loss))

    @classmethod
    def thesis(cls, **changes: Any) -> "DQNConfig":
        """The thesis's settings (§7.6): two layers of eight, gamma 0.1,
        batch 50, memory 100, target sync 50, one update per decision.

        What the thesis does not fix is filled in plainly: squared error, no
        gradient clipping, training from the first full batch, and the
        project's Adam rate (the thesis's alpha = 0.2 is not an optimiser's).
        ``changes`` override fields, e.g. ``DQNConfig.thesis(gamma=0.9)``.
        """
        values: dict[str, Any] = dict(hidden=(8, 8), gamma=0.1, batch_size=50,
                                      memory_size=100, target_sync=50, train_every=1,
                                      learning_starts=50, loss="mse", max_grad_norm=None)
        values.update(changes)
        return cls(**values)
