"""The benchmark a user can trust: every planner on the same products, and robustness under uncertainty.

Part 1, comparison (deterministic crisp model): for both case studies and
generated products of 15, 20, 35, 50, 100 and 200 components, for each skill
level: episode reward, gap to the exact optimum (or to its bound when only
FEASIBLE), makespan, the other KPIs and wall time, for the exact planner, the
fuzzy-guided DQN, the DQN with random exploration, the DQN with none, the
copilot alone, greedy and random.

Part 2, robustness: seeded episodes with variable times and cobot failures;
the real-time policies (trained agents, copilot, greedy) against the exact
nominal plan executed as fixed per-operator lists with repair. Mean and 95th
percentile of reward and makespan; invalid or stuck episodes (must be 0).

Writes Markdown and CSV to benchmarks/out/ and prints the Markdown.
Run: python benchmarks/compare.py [--sizes 15,35] [--skills medium] [--episodes 300] [--robust 200]
"""
from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, generate_product, load_product  # noqa: E402
from hrc_core.cell import CellStuck  # noqa: E402
from hrc_core.exact import optimal_lists, solve  # noqa: E402
from hrc_core.plan import episode_plan, validate_plan  # noqa: E402
from hrc_core.policies import FixedListPolicy, make_policy  # noqa: E402
from hrc_core.training import TrainingSettings, train, trained_plan  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "out"
KPIS = ("makespan", "quality", "tool_changes", "cobot_tasks", "human_hazardous", "human_ergonomic")


def products(sizes):
    yield "electric meter (35)", load_product(ROOT / "data" / "electric_meter.csv")
    yield "hard disk drive (15)", load_product(ROOT / "data" / "hard_disk_drive.csv")
    for n in sizes:
        yield f"generated {n}", generate_product(n, seed=0)


def compare(sizes, skills, episodes, seed) -> list[dict]:
    rows = []
    for name, product in products(sizes):
        for skill in skills:
            cell = Cell(product, CellSettings(skill=skill))
            t0 = time.perf_counter()
            limit = 20.0 if product.n <= 35 else 60.0
            ex = solve(cell, time_limit=limit)
            entries = [("exact", ex.plan, time.perf_counter() - t0, ex.status)]
            for exploration in ("fuzzy", "random", "none"):
                t0 = time.perf_counter()
                trained, res = train(cell, TrainingSettings(episodes=episodes, exploration=exploration, seed=seed))
                entries.append((f"DQN {exploration}", trained_plan(trained, res), time.perf_counter() - t0, ""))
            for policy in ("fuzzy", "greedy", "random"):
                t0 = time.perf_counter()
                pol = make_policy(policy, cell, seed)
                plan = episode_plan(cell.run(pol, seed=seed))
                label = {"fuzzy": "copilot alone"}.get(policy, policy)
                entries.append((label, plan, time.perf_counter() - t0, ""))
            ref = ex.reward if ex.status == "OPTIMAL" else ex.bound
            for method, plan, wall, status in entries:
                assert validate_plan(plan, product) == [], (name, method)
                k = plan.kpis
                rows.append({"product": name, "skill": skill, "method": method, "status": status,
                             "reward": round(k["episode_reward"], 2),
                             "gap_%": round(100 * (ref - k["episode_reward"]) / abs(ref), 2),
                             **{key: k[key] for key in KPIS}, "wall_s": round(wall, 2)})
            print(f"  {name} / {skill}: exact {ex.status} {ex.reward:.1f} (bound {ex.bound:.1f})", file=sys.stderr,
                  flush=True)
    return rows


