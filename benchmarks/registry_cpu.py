"""The CPU an event costs the cell service's registry alone (issue 27): no HTTP, no threads, one process.

Creates ``--cells`` copilot cells of the electric meter over a fresh SQLite store (``FULL`` sync, as served),
freezes what lives as ``serve`` does, then reports each cell's busy operator done, round after round, to the
end of every episode, and prints the process CPU an event. Set beside ``benchmarks/cell_load.py``'s service
CPU an event (the same events through uvicorn), it says how much of an event's cost is the planner's code.

    .venv/bin/python benchmarks/registry_cpu.py [--cells 40] [--repeats 3] > benchmarks/results/registry_cpu.txt
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hrc_core.service.cells import CellRegistry  # noqa: E402
from hrc_core.service.serve import freeze_what_lives  # noqa: E402
from hrc_core.store import RunStore  # noqa: E402


def one_run(cells: int) -> tuple[int, float]:
    with tempfile.TemporaryDirectory() as tmp:
        store = RunStore(f"sqlite:///{Path(tmp) / 'cells.sqlite'}")
        reg = CellRegistry(store)
        csv = (ROOT / "data" / "electric_meter.csv").read_text()
        states = {c.cell_id: c.state for c in (reg.create(product_csv=csv, method="copilot") for _ in range(cells))}
        freeze_what_lives()
        events, t0 = 0, time.process_time()
        for n in range(10_000):
            open_ = [(cid, st) for cid, st in states.items() if not st["finished"]]
            if not open_:
                break
            for cid, st in open_:
                op = next((o for o in ("human", "cobot") if st["assignments"][o] is not None), None)
                if op is None:
                    continue
                states[cid] = reg.event(cid, event_id=f"e{n}", operator=op, type="done",
                                        task=st["assignments"][op], time=st["time"] + 1.0, version=st["version"])
                events += 1
        cpu = time.process_time() - t0
        store.close()
        return events, cpu


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    per = []
    print(f"registry_cpu: {args.cells} copilot cells of the electric meter, whole episodes, in one thread, "
          f"SQLite (FULL), python {sys.version.split()[0]}")
    for k in range(args.repeats):
        events, cpu = one_run(args.cells)
        per.append(1000 * cpu / events)
        print(f"  run {k + 1}: {events} events, {cpu:.2f} s CPU, {per[-1]:.2f} ms CPU an event")
    print(f"median {statistics.median(per):.2f} ms CPU an event over {args.repeats} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
