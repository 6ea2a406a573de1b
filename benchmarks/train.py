"""Training benchmark (issue: the fuzzy-guided dual DQN planner). Prints every figure.

Sections (each can be chosen with --only):
  quality      the learned plan's episode reward against greedy, the copilot, and the
               exact optimum (hrc_core.exact, when present) or else the bound "each
               task to its best completing operator, minus the fewest tool changes
               the person's set of tools forces"; both case studies and generated
               products of 20, 35, 50 components; every skill level
  convergence  the convergence episode on the electric meter (thesis: 49-57 in ch. 5,
               26-37 in ch. 4; target 25 or fewer)
  speed        300 episodes on the electric meter with the defaults, wall time and
               decisions/s, beside a plain torch reference loop measured in the same
               run (one unbatched forward pass and one Adam step per decision);
               also at 100 and 200 components
  finding      does fuzzy exploration give steadier late-training rewards than random
               (Table 7.6, configurations 18 and 12)? Spread of the last 50 episodes'
               rewards over 5 seeds (--finding-seeds for more)

The sections that reproduce the thesis's figures (convergence, finding: Table 7.6) and the
sweep docs/training.md reports (quality) run on objective ``thesis``, the model those
figures were measured on (SPEC §2.6); benchmarks/compare.py measures the default ``cycle``.

Run: python benchmarks/train.py [--only quality,speed] [--seeds 3]
"""
from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time
from itertools import combinations
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.agents import DQNConfig  # noqa: E402
from hrc_core.policies import make_policy  # noqa: E402
from hrc_core.training import PRESETS, TrainingSettings, train, trained_plan  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data"


def products():
    yield "electric meter", load_product(DATA / "electric_meter.csv")
    yield "hard disk drive", load_product(DATA / "hard_disk_drive.csv")
    for n in (20, 35, 50):
        yield f"generated {n}", generate_product(n, seed=0)


def reward_bound(cell: Cell) -> float:
    """Each task to its best completing operator, minus the tool changes the person's tool set forces."""
    al = cell.alphas

    def r(op, i):
        if not cell.completes[op][i]:
            return None
        return cell.completed_reward(op, i, cell.nominal_duration(op, i))

    tools = sorted(set(cell.tool))
    best = -float("inf")
    for k in range(1, len(tools) + 1):
        for allowed in combinations(tools, k):
            total, used, ok = 0.0, set(), True
            for i in range(cell.n):
                options = []
                if r(0, i) is not None and cell.tool[i] in allowed:
                    options.append((r(0, i), 0))
                if r(1, i) is not None:
                    options.append((r(1, i), 1))
                if not options:
                    ok = False
                    break
                v, who = max(options)
                total += v
                if who == 0:
                    used.add(cell.tool[i])
            if ok:
                best = max(best, total - al.tool * max(len(used) - 1, 0))
    return best


def optimum(cell: Cell):
    try:
        from hrc_core.exact import solve
    except ImportError:
        return None, "bound", reward_bound(cell)
    res = solve(cell, time_limit=20.0)
    return res, res.status, res.reward


def section_quality(seeds: int) -> None:
    print("\n## Plan quality (episode reward of the plan)")
    print("| product | skill | greedy | copilot | learned min / mean / max | reference | kind | learned/greedy | learned/reference |")
    print("|---|---|---|---|---|---|---|---|---|")
    below = 0
    ratios_g, ratios_o = [], []
    for name, p in products():
        for skill in ("acceptable", "medium", "high"):
            cell = Cell(p, CellSettings(skill=skill, objective="thesis"))
            g = cell.run(make_policy("greedy", cell)).total_reward
            f = cell.run(make_policy("fuzzy", cell)).total_reward
            learned = [trained_plan(*train(cell, TrainingSettings(seed=s))).kpis["episode_reward"] for s in range(seeds)]
            _, kind, ref = optimum(cell)
            mean = statistics.mean(learned)
            below += sum(x < g - 1e-9 for x in learned)
            ratios_g.append(mean / g)
            ratios_o.append(mean / ref)
            print(f"| {name} | {skill} | {g:.1f} | {f:.1f} | {min(learned):.1f} / {mean:.1f} / {max(learned):.1f} "
                  f"| {ref:.1f} | {kind} | {mean / g:.4f} | {mean / ref:.4f} |", flush=True)
    print(f"\nlearned plans below greedy: {below} of {len(ratios_g) * seeds}; "
          f"mean learned/greedy {statistics.mean(ratios_g):.4f}; mean learned/reference {statistics.mean(ratios_o):.4f}; "
          f"min learned/reference {min(ratios_o):.4f}")


