"""The exact planner (issues 4, 12): what it proves, how fast, and how far the greedy policy is.

Targets on a 2-core machine: every product of up to 100 components (both case studies,
generated 12-100) proven OPTIMAL within 20 s each, on both objectives (``cycle``, the
default, SPEC §2.6, and ``thesis``). The greedy policy is played in the same run
(``make_policy("greedy")`` through ``Cell.run``) and scored on the same objective.

Run: python benchmarks/exact.py [--sizes 12 20 35 50 75 100] [--seeds 0 1] [--workers 2]
     [--limit S] [--skill medium] [--objectives cycle thesis] [--precedence] [--nominal-times]
     [--no-case-studies]

The default run takes about a minute; ``--sizes 150 200 300 --no-case-studies`` shows where
it stops proving (several minutes).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.exact import solve  # noqa: E402
from hrc_core.plan import validate_plan  # noqa: E402
from hrc_core.policies import make_policy  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data"
SMALL_LIMIT, LARGE_LIMIT = 20.0, 60.0
SMALL_MAX = 100
"""Products of up to this many components get SMALL_LIMIT and must be proven OPTIMAL."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[12, 20, 35, 50, 75, 100],
                    help="generated product sizes")
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1], help="generator seeds")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--limit", type=float, default=None,
                    help=f"time limit per product (default {SMALL_LIMIT:g} s up to {SMALL_MAX} components, "
                         f"{LARGE_LIMIT:g} s above)")
    ap.add_argument("--skill", default="medium", choices=("acceptable", "medium", "high"))
    ap.add_argument("--objectives", nargs="*", default=["cycle", "thesis"], choices=("cycle", "thesis"))
    ap.add_argument("--precedence", action="store_true", help="generated products use explicit precedence")
    ap.add_argument("--nominal-times", action="store_true", help="generated products have nominal times")
    ap.add_argument("--no-case-studies", action="store_true")
    args = ap.parse_args()

    products = []
    if not args.no_case_studies:
        products += [("hard disk drive", load_product(DATA / "hard_disk_drive.csv")),
                     ("electric meter", load_product(DATA / "electric_meter.csv"))]
    for n in args.sizes:
        for seed in args.seeds:
            products.append((f"generated {n} seed {seed}",
                             generate_product(n, seed, precedence=args.precedence,
                                              nominal_times=args.nominal_times)))
    print(f"exact planner, {args.workers} workers, skill {args.skill}"
          + (", explicit precedence" if args.precedence else "")
          + (", nominal times" if args.nominal_times else ""))
    head = (f"{'objective':9} {'product':24} {'n':>4} {'limit':>5} {'status':8} {'reward':>9} {'bound':>9} "
            f"{'gap %':>6} {'makespan':>9} {'ms bound':>9} {'s1':>6} {'s2':>6} {'wall s':>7} {'greedy':>9} "
            f"{'greedy/opt':>10}")
    print(head)
    print("-" * len(head))
    t_all = time.perf_counter()
    misses = []
    for objective in args.objectives:
        settings = CellSettings(skill=args.skill, objective=objective)
        for name, product in products:
            cell = Cell(product, settings)
            limit = args.limit if args.limit is not None else (SMALL_LIMIT if product.n <= SMALL_MAX else LARGE_LIMIT)
            greedy = cell.run(make_policy("greedy", cell)).total_reward
            r = solve(cell, time_limit=limit, workers=args.workers)
            assert validate_plan(r.plan, product) == []
            ratio = greedy / r.reward if r.reward else float("nan")
            mb = f"{r.makespan_bound:9.6g}" if r.makespan_bound is not None else f"{'-':>9}"
            s = r.stats
            print(f"{objective:9} {name:24} {product.n:4d} {limit:5.0f} {r.status:8} {r.reward:9.2f} {r.bound:9.2f} "
                  f"{100 * r.gap:6.2f} {r.makespan:9.6g} {mb} {s['stage1_seconds']:6.2f} {s['stage2_seconds']:6.2f} "
                  f"{r.wall_seconds:7.2f} {greedy:9.2f} {ratio:10.4f}", flush=True)
            target_optimal = product.n <= SMALL_MAX
            if (target_optimal and (r.status != "OPTIMAL" or r.wall_seconds > SMALL_LIMIT)) or \
                    (not target_optimal and r.gap > 0.01):
                misses.append(f"{name} ({objective})")
    print(f"\ns1 / s2: seconds in stage 1 (the reward, without the cobot's mode rule) and stage 2 (the "
          f"scheduling model with the rule: the makespan at that reward, or the cycle objective). "
          f"Total {time.perf_counter() - t_all:.1f} s.")
    print(f"targets (OPTIMAL within {SMALL_LIMIT:g} s up to {SMALL_MAX} components, gap <= 1 % above): "
          + ("met" if not misses else "NOT met for " + ", ".join(misses)))


if __name__ == "__main__":
    main()
