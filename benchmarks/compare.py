"""The benchmark a user can trust: every planner on the same products, on both objectives,
and robustness under uncertainty.

Part 1, comparison (deterministic crisp model): for both case studies and
generated products of 15, 20, 35, 50, 100 and 200 components, for each skill
level and each objective (``cycle``, the default, SPEC §2.6, and ``thesis``):
episode reward, gap to the exact optimum of that objective (or to its bound
when only FEASIBLE), makespan, each operator's idle time, the other KPIs and
wall time, for the exact planner, the fuzzy-guided DQN, the DQN with random
exploration, the DQN with none, the copilot alone, greedy and random. Each
DQN is trained on the objective of its row.

Part 2, robustness (objective ``cycle`` unless ``--robust-objectives`` says
otherwise): seeded episodes with variable times and cobot failures; the
real-time policies (trained agents: by default they learn on the nominal cell,
``nominal_training``; and agents that learn on the uncertain cell; copilot, greedy)
against the exact nominal plan executed as fixed per-operator lists with repair. Mean and 5th/95th
percentile of reward and makespan, mean idle times; invalid or stuck episodes
(must be 0).

Targets (issue 12), printed at the end: on objective ``cycle``, for both case
studies and generated 20, 35, 50, 100 at each skill the fuzzy-guided DQN's plan
earns >= 99 % of the proven optimum and >= greedy; under uncertainty the
trained agents' mean makespan <= the repaired optimal plan's and their mean
reward >= it on both case studies.

Writes Markdown and CSV to ``--out`` (default benchmarks/out/) and prints the Markdown.
Run: python benchmarks/compare.py [--sizes 15,35] [--skills medium] [--objectives cycle,thesis]
     [--episodes 300] [--robust 200] [--out benchmarks/results]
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
KPIS = ("makespan", "human_idle", "cobot_idle", "cycle_cost", "quality", "tool_changes", "cobot_tasks",
        "human_hazardous", "human_ergonomic")
TARGET_SIZES = (20, 35, 50, 100)


EXACT_LIMIT = None
"""Time limit of the exact planner per case (None: 20 s up to 100 components, 60 s above)."""


def products(sizes, case_studies=True):
    if case_studies:
        yield "electric meter (35)", load_product(ROOT / "data" / "electric_meter.csv")
        yield "hard disk drive (15)", load_product(ROOT / "data" / "hard_disk_drive.csv")
    for n in sizes:
        yield f"generated {n}", generate_product(n, seed=0)


def compare(sizes, skills, episodes, seed, objectives=("cycle", "thesis"),
            explorations=("fuzzy", "random", "none"), case_studies=True) -> list[dict]:
    rows = []
    for name, product in products(sizes, case_studies):
        for skill in skills:
            for objective in objectives:
                rows += compare_case(name, product, skill, objective, episodes, seed, explorations)
    return rows


def compare_case(name, product, skill, objective, episodes, seed, explorations) -> list[dict]:
    rows = []
    cell = Cell(product, CellSettings(skill=skill, objective=objective))
    t0 = time.perf_counter()
    limit = EXACT_LIMIT or (20.0 if product.n <= 100 else 60.0)
    ex = solve(cell, time_limit=limit)
    entries = [("exact", ex.plan, time.perf_counter() - t0, ex.status)]
    for exploration in explorations:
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
        rows.append({"product": name, "skill": skill, "objective": objective, "method": method, "status": status,
                     "reward": round(k["episode_reward"], 2),
                     "gap_%": round(100 * (ref - k["episode_reward"]) / abs(ref), 2),
                     **{key: round(k[key], 2) for key in KPIS}, "wall_s": round(wall, 2)})
    print(f"  {name} / {skill} / {objective}: exact {ex.status} {ex.reward:.1f} (bound {ex.bound:.1f}, "
          f"{ex.wall_seconds:.1f} s)", file=sys.stderr, flush=True)
    return rows


def robustness(episodes_train, n_episodes, seed, objective="cycle") -> list[dict]:
    rows = []
    settings = CellSettings(variable_times=True, failures=True, objective=objective)
    for name, product in (("electric meter (35)", load_product(ROOT / "data" / "electric_meter.csv")),
                          ("hard disk drive (15)", load_product(ROOT / "data" / "hard_disk_drive.csv"))):
        nominal = Cell(product, CellSettings(objective=objective))
        # one worker, as hrc_core.policies.repair_policy and the agents' anchor solve it: the nominal
        # optimum has ties, and with several workers CP-SAT returns one or another from run to run
        # (repair then gave 364.05 / 59.98, 362.785 / 60.01 and, with one worker, 363.94 / 59.955
        # on the electric meter)
        ex = solve(nominal, time_limit=20.0, workers=1)
        cell = Cell(product, settings)
        trained, _ = train(cell, TrainingSettings(episodes=episodes_train, seed=seed))
        # the default before the plan anchor (issue 13): learn on the nominal cell, play on the uncertain one
        on_nominal, _ = train(cell, TrainingSettings.of(episodes=episodes_train, seed=seed, nominal_training=True,
                                                     anchor=False, validation=0))
        fixed = FixedListPolicy(optimal_lists(ex))
        policies = {"trained agents": trained.policy,
                    "agents trained on the nominal cell, no anchor": on_nominal.policy, "copilot alone": make_policy("fuzzy", cell),
                    "greedy": make_policy("greedy", cell), "exact plan, fixed lists + repair": fixed}
        for label, pol in policies.items():
            rewards, spans, idle_h, idle_c, bad, stuck, repairs = [], [], [], [], 0, 0, 0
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
                idle_h.append(plan.kpis["human_idle"])
                idle_c.append(plan.kpis["cobot_idle"])
                if isinstance(pol, FixedListPolicy):
                    repairs += pol.repairs
            rows.append({"product": name, "objective": objective, "policy": label, "episodes": n_episodes,
                         "reward_mean": round(statistics.mean(rewards), 3),
                         "reward_p95": round(float(np.percentile(rewards, 95)), 2),
                         "reward_p5": round(float(np.percentile(rewards, 5)), 2),
                         "makespan_mean": round(statistics.mean(spans), 3),
                         "makespan_p95": round(float(np.percentile(spans, 95)), 2),
                         "human_idle_mean": round(statistics.mean(idle_h), 2),
                         "cobot_idle_mean": round(statistics.mean(idle_c), 2),
                         "invalid": bad, "stuck": stuck, "repairs": repairs})
        print(f"  robustness {name} / {objective}: exact nominal {ex.status} {ex.reward:.1f}", file=sys.stderr,
              flush=True)
    return rows


def markdown(rows: list[dict]) -> str:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def summary(rows: list[dict], objective: str = "cycle") -> str:
    """One line per product and skill on one objective: the optimum and its makespan, then each
    method's gap in % (the README's table keeps the cycle objective's)."""
    methods = [m for m in ("DQN fuzzy", "DQN random", "DQN none", "copilot alone", "greedy", "random")
               if any(r["method"] == m for r in rows)]
    cols = (["product", "skill", "optimum (exact)", "makespan", "exact s"] + [f"{m} gap %" for m in methods]
            + ["DQN fuzzy makespan", "DQN fuzzy above greedy", "DQN fuzzy s"])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    cases: dict = {}
    for r in rows:
        if r.get("objective", "thesis") == objective:
            cases.setdefault((r["product"], r["skill"]), {})[r["method"]] = r
    for (product, skill), by in cases.items():
        ex, dqn, greedy = by["exact"], by["DQN fuzzy"], by["greedy"]
        above = float(dqn["reward"]) - float(greedy["reward"])
        lines.append("| " + " | ".join([product, skill, f"{ex['reward']} ({ex['status']})", str(ex["makespan"]),
                                        str(ex["wall_s"])]
                                       + [str(by[m]["gap_%"]) for m in methods]
                                       + [str(dqn["makespan"]), f"{above:+g}", str(dqn["wall_s"])]) + " |")
    return "\n".join(lines)


