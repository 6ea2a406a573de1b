"""Every snapshot robust selection scores in one training run, judged on three disjoint seed sets.

For one product and training seed (variable times and failures, objective ``cycle``), training
runs with the default settings except that every snapshot is recorded (``validation_margin=0``, no
confirmation: the settings of selection do not change what the agents learn, only which snapshot
is returned). Each snapshot is then scored on the 100 validation episodes (``VALIDATION_SEED0 +
k``), 1000 confirmation episodes (``CONFIRM_SEED0 + k``) and the 200 evaluation episodes of the
benchmarks (10000 + k), and printed as its paired difference to the untrained agents (episode 0)
on each set, in units and in standard errors of the paired differences; ``ms`` is the mean makespan
on the evaluation episodes, ``cms`` on the confirmation episodes. It shows how much of a gain on
the validation seeds survives on seeds that took no part in the choice (docs/training.md, run 12).

Run: python benchmarks/snapshot_scores.py PRODUCT SEED   (PRODUCT: hdd, meter, gen20, gen35, gen50, gen100)
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings  # noqa: E402
from hrc_core import training as T  # noqa: E402

from robustness import EVAL_SEED0, PRODUCTS  # noqa: E402


def se(d: np.ndarray) -> float:
    return float(d.std(ddof=1) / np.sqrt(len(d)))


def z(d: np.ndarray) -> float:
    return float(d.mean() / max(se(d), 1e-9))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("product", choices=list(PRODUCTS))
    ap.add_argument("seed", type=int)
    ap.add_argument("--confirm", type=int, default=1000)
    ap.add_argument("--episodes", type=int, default=200)
    args = ap.parse_args()
    cell = Cell(PRODUCTS[args.product](), CellSettings(variable_times=True, failures=True, objective="cycle"))
    rec = []
    scored = T.RobustKeepBest._evaluate

    def record(self, trained, result, episode):
        n = len(result.validation_rewards)
        scored(self, trained, result, episode)
        if len(result.validation_rewards) > n:          # a snapshot was scored: judge it on every set
            def run(seed0, count):
                eps = [cell.run(trained.policy, seed=seed0 + k) for k in range(count)]
                return np.array([e.total_reward for e in eps]), float(np.mean([e.makespan for e in eps]))
            val, _ = run(T.VALIDATION_SEED0, 100)
            conf, cms = run(T.CONFIRM_SEED0, args.confirm)
            ev, ms = run(EVAL_SEED0, args.episodes)
            rec.append((episode, val, conf, ev, ms, cms))
    T.RobustKeepBest._evaluate = record
    T.train(cell, T.TrainingSettings.of(seed=args.seed, validation_margin=0.0, validation_confirm=0))
    _, v0, c0, x0, m0, cm0 = rec[0]
    print(f"{args.product} seed {args.seed}: untrained val {v0.mean():.3f} conf{args.confirm} {c0.mean():.3f} "
          f"eval {x0.mean():.3f} ms {m0:.3f} cms {cm0:.3f}")
    for e, v, c, x, m, cm in rec[1:]:
        print(f"ep {e:4d} val {(v - v0).mean():+.3f} ({z(v - v0):+.1f} se)  conf{args.confirm} {(c - c0).mean():+.3f} "
              f"({z(c - c0):+.1f} se)  eval {(x - x0).mean():+.3f} ({z(x - x0):+.1f} se) ms {m:.3f} cms {cm:.3f}",
              flush=True)


if __name__ == "__main__":
    main()
