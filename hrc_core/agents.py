"""Deep Q-learning agents: replay memory, prediction and target MLPs (§4 of the SPEC).

This module knows tensors, not disassembly. An agent takes state vectors,
boolean masks of the actions allowed in a state, and rewards; what a state or
an action means is the caller's business. It imports nothing else of the
project but its two parts, both re-exported here: the settings
(:class:`DQNConfig`, in :mod:`hrc_core.dqn_config`) and the replay memory
(:class:`ReplayMemory` and its minibatch :class:`Batch`, in :mod:`hrc_core.replay`).

The algorithm is the DQN of the thesis (§7.5) and of CleanRL's ``dqn.py``:

    target   y = r + gamma * (1 - done) * max_{a' allowed in s'} Q_target(s', a')
    loss       L = mean(huber(Q(s, a) - y))          (or the squared error)
    step       one Adam step on the prediction network, gradient clipped by norm
    sync       target <- prediction every ``target_sync`` updates

A next state with no allowed action counts as terminal.

How it runs. The networks are small (140 inputs, two layers of eight, 35
outputs in the thesis), so a step costs far more in framework overhead than
in arithmetic: ``benchmarks/agents_speed.py`` times a plain torch loop, the
same algorithm done carefully in torch, and this agent (figures in
``docs/training.md``, "Speed"). So the hot path (acting,
sampling, the gradient, Adam) runs on the agent's own float32 numpy arrays;
the backward pass is checked against torch autograd and the Adam step against
``torch.optim.Adam`` in ``tests/test_agents.py``. Torch is the exchange
format: :class:`Batch` holds torch tensors, :meth:`DQNAgent.state_dict` gives
tensors keyed like an ``nn.Sequential`` of ``nn.Linear``/``nn.ReLU`` (so
:meth:`DQNAgent.to_torch` can rebuild the network), and ``torch.save`` /
``torch.load`` store a trained agent.

Reproducibility. An agent draws all of its randomness from its own
generators: the initial weights from a ``torch.Generator`` and the minibatch
indices from a ``numpy.random.Generator``, both seeded with the ``seed`` given
to the constructor. Nothing global is seeded or read, so two agents built with
one seed and fed the same transitions hold bit-identical weights (on one
machine, with one BLAS thread setting).
"""
from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .dqn_config import DQNConfig
from .replay import Batch, ReplayMemory

if TYPE_CHECKING:  # torch is imported where it is used, so importing this module does not wait for it
    import torch

__all__ = [
    "Batch",
    "DQNAgent",
    "DQNConfig",
    "ReplayMemory",
    "configure_blas_threads",
    "configure_torch_threads",
]

# torch.optim.Adam's defaults, used as they are.
_ADAM_BETAS = (0.9, 0.999)
_ADAM_EPS = 1e-8
_STATE_FORMAT = "hrc_core.agents.DQNAgent/1"
Network = Literal["prediction", "target"]


def configure_torch_threads(n: int = 1) -> None:
    """Set torch's intra-op thread count to ``n`` (a process-wide setting).

    The agents never call this; it is the caller's choice, made once at start
    up. One thread is the better choice for this project's workloads: the
    tensors are tiny, so waking a thread pool costs more than it saves
    (``benchmarks/agents_speed.py`` shows the plain torch reference loop no
    faster with two threads than with one), and on a 2-core machine several
    trainings in parallel processes would otherwise oversubscribe the cores.
    The agents' own hot path runs on numpy and does not depend on it.
    """
    import torch
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    torch.set_num_threads(n)


_FLT_MIN = np.float32(np.finfo(np.float32).tiny)  # the smallest normal float32


def configure_blas_threads(n: int = 1) -> None:
    """Set numpy's BLAS (OpenBLAS here) to ``n`` threads, process-wide, with threadpoolctl.

    ``configure_torch_threads`` does not reach numpy's own BLAS, which starts
    its threads for the first layer's products once a state has a few
    thousand entries (about 1,000 components): there the threads cost more
    than they give (``benchmarks/scale.py``). :func:`hrc_core.training.train`
    calls this with 1, as it does ``configure_torch_threads``.
    """
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    from threadpoolctl import ThreadpoolController
    # a new controller each time (0.2 ms): a BLAS loaded since the last call (scipy's, torch's) is
    # limited too
    ThreadpoolController().limit(limits=n, user_api="blas")


