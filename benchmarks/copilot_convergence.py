"""The fuzzy copilot, measured where it can matter (issue 13 item 4): convergence of training on the
uncertain cell with fuzzy, random and no exploration, over several training seeds.

Every ``--every`` training episodes (and before the first) the agents as they are play
``--eval`` episodes greedily on held-apart seeds (20000 and up, never used in training); the
final value is the mean at the last checkpoint; *convergence* is the first checkpoint from
which every later checkpoint is within 1 % of that final value. Default training settings
(keep-best included) except the exploration, the seed and the episode count.

Run: python benchmarks/copilot_convergence.py [--product hdd] [--seeds 10] [--episodes 300]
     [--every 20] [--eval 20]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, load_product  # noqa: E402
from hrc_core.agents import DQNAgent  # noqa: E402
from hrc_core.training import TrainedAgents, TrainingSettings, train  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data"
FILES = {"hdd": "hard_disk_drive.csv", "meter": "electric_meter.csv"}
EVAL_SEED0 = 20_000


def run(cell, exploration, seed, episodes, every, n_eval):
    settings = TrainingSettings(episodes=episodes, seed=seed, exploration=exploration)
    made = []

    def make_agent(*a, **k):
        made.append(DQNAgent(*a, **k))
        return made[-1]

    curve = []

    def evaluate():
        agents = TrainedAgents(cell, settings, made[0], made[1])
        return statistics.mean(cell.run(agents.policy, seed=EVAL_SEED0 + k).total_reward for k in range(n_eval))

    def on_progress(info):
        done = len(curve_eps)
        curve_eps.append(done + 1)
        if (done + 1) % every == 0:
            curve.append((done + 1, evaluate()))

    curve_eps: list[int] = []
    first = []

    def make_first(*a, **k):
        agent = make_agent(*a, **k)
        if len(made) == 2:
            first.append(evaluate())
        return agent
    train(cell, settings, on_progress=on_progress, make_agent=make_first)
    curve.insert(0, (0, first[0]))
    final = curve[-1][1]
    conv = next(e for k, (e, v) in enumerate(curve)
                if all(abs(w - final) <= 0.01 * abs(final) for _, w in curve[k:]))
    return curve, conv


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--product", default="hdd", choices=list(FILES))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--eval", type=int, default=20)
    args = ap.parse_args()
    cell = Cell(load_product(DATA / FILES[args.product]), CellSettings(variable_times=True, failures=True))
    print(f"{args.product}: variable times and failures on, objective cycle; training seeds 0..{args.seeds - 1}, "
          f"{args.episodes} episodes; eval every {args.every} episodes on {args.eval} held-apart seeds "
          f"({EVAL_SEED0}..)")
    print(f"{'exploration':11} {'untrained':>9} {'final':>8} {'final-untrained':>15} {'conv. episode':>13} "
          f"{'(per seed)':<40} {'wall s':>7}")
    for exploration in ("fuzzy", "random", "none"):
        t = time.perf_counter()
        rows = [run(cell, exploration, s, args.episodes, args.every, args.eval) for s in range(args.seeds)]
        untrained = statistics.mean(c[0][1] for c, _ in rows)
        final = statistics.mean(c[-1][1] for c, _ in rows)
        convs = [conv for _, conv in rows]
        print(f"{exploration:11} {untrained:9.2f} {final:8.2f} {final - untrained:15.2f} "
              f"{statistics.mean(convs):13.1f} {' '.join(map(str, convs)):<40} {time.perf_counter() - t:7.1f}",
              flush=True)


if __name__ == "__main__":
    main()
