"""Live dispatch latency: one decision (a report and the next assignment) on a 200-component product.

Target: under 10 ms a decision. A baseline measured in the same run: one
call of the simulator's own episode step (Cell.run of a whole episode,
divided by its decisions), so the figure can be read against this machine.
Run: python benchmarks/dispatch.py
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, generate_product  # noqa: E402
from hrc_core.dispatch import Dispatcher  # noqa: E402
from hrc_core.policies import Copilot  # noqa: E402
from hrc_core.training import TrainingSettings, train  # noqa: E402


def decision_times(d: Dispatcher) -> list[float]:
    times = []
    d.start()
    while not d.finished:
        end, op = min((a.end, op) for op, a in enumerate(d.ep.current) if a is not None)
        a = d.ep.current[op]
        t0 = time.perf_counter()
        d.report(("human", "cobot")[op], d.cell.task_id(a.task), "done" if a.completed else "failed", end)
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    product = generate_product(200, seed=0)
    cell = Cell(product)
    copilot = Copilot(cell)
    t0 = time.perf_counter()
    ep = cell.run(copilot)
    base = (time.perf_counter() - t0) / len(ep.attempts)
    print(f"baseline: the simulator's own decision with the copilot, {base * 1e3:.3f} ms")
    trained, _ = train(cell, TrainingSettings(episodes=3))
    for label, d in (("copilot alone", Dispatcher(product)), ("trained agents", Dispatcher(product, trained))):
        ts = decision_times(d)
        ts.sort()
        p95 = ts[int(0.95 * len(ts))]
        print(f"{label:15}: {len(ts)} decisions, median {statistics.median(ts) * 1e3:.3f} ms, "
              f"p95 {p95 * 1e3:.3f} ms, max {ts[-1] * 1e3:.3f} ms, median/baseline {statistics.median(ts) / base:.1f}x "
              f"(target < 10 ms: {'met' if p95 < 0.010 else 'NOT met'})")


if __name__ == "__main__":
    main()
