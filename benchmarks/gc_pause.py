"""How long one full garbage collection holds the cell service, with and without ``gc.freeze()`` (issue 27).

The service's process as ``serve`` builds it (its libraries imported, HTTP and OPC UA up) with ``--cells``
cells created through the registry; then ``--repeats`` full collections timed (CPU seconds of this
process: a collection holds the interpreter, so every request in flight waits that long), first as
served (``freeze_what_lives()`` at the start, as ``serve`` calls it, before any cell), then with the same process
unfrozen (every object scanned, as before the freeze was added).

    python benchmarks/gc_pause.py --out benchmarks/results/gc_pause.txt
"""
from __future__ import annotations

import argparse
import asyncio
import gc
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from hrc_core.service.cells import CellRegistry  # noqa: E402
from hrc_core.service.http import create_app  # noqa: E402
from hrc_core.service.opcua import OpcUaCells  # noqa: E402
from hrc_core.service.serve import freeze_what_lives  # noqa: E402
from hrc_core.store import RunStore  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def collection_ms(repeats: int) -> tuple[float, float]:
    """Median and largest CPU time of one full collection, in ms."""
    times = []
    for _ in range(repeats):
        t = time.process_time()
        gc.collect()
        times.append((time.process_time() - t) * 1000)
    times.sort()
    return times[len(times) // 2], times[-1]


async def main(args) -> list[str]:
    folder = tempfile.mkdtemp()
    registry = CellRegistry(RunStore(f"sqlite:///{os.path.join(folder, 'runs.sqlite')}"))
    create_app(registry=registry, restore=False)
    opc = OpcUaCells(registry, "127.0.0.1", free_port())
    await opc.start()
    csv = (ROOT / "data" / "electric_meter.csv").read_text()

    async def cells(n: int) -> None:
        for _ in range(n):
            await asyncio.to_thread(registry.create, product_csv=csv, method="copilot")
        await asyncio.sleep(1.0)                          # the OPC UA mirror adds their nodes

    frozen = freeze_what_lives()                           # as serve does, before any cell
    await cells(args.cells)
    gc.collect()
    med, top = collection_ms(args.repeats)
    lines = [f"  as served (frozen at the start: {frozen:,} objects), {args.cells} cells made after it "
             f"({len(gc.get_objects()):,} objects tracked): a full collection {med:.1f} ms (median), "
             f"{top:.1f} ms (largest) of {args.repeats}"]
    gc.unfreeze()
    med, top = collection_ms(args.repeats)
    lines.append(f"  the same process unfrozen ({len(gc.get_objects()):,} objects tracked): a full collection "
                 f"{med:.1f} ms (median), {top:.1f} ms (largest) of {args.repeats}")
    await opc.stop()
    return lines


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cells", type=int, default=100)
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--out")
    a = p.parse_args()
    head = (f"gc_pause: the cell service's process, meter cells (copilot), python {sys.version.split()[0]}, "
            f"{os.cpu_count()} cores")
    print(head, flush=True)
    body = asyncio.run(main(a))
    print("\n".join(body))
    if a.out:
        Path(a.out).write_text("\n".join([head, *body]) + "\n")