def section_convergence(seeds: int) -> None:
    print("\n## Convergence episode on the electric meter (window 10, band 2 %)")
    cell = Cell(load_product(DATA / "electric_meter.csv"), CellSettings(objective="thesis"))
    for preset in ("default", "thesis"):
        eps = [train(cell, PRESETS[preset].replace(seed=s))[1].converged_episode for s in range(seeds)]
        print(f"{preset:8}: {eps}  (median {statistics.median([e for e in eps if e is not None] or [0])})")


class ReferenceAgent:
    """A straightforward torch DQN: one unbatched forward pass per decision, one Adam step per transition."""

    def __init__(self, state_dim, n_actions, config: DQNConfig, seed: int):
        torch.manual_seed(seed)
        sizes = (state_dim, *config.hidden, n_actions)
        layers = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [torch.nn.Linear(a, b), torch.nn.ReLU()]
        self.net = torch.nn.Sequential(*layers[:-1])
        self.target = torch.nn.Sequential(*[type(m)(m.in_features, m.out_features) if isinstance(m, torch.nn.Linear)
                                            else torch.nn.ReLU() for m in self.net])
        self.target.load_state_dict(self.net.state_dict())
        self.opt = torch.optim.Adam(self.net.parameters(), lr=config.lr)
        self.c = config
        self.memory = []
        self.rng = np.random.default_rng(seed)
        self.updates = 0

    def act(self, state, mask, prior=None):
        q = self.net(torch.as_tensor(state)).detach().numpy()
        if prior is not None:
            q = q + prior
        return int(np.argmax(np.where(mask, q, -np.inf)))

    def remember(self, s, a, r, s2, m2, done, next_prior=None):
        p2 = np.zeros(len(m2), np.float32) if next_prior is None else next_prior
        self.memory.append((s, a, r, s2, m2, done, p2))
        if len(self.memory) > self.c.memory_size:
            del self.memory[0]

    def snapshot(self):
        return copy.deepcopy(self.net.state_dict()), copy.deepcopy(self.target.state_dict())

    def restore(self, snap):
        self.net.load_state_dict(snap[0])
        self.target.load_state_dict(snap[1])

    def maybe_update(self):
        if len(self.memory) < self.c.batch_size:
            return False
        idx = self.rng.integers(0, len(self.memory), self.c.batch_size)
        s, a, r, s2, m2, d, p2 = zip(*(self.memory[i] for i in idx))
        p2 = torch.as_tensor(np.stack(p2))
        s, s2 = torch.as_tensor(np.stack(s)), torch.as_tensor(np.stack(s2))
        a = torch.as_tensor(a)
        r = torch.as_tensor(r, dtype=torch.float32)
        d = torch.as_tensor(d, dtype=torch.float32)
        m2 = torch.as_tensor(np.stack(m2))
        with torch.no_grad():
            qn = (self.target(s2) + p2).masked_fill(~m2, -1e9).max(1).values
            qn = torch.where(m2.any(1), qn, torch.zeros_like(qn))
            y = r + self.c.gamma * (1 - d) * qn
        q = self.net(s).gather(1, a[:, None]).squeeze(1)
        loss = torch.nn.functional.smooth_l1_loss(q, y)
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        self.updates += 1
        if self.updates % self.c.target_sync == 0:
            self.target.load_state_dict(self.net.state_dict())
        return True


