"""How long a start waits: validating a file, importing the product module, a page's first load.

    .venv/bin/python benchmarks/startup.py [--repeat 5] [--baseline-rev f1b2348] [--out FILE]

Each figure is the median of ``--repeat`` fresh processes: wall time and the
process's peak resident memory (from ``os.wait4``). Measured, in the same run:

- the interpreter alone (``python -c pass``) and ``python -c "import torch"``;
- ``python -m hrc_core validate data/electric_meter.csv``;
- ``python -c "import hrc_core.product"``;
- a page's first load: a fresh process imports Streamlit's AppTest (not
  timed: a running server has Streamlit loaded), then runs the page once;
  the figure is that run. Pages: the start page, Product, Plan, History,
  Ergonomics (the Live cell page imports the same services as the others).

Each is run on this tree and on the tree of ``--baseline-rev`` (the commit
before issue 15's lazy imports, taken out with ``git archive`` into a
temporary folder), and the table gives new / old. For each process it also
says whether torch, OR-Tools, plotly or scikit-fuzzy were loaded.

Targets: validate <= 1 s, a page's first load <= 2 s. The machine's load
average is printed first and last: other work on the two cores stretches
every figure, the ratios less.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "ortools", "plotly", "skfuzzy")
PRODUCT = "data/electric_meter.csv"
PAGES = ("app.py", "pages/1_Product.py", "pages/2_Plan.py", "pages/3_History.py", "pages/5_Ergonomics.py")

# Run in the child: report which heavy modules were loaded, as JSON on the last line of stdout.
_REPORT = ("import json, sys; print(json.dumps({'heavy': [m for m in %r if m in sys.modules]}))" % (HEAVY,))
_PAGE = """
import json, sys, time
from streamlit.testing.v1 import AppTest
page = sys.argv[1]
t = time.perf_counter()
at = AppTest.from_file(page, default_timeout=120).run()
seconds = time.perf_counter() - t
print(json.dumps({"page_seconds": seconds, "errors": [str(e.value)[:200] for e in at.exception],
                  "heavy": [m for m in %r if m in sys.modules]}))
""" % (HEAVY,)


def popen_rusage(args: list[str], cwd: Path, env: dict) -> dict:
    """One fresh process: wall seconds, its own peak RSS in MB (``os.wait4``), and the
    JSON it printed last."""
    with tempfile.TemporaryFile() as errfile:
        t = time.perf_counter()
        proc = subprocess.Popen(args, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=errfile)
        out = proc.stdout.read()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t
        proc.stdout.close()
        code = os.waitstatus_to_exitcode(status)
        if code != 0:
            errfile.seek(0)
            raise SystemExit(f"{' '.join(args)[:200]} failed ({code}):\n{errfile.read().decode()[-2000:]}")
    lines = [line for line in out.decode().splitlines() if line.startswith("{")]
    info = json.loads(lines[-1]) if lines else {}
    info["wall"] = wall
    info["rss_mb"] = usage.ru_maxrss / 1024
    return info


def measure(name: str, args: list[str], tree: Path, repeat: int, env: dict, key: str = "wall") -> dict:
    runs = [popen_rusage(args, tree, env) for _ in range(repeat)]
    return {"name": name, "seconds": statistics.median(r[key] for r in runs),
            "rss_mb": statistics.median(r["rss_mb"] for r in runs),
            "heavy": sorted(set().union(*(r.get("heavy", []) for r in runs))),
            "errors": [e for r in runs for e in r.get("errors", [])]}


def old_tree(rev: str, into: Path) -> Path:
    """The project's files at ``rev``, taken out with ``git archive``."""
    archive = into / "old.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "archive", rev, "hrc_core", "pages", "app.py", "data"], cwd=ROOT, stdout=f,
                       check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "old", filter="data")
    return into / "old"


def cases(py: str) -> list[tuple[str, list[str], str]]:
    """(name, command, which figure) of everything measured on both trees."""
    # python -m runs a module through runpy too; this adds only the report at exit
    validate = ("import atexit, runpy, sys; atexit.register(lambda: exec(%r)); "
                "sys.argv = ['hrc_core', 'validate', %r]; runpy.run_module('hrc_core', run_name='__main__')"
                % (_REPORT, PRODUCT))
    out = [("python -m hrc_core validate", [py, "-c", validate], "wall"),
           ("import hrc_core.product", [py, "-c", "import hrc_core.product; " + _REPORT], "wall")]
    for page in PAGES:
        out.append((f"first load of {page}", [py, "-c", _PAGE, page], "page_seconds"))
    return out


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline-rev", default="f1b2348", help="the tree compared with (default f1b2348)")
    ap.add_argument("--out", help="also write the report to this file")
    args = ap.parse_args()
    py = sys.executable
    lines = [f"load average at start: {load()}", f"python {sys.version.split()[0]}, repeat {args.repeat}, "
             f"medians; baseline tree: {args.baseline_rev}", ""]
    print("\n".join(lines), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = old_tree(args.baseline_rev, tmp)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "HRC_DATABASE_URL")}
        env["HRC_DATABASE_URL"] = f"sqlite:///{tmp / 'runs.sqlite'}"
        base = [measure("python -c pass", [py, "-c", "pass"], ROOT, args.repeat, env),
                measure("python -c 'import torch'", [py, "-c", "import torch; " + _REPORT], ROOT, args.repeat, env)]
        head = f"{'':44} {'wall s':>8} {'peak MB':>8}   loaded"
        rows = [head] + [f"{b['name']:44} {b['seconds']:8.2f} {b['rss_mb']:8.0f}   {', '.join(b['heavy']) or '-'}"
                         for b in base]
        print("\n".join(rows), flush=True)
        rows.append("")
        table = [f"{'':36} {'new s':>7} {'old s':>7} {'new/old':>7}  {'new MB':>6} {'old MB':>6}  "
                 f"loaded now (before)"]
        print(table[0], flush=True)
        for name, cmd, key in cases(py):
            env_new = dict(env, PYTHONPATH=str(ROOT))
            env_old = dict(env, PYTHONPATH=str(old))
            page_new = cmd[:3] + [str(ROOT / cmd[3])] if len(cmd) > 3 else cmd
            page_old = cmd[:3] + [str(old / cmd[3])] if len(cmd) > 3 else cmd
            new = measure(name, page_new, ROOT, args.repeat, env_new, key)
            was = measure(name, page_old, old, args.repeat, env_old, key)
            for m in (new, was):
                if m["errors"]:
                    raise SystemExit(f"{name}: the page raised {m['errors'][0]}")
            line = (f"{name:36} {new['seconds']:7.2f} {was['seconds']:7.2f} {new['seconds'] / was['seconds']:7.2f}  "
                    f"{new['rss_mb']:6.0f} {was['rss_mb']:6.0f}  {', '.join(new['heavy']) or '-'} "
                    f"({', '.join(was['heavy']) or '-'})")
            print(line, flush=True)
            table.append(line)
    tail = ["", "targets: validate <= 1 s, a page's first load <= 2 s (new column)",
            f"load average at end: {load()}"]
    print("\n".join(tail))
    if args.out:
        Path(args.out).write_text("\n".join(lines + rows + table + tail) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
