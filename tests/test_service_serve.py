"""hrc_core/service/serve.py beyond what the HTTP and OPC UA tests start through it: what is frozen out of the
garbage collector's sight before the first request (issue 27's p99: a full collection over SciPy's and
OR-Tools' objects held every request in flight)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_libraries_a_cell_needs_are_imported_and_frozen_before_the_service_answers():
    code = ("import gc, json, sys\n"
            "from hrc_core.service.serve import freeze_what_lives\n"
            "before = {m: m in sys.modules for m in ('skfuzzy', 'scipy', 'ortools')}\n"
            "frozen = freeze_what_lives()\n"
            "after = {m: m in sys.modules for m in ('skfuzzy', 'scipy', 'ortools')}\n"
            "print(json.dumps([before, after, frozen, gc.get_freeze_count(), len(gc.get_objects())]))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    before, after, frozen, count, tracked = json.loads(out.stdout.splitlines()[-1])
    assert not any(before.values()) and all(after.values())     # a cell's libraries come with the freeze
    assert frozen == count > 10 * tracked                        # most of the heap is out of the collector's way
