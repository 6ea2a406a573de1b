"""The run store's write path alone: is SQLite's fsync where an event's latency goes? (issue 27)

50 threads, each a live session of the store, save their session (a ``--row-kb`` kB dispatch) after
exponential pauses, ``--rate`` saves a second in all, for ``--seconds``; once with the store's
``synchronous=FULL`` (every commit synced to the disk) and once with ``NORMAL`` (synced at checkpoints
only), on a fresh SQLite file each (WAL). Prints each one's save latency p50 / p99 / max.

    python benchmarks/store_writes.py --out benchmarks/results/store_writes.txt
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import threading
import time
from pathlib import Path

from sqlalchemy import event

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from hrc_core.store import RunStore  # noqa: E402


def run(synchronous: str, args) -> str:
    folder = tempfile.mkdtemp()
    store = RunStore(f"sqlite:///{os.path.join(folder, 'runs.sqlite')}")
    if synchronous != "FULL":           # after the store's own pragmas, on every new connection
        event.listen(store.engine, "connect", lambda c, _r: c.execute(f"PRAGMA synchronous={synchronous}"))
        store.engine.dispose()
    dispatch = {"events": [{"t": i} for i in range(40)], "blob": "z" * (args.row_kb * 1000)}
    keys = [store.add_live(product_name=f"c{i}", product_csv=b"x", dispatch=dispatch, clock_start=0.0,
                           components=3) for i in range(args.threads)]
    latencies: list[float] = []
    lock = threading.Lock()

    def cell(key: str, seed: int) -> None:
        rng, version, end = random.Random(seed), 1, time.time() + args.seconds
        while time.time() < end:
            time.sleep(rng.expovariate(args.rate / args.threads))
            t = time.perf_counter()
            version = store.save_live(key, dispatch, version)
            with lock:
                latencies.append((time.perf_counter() - t) * 1000)

    threads = [threading.Thread(target=cell, args=(k, i)) for i, k in enumerate(keys)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    store.close()
    latencies.sort()
    n = len(latencies)
    return (f"synchronous={synchronous:6s} {n} saves ({n / args.seconds:.0f}/s): p50 {latencies[n // 2]:.2f} ms  "
            f"p99 {latencies[int(n * 0.99)]:.2f} ms  max {latencies[-1]:.2f} ms")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--threads", type=int, default=50)
    p.add_argument("--rate", type=float, default=100, help="saves a second, all threads together")
    p.add_argument("--seconds", type=float, default=20)
    p.add_argument("--row-kb", type=int, default=60)
    p.add_argument("--out")
    args = p.parse_args()
    lines = [f"store_writes: {args.threads} threads, {args.rate:g} saves/s in all, {args.row_kb} kB rows, "
             f"{args.seconds:g} s each, SQLite WAL, python {sys.version.split()[0]}, {os.cpu_count()} cores"]
    for synchronous in ("FULL", "NORMAL"):
        lines.append("  " + run(synchronous, args))
        print(lines[-1], flush=True)
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
