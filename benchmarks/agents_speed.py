"""How fast hrc_core.agents learns, per decision, against a plain torch DQN loop.

    python benchmarks/agents_speed.py              # speed: reference vs agent
    python benchmarks/agents_speed.py --quality    # and learning quality per setting

Speed. One decision is act + remember + maybe_update, on random states
(dims 140 and 70, the human's and the cobot's for a 35-component product)
and 35 actions with a random mask. The reference is the straightforward DQN
loop: an ``nn.Sequential`` forward pass for one state, a deque memory,
``random.sample`` of 50, tensors stacked from Python lists, one Adam step per
decision, squared error. It runs under torch's default thread count and under
one thread; the ratio is taken against the faster of the two. "torch tuned"
is the same algorithm done well in torch (inference_mode acting, a
preallocated memory, fused Adam, one thread, no .item()), to show what torch
alone gets. Each figure is the median of ``--repeats`` interleaved runs.

Quality (``--quality``). A synthetic masked task shaped like a disassembly
agent's: 35 items with features (difficulty, feasibility, hazard, ergonomic
risk) drawn per task seed, a state of 4 features per item (zero once the item
is removed), levels that open in order, a reward per pick taken from the
thesis's tables (medium-skill person, Table 4.5) minus hazard and ergonomic
risk, plus variable-time noise (46 zeros and 1..4). 300 episodes of 35
decisions, epsilon-greedy over the allowed items (0.5, times 0.98 per
episode). The figure is the greedy policy's regret per decision after
training (mean over the episode of best allowed reward minus the reward of
the pick), averaged over seeds; 0 is perfect, "random" is a random allowed
pick. It knows nothing of hrc_core but the agent.
"""
from __future__ import annotations

import argparse
import collections
import os
import random
import statistics
import sys
import time
from dataclasses import replace

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from hrc_core.agents import DQNAgent, DQNConfig  # noqa: E402

N_ACTIONS = 35
DIMS = (140, 70)


# -- speed ------------------------------------------------------------------

