"""Speed of a study (SPEC §8): rows per second with 1 and 2 Ray workers, Ray's start-up, the simplex study.

All in one run, so that the ratios compare like with like on a shared machine:

1. the same batch of rows (the first ``--rows`` of ``studies/weights_simplex.toml``, trained
   planner, 300 episodes, the electric meter) in this process without Ray (the baseline),
   then on one local Ray of 2 CPUs with 1 row and with 2 rows in flight, alternately
   (``--rounds``); rows/s of each and the 2-worker speed-up over 1 worker (target >= 1.7 on
   a 2-core machine);
2. Ray's start-up cost (``ray.init`` of a local Ray until it answers), per start;
3. the whole simplex study (66 rows) with 2 workers, wall time including Ray's start
   (target <= 2 min here), unless ``--no-simplex``.

The machine's load (``os.getloadavg``) is printed before and after: other work on the cores
slows the 2-worker figure first. Ray runs its workers at niceness 15 by default; this script
runs them at the driver's (normal) priority, as the in-process baseline. Writes ``benchmarks/results/study.md``.

Run: python benchmarks/study.py [--rows 8] [--rounds 2] [--no-simplex]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hrc_core.study import SerialExecutor, expand, load_study, run_study  # noqa: E402
from hrc_core.study_ray import RayExecutor  # noqa: E402
from hrc_core.study_table import read_table  # noqa: E402

SIMPLEX = ROOT / "studies" / "weights_simplex.toml"
RESULTS = ROOT / "benchmarks" / "results" / "study.md"


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed_rows(executor, specs) -> float:
    """Seconds to run ``specs`` on ``executor`` (start-up excluded), rows drained as they finish."""
    t0 = time.perf_counter()
    n = sum(1 for _ in executor.run(specs))
    assert n == len(specs)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=8, help="rows in the speed batch (default 8)")
    ap.add_argument("--rounds", type=int, default=2, help="alternate 1 and 2 workers this many times (default 2)")
    ap.add_argument("--no-simplex", action="store_true", help="skip the whole simplex study")
    ap.add_argument("--full-rows", action="store_true",
                    help="train every row all 300 episodes (no early stopping): rows of seconds, not tenths")
    args = ap.parse_args(argv)
    # Ray runs its workers 15 nicer than the driver (its default, kept by hrc_core.study_ray). At
    # niceness 15 a row gets only what other work leaves idle, so neither the baseline nor a second
    # worker could show anything on a shared machine: here the workers keep the driver's priority
    # (RAY_worker_niceness=0), the in-process baseline's.
    os.environ["RAY_worker_niceness"] = "0"
    study = load_study(SIMPLEX)
    if args.full_rows:   # early stopping ends a meter row after ~40 episodes (~0.4 s): Ray's overhead then dominates
        study = dataclasses.replace(study, training={**study.training, "early_stop": None})
    specs = expand(study)[: args.rows]
    lines = [f"# Speed of a study (benchmarks/study.py)", "",
             f"{os.cpu_count()} CPUs; load average before: {load()}", ""]
    print(lines[2], flush=True)

    # one local Ray of 2 CPUs; "1 worker" = one row in flight at a time. The two are measured
    # alternately, twice, so that a change of the machine's load hits both alike.
    serial = timed_rows(SerialExecutor(), specs)
    starts = []
    ex = RayExecutor(workers=2)
    starts.append(ex.startup_seconds)
    seconds = {1: 0.0, 2: 0.0}
    try:
        timed_rows(ex, specs[:2])                    # warm both workers (imports, first row)
        for _ in range(args.rounds):
            for workers in (1, 2):
                ex.limit = workers
                seconds[workers] += timed_rows(ex, specs)
    finally:
        ex.close()
    rates = {w: args.rounds * len(specs) / seconds[w] for w in seconds}
    base = len(specs) / serial
    lines += [f"Speed batch: the first {len(specs)} rows of the simplex study (trained, 300 episodes"
              f"{', no early stopping' if args.full_rows else ', early stopping as by default'}, "
              f"electric meter) on one local Ray of 2 CPUs, workers warmed first; 1 and 2 rows in flight "
              f"measured alternately, {args.rounds} rounds each.", "",
              "| run | rows/s | vs. in-process |", "|---|---|---|",
              f"| in process, no Ray | {base:.3f} | 1.00 |",
              f"| Ray, 1 worker | {rates[1]:.3f} | {rates[1] / base:.2f} |",
              f"| Ray, 2 workers | {rates[2]:.3f} | {rates[2] / base:.2f} |", "",
              f"**2 workers / 1 worker: {rates[2] / rates[1]:.2f}x** (target >= 1.7)", ""]
    t0 = time.perf_counter()
    ex = RayExecutor(workers=2)
    starts.append(time.perf_counter() - t0)
    ex.close()
    lines += [f"Ray start-up (local, ray.init until ready): " + ", ".join(f"{s:.1f} s" for s in starts), ""]
    print("\n".join(lines[4:]), flush=True)

    if not args.no_simplex:
        out = Path(tempfile.mkdtemp(prefix="study-bench-"))
        try:
            t0 = time.perf_counter()
            ex = RayExecutor(workers=2)
            prog = run_study(study, out, ex, progress=lambda p: None)
            wall = time.perf_counter() - t0
            cpu = float(read_table(out)["cpu_seconds"].sum())
        finally:
            shutil.rmtree(out, ignore_errors=True)
        line = (f"Simplex study (studies/weights_simplex.toml, {prog.total} rows, 2 workers): "
                f"**{wall:.0f} s** wall, Ray's start included (target <= 120 s). The rows' own CPU time "
                f"adds up to {cpu:.0f} s: {cpu / 2:.0f} s on two otherwise idle cores.")
        lines += [line, ""]
        print(line, flush=True)
    lines += [f"Load average after: {load()}", ""]
    print(lines[-2])
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    results = RESULTS.with_name("study_full_rows.md") if args.full_rows else RESULTS
    results.write_text("\n".join(lines), encoding="utf-8")
    print(f"-> {results.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