def section_speed() -> None:
    print("\n## Speed: 300 training episodes, default settings")
    print("| product | implementation | wall s | decisions | decisions/s | ms/decision | speed-up |")
    print("|---|---|---|---|---|---|---|")
    torch.set_num_threads(1)
    for name, p in (("electric meter", load_product(DATA / "electric_meter.csv")),
                    ("generated 100", generate_product(100, seed=0)),
                    ("generated 200", generate_product(200, seed=0))):
        cell = Cell(p)
        st = TrainingSettings(episodes=300 if p.n <= 35 else 100)
        figures = {}
        for impl, factory in (("reference (torch, per decision)", ReferenceAgent), ("hrc_core", None)):
            t0 = time.perf_counter()
            _, res = train(cell, st) if factory is None else train(cell, st, make_agent=factory)
            wall = time.perf_counter() - t0
            figures[impl] = (wall, res.decisions)
        ref_rate = figures["reference (torch, per decision)"][1] / figures["reference (torch, per decision)"][0]
        for impl, (wall, dec) in figures.items():
            rate = dec / wall
            print(f"| {name} ({st.episodes} episodes) | {impl} | {wall:.2f} | {dec} | {rate:,.0f} | "
                  f"{1000 / rate:.3f} | {rate / ref_rate:.2f}x |", flush=True)


def section_finding(seeds: int) -> None:
    print("\n## Finding: fuzzy vs random exploration, spread of the last 50 episodes' total reward")
    cell = Cell(load_product(DATA / "electric_meter.csv"))
    thesis = PRESETS["thesis"]
    configs = {
        "config 18 (4 layers, eps 0.1, decay 0.975, fuzzy)":
            thesis.replace(exploration="fuzzy", human=DQNConfig.thesis(hidden=(8, 8, 8)),
                           cobot=DQNConfig.thesis(hidden=(8, 8, 8))),
        "config 12 (3 layers, eps 0.1, decay 0.975, random)": thesis.replace(exploration="random"),
        "3 layers, fuzzy (same net as config 12)": thesis.replace(exploration="fuzzy"),
        "4 layers, random (same net as config 18)":
            thesis.replace(exploration="random", human=DQNConfig.thesis(hidden=(8, 8, 8)),
                           cobot=DQNConfig.thesis(hidden=(8, 8, 8))),
    }
    for fail in (False, True):
        cell = Cell(load_product(DATA / "electric_meter.csv"), CellSettings(failures=fail, variable_times=fail,
                                                                                   objective="thesis"))
        print(f"\nuncertainty {'on (variable times, failures)' if fail else 'off'}; {seeds} seeds, 300 episodes")
        print("| configuration | mean std of last 50 ± standard error | per-seed std | mean of last 50 |")
        print("|---|---|---|---|")
        for label, st in configs.items():
            stds, means = [], []
            for s in range(seeds):
                _, res = train(cell, st.replace(seed=s))
                last = res.rewards_total[-50:]
                stds.append(statistics.pstdev(last))
                means.append(statistics.mean(last))
            se = statistics.stdev(stds) / len(stds) ** 0.5
            print(f"| {label} | {statistics.mean(stds):.2f} ± {se:.2f} | {', '.join(f'{x:.1f}' for x in stds)} | "
                  f"{statistics.mean(means):.1f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="quality,convergence,speed,finding")
    ap.add_argument("--seeds", type=int, default=3, help="seeds for quality and convergence")
    ap.add_argument("--finding-seeds", type=int, default=5, help="seeds for the finding (at least 5)")
    args = ap.parse_args()
    parts = args.only.split(",")
    if "quality" in parts:
        section_quality(args.seeds)
    if "convergence" in parts:
        section_convergence(max(args.seeds, 5))
    if "speed" in parts:
        section_speed()
    if "finding" in parts:
        section_finding(max(args.finding_seeds, 5))


if __name__ == "__main__":
    main()