class DQNAgent:
    """A DQN agent: prediction and target MLPs, replay memory, Adam.

    ``state_dim`` inputs, ``n_actions`` outputs (one Q-value per action).
    Typical use, once per decision::

        a = agent.act(state, mask)
        ...                              # the environment plays a
        agent.remember(state, a, reward, next_state, next_mask, done)
        agent.maybe_update()
    """

    def __init__(self, state_dim: int, n_actions: int, config: DQNConfig | None = None,
                 seed: int = 0):
        import torch
        for name, value in (("state_dim", state_dim), ("n_actions", n_actions)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        config = DQNConfig() if config is None else config
        if not isinstance(config, DQNConfig):
            raise ValueError(f"config: expected a DQNConfig, got {type(config).__name__}")
        self.state_dim = int(state_dim)
        self.n_actions = int(n_actions)
        self.seed = int(seed)
        self.config = config
        self._build(config)
        self._init_weights(torch.Generator().manual_seed(self.seed))
        self._rng = np.random.default_rng(self.seed)
        self.memory = ReplayMemory(config.memory_size, self.state_dim, self.n_actions)
        self.n_stored = 0
        """Transitions given to :meth:`remember` so far."""
        self.n_updates = 0
        """Gradient updates done so far."""
        self._next_update_at = config.learning_starts
        self._last_td: np.ndarray | None = None

    # -- parameters -------------------------------------------------------

    def _build(self, config: DQNConfig) -> None:
        """Allocate the flat parameter, gradient and Adam buffers and their views."""
        sizes = (self.state_dim, *config.hidden, self.n_actions)
        self._layer_shapes = [((i, o), (o,)) for i, o in zip(sizes[:-1], sizes[1:])]
        n = sum(i * o + o for (i, o), _ in self._layer_shapes)
        self._theta = np.zeros(n, np.float32)         # prediction network
        self._theta_target = np.zeros(n, np.float32)  # target network
        self._grad = np.zeros(n, np.float32)
        self._adam_m = np.zeros(n, np.float32)
        self._adam_v = np.zeros(n, np.float32)
        self._adam_tmp = np.zeros(n, np.float32)
        self._adam_step = 0
        self._params = self._views(self._theta)
        self._params_target = self._views(self._theta_target)
        self._grads = self._views(self._grad)

    def _views(self, flat: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(W, b) per layer as views of ``flat``; W is (in, out): y = x @ W + b."""
        out, k = [], 0
        for (i, o), _ in self._layer_shapes:
            w = flat[k:k + i * o].reshape(i, o)
            k += i * o
            b = flat[k:k + o]
            k += o
            out.append((w, b))
        return out

    def _init_weights(self, gen: torch.Generator) -> None:
        """nn.Linear's default: W and b uniform in +-1/sqrt(fan_in), from ``gen``."""
        import torch
        for w, b in self._params:
            bound = 1.0 / math.sqrt(w.shape[0])
            wt = torch.empty(w.shape[1], w.shape[0]).uniform_(-bound, bound, generator=gen)
            w[...] = wt.numpy().T
            b[...] = torch.empty(b.shape[0]).uniform_(-bound, bound, generator=gen).numpy()
        if self.config.zero_output:
            w, b = self._params[-1]
            w[...] = 0.0
            b[...] = 0.0
        np.copyto(self._theta_target, self._theta)

    # -- forward ----------------------------------------------------------

    @staticmethod
    def _forward(params, x: np.ndarray, keep: list | None = None) -> np.ndarray:
        """The MLP on ``x`` (1-D or 2-D float32). ``keep`` collects each layer's output."""
        last = len(params) - 1
        for k, (w, b) in enumerate(params):
            x = x @ w
            x += b
            if k < last:
                np.maximum(x, 0.0, out=x)
            if keep is not None:
                keep.append(x)
        return x

    def _network(self, network: str):
        if network == "prediction":
            return self._params
        if network == "target":
            return self._params_target
        raise ValueError(f"network: expected 'prediction' or 'target', got {network!r}")

    def q_values(self, state, network: Network = "prediction") -> np.ndarray:
        """Q-values of one state (shape (n_actions,)) or of a batch (B, n_actions)."""
        x = np.asarray(state, dtype=np.float32)
        if x.shape[-1:] != (self.state_dim,) or x.ndim > 2:
            raise ValueError(f"state: expected shape ({self.state_dim},) or (B, {self.state_dim}),"
                             f" got {x.shape}")
        return self._forward(self._network(network), x)

    def act(self, state, mask, prior=None) -> int:
        """The allowed action of highest Q-value; ties go to the lowest index.

        ``mask`` is a boolean vector of length ``n_actions``, True where the
        action is allowed. Disallowed actions get -inf, so one is never
        returned; a mask with no allowed action raises ``ValueError``.
        ``prior`` (optional, length ``n_actions``) is a known part of each
        action's value added to the network's output: the network then learns
        only the rest. Give the same prior of the next state to
        :meth:`remember` as ``next_prior``, and store ``reward - prior[action]``
        as the reward, so that ``prior + Q`` satisfies the Bellman equation.
        """
        mask = np.asarray(mask, dtype=np.bool_)
        if mask.shape != (self.n_actions,):
            raise ValueError(f"mask: expected shape ({self.n_actions},), got {mask.shape}")
        if not mask.any():
            raise ValueError("mask: no action is allowed")
        q = self.q_values(state)
        if prior is not None:
            q = q + np.asarray(prior, np.float32)
        return int(np.argmax(np.where(mask, q, -np.inf)))

    # -- learning ---------------------------------------------------------

    def remember(self, state, action: int, reward: float, next_state, next_mask,
                 done: bool, next_prior=None) -> None:
        """Store one transition in the replay memory (``next_prior``: see :meth:`act`)."""
        self.memory.add(state, action, reward, next_state, next_mask, done, next_prior)
        self.n_stored += 1

    def maybe_update(self) -> bool:
        """Run :meth:`update` if one is due; True when it ran.

        The first update comes when ``learning_starts`` transitions are
        stored, then one every ``train_every`` transitions. Calling it twice
        without a new transition in between does not update twice.
        """
        if self.n_stored < self._next_update_at:
            return False
        self._next_update_at = self.n_stored + self.config.train_every
        self.update()
        return True

    def _targets(self, rewards, next_states, next_masks, dones, next_priors=None) -> np.ndarray:
        if dones.all():                      # every transition terminal: y = r, no forward pass needed
            return rewards.astype(np.float32, copy=True)
        q_next = self._forward(self._params_target, next_states)
        if next_priors is not None:
            q_next += next_priors
        q_next = np.where(next_masks, q_next, -np.inf).max(axis=1)
        # No allowed action in s' is terminal; this also keeps -inf out of y.
        live = next_masks.any(axis=1) & ~dones
        return rewards + np.float32(self.config.gamma) * np.where(live, q_next, np.float32(0.0))

    def targets(self, batch: Batch) -> np.ndarray:
        """The TD targets y of a batch (float32, (B,)), from the target network."""
        _, _, r, s2, m2, d = (t.numpy() for t in batch[:6])
        p2 = batch.next_priors.numpy() if batch.next_priors is not None else None
        return self._targets(r, s2, m2, d, p2)

    def _backward(self, states, actions, rewards, next_states, next_masks, dones,
                  next_priors=None) -> None:
        """Fill ``self._grad`` with the gradient of the loss on one batch."""
        y = self._targets(rewards, next_states, next_masks, dones, next_priors)
        acts: list[np.ndarray] = []
        q = self._forward(self._params, states, keep=acts)
        rows = np.arange(states.shape[0])
        td = q[rows, actions] - y
        self._last_td = td
        n = np.float32(states.shape[0])
        if self.config.loss == "huber":
            g = np.clip(td, -1.0, 1.0) / n
        else:
            g = td * (np.float32(2.0) / n)
        dz = np.zeros_like(q)
        dz[rows, actions] = g
        for k in range(len(self._params) - 1, -1, -1):
            w, _ = self._params[k]
            gw, gb = self._grads[k]
            x = acts[k - 1] if k > 0 else states
            np.matmul(x.T, dz, out=gw)
            dz.sum(axis=0, out=gb)
            if k > 0:
                dz = dz @ w.T
                dz *= acts[k - 1] > 0

    def _adam_step_(self) -> None:
        """Clip the gradient, then one Adam step (as torch.optim.Adam) on the prediction net."""
        g = self._grad
        if self.config.max_grad_norm is not None:
            norm = math.sqrt(float(np.dot(g, g)))
            coef = self.config.max_grad_norm / (norm + 1e-6)
            if coef < 1.0:
                g *= np.float32(coef)
        b1, b2 = _ADAM_BETAS
        self._adam_step += 1
        t = self._adam_step
        m, v, tmp = self._adam_m, self._adam_v, self._adam_tmp
        m *= np.float32(b1)
        np.multiply(g, np.float32(1.0 - b1), out=tmp)
        m += tmp
        v *= np.float32(b2)
        np.multiply(g, g, out=tmp)
        tmp *= np.float32(1.0 - b2)
        v += tmp
        # Flush the moments' subnormal floats to zero, as hardware flush-to-zero does: the first
        # layer's rows of removed components get no gradient, their moments decay into subnormals,
        # and subnormal arithmetic made this step 5-10 times slower at 1,000 components. A step
        # from a subnormal moment is below float32's resolution of any weight it could move.
        np.abs(m, out=tmp)
        np.putmask(m, tmp < _FLT_MIN, np.float32(0.0))
        np.putmask(v, v < _FLT_MIN, np.float32(0.0))
        step_size = self.config.lr / (1.0 - b1 ** t)
        np.sqrt(v, out=tmp)
        tmp *= np.float32(1.0 / math.sqrt(1.0 - b2 ** t))
        tmp += np.float32(_ADAM_EPS)
        np.divide(m, tmp, out=tmp)
        tmp *= np.float32(step_size)
        self._theta -= tmp

    def update(self) -> None:
        """One gradient step on a batch sampled from memory; sync the target when due.

        Raises ``ValueError`` while the memory holds fewer than
        ``batch_size`` transitions. The loss of the step is :attr:`last_loss`.
        """
        mem = self.memory
        idx = mem.sample_indices(self.config.batch_size, self._rng)
        dones = mem.dones[idx]
        if dones.all():      # every target is r: the next states, masks and priors are never read
            self._backward(mem.states[idx], mem.actions[idx], mem.rewards[idx], None, None, dones)
        else:
            self._backward(mem.states[idx], mem.actions[idx], mem.rewards[idx], mem.next_states[idx],
                           mem.next_masks[idx], dones, mem.next_priors[idx])
        self._adam_step_()
        self.n_updates += 1
        if self.n_updates % self.config.target_sync == 0:
            self.sync_target()

    def snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the prediction and target weights, for :meth:`restore`."""
        return self._theta.copy(), self._theta_target.copy()

    def restore(self, snapshot: tuple[np.ndarray, np.ndarray]) -> None:
        """Put back the weights of a :meth:`snapshot` (memory, Adam and counters stay)."""
        theta, target = snapshot
        if theta.shape != self._theta.shape or target.shape != self._theta_target.shape:
            raise ValueError(f"snapshot: expected {self._theta.shape[0]} weights, got {theta.shape[0]}")
        np.copyto(self._theta, theta)
        np.copyto(self._theta_target, target)

    def sync_target(self) -> None:
        """Copy the prediction network into the target network."""
        np.copyto(self._theta_target, self._theta)

    @property
    def last_loss(self) -> float | None:
        """The loss of the last update's batch (before its step), or None before any."""
        if self._last_td is None:
            return None
        d = self._last_td.astype(np.float64)
        if self.config.loss == "huber":
            a = np.abs(d)
            return float(np.mean(np.where(a < 1.0, 0.5 * d * d, a - 0.5)))
        return float(np.mean(d * d))

    def gradients(self, batch: Batch) -> dict[str, torch.Tensor]:
        """The loss gradient on ``batch`` w.r.t. the prediction net, keyed as :meth:`to_torch`.

        For checks and diagnostics; changes nothing but :attr:`last_loss`.
        """
        self._backward(*(None if t is None else t.numpy() for t in batch))
        return self._torch_params(self._grads)

    # -- torch interop, saving and loading ---------------------------------

    def _torch_params(self, views) -> dict[str, torch.Tensor]:
        """Copies as ``nn.Sequential`` keys: layer k is module 2k, weight (out, in)."""
        import torch
        out = {}
        for k, (w, b) in enumerate(views):
            out[f"{2 * k}.weight"] = torch.from_numpy(np.ascontiguousarray(w.T))
            out[f"{2 * k}.bias"] = torch.from_numpy(b.copy())
        return out

    def to_torch(self, network: Network = "prediction") -> torch.nn.Sequential:
        """A ``torch.nn.Sequential`` (Linear, ReLU, ..., Linear) holding a copy of a network."""
        import torch
        sizes = (self.state_dim, *self.config.hidden, self.n_actions)
        layers: list[torch.nn.Module] = []
        for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
            layers.append(torch.nn.Linear(i, o, device="meta"))
            if k < len(sizes) - 2:
                layers.append(torch.nn.ReLU())
        module = torch.nn.Sequential(*layers)
        views = self._network(network)
        module.load_state_dict(self._torch_params(views), assign=True)
        return module

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: weights, Adam moments, memory, counters, RNG.

        Plain dicts of tensors, numbers and strings, fit for ``torch.save``
        and for ``torch.load(..., weights_only=True)``.
        """
        import torch
        return {
            "format": _STATE_FORMAT,
            "config": dataclasses.asdict(self.config),
            "state_dim": self.state_dim,
            "n_actions": self.n_actions,
            "seed": self.seed,
            "prediction": self._torch_params(self._params),
            "target": self._torch_params(self._params_target),
            "optimizer": {"step": self._adam_step,
                          "exp_avg": torch.from_numpy(self._adam_m.copy()),
                          "exp_avg_sq": torch.from_numpy(self._adam_v.copy())},
            "counters": {"n_stored": self.n_stored, "n_updates": self.n_updates,
                         "next_update_at": self._next_update_at},
            "memory": self.memory.state_dict(),
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` gave; the agent takes the saved config.

        Raises ``ValueError`` when the saved networks do not fit this agent's
        ``state_dim``, ``n_actions`` or hidden layers.
        """
        if state.get("format") != _STATE_FORMAT:
            raise ValueError(f"format: expected {_STATE_FORMAT!r}, got {state.get('format')!r}")
        config = DQNConfig(**state["config"])
        for name, mine in (("state_dim", self.state_dim), ("n_actions", self.n_actions)):
            if state[name] != mine:
                raise ValueError(f"{name}: saved {state[name]}, this agent {mine}")
        if config.hidden != self.config.hidden:
            raise ValueError(f"hidden: saved {config.hidden}, this agent {self.config.hidden}")
        for key, views in (("prediction", self._params), ("target", self._params_target)):
            saved = state[key]
            for k, (w, b) in enumerate(views):
                sw, sb = saved[f"{2 * k}.weight"], saved[f"{2 * k}.bias"]
                if tuple(sw.shape) != w.T.shape or tuple(sb.shape) != b.shape:
                    raise ValueError(f"{key}.{2 * k}: saved shape {tuple(sw.shape)}, "
                                     f"expected {w.T.shape}")
                w[...] = sw.numpy().T
                b[...] = sb.numpy()
        if config.memory_size != self.memory.capacity:
            self.memory = ReplayMemory(config.memory_size, self.state_dim, self.n_actions)
        self.config = config
        opt = state["optimizer"]
        self._adam_step = int(opt["step"])
        self._adam_m[...] = opt["exp_avg"].numpy()
        self._adam_v[...] = opt["exp_avg_sq"].numpy()
        counters = state["counters"]
        self.n_stored = int(counters["n_stored"])
        self.n_updates = int(counters["n_updates"])
        self._next_update_at = int(counters["next_update_at"])
        self.memory.load_state_dict(state["memory"])
        self._rng = np.random.default_rng()
        self._rng.bit_generator.state = state["rng"]
        self.seed = int(state["seed"])
        self._last_td = None

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> "DQNAgent":
        """A new agent restored from :meth:`state_dict`'s output."""
        agent = cls(state["state_dim"], state["n_actions"], DQNConfig(**state["config"]),
                    seed=state["seed"])
        agent.load_state_dict(state)
        return agent
