"""Simulator speed: episodes per second with built-in policies (issue: foundation).

Target: at least 1,000 episodes/s on the electric meter with the random
policy on a 2-core machine. Also a generated 200-component product. A fixed
pure-Python workload is timed in the same run as a baseline, so that figures
from noisy machines can be compared (``episodes per baseline unit``).

Run: python benchmarks/simulate.py [--seconds S]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.policies import make_policy  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data"


def baseline_units_per_s(seconds: float) -> float:
    """A fixed pure-Python workload (dict and list churn, like a simulator's)."""
    def unit():
        d = {}
        for k in range(1000):
            d[k] = k * 2
        return sum(d.values())
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        unit()
        n += 1
    return n / (time.perf_counter() - t0)


def episodes_per_s(cell: Cell, policy: str, seconds: float) -> tuple[float, float]:
    pol = make_policy(policy, cell, 0)
    n = decisions = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        ep = cell.run(pol, seed=n)
        decisions += len(ep.attempts)
        n += 1
    dt = time.perf_counter() - t0
    return n / dt, decisions / dt


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    args = ap.parse_args()
    base = baseline_units_per_s(args.seconds)
    print(f"baseline: {base:,.0f} units/s (a fixed pure-Python workload)")
    products = [("electric meter (35)", load_product(DATA / "electric_meter.csv")),
                ("generated 200", generate_product(200, seed=0))]
    print(f"{'product':22} {'policy':7} {'uncertainty':11} {'episodes/s':>11} {'decisions/s':>12} {'eps/unit':>9}")
    for name, product in products:
        for uncertain in (False, True):
            cell = Cell(product, CellSettings(variable_times=uncertain, failures=uncertain))
            for policy in ("random", "greedy", "fuzzy"):
                eps, dec = episodes_per_s(cell, policy, args.seconds)
                print(f"{name:22} {policy:7} {'on' if uncertain else 'off':11} {eps:11,.0f} {dec:12,.0f} "
                      f"{eps / base:9.3f}")
    em = Cell(products[0][1])
    eps, _ = episodes_per_s(em, "random", args.seconds)
    print(f"target: >= 1,000 episodes/s on the electric meter, random policy: {eps:,.0f} "
          f"({'met' if eps >= 1000 else 'NOT met'})")


if __name__ == "__main__":
    main()