def robustness(episodes_train, n_episodes, seed) -> list[dict]:
    rows = []
    settings = CellSettings(variable_times=True, failures=True)
    for name, product in (("electric meter (35)", load_product(ROOT / "data" / "electric_meter.csv")),
                          ("hard disk drive (15)", load_product(ROOT / "data" / "hard_disk_drive.csv"))):
        nominal = Cell(product, CellSettings())
        ex = solve(nominal, time_limit=20.0)
        cell = Cell(product, settings)
        trained, _ = train(cell, TrainingSettings(episodes=episodes_train, seed=seed))
        fixed = FixedListPolicy(optimal_lists(ex))
        policies = {"trained agents": trained.policy, "copilot alone": make_policy("fuzzy", cell),
                    "greedy": make_policy("greedy", cell), "exact plan, fixed lists + repair": fixed}
        for label, pol in policies.items():
            rewards, spans, bad, stuck, repairs = [], [], 0, 0, 0
            for k in range(n_episodes):
                if isinstance(pol, FixedListPolicy):
                    pol.reset()
                try:
                    ep = cell.run(pol, seed=10_000 + k)
                except CellStuck:
                    stuck += 1
                    continue
                plan = episode_plan(ep)
                if validate_plan(plan, product):
                    bad += 1
                rewards.append(plan.kpis["episode_reward"])
                spans.append(plan.kpis["makespan"])
                if isinstance(pol, FixedListPolicy):
                    repairs += pol.repairs
            rows.append({"product": name, "policy": label, "episodes": n_episodes,
                         "reward_mean": round(statistics.mean(rewards), 2),
                         "reward_p95": round(float(np.percentile(rewards, 95)), 2),
                         "reward_p5": round(float(np.percentile(rewards, 5)), 2),
                         "makespan_mean": round(statistics.mean(spans), 2),
                         "makespan_p95": round(float(np.percentile(spans, 95)), 2),
                         "invalid": bad, "stuck": stuck, "repairs": repairs})
        print(f"  robustness {name}: exact nominal {ex.status} {ex.reward:.1f}", file=sys.stderr, flush=True)
    return rows


def markdown(rows: list[dict]) -> str:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def summary(rows: list[dict]) -> str:
    """One line per product and skill: the optimum, then each method's gap in % (the README's table)."""
    methods = ["DQN fuzzy", "DQN random", "DQN none", "copilot alone", "greedy", "random"]
    cols = (["product", "skill", "optimum (exact)", "exact s"] + [f"{m} gap %" for m in methods]
            + ["DQN fuzzy above greedy", "DQN fuzzy s"])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    cases: dict = {}
    for r in rows:
        cases.setdefault((r["product"], r["skill"]), {})[r["method"]] = r
    for (product, skill), by in cases.items():
        ex, dqn, greedy = by["exact"], by["DQN fuzzy"], by["greedy"]
        above = float(dqn["reward"]) - float(greedy["reward"])
        lines.append("| " + " | ".join([product, skill, f"{ex['reward']} ({ex['status']})", str(ex["wall_s"])]
                                       + [str(by[m]["gap_%"]) for m in methods]
                                       + [f"{above:+g}", str(dqn["wall_s"])]) + " |")
    return "\n".join(lines)


def write(rows, stem):
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (OUT / f"{stem}.md").write_text(markdown(rows) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="15,20,35,50,100,200")
    ap.add_argument("--skills", default="acceptable,medium,high")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--robust", type=int, default=200, help="episodes of the robustness study (0: skip)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-compare", action="store_true")
    ap.add_argument("--summary-only", action="store_true",
                    help="print the summary table of the last run (benchmarks/out/compare.csv) and stop")
    args = ap.parse_args()
    if args.summary_only:
        with open(OUT / "compare.csv", newline="") as f:
            print(summary(list(csv.DictReader(f))))
        return
    if not args.skip_compare:
        rows = compare([int(x) for x in args.sizes.split(",") if x], args.skills.split(","), args.episodes, args.seed)
        write(rows, "compare")
        (OUT / "summary.md").write_text(summary(rows) + "\n")
        print("## Comparison (deterministic crisp model; gap to the exact optimum, or to its bound)\n")
        print(markdown(rows))
        print("\n## Summary\n")
        print(summary(rows))
    if args.robust:
        rows = robustness(args.episodes, args.robust, args.seed)
        write(rows, "robustness")
        print(f"\n## Robustness: {args.robust} seeded episodes with variable times and cobot failures\n")
        print(markdown(rows))


if __name__ == "__main__":
    main()
