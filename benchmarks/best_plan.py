"""The plan handed over is the best the product knows (issue 22, SPEC §5): measured, not assumed.

For each product and each corner of the weights (50/50/50, 100/0/0, 0/100/0, 0/0/100) it runs the
planning path with the project's default settings (:func:`hrc_core.planning.best_plan`: the exact
plan, the agents anchored to it and trained, the copilot alone; the best handed over) and checks:

- the handed-over plan's reward >= the exact plan's and >= the copilot's, in every case;
- its makespan <= the exact plan's wherever their rewards tie;
- the exact planner proves the optimum or is within 1 % of its bound (reported per case).

Products: both case studies, generated 20/35/50/100 (table units), the laptop of
``tests/fixtures/laptop_seconds.csv`` (written from ``data/template.csv``, times in seconds) and 20
generated products with nominal times in seconds (5-40 s a task, 12 to 50 components, seeds 0/1).
Then the time from the Plan page's click to its first result on the electric meter: a
:class:`hrc_core.dashboard.jobs.TrainingJob` is started as the page starts it, and the time until
its first result (the best of the exact plan and the copilot's, shown while the agents train) is
taken, five times (the page redraws its progress every 0.4 s on top of it).

    .venv/bin/python benchmarks/best_plan.py [--quick] > benchmarks/results/best_plan.txt
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hrc_core.cell import Cell  # noqa: E402
from hrc_core.generate import generate_product  # noqa: E402
from hrc_core.plan import validate_plan  # noqa: E402
from hrc_core.planning import EXACT_TIME_LIMIT, Stages, best_plan  # noqa: E402
from hrc_core.product import load_product  # noqa: E402
from hrc_core.rewards import PillarWeights  # noqa: E402
from hrc_core.settings import CellSettings  # noqa: E402
from hrc_core.training import TrainingSettings  # noqa: E402

CORNERS = [(50, 50, 50), (100, 0, 0), (0, 100, 0), (0, 0, 100)]
SECONDS_SIZES = (12, 16, 20, 24, 28, 32, 36, 40, 45, 50)


def products(quick: bool):
    yield "hard disk drive", load_product(ROOT / "data" / "hard_disk_drive.csv")
    yield "electric meter", load_product(ROOT / "data" / "electric_meter.csv")
    yield "laptop (s)", load_product(ROOT / "tests" / "fixtures" / "laptop_seconds.csv")
    for n in ((20, 35) if quick else (20, 35, 50, 100)):
        yield f"generated {n}", generate_product(n, seed=0)
    for n in (SECONDS_SIZES[:2] if quick else SECONDS_SIZES):
        for seed in ((0,) if quick else (0, 1)):
            yield f"gen {n} s seed {seed}", generate_product(n, seed=seed, nominal_times=True)


def one(name: str, product, weights) -> dict:
    cell = Cell(product, CellSettings(weights=PillarWeights(*weights)))
    stages = Stages()
    t0 = time.perf_counter()
    res = best_plan(cell, TrainingSettings(), stages=stages)
    wall = time.perf_counter() - t0
    c = res.candidates
    ex, le, co = c["exact"], c["learned"], c["copilot"]
    reward, makespan = res.plan.kpis["episode_reward"], res.plan.kpis["makespan"]
    tol = 1e-9 * max(1.0, abs(reward))
    ok_reward = reward >= ex.score - tol and reward >= co.score - tol
    ok_makespan = not (abs(reward - ex.score) <= tol and makespan > ex.makespan + 1e-9)
    exact_ok = ex.status == "OPTIMAL" or (ex.gap is not None and ex.gap <= 0.01)
    valid = not validate_plan(res.plan, product)
    return dict(name=name, n=product.n, weights="/".join(map(str, weights)), method=res.method, reward=reward,
                makespan=makespan, exact=ex.score, exact_status=ex.status, gap=ex.gap, exact_s=ex.seconds,
                learned=le.score, learned_s=le.seconds, copilot=co.score, wall=wall, ok_reward=ok_reward,
                ok_makespan=ok_makespan, exact_ok=exact_ok, valid=valid)


def click_to_result(repeats: int = 5) -> list[float]:
    """Seconds from a Plan page's job start to its first result on the electric meter (default settings)."""
    from hrc_core.dashboard.jobs import TrainingJob
    from hrc_core.dashboard.app_state import DEFAULT_EXACT_SECONDS
    data = (ROOT / "data" / "electric_meter.csv").read_bytes()
    product = load_product(data)
    out = []
    for _ in range(repeats):
        job = TrainingJob(product, data, CellSettings(), TrainingSettings(), exact_seconds=DEFAULT_EXACT_SECONDS)
        t0 = time.perf_counter()
        job.start()
        while job.preliminary is None and job.result is None and not job.finished:
            time.sleep(0.01)
        out.append(time.perf_counter() - t0)
        job.join(300)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer products (a smoke run)")
    args = ap.parse_args()
    print(f"the planning path with the default settings: exact ({EXACT_TIME_LIMIT:g} s, 1 worker), "
          "agents anchored and trained, copilot; the best handed over")
    head = (f"{'product':<20} {'n':>4} {'weights':<10} {'handed':<8} {'reward':>12} {'makespan':>9} "
            f"{'exact':>12} {'status':<8} {'gap %':>6} {'learned':>12} {'copilot':>12} {'exact s':>7} "
            f"{'train s':>7} {'wall s':>6}  checks")
    print(head)
    print("-" * len(head))
    rows = []
    for name, product in products(args.quick):
        for w in CORNERS:
            r = one(name, product, w)
            rows.append(r)
            gap = f"{100 * r['gap']:.2f}" if r["gap"] is not None else "-"
            checks = ",".join(k for k in ("ok_reward", "ok_makespan", "exact_ok", "valid") if not r[k]) or "ok"
            print(f"{r['name']:<20} {r['n']:>4} {r['weights']:<10} {r['method']:<8} {r['reward']:>12.2f} "
                  f"{r['makespan']:>9g} {r['exact']:>12.2f} {r['exact_status']:<8} {gap:>6} {r['learned']:>12.2f} "
                  f"{r['copilot']:>12.2f} {r['exact_s']:>7.1f} {r['learned_s']:>7.1f} {r['wall']:>6.1f}  {checks}",
                  flush=True)
    n = len(rows)
    methods = {m: sum(r["method"] == m for r in rows) for m in ("exact", "learned", "copilot")}
    print()
    print(f"{n} cases ({len({r['name'] for r in rows})} products x {len(CORNERS)} weight settings); handed over: "
          + ", ".join(f"{m} {k}" for m, k in methods.items()))
    miss_r = [r for r in rows if not r["ok_reward"]]
    miss_m = [r for r in rows if not r["ok_makespan"]]
    miss_x = [r for r in rows if not r["exact_ok"]]
    print(f"target: handed-over reward >= exact and >= copilot in every case: "
          f"{'met' if not miss_r else f'NOT met ({len(miss_r)} misses)'}")
    print(f"target: makespan <= the exact plan's where the rewards tie: "
          f"{'met' if not miss_m else f'NOT met ({len(miss_m)} misses)'}")
    print(f"every handed-over plan valid: {'yes' if all(r['valid'] for r in rows) else 'NO'}")
    beat = [r for r in rows if r["learned"] > r["exact"] + 1e-9]
    print(f"the learned plan beat the exact plan in {len(beat)} of {n} cases"
          + (": " + "; ".join(f"{r['name']} {r['weights']} +{r['learned'] - r['exact']:.2f}" for r in beat)
             if beat else ""))
    print(f"exact planner proves the optimum or is within 1 % of its bound: {n - len(miss_x)} of {n} cases"
          + ("; not: " + "; ".join(f"{r['name']} {r['weights']} {r['exact_status']} gap "
                                    f"{100 * r['gap']:.2f} %" if r["gap"] is not None else
                                    f"{r['name']} {r['weights']} {r['exact_status']}" for r in miss_x)
             if miss_x else ""))
    times = click_to_result(3 if args.quick else 5)
    med = statistics.median(times)
    print(f"click to first result on the electric meter (job start to its first outcome, default settings), "
          f"{len(times)} runs: " + ", ".join(f"{t:.2f}" for t in times) + f" s; median {med:.2f} s "
          f"(target <= 5 s: {'met' if med <= 5 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
