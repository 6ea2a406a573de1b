"""Early stopping's patience (issue 16, item 2): how many episodes without a better plan before training stops.

Each case trains for ``--episodes`` (300) with early stopping off and records the
plan's reward after every episode (keep-best's evaluation) and the training
reward. Early stopping only cuts a run short (the episodes before the stop are
the same, seeded), so the stop that each patience K would make is found from
the one full run: the first episode k with no better plan since episode
k - K and flat training rewards over the last K episodes
(``hrc_core.training.flat_rewards``). For each K: the episodes played, and the
cases whose kept plan would be worse than the full run's (and by how much).

Cases: both case studies and generated 15, 20, 35 and 50 at every skill
level, generated 100 and 200 at medium skill; objective ``cycle`` (the
default), training seed 0.

Run: python benchmarks/early_stop.py [--episodes 300] [--patience 10,20,30,40,50]
     [--out benchmarks/results/early_stop.txt]
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.training import TrainingSettings, flat_rewards, train  # noqa: E402


def cases():
    for skill in ("acceptable", "medium", "high"):
        yield f"electric meter, {skill}", load_product(ROOT / "data" / "electric_meter.csv"), skill
        yield f"hard disk drive, {skill}", load_product(ROOT / "data" / "hard_disk_drive.csv"), skill
        for n in (15, 20, 35, 50):
            yield f"generated {n}, {skill}", generate_product(n, seed=0), skill
    for n in (100, 200):
        yield f"generated {n}, medium", generate_product(n, seed=0), "medium"


def stop_episode(plan_rewards, rewards, patience: int) -> int:
    """The episode after which EarlyStop(patience) ends the run (the last one when it does not)."""
    best, kept = -float("inf"), 0
    for k, r in enumerate(plan_rewards):
        if r > best:
            best, kept = r, k
        if k >= 1 and k - kept >= patience and flat_rewards(rewards[:k], patience):
            return k
    return len(rewards)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--patience", default="10,20,30,40,50")
    ap.add_argument("--out")
    args = ap.parse_args(argv)
    ks = [int(k) for k in args.patience.split(",")]
    lines = []

    def say(line=""):
        print(line, flush=True)
        lines.append(line)

    say(f"python benchmarks/early_stop.py --episodes {args.episodes} --patience {args.patience}")
    say(f"{'case':30} {'best plan at':>12} {'best':>10}  " + "  ".join(f"K={k}: stop, loss" for k in ks))
    runs = []
    for name, product, skill in cases():
        cell = Cell(product, CellSettings(skill=skill))
        _, res = train(cell, TrainingSettings(episodes=args.episodes, early_stop=None))
        pr, rw = res.plan_rewards, res.rewards_total
        full = max(pr)
        stops = {k: stop_episode(pr, rw, k) for k in ks}
        losses = {k: full - max(pr[:stops[k] + 1]) for k in ks}
        runs.append((name, res.kept_episode, stops, losses))
        say(f"{name:30} {res.kept_episode:12d} {full:10.2f}  "
            + "  ".join(f"{stops[k]:7d} {losses[k]:6.2f}" for k in ks))
    say()
    say(f"{len(runs)} cases; best plan found by episode 10 in "
        f"{sum(1 for r in runs if r[1] <= 10)}, latest at episode {max(r[1] for r in runs)}")
    for k in ks:
        played = [r[2][k] for r in runs]
        lost = [r for r in runs if r[3][k] > 1e-9]
        say(f"K={k:3d}: episodes played mean {statistics.mean(played):6.1f}, median {statistics.median(played):5.1f}, "
            f"max {max(played)} of {args.episodes} ({100 * (1 - sum(played) / (len(runs) * args.episodes)):.0f} % saved); "
            f"worse plan in {len(lost)} case(s)"
            + (": " + ", ".join(f"{r[0]} -{r[3][k]:.2f}" for r in lost) if lost else ""))
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