def short_summary(rows: list[dict], skill: str = "medium") -> str:
    """The README's table: one line per product at one skill, both objectives, the DQN (fuzzy
    exploration) and greedy against the proven optimum, with the makespans."""
    cols = ["product", "cycle optimum (makespan)", "DQN gap % (makespan)", "greedy gap % (makespan)",
            "thesis optimum (makespan)", "DQN gap % (makespan)", "greedy gap % (makespan)"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    cases: dict = {}
    for r in rows:
        if r["skill"] == skill:
            cases.setdefault(r["product"], {})[(r["objective"], r["method"])] = r
    for product, by in cases.items():
        cells = [product]
        for objective in ("cycle", "thesis"):
            ex, dqn, gr = (by.get((objective, m)) for m in ("exact", "DQN fuzzy", "greedy"))
            if ex is None:
                cells += ["–"] * 3
                continue
            cells += [f"{ex['reward']} ({ex['makespan']})", f"{dqn['gap_%']} ({dqn['makespan']})",
                      f"{gr['gap_%']} ({gr['makespan']})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def targets(rows: list[dict], robust: list[dict]) -> list[str]:
    """Issue 12's targets, each as one line saying met or NOT met, with the numbers."""
    out = []
    cases: dict = {}
    for r in rows:
        if r["objective"] == "cycle":
            cases.setdefault((r["product"], r["skill"]), {})[r["method"]] = r
    wanted = ("electric meter", "hard disk drive") + tuple(f"generated {n}" for n in TARGET_SIZES)
    for (product, skill), by in cases.items():
        if not product.startswith(wanted) or "DQN fuzzy" not in by:
            continue
        ex, dqn, greedy = (float(by[m]["reward"]) for m in ("exact", "DQN fuzzy", "greedy"))
        ratio = dqn / ex if ex else float("nan")
        ok = (ratio >= 0.99 if ex > 0 else dqn >= ex) and dqn >= greedy and by["exact"]["status"] == "OPTIMAL"
        out.append(f"{'met    ' if ok else 'NOT met'} {product} / {skill}: learned {dqn:g} = {100 * ratio:.2f} % "
                   f"of the optimum {ex:g} ({by['exact']['status']}), greedy {greedy:g}")
    by_product: dict = {}
    for r in robust:
        if r["objective"] == "cycle":
            by_product.setdefault(r["product"], {})[r["policy"]] = r
    for product, by in by_product.items():
        tr, rep = by["trained agents"], by["exact plan, fixed lists + repair"]
        ok = tr["makespan_mean"] <= rep["makespan_mean"] and tr["reward_mean"] >= rep["reward_mean"]
        out.append(f"{'met    ' if ok else 'NOT met'} robustness {product}: trained agents makespan "
                   f"{tr['makespan_mean']} (repaired optimum {rep['makespan_mean']}), reward {tr['reward_mean']} "
                   f"(repaired optimum {rep['reward_mean']})")
    return out


def write(rows, stem, out: Path):
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / f"{stem}.md").write_text(markdown(rows) + "\n")


def read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="15,20,35,50,100,200")
    ap.add_argument("--skills", default="acceptable,medium,high")
    ap.add_argument("--objectives", default="cycle,thesis")
    ap.add_argument("--explorations", default="fuzzy,random,none")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--robust", type=int, default=200, help="episodes of the robustness study (0: skip)")
    ap.add_argument("--robust-objectives", default="cycle")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-compare", action="store_true")
    ap.add_argument("--out", default=str(OUT), help="folder of the CSV and Markdown outputs")
    ap.add_argument("--no-case-studies", action="store_true")
    ap.add_argument("--exact-limit", type=float, default=None,
                    help="the exact planner's time limit per case (default 20 s up to 100 components, 60 s above)")
    ap.add_argument("--merge", action="store_true",
                    help="replace, in --out's compare.csv, the rows of the cases run and keep the others")
    ap.add_argument("--summary-only", action="store_true",
                    help="print the summary tables and targets of the last run in --out and stop")
    args = ap.parse_args()
    out = Path(args.out)
    if args.summary_only:
        rows, robust = read(out / "compare.csv"), read(out / "robustness.csv")
        for r in robust:
            for k in ("makespan_mean", "reward_mean"):
                r[k] = float(r[k])
        for objective in args.objectives.split(","):
            print(f"\n## Summary, objective {objective}\n")
            print(summary(rows, objective))
        print("\n## Short summary (README), skill medium\n")
        print(short_summary(rows))
        print("\n## Targets (issue 12)\n")
        print("\n".join(targets(rows, robust)))
        return
    rows, robust = read(out / "compare.csv"), []
    global EXACT_LIMIT
    EXACT_LIMIT = args.exact_limit
    if not args.skip_compare:
        new = compare([int(x) for x in args.sizes.split(",") if x], args.skills.split(","), args.episodes, args.seed,
                      tuple(args.objectives.split(",")), tuple(x for x in args.explorations.split(",") if x),
                      not args.no_case_studies)
        if args.merge:
            done = {(r["product"], r["skill"], r["objective"]) for r in new}
            kept = [r for r in rows if (r["product"], r["skill"], r["objective"]) not in done]
            order = list(dict.fromkeys([(r["product"], r["skill"], r["objective"]) for r in rows + new]))
            by_case: dict = {}
            for r in kept + new:
                by_case.setdefault((r["product"], r["skill"], r["objective"]), []).append(r)
            new = [r for case in order for r in by_case.get(case, [])]
        rows = new
        write(rows, "compare", out)
        print("## Comparison (deterministic crisp model; gap to the exact optimum of the row's objective, "
              "or to its bound)\n")
        print(markdown(rows))
        for objective in args.objectives.split(","):
            (out / f"summary_{objective}.md").write_text(summary(rows, objective) + "\n")
            print(f"\n## Summary, objective {objective}\n")
            print(summary(rows, objective))
    if args.robust:
        for objective in args.robust_objectives.split(","):
            robust += robustness(args.episodes, args.robust, args.seed, objective)
        write(robust, "robustness", out)
        print(f"\n## Robustness: {args.robust} seeded episodes with variable times and cobot failures\n")
        print(markdown(robust))
    print("\n## Targets (issue 12)\n")
    print("\n".join(targets(rows, robust)))


if __name__ == "__main__":
    main()
