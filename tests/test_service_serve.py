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


# ---------------------------------------------------------------- serve --workers
def _http(base: str, method: str, path: str, body=None, key: str | None = None) -> tuple[int, dict]:
    """One request on a new connection (so that the kernel may hand it to either worker)."""
    import urllib.error
    import urllib.request
    req = urllib.request.Request(base + path, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json",
                                          **({"Authorization": f"Bearer {key}"} if key else {})})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def _start(store_url: str, *more: str):
    import os
    import socket
    import time
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HRC_API_TOKEN": ""}
    proc = subprocess.Popen([sys.executable, "-m", "hrc_core", "serve", "--port", str(port), "--opcua-port", "0",
                             "--store", store_url, "--log-level", "warning", *more],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        try:
            if _http(base, "GET", "/v1/health")[0] == 200:
                return proc, base
        except OSError:
            time.sleep(0.1)
    proc.kill()
    raise AssertionError("the service did not come up")


def _play(base: str, csv: str, resend: bool) -> tuple[dict, list[dict]]:
    """Create a copilot cell and report the busy operator's task done until the end; with ``resend`` every event
    is also sent a second time and a stale version once. Returns the plan and the stored event log."""
    status, cell = _http(base, "POST", "/v1/cells", {"product_csv": csv, "method": "copilot"})
    assert status == 201, cell
    cid, key, state = cell["cell_id"], cell["key"], cell["state"]
    for n in range(500):
        if state["finished"]:
            break
        op = next(o for o in ("human", "cobot") if state["assignments"][o] is not None)
        body = {"event_id": f"e{n}", "version": state["version"], "operator": op, "type": "done",
                "task": state["assignments"][op], "time": state["time"] + 1.0}
        status, new = _http(base, "POST", f"/v1/cells/{cid}/events", body, key)
        assert status == 200, new
        if resend:
            again = _http(base, "POST", f"/v1/cells/{cid}/events", body, key)
            assert again == (200, new)                                   # the same answer, no second effect
            if n == 3:
                stale, answer = _http(base, "POST", f"/v1/cells/{cid}/events", {**body, "event_id": "stale"}, key)
                assert stale == 409 and answer["state"]["version"] == new["version"]
        state = new
    assert state["finished"]
    return _http(base, "GET", f"/v1/cells/{cid}/plan", key=key)[1], _http(base, "GET", f"/v1/cells/{cid}/events",
                                                                          key=key)[1]


def test_two_workers_take_every_event_once_whichever_answers_and_end_with_the_service(tmp_path):
    import time
    csv = (ROOT / "data" / "hard_disk_drive.csv").read_text()
    proc, base = _start(f"sqlite:///{tmp_path / 'two.sqlite'}", "--workers", "2")
    try:
        seen, deadline = set(), time.monotonic() + 90                   # the second worker starts after the first
        while seen != {1, 2} and time.monotonic() < deadline:
            seen.add(_http(base, "GET", "/v1/health")[1].get("worker"))
        assert seen == {1, 2}                                            # new connections reach both
        plan, log = _play(base, csv, resend=True)
    finally:
        proc.kill()                                                      # kill -9: the other worker ends too
        proc.wait(10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            _http(base, "GET", "/v1/health")
            time.sleep(0.2)
        except OSError:
            break
    else:
        raise AssertionError("a worker went on answering after the service was killed")
    assert [e["version"] for e in log] == list(range(2, len(log) + 2))   # each event once, in order
    assert [e["event_id"] for e in log] == [f"e{n}" for n in range(len(log))]
    one, base1 = _start(f"sqlite:///{tmp_path / 'one.sqlite'}")
    try:
        reference, _ = _play(base1, csv, resend=False)                   # the same events, one worker
    finally:
        one.terminate()
        one.wait(10)
    assert plan["attempts"] == reference["attempts"] and plan["kpis"] == reference["kpis"]


def test_workers_are_checked_before_anything_starts():
    out = subprocess.run([sys.executable, "-m", "hrc_core", "serve", "--workers", "0", "--opcua-port", "0"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--workers must be a whole number from 1 to 64" in out.stderr
    assert "Traceback" not in out.stderr
