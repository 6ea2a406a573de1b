"""Validation in bounded time and memory for any file under the size limit (issue 11, item 2).

Target: every product file of at most ``MAX_BYTES`` (2,000,000 bytes) is
validated (``python -m hrc_core validate``: read, check, build the graph and
the cell) in under 2 s and 300 MB. Before the fix an 11-row file in which
every component waits for all others took 29 s and 1.75 GB (cycles were
enumerated).

The adversarial set is built at the size limit: complete precedence graphs
(the worst case for cycle search), with short ids to pack in more edges; a
complete acyclic precedence graph; long chains (valid, and closed into one
cycle of 2,000); a star; dense liaison graphs; a cell of unknown ids; a
table of 2,000 rows in which every cell is wrong.

Each case runs in a fresh process that validates it the way the command
does (``load_product`` and the cell) and reports the CPU seconds of
validation (CPU, not wall-clock time: other work on a shared machine does not
count);
and its peak resident memory (VmHWM: its own address space, not the parent's
it was forked from). Baseline, in the same run: validating the shipped electric
meter the same way; memory is given over that baseline (the interpreter and
the package, loaded whatever the file; the command line also loads torch, about
190 MB more, before it reads the file) and time as a ratio to it.

Run: python benchmarks/validate_bounds.py [--out benchmarks/results/validate_bounds.txt]
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import string
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hrc_core.product import MAX_BYTES, MAX_LINKS, MAX_ROWS  # noqa: E402

HEADER = ["id", "name", "strength", "weight", "size", "positioning", "accessibility", "destructive",
          "liaison_score", "liaison_property", "hazardous", "ergonomic_risk", "human_feasibility",
          "cobot_feasibility", "tool", "connections", "origin", "predecessors", "human_time", "cobot_time"]
TIME_BOUND_S, MEMORY_BOUND_MB = 2.0, 300.0

CHILD = """
import json, sys, time
sys.path.insert(0, {root!r})
from hrc_core.cell import Cell
from hrc_core.product import ProductError, load_product
path = sys.argv[1]
t0 = time.process_time()
try:
    product = load_product(path)
    Cell(product)
    result = f"valid, {{product.n}} components"
except ProductError as exc:
    p = exc.problems[0]
    result = f"refused ({{len(exc.problems)}}): " + str(p)[:70]
seconds = time.process_time() - t0
with open("/proc/self/status") as f:
    peak_kb = int(next(line.split()[1] for line in f if line.startswith("VmHWM:")))