def random_stream(dim: int, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    states = rng.random((n + 1, dim), dtype=np.float32)
    masks = rng.random((n + 1, N_ACTIONS)) < 0.3
    masks[:, 0] = True
    rewards = rng.normal(0, 10, n).astype(np.float32)
    dones = (np.arange(n) % 40) == 39
    return states, masks, rewards, dones


def mlp(dim: int, hidden: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(dim, width), nn.ReLU()]
        dim = width
    layers.append(nn.Linear(dim, N_ACTIONS))
    return nn.Sequential(*layers)


def reference_loop(dim: int, hidden, n: int, warmup: int, cfg: DQNConfig) -> float:
    """Seconds per decision of the straightforward loop."""
    torch.manual_seed(0)
    random.seed(0)
    states, masks, rewards, dones = random_stream(dim, n + warmup)
    pred, target = mlp(dim, hidden), mlp(dim, hidden)
    target.load_state_dict(pred.state_dict())
    opt = torch.optim.Adam(pred.parameters(), lr=cfg.lr)
    memory: collections.deque = collections.deque(maxlen=cfg.memory_size)
    updates = 0
    start = 0.0
    for t in range(n + warmup):
        if t == warmup:
            start = time.perf_counter()
        s, m = states[t], masks[t]
        with torch.no_grad():
            q = pred(torch.tensor(s)).numpy()
        a = int(np.argmax(q + np.where(m, 0.0, -100.0)))
        memory.append((s, a, float(rewards[t]), states[t + 1], masks[t + 1], bool(dones[t])))
        if len(memory) >= cfg.batch_size:
            batch = random.sample(list(memory), cfg.batch_size)
            bs = torch.tensor(np.array([b[0] for b in batch]))
            ba = torch.tensor([b[1] for b in batch])
            br = torch.tensor([b[2] for b in batch], dtype=torch.float32)
            bs2 = torch.tensor(np.array([b[3] for b in batch]))
            bm2 = torch.tensor(np.array([b[4] for b in batch]))
            bd = torch.tensor([b[5] for b in batch], dtype=torch.float32)
            with torch.no_grad():
                q_next = target(bs2).masked_fill(~bm2, -1e9).max(1).values
                y = br + cfg.gamma * (1 - bd) * q_next
            q_sa = pred(bs).gather(1, ba[:, None]).squeeze(1)
            loss = F.mse_loss(q_sa, y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            updates += 1
            if updates % cfg.target_sync == 0:
                target.load_state_dict(pred.state_dict())
    return (time.perf_counter() - start) / n


def torch_tuned_loop(dim: int, hidden, n: int, warmup: int, cfg: DQNConfig) -> float:
    """Seconds per decision of the same algorithm written carefully in torch."""
    torch.manual_seed(0)
    states, masks, rewards, dones = random_stream(dim, n + warmup)
    pred, target = mlp(dim, hidden), mlp(dim, hidden)
    target.load_state_dict(pred.state_dict())
    opt = torch.optim.Adam(pred.parameters(), lr=cfg.lr, fused=True)
    cap = cfg.memory_size
    S = torch.zeros(cap, dim)
    A = torch.zeros(cap, dtype=torch.long)
    R = torch.zeros(cap)
    S2 = torch.zeros(cap, dim)
    M2 = torch.zeros(cap, N_ACTIONS, dtype=torch.bool)
    D = torch.zeros(cap)
    rng = np.random.default_rng(0)
    size = pos = updates = 0
    start = 0.0
    ts, tm = torch.from_numpy(states), torch.from_numpy(masks)
    for t in range(n + warmup):
        if t == warmup:
            start = time.perf_counter()
        with torch.inference_mode():
            q = pred(ts[t]).masked_fill(~tm[t], -torch.inf)
            a = int(q.argmax())
        S[pos], A[pos], R[pos], S2[pos], M2[pos], D[pos] = (
            ts[t], a, float(rewards[t]), ts[t + 1], tm[t + 1], float(dones[t]))
        pos = (pos + 1) % cap
        size = min(size + 1, cap)
        if size >= cfg.learning_starts:
            idx = torch.from_numpy(rng.choice(size, cfg.batch_size, replace=False))
            with torch.no_grad():
                q_next = target(S2[idx]).masked_fill(~M2[idx], -1e9).amax(1)
                y = R[idx] + cfg.gamma * (1 - D[idx]) * q_next
            q_sa = pred(S[idx]).gather(1, A[idx, None]).squeeze(1)
            loss = F.smooth_l1_loss(q_sa, y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            updates += 1
            if updates % cfg.target_sync == 0:
                target.load_state_dict(pred.state_dict())
    return (time.perf_counter() - start) / n


def agent_loop(dim: int, hidden, n: int, warmup: int, cfg: DQNConfig) -> float:
    """Seconds per decision of hrc_core.agents.DQNAgent."""
    states, masks, rewards, dones = random_stream(dim, n + warmup)
    agent = DQNAgent(dim, N_ACTIONS, replace(cfg, hidden=hidden), seed=0)
    start = 0.0
    for t in range(n + warmup):
        if t == warmup:
            start = time.perf_counter()
        a = agent.act(states[t], masks[t])
        agent.remember(states[t], a, rewards[t], states[t + 1], masks[t + 1], dones[t])
        agent.maybe_update()
    return (time.perf_counter() - start) / n


def speed(args) -> None:
    default = DQNConfig()
    nets = list(dict.fromkeys([(8, 8), default.hidden, (32, 32), *args.extra_nets]))
    threads0 = torch.get_num_threads()
    print(f"per-decision cost, microseconds (median of {args.repeats}; "
          f"{args.decisions} decisions after {args.warmup} of warm-up; 35 actions; "
          f"torch {torch.__version__}, numpy {np.__version__}, {os.cpu_count()} CPUs)")
    print(f"{'net':>9} {'dim':>4} {'ref T=' + str(threads0):>9} {'ref T=1':>8} "
          f"{'tuned T=1':>10} {'agent':>7} {'ref/agent':>10}")
    default_us: list[float] = []
    ref_default_us: list[float] = []
    for hidden in nets:
        for dim in DIMS:
            runs: dict[str, list[float]] = collections.defaultdict(list)
            run = (dim, hidden, args.decisions, args.warmup, default)
            for _ in range(args.repeats):
                torch.set_num_threads(threads0)
                runs["ref"].append(reference_loop(*run))
                torch.set_num_threads(1)
                runs["ref1"].append(reference_loop(*run))
                runs["tuned"].append(torch_tuned_loop(*run))
                runs["agent"].append(agent_loop(*run))
            torch.set_num_threads(threads0)
            us = {k: statistics.median(v) * 1e6 for k, v in runs.items()}
            ratio = min(us["ref"], us["ref1"]) / us["agent"]
            if hidden == default.hidden:
                ref_default_us.append(min(us["ref"], us["ref1"]))
            print(f"{str(hidden):>9} {dim:>4} {us['ref']:>9.0f} {us['ref1']:>8.0f} "
                  f"{us['tuned']:>10.0f} {us['agent']:>7.0f} {ratio:>9.1f}x", flush=True)
            if hidden == default.hidden:
                default_us.append(us["agent"])
    # The thesis's training: 300 episodes of about 40 decisions, split between the agents.
    print(f"default config: {default}")
    print(f"agent work for 300 x 40 decisions with the default net: about "
          f"{12_000 * statistics.mean(default_us) / 1e6:.1f} s "
          f"(the reference: {12_000 * statistics.mean(ref_default_us) / 1e6:.1f} s)")


# -- quality -----------------------------------------------------------------

T_VAR = np.array([0] * 46 + [1, 2, 3, 4], dtype=np.float32)


class MaskedTask:
    """The synthetic masked selection task described in the module docstring."""

    TOOL_CHANGE = 5.0

    def __init__(self, seed: int, features: int = 4, k: int = N_ACTIONS):
        rng = np.random.default_rng(10_000 + seed)
        self.k, self.features = k, features
        d = rng.uniform(5, 25, k)
        f = rng.uniform(0, 8, k)
        h = (rng.random(k) < 0.2).astype(np.float32)
        e = rng.choice([0.0, 0.5, 1.0], k)
        self.tool = rng.integers(0, 4, k)
        self.level = rng.integers(1, 6, k)
        # Table 4.5, medium skill: Low (t1, q10, p-10), Medium (t2, q7, p+10), High (t3, q2, p+10).
        base = np.where(d < 14.9, 10 - 1 - 10, np.where(d < 19, 7 - 2 + 10, 2 - 3 + 10))
        self.feasible = f >= 1
        self.value = np.where(self.feasible, base - h - e, -10.0).astype(np.float32)
        static = [d / 25, f / 8, h] if features == 4 else [f / 8]
        self.static = np.stack(static, axis=1).astype(np.float32)

    def reset(self):
        self.removed = np.zeros(self.k, np.bool_)
        self.last_tool = -1
        return self.state(), self.mask()

    def state(self) -> np.ndarray:
        same_tool = (self.tool == self.last_tool).astype(np.float32)[:, None]
        s = np.concatenate([self.static, same_tool], axis=1)
        s[self.removed] = 0
        return s.reshape(-1)

    def mask(self) -> np.ndarray:
        if self.removed.all():
            return np.zeros(self.k, np.bool_)
        top = self.level[~self.removed].max()
        return (~self.removed) & (self.level == top)

    def expected_reward(self) -> np.ndarray:
        """Expected reward of each action now (noise-free)."""
        change = (self.tool != self.last_tool) & (self.last_tool >= 0) & self.feasible
        return self.value - self.TOOL_CHANGE * change

    def step(self, a: int, rng: np.random.Generator):
        """The agent does ``a``, then the partner does a random allowed item."""
        r = float(self.expected_reward()[a])
        if self.feasible[a]:
            r -= float(T_VAR[rng.integers(len(T_VAR))])  # variable times
            self.last_tool = self.tool[a]
        self.removed[a] = True
        m = self.mask()
        if m.any():
            self.removed[rng.choice(np.flatnonzero(m))] = True
        return self.state(), self.mask(), r, bool(self.removed.all())


def train_on_task(cfg: DQNConfig, seed: int, episodes: int = 300, features: int = 4,
                  eps0: float = 0.5, decay: float = 0.98) -> tuple[float, float, float]:
    """(greedy shortfall per decision, random shortfall per decision, wall seconds).

    The shortfall is the myopic oracle's episode return minus the policy's,
    per decision, on expected rewards.
    """
    task = MaskedTask(seed, features)
    agent = DQNAgent(task.k * features, task.k, cfg, seed=seed)
    rng = np.random.default_rng(seed)
    eps = eps0
    start = time.perf_counter()
    for _ in range(episodes):
        s, m = task.reset()
        done = False
        while not done:
            if rng.random() < eps:
                a = int(rng.choice(np.flatnonzero(m)))
            else:
                a = agent.act(s, m)
            s2, m2, r, done = task.step(a, rng)
            agent.remember(s, a, r, s2, m2, done)
            agent.maybe_update()
            s, m = s2, m2
        eps *= decay
    wall = time.perf_counter() - start

    def per_decision(policy, episodes: int = 20) -> float:
        """Mean expected reward per decision; partner draws seeded alike for every policy."""
        total, n = 0.0, 0
        for k in range(episodes):
            prng = np.random.default_rng([seed, k])
            s, m = task.reset()
            done = False
            while not done:
                a = policy(s, m, prng)
                total += float(task.expected_reward()[a])
                s, m, _, done = task.step(a, prng)
                n += 1
        return total / n

    def oracle(s, m, prng) -> int:
        return int(np.argmax(np.where(m, task.expected_reward(), -np.inf)))

    best = per_decision(oracle)
    greedy = best - per_decision(lambda s, m, prng: agent.act(s, m))
    rand = best - per_decision(lambda s, m, prng: int(prng.choice(np.flatnonzero(m))))
    return greedy, rand, wall


def quality(args) -> None:
    base = DQNConfig()
    settings: list[tuple[str, DQNConfig]] = [
        ("default", base),
        ("thesis preset", DQNConfig.thesis()),
        ("lr 1e-3", replace(base, lr=1e-3)),
        ("lr 1e-2", replace(base, lr=1e-2)),
        ("mse loss", replace(base, loss="mse")),
        ("no grad clipping", replace(base, max_grad_norm=None)),
        ("hidden (16, 16)", replace(base, hidden=(16, 16))),
        ("hidden (32, 32)", replace(base, hidden=(32, 32))),
        ("train_every 2", replace(base, train_every=2)),
        ("train_every 4", replace(base, train_every=4)),
    ]
    seeds = range(args.seeds)
    print(f"\nlearning quality on the synthetic masked task (state dim 140, 35 actions): "
          f"shortfall per decision of the greedy policy against the myopic oracle, "
          f"mean +- standard error over {args.seeds} seeds; lower is better. "
          f"Changes are against the default ({base.hidden}, lr {base.lr}).")
    print(f"{'setting':>18} {'100 episodes':>14} {'300 episodes':>14} {'s per 300':>10}")
    rand: list[float] = []
    for name, cfg in settings:
        cols, walls = [], []
        for episodes in (100, 300):
            res = [train_on_task(cfg, s, episodes=episodes) for s in seeds]
            v = [r[0] for r in res]
            se = statistics.stdev(v) / len(v) ** 0.5 if len(v) > 1 else float("nan")
            cols.append(f"{statistics.mean(v):6.3f} +- {se:5.3f}")
            walls = [r[2] for r in res]
            rand += [r[1] for r in res]
        print(f"{name:>18} {cols[0]:>14} {cols[1]:>14} {statistics.mean(walls):>10.2f}",
              flush=True)
    print(f"{'random pick':>18} {statistics.mean(rand):6.3f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--decisions", type=int, default=1500)
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--extra-nets", type=lambda s: [tuple(int(x) for x in n.split("x"))
                                                  for n in s.split(",")], default=[],
                   help="more hidden sizes, e.g. 64x64,16x16x16")
    p.add_argument("--quality", action="store_true", help="also measure learning quality")
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--no-speed", action="store_true")
    args = p.parse_args()
    if not args.no_speed:
        speed(args)
    if args.quality:
        quality(args)


if __name__ == "__main__":
    main()
