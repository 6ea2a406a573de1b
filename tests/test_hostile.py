"""Every hostile file of tests/fixtures/hostile/ through ``python -m hrc_core validate``, each in its own process.

Each must exit 2 with the lines of its ``.expected`` file on stderr, no
traceback, in bounded time and memory. The bounds are relative to a baseline
measured in the same test (validating a shipped product: the interpreter,
torch and the package cost most of it), so that a slow machine does not fail
the test while a file that makes validation explode does: the 11-row file
with complete precedence took 29 s and 1.75 GB before the fix. The child's
address space is capped too, so that a regression cannot take the machine
down while the test runs.
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HOSTILE = Path(__file__).resolve().parent / "fixtures" / "hostile"
CASES = sorted(p.name[: -len(".expected")] for p in HOSTILE.glob("*.expected"))
EXTRA_SECONDS = 3.0
"""A hostile file may take this much more CPU time than the baseline."""
EXTRA_MB = 100.0
"""And this much more peak memory (resident) than the baseline."""
ADDRESS_SPACE_CAP = 4 * 1024**3


def _cap_memory():  # in the child, before exec
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_CAP, ADDRESS_SPACE_CAP))


# ``python -m hrc_core validate PATH`` exactly (runpy is what -m uses), plus the process's own peak memory:
# VmHWM of its address space, since the rusage peak of a child also counts the (large) pytest process it was
# forked from.
LAUNCH = """
import atexit, os, runpy, sys
def peak():
    with open("/proc/self/status") as f:
        kb = next(line.split()[1] for line in f if line.startswith("VmHWM:"))
    os.write(fd, kb.encode())
fd = int(sys.argv[2])
atexit.register(peak)
sys.argv = ["hrc_core", "validate", sys.argv[1]]
runpy.run_module("hrc_core", run_name="__main__", alter_sys=True)
"""


def validate(path: Path, timeout: float = 120.0) -> tuple[int, str, float, float]:
    """(exit code, stderr, CPU seconds, peak resident MB of its own) of one ``validate`` run.

    CPU time, not wall time: other work on the machine slows the wall clock, not the child's CPU use.
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    read, write = os.pipe()
    proc = subprocess.Popen([sys.executable, "-c", LAUNCH, str(path), str(write)], cwd=ROOT, env=env,
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=_cap_memory)
    os.close(write)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"validate {path.name} ran for more than {timeout:g} s")
    finally:
        with os.fdopen(read, "rb") as fh:
            peak_kb = fh.read()
    seconds, _ = _child_peak[proc.pid]
    return proc.returncode, err.decode("utf-8", "replace"), seconds, int(peak_kb) / 1024.0


_child_peak: dict[int, float] = {}


@pytest.fixture(autouse=True)
def _record_child_peaks(monkeypatch):
    """Popen reaps its child with os.waitpid; use os.wait4 instead to keep each child's own peak memory."""
    real_waitpid = os.waitpid

    def waitpid(pid, options):
        if pid > 0:
            got, status, usage = os.wait4(pid, options)
            if got:
                _child_peak[got] = (usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0)
            return got, status
        return real_waitpid(pid, options)

    monkeypatch.setattr(os, "waitpid", waitpid)


def _check(name: str) -> list[str]:
    expected = [line for line in (HOSTILE / f"{name}.expected").read_text("utf-8").splitlines() if line]
    code, err, seconds, mb = validate(HOSTILE / name)
    missing = [line for line in expected if line not in err]
    if code != 2 or missing or "Traceback" in err:
        return [f"{name}: exit {code}, missing {missing}, stderr:\n{err[:600]}"]
    return [(name, seconds, mb)]


def test_hostile_files_are_refused_in_bounded_time_and_memory():
    assert len(CASES) >= 15, "the hostile fixtures are missing"
    workers = 2   # two at a time keeps the test near 20 s; the baseline runs under the same load
    with ThreadPoolExecutor(workers) as pool:
        baselines = list(pool.map(lambda _: validate(ROOT / "data" / "electric_meter.csv"), range(workers)))
        results = [r for rs in pool.map(_check, CASES) for r in rs]
    assert all(code == 0 for code, *_ in baselines), baselines
    base_seconds = max(s for _, _, s, _ in baselines)
    base_mb = max(mb for *_, mb in baselines)
    failures = [r for r in results if isinstance(r, str)]
    for name, seconds, mb in (r for r in results if not isinstance(r, str)):
        if seconds > base_seconds + EXTRA_SECONDS:
            failures.append(f"{name}: {seconds:.1f} s of CPU (baseline {base_seconds:.1f} s)")
        if mb > base_mb + EXTRA_MB:
            failures.append(f"{name}: {mb:.0f} MB peak (baseline {base_mb:.0f} MB)")
    assert not failures, "\n".join(failures)
