"""The robustness benchmark (issue 13, SPEC §3.1–3.2): the real-time policies under variable times
and cobot failures, on evaluation seeds no training used (10_000 and up).

Policies: greedy, the copilot alone (fuzzy), repair (the nominal optimum played as lists with
repair) and rolling (the exact model re-solved at every event). Per product and policy: mean
and p5 episode reward, mean and p95 makespan, mean idle times, p95 decision time (wall, one
core) and the gap of the mean reward to rolling's. The trained and untrained agents are not in
this run (see docs/benchmarks.md, "Robustness", for what is measured and what is not).

Run: python benchmarks/robustness.py [--products hdd meter gen20] [--episodes 20]
     [--objectives cycle] [--rolling-limit 0.2] [--out FILE]
The committed output (benchmarks/results/robustness.txt) is what the docs and the dashboard's
recommendation line cite.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.plan import episode_plan  # noqa: E402
from hrc_core.policies import RollingPolicy, make_policy  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data"
EVAL_SEED0 = 10_000
PRODUCTS = {"hdd": lambda: load_product(DATA / "hard_disk_drive.csv"),
            "meter": lambda: load_product(DATA / "electric_meter.csv"),
            "gen20": lambda: generate_product(20, 0), "gen35": lambda: generate_product(35, 0),
            "gen50": lambda: generate_product(50, 0), "gen100": lambda: generate_product(100, 0)}
POLICIES = ("greedy", "fuzzy", "repair", "rolling")


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, max(0, int(round(q * (len(v) - 1)))))]


def run_policy(cell, name, episodes, rolling_limit):
    policy = RollingPolicy(cell, rolling_limit) if name == "rolling" else make_policy(name, cell)
    rows, decisions = [], []
    for k in range(episodes):
        if hasattr(policy, "reset"):
            policy.reset()

        def timed(ep, op, cands, _p=policy):
            t = time.perf_counter()
            out = _p(ep, op, cands)
            decisions.append(time.perf_counter() - t)
            return out
        ep = cell.run(timed, seed=EVAL_SEED0 + k)
        kp = episode_plan(ep, {"policy": name, "exploration": "none", "episodes": 0, "seed": EVAL_SEED0 + k}).kpis
        rows.append((ep.total_reward, ep.makespan, kp["human_idle"], kp["cobot_idle"]))
    return rows, decisions


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--products", nargs="+", default=["hdd", "meter", "gen20"], choices=list(PRODUCTS))
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--objectives", nargs="+", default=["cycle"], choices=["cycle", "thesis"])
    ap.add_argument("--rolling-limit", type=float, default=0.2)
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON (the dashboard's "
                    "recommendation reads hrc_core/results/robustness.json)")
    args = ap.parse_args()
    out = {"episodes": args.episodes, "eval_seed0": EVAL_SEED0, "rolling_limit": args.rolling_limit,
           "uncertainty": "variable times and failures", "rows": []}
    print(f"robustness: variable times and failures on, skill medium, default weights; {args.episodes} episodes "
          f"per cell on seeds {EVAL_SEED0}..{EVAL_SEED0 + args.episodes - 1}; rolling budget "
          f"{args.rolling_limit} (CP-SAT deterministic time, 1 worker); repair from the nominal optimum")
    head = (f"{'objective':9} {'product':8} {'policy':8} {'mean R':>8} {'p5 R':>8} {'mean MS':>8} {'p95 MS':>7} "
            f"{'h idle':>7} {'c idle':>7} {'dec p95 s':>10} {'wall s':>7} {'gap to rolling %':>16}")
    print(head)
    print("-" * len(head))
    for objective in args.objectives:
        for key in args.products:
            product = PRODUCTS[key]()
            cell = Cell(product, CellSettings(variable_times=True, failures=True, objective=objective))
            res = {}
            for name in POLICIES:
                t = time.perf_counter()
                rows, dec = run_policy(cell, name, args.episodes, args.rolling_limit)
                res[name] = (rows, dec, time.perf_counter() - t)
            ref = statistics.mean(r[0] for r in res["rolling"][0])
            for name in POLICIES:
                rows, dec, wall = res[name]
                mean_r = statistics.mean(r[0] for r in rows)
                out["rows"].append({"objective": objective, "product": key, "n": product.n, "policy": name,
                                    "mean_reward": round(mean_r, 3),
                                    "mean_makespan": round(statistics.mean(r[1] for r in rows), 3),
                                    "decision_p95_s": pct(dec, 0.95)})
                print(f"{objective:9} {key:8} {name:8} {mean_r:8.2f} {pct([r[0] for r in rows], 0.05):8.2f} "
                      f"{statistics.mean(r[1] for r in rows):8.2f} {pct([r[1] for r in rows], 0.95):7.1f} "
                      f"{statistics.mean(r[2] for r in rows):7.2f} {statistics.mean(r[3] for r in rows):7.2f} "
                      f"{pct(dec, 0.95):10.5f} {wall:7.1f} {100 * (mean_r - ref) / abs(ref):16.2f}", flush=True)
            if args.json:
                Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