print(json.dumps({{"seconds": seconds, "result": result, "rss_mb": peak_kb / 1024}}))
"""


def ids(n: int, short: bool = False) -> list[str]:
    if not short:
        return [str(i) for i in range(1, n + 1)]
    alphabet = string.ascii_letters + string.digits
    out = list(alphabet)
    out += [a + b for a in alphabet for b in alphabet]
    return out[:n]


def table(rows: list[dict]) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(HEADER)
    for r in rows:
        base = dict(name="", strength="1", weight="1", size="1", positioning="1", accessibility="1",
                    destructive="0", liaison_score="1", liaison_property="1", hazardous="0", ergonomic_risk="Low",
                    human_feasibility="10", cobot_feasibility="10", tool="A", connections="", origin="0",
                    predecessors="", human_time="10", cobot_time="10")
        base.update(r)
        w.writerow([base[h] for h in HEADER])
    return buf.getvalue().encode()


def star_rows(names: list[str]) -> list[dict]:
    rows = [dict(id=names[0], origin="1", connections=";".join(names[1:]))]
    return rows + [dict(id=x, connections=names[0]) for x in names[1:]]


def complete_precedence(n: int, short: bool = False) -> bytes:
    names = ids(n, short)
    rows = star_rows(names)
    for r in rows:
        r["predecessors"] = ";".join(x for x in names if x != r["id"])
    return table(rows)


def complete_dag(n: int) -> bytes:
    names = ids(n, True)
    rows = star_rows(names)
    for k, r in enumerate(rows):
        r["predecessors"] = ";".join(names[:k])
    return table(rows)


def chain(n: int, closed: bool) -> bytes:
    names = ids(n)
    rows = [dict(id=x, origin="1" if k == 0 else "0",
                 connections=";".join(names[j] for j in (k - 1, k + 1) if 0 <= j < n),
                 predecessors=names[k - 1] if k else (names[-1] if closed else "")) for k, x in enumerate(names)]
    return table(rows)


def dense_liaison(n: int) -> bytes:
    names = ids(n, True)
    return table([dict(id=x, origin="1" if k == 0 else "0", connections=";".join(y for y in names if y != x))
                  for k, x in enumerate(names)])


def unknown_ids(n: int) -> bytes:
    return table([dict(id="1", origin="1", connections=";".join(f"x{k}" for k in range(n)))])


def all_wrong(n: int) -> bytes:
    return table([dict(id=str(k), strength="-1", weight="w", size="nan", positioning="1e999", accessibility="x",
                       destructive="2", liaison_property="9", ergonomic_risk="bad", tool="", connections="nope",
                       human_time="0", cobot_time="1e308") for k in range(n)])


def largest(make, hi: int) -> tuple[int, bytes]:
    """The largest n (<= hi) whose file is at most MAX_BYTES."""
    lo, best = 1, (1, make(1))
    while lo <= hi:
        mid = (lo + hi) // 2
        data = make(mid)
        if len(data) <= MAX_BYTES:
            best, lo = (mid, data), mid + 1
        else:
            hi = mid - 1
    return best


def within_links(make):
    """``make``, but a file over the size limit when it lists more than MAX_LINKS ids (for :func:`largest`)."""
    def made(n: int) -> bytes:
        data = make(n)
        rows = list(csv.DictReader(io.StringIO(data.decode())))
        count = sum(len([x for x in r[c].split(";") if x]) for r in rows for c in ("connections", "predecessors"))
        return data if count <= MAX_LINKS else b"x" * (MAX_BYTES + 1)
    return made


CASES = {
    "complete precedence, 11 rows (the 1 KB file)": lambda: (11, complete_precedence(11)),
    "complete precedence at the limit": lambda: largest(complete_precedence, MAX_ROWS),
    "complete precedence, short ids": lambda: largest(lambda n: complete_precedence(n, True), MAX_ROWS),
    "complete acyclic precedence (valid)": lambda: largest(complete_dag, MAX_ROWS),
    "complete precedence, at the link limit": lambda: largest(within_links(complete_precedence), MAX_ROWS),
    "complete acyclic precedence, at the link limit (valid)": lambda: largest(within_links(complete_dag), MAX_ROWS),
    "dense liaison graph, at the link limit (valid)": lambda: largest(within_links(dense_liaison), MAX_ROWS),
    "chain of 2,000 (valid)": lambda: (MAX_ROWS, chain(MAX_ROWS, False)),
    "chain of 2,000 closed into a cycle": lambda: (MAX_ROWS, chain(MAX_ROWS, True)),
    "star of 2,000 (valid)": lambda: (MAX_ROWS, table(star_rows(ids(MAX_ROWS)))),
    "dense liaison graph (valid)": lambda: largest(dense_liaison, MAX_ROWS),
    "one cell of unknown ids": lambda: largest(unknown_ids, 400_000),
    "2,000 rows, every cell wrong": lambda: (MAX_ROWS, all_wrong(MAX_ROWS)),
}


def measure(path: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD.format(root=str(ROOT)), str(path)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{path.name}: the child failed\n{proc.stderr}")
    return json.loads(proc.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="also write the table to this file")
    args = ap.parse_args()
    lines = []

    def say(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    with tempfile.TemporaryDirectory() as tmp:
        base = measure(ROOT / "data" / "electric_meter.csv")
        say(f"baseline (electric meter, 35 components): {base['seconds'] * 1000:.1f} ms, "
            f"{base['rss_mb']:.0f} MB resident (the interpreter and the package)")
        say(f"bounds: {TIME_BOUND_S:g} s and {MEMORY_BOUND_MB:g} MB of validation for any file of at most "
            f"{MAX_BYTES:,} bytes")
        say()
        say(f"{'case':46} {'bytes':>9} {'n':>6} {'seconds':>8} {'x base':>7} {'RSS +MB':>8}  result")
        worst_s = worst_mb = 0.0
        for name, make in CASES.items():
            n, data = make()
            path = Path(tmp) / "case.csv"
            path.write_bytes(data)
            m = measure(path)
            over = m["rss_mb"] - base["rss_mb"]
            worst_s, worst_mb = max(worst_s, m["seconds"]), max(worst_mb, over)
            say(f"{name:46} {len(data):>9,} {n:>6,} {m['seconds']:>8.3f} {m['seconds'] / base['seconds']:>7.0f} "
                f"{over:>8.0f}  {m['result']}")
        say()
        ok = worst_s < TIME_BOUND_S and worst_mb < MEMORY_BOUND_MB
        say(f"worst: {worst_s:.2f} s, {worst_mb:.0f} MB -> {'within' if ok else 'OUTSIDE'} the bounds")
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
