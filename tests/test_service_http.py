"""The cell service over HTTP (SPEC §9): creating and reading cells, events exactly once, stale versions,
keys and tokens, bounded and malformed bodies, no stack traces, CORS, the state stream, hold, close, the
plan; and, on a real uvicorn in a subprocess, kill -9 mid-episode and the cell client."""
from __future__ import annotations

import asyncio
import importlib.util
import json
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from conftest import DATA, free_port
from hrc_core.plan import Plan, validate_plan
from hrc_core.product import MAX_BYTES, load_product
from hrc_core.service.cells import key_hash
from hrc_core.service.http import CREATE_MAX_BYTES, EVENT_MAX_BYTES, State, create_app
from hrc_core.store import RunStore

ROOT = Path(__file__).resolve().parent.parent
DISK_CSV = (DATA / "hard_disk_drive.csv").read_text()
METER_CSV = (DATA / "electric_meter.csv").read_text()
SPEC_KEYS = {"version", "assignments", "reasons", "done", "in_progress", "finished", "kpis"}

@pytest.fixture
def store(tmp_path):
    s = RunStore(f"sqlite:///{tmp_path / 'cells.sqlite'}")
    yield s
    s.close()


@pytest.fixture
def client(store):
    with TestClient(create_app(store, api_token="")) as c:
        yield c


def _new(client, csv=DISK_CSV, **fields) -> dict:
    r = client.post("/v1/cells", json={"product_csv": csv, "method": "copilot", **fields})
    assert r.status_code == 201, r.text
    return r.json()


def _auth(cell) -> dict:
    return {"Authorization": f"Bearer {cell['key']}"}


def _busy(state) -> str:
    return next(op for op in ("human", "cobot") if state["assignments"][op] is not None)


def _event(state, event_id, kind="done", op=None, **extra) -> dict:
    op = op or _busy(state)
    return {"event_id": event_id, "version": state["version"], "operator": op, "type": kind,
            "task": state["assignments"][op], "time": state["time"] + 1.0, **extra}


def _post(client, cell, body):
    return client.post(f"/v1/cells/{cell['cell_id']}/events", json=body, headers=_auth(cell))


def _finish(client, cell, state, prefix="e") -> dict:
    for n in range(500):
        if state["finished"]:
            return state
        r = _post(client, cell, _event(state, f"{prefix}{n}"))
        assert r.status_code == 200, r.text
        state = r.json()
    raise AssertionError("no end")


# ---------------------------------------------------------------- cells and events
def test_a_cell_is_created_read_played_to_the_end_and_its_plan_is_valid(client):
    cell = _new(client)
    assert {"cell_id", "key", "live", "state"} <= set(cell) and cell["key"] != cell["cell_id"] != cell["live"]
    st = client.get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell)).json()
    assert SPEC_KEYS <= set(st) and st == cell["state"] and st["version"] == 1 and st["packml"] == "Idle"
    assert isinstance(st["reasons"]["human"], str) and st["reasons"]["human"].startswith("Task ")
    end = _finish(client, cell, st)
    assert end["finished"] and end["packml"] == "Complete" and end["assignments"] == {"human": None, "cobot": None}
    plan = client.get(f"/v1/cells/{cell['cell_id']}/plan", headers=_auth(cell)).json()
    assert plan["schema"] == "hrc-plan/2" and plan["kpis"] == end["kpis"]
    assert validate_plan(Plan.from_dict(plan), load_product(DISK_CSV.encode(), "disk")) == []
    log = client.get(f"/v1/cells/{cell['cell_id']}/events", headers=_auth(cell)).json()
    assert [e["version"] for e in log] == list(range(2, end["version"] + 1))      # each event once, in order


def test_every_state_answered_is_the_documented_model_field_for_field(client):
    # the event and state routes answer cell_state's dict as it is (not validated again on the hot path):
    # it must be what OpenAPI says, with no field missing or extra, at the start, mid-episode and at the end
    cell = _new(client)
    states = [cell["state"]]
    st = cell["state"]
    for n in range(3):
        st = _post(client, cell, _event(st, f"m{n}")).json()
        states.append(st)
    states.append(client.get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell)).json())
    states.append(_finish(client, cell, st, prefix="z"))
    for st in states:
        assert set(st) == set(State.model_fields), set(st) ^ set(State.model_fields)
        assert State.model_validate(st).model_dump() == st


def test_the_same_event_id_again_gets_the_same_answer_and_no_second_effect(client, store):
    cell = _new(client)
    body = _event(cell["state"], "once")
    first = _post(client, cell, body)
    assert first.status_code == 200 and first.json()["version"] == 2
    again = _post(client, cell, body)
    assert again.status_code == 200 and again.json() == first.json()
    assert client.get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell)).json()["version"] == 2
    assert len(store.cell_events(cell["cell_id"])) == 1
    other = _post(client, cell, {**_event(first.json(), "once")})                 # the id of another event
    assert other.status_code == 422 and other.json()["field"] == "event_id"
    assert client.get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell)).json()["version"] == 2


def test_a_stale_version_is_409_with_the_current_state_and_changes_nothing(client):
    cell = _new(client)
    now = _post(client, cell, _event(cell["state"], "a")).json()
    stale = _post(client, cell, _event({**now, "version": 1}, "b"))
    assert stale.status_code == 409
    body = stale.json()
    assert body["field"] == "version" and body["state"] == now and "version 1" in body["detail"]
    ahead = _post(client, cell, _event({**now, "version": 99}, "c"))
    assert ahead.status_code == 409
    assert client.get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell)).json() == now


@pytest.mark.parametrize("change, field", [
    ({"operator": "robot"}, "operator"),
    ({"type": "finished"}, "type"),
    ({"task": "no-such-task"}, "task"),
    ({"time": -1}, "time"),
    ({"version": "two"}, "version"),
    ({"event_id": ""}, "event_id"),
    ({"colour": "red"}, "colour"),
    ({"task": None}, "task"),
])
def test_bad_input_is_422_naming_the_field_and_changes_nothing(client, change, field):
    cell = _new(client)
    r = _post(client, cell, {**_event(cell["state"], "x"), **change})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field and field in r.json()["detail"]
    assert client.get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell)).json()["version"] == 1


def test_a_missing_field_and_a_body_that_is_not_json_are_422(client):
    cell = _new(client)
    body = _event(cell["state"], "x")
    del body["version"]
    r = _post(client, cell, body)
    assert r.status_code == 422 and r.json()["field"] == "version" and "required" in r.json()["detail"]
    r = client.post(f"/v1/cells/{cell['cell_id']}/events", content=b"{not json", headers={
        **_auth(cell), "Content-Type": "application/json"})
    assert r.status_code == 422 and "JSON" in r.json()["detail"]
    nan = json.dumps(_event(cell["state"], "y")).replace('"time": 1.0', '"time": NaN')
    r = client.post(f"/v1/cells/{cell['cell_id']}/events", content=nan, headers={
        **_auth(cell), "Content-Type": "application/json"})
    assert r.status_code == 422 and r.json()["field"] == "time"


def test_a_bad_product_names_its_row_and_column_and_stores_nothing(client, store):
    bad = METER_CSV.replace("\n3,voltage sensing leads,2,", "\n3,voltage sensing leads,x,", 1)
    r = client.post("/v1/cells", json={"product_csv": bad, "method": "copilot"})
    assert r.status_code == 422 and r.json()["field"] == "product_csv"
    assert "'3'" in r.json()["detail"] and "strength" in r.json()["detail"]
    for body, field in [({"product_csv": DISK_CSV, "method": "magic"}, "method"),
                        ({"product_csv": DISK_CSV, "skill": "expert"}, "skill"),
                        ({"product_csv": DISK_CSV, "method": "copilot", "weights": {"economic": 200}},
                         "weights.economic"),
                        ({"product_csv": DISK_CSV, "method": "copilot",
                          "weights": {"economic": 0, "social": 0, "environmental": 0}}, "weights"),
                        ({"product_csv": DISK_CSV, "method": "agents"}, "method"),
                        ({"method": "copilot"}, "product_csv"),
                        ({"run_id": 7, "method": "copilot"}, "run_id"),
                        ({"run_id": 7, "product_csv": DISK_CSV}, "product_csv")]:
        r = client.post("/v1/cells", json=body)
        assert r.status_code == 422 and r.json()["field"] == field, (body.keys(), r.text)
    assert store.list_cells(None) == [] and store.list_live(None) == []


def test_a_cell_from_a_stored_run_uses_its_product_and_settings(client, store):
    from hrc_core.cell import Cell
    from hrc_core.dashboard.jobs import copilot_plan
    product = load_product(DISK_CSV.encode(), "disk")
    plan = copilot_plan(Cell(product))
    plan.settings["method"] = "copilot"
    run_id = store.add_run(product_name="disk", product_csv=DISK_CSV.encode(), cell_settings={},
                           training_settings={}, plan_json=plan.to_json(), kpis=plan.kpis)
    r = client.post("/v1/cells", json={"run_id": run_id})
    assert r.status_code == 201, r.text
    cell = r.json()
    assert cell["state"]["method"] == "copilot" and store.get_live(cell["live"]).run_id == run_id
    assert _finish(client, cell, cell["state"])["finished"]


# ---------------------------------------------------------------- keys and tokens
def test_cell_keys_401_403_404_and_only_a_hash_is_stored(client, store, tmp_path):
    cell = _new(client)
    url = f"/v1/cells/{cell['cell_id']}"
    assert client.get(url).status_code == 401 and client.get(url).headers["www-authenticate"] == "Bearer"
    assert client.get(url, headers={"Authorization": "Bearer not-the-key"}).status_code == 403
    assert client.get(url, headers={"Authorization": "Basic abc"}).status_code == 401
    assert client.get("/v1/cells/0000000000000000", headers=_auth(cell)).status_code == 404
    other = _new(client)
    assert client.get(url, headers=_auth(other)).status_code == 403                   # another cell's key
    for path in ("", "/plan", "/events"):
        assert client.get(url + path).status_code == 401
    assert _post(client, {**cell, "key": "x"}, _event(cell["state"], "k")).status_code == 403
    assert client.delete(url).status_code == 401
    assert store.get_cell(cell["cell_id"]).key_sha256 == key_hash(cell["key"])
    data = b"".join(p.read_bytes() for p in tmp_path.glob("cells.sqlite*"))
    assert cell["key"].encode() not in data


def test_creating_a_cell_needs_the_deployment_token_when_one_is_set(store, monkeypatch):
    monkeypatch.setenv("HRC_API_TOKEN", "deploy-secret")
    with TestClient(create_app(store)) as c:
        body = {"product_csv": DISK_CSV, "method": "copilot"}
        assert c.post("/v1/cells", json=body).status_code == 401
        assert c.post("/v1/cells", json=body, headers={"Authorization": "Bearer wrong"}).status_code == 403
        r = c.post("/v1/cells", json=body, headers={"Authorization": "Bearer deploy-secret"})
        assert r.status_code == 201
        cell = r.json()     # the cell's own endpoints need its key, not the token
        assert c.get(f"/v1/cells/{cell['cell_id']}", headers={"Authorization": "Bearer deploy-secret"}).status_code == 403


# ---------------------------------------------------------------- bodies, errors, CORS
def test_bodies_over_their_bound_are_413_before_they_are_read(client):
    cell = _new(client)
    url = f"/v1/cells/{cell['cell_id']}/events"
    r = client.post(url, content=b"x" * (EVENT_MAX_BYTES + 1), headers={**_auth(cell), "Content-Type":
                                                                        "application/json"})
    assert r.status_code == 413 and "larger than" in r.json()["detail"]
    asyncio.run(_chunked_upload(client.app, url, cell["key"]))
    r = client.post("/v1/cells", content=b"x" * (CREATE_MAX_BYTES + 1), headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    big = DISK_CSV + "#" * (MAX_BYTES + 1 - len(DISK_CSV.encode()))              # fits the body, not the bound
    r = client.post("/v1/cells", json={"product_csv": big, "method": "copilot"})
    assert r.status_code == 422 and r.json()["field"] == "product_csv" and "2,000,000" in r.json()["detail"]


async def _chunked_upload(app, path: str, key: str) -> None:
    """A body without Content-Length, sent in 8 KiB chunks: refused once the bound is passed, the rest unread."""
    pulled, sent = 0, []

    async def receive():
        nonlocal pulled
        pulled += 1
        return {"type": "http.request", "body": b"x" * 8192, "more_body": pulled < 1000}

    async def send(message):
        sent.append(message)
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
             "path": path, "raw_path": path.encode(), "query_string": b"", "root_path": "",
             "headers": [(b"content-type", b"application/json"), (b"authorization", f"Bearer {key}".encode()),
                         (b"transfer-encoding", b"chunked")], "client": ("127.0.0.1", 1), "server": ("test", 80)}
    await app(scope, receive, send)
    assert sent[0]["status"] == 413
    assert pulled <= EVENT_MAX_BYTES // 8192 + 2         # read no further than the bound


def test_an_internal_error_answers_without_a_stack_trace(store):
    app = create_app(store, api_token="")
    cell = TestClient(app).post("/v1/cells", json={"product_csv": DISK_CSV, "method": "copilot"}).json()

    def broken(cell_id):
        raise RuntimeError("secret detail of the failure")
    app.state.registry.state = broken
    r = TestClient(app, raise_server_exceptions=False).get(f"/v1/cells/{cell['cell_id']}", headers=_auth(cell))
    assert r.status_code == 500 and set(r.json()) == {"detail"}
    assert "Traceback" not in r.text and "secret" not in r.text and "RuntimeError" not in r.text


def test_cors_is_off_unless_origins_are_given(store):
    pre = {"Origin": "https://evil.example", "Access-Control-Request-Method": "POST"}
    with TestClient(create_app(store, api_token="")) as c:
        r = c.options("/v1/cells", headers=pre)
        assert "access-control-allow-origin" not in r.headers
        assert "access-control-allow-origin" not in c.get("/v1/health", headers=pre).headers
    with TestClient(create_app(store, api_token="", cors_origins=["https://mes.example"])) as c:
        r = c.options("/v1/cells", headers={**pre, "Origin": "https://mes.example"})
        assert r.headers.get("access-control-allow-origin") == "https://mes.example"
        assert "access-control-allow-origin" not in c.options("/v1/cells", headers=pre).headers


def test_openapi_documents_the_spec_endpoints(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert {"/v1/cells", "/v1/cells/{cell_id}", "/v1/cells/{cell_id}/events", "/v1/cells/{cell_id}/plan"} <= set(paths)
    assert set(paths["/v1/cells/{cell_id}"]) == {"get", "delete"}
    assert client.get("/docs").status_code == 200


# ---------------------------------------------------------------- stream, hold, close, stops
def test_the_stream_sends_the_current_state_then_every_new_one(client):
    cell = _new(client)
    url = f"/v1/cells/{cell['cell_id']}/stream"
    with client.websocket_connect(url, headers=_auth(cell)) as ws:
        assert ws.receive_json() == cell["state"]
        answer = _post(client, cell, _event(cell["state"], "s1")).json()
        assert ws.receive_json() == answer
        answer2 = _post(client, cell, _event(answer, "s2")).json()
        assert ws.receive_json() == answer2
    with client.websocket_connect(url) as ws:                      # no header: the key as the first message
        ws.send_text(json.dumps({"key": cell["key"]}))
        assert ws.receive_json()["version"] == answer2["version"]
    from starlette.websockets import WebSocketDisconnect
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect(url, headers={"Authorization": "Bearer wrong"}) as ws:
            ws.receive_json()
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect(url) as ws:
            ws.send_text(json.dumps({"key": "wrong"}))
            ws.receive_json()


def test_a_held_cell_takes_no_events_until_unheld_and_a_closed_one_none(client):
    cell = _new(client)
    base = f"/v1/cells/{cell['cell_id']}"
    held = client.post(base + "/hold", headers=_auth(cell)).json()
    assert held["packml"] == "Held" and held["held"] and held["version"] == 2
    r = _post(client, cell, _event(held, "h1"))
    assert r.status_code == 409 and "held" in r.json()["detail"] and r.json()["state"] == held
    back = client.post(base + "/unhold", headers=_auth(cell)).json()
    assert back["packml"] == "Idle" and back["version"] == 3
    assert _post(client, cell, _event(back, "h2")).status_code == 200
    closed = client.delete(base, headers=_auth(cell)).json()
    assert closed["status"] == "closed" and closed["packml"] == "Stopped"
    r = _post(client, cell, _event({**closed, "assignments": back["assignments"]}, "h3"))
    assert r.status_code == 409 and r.json()["state"]["status"] == "closed"
    assert client.get(base, headers=_auth(cell)).json()["status"] == "closed"          # kept, readable


# ---------------------------------------------------------------- a real service in a subprocess
class Service:
    """``python -m hrc_core serve`` (uvicorn) in a subprocess on a free port, HTTP only."""

    def __init__(self, url: str):
        self.store_url, self.port, self.proc = url, free_port(), None

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> "Service":
        env = {**os.environ, "PYTHONPATH": str(ROOT), "HRC_API_TOKEN": ""}
        self.proc = subprocess.Popen([sys.executable, "-m", "hrc_core", "serve", "--port", str(self.port),
                                      "--opcua-port", "0", "--store", self.store_url, "--log-level", "warning"],
                                     cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.proc.stderr.read().decode()[-2000:]
            try:
                with urllib.request.urlopen(self.base + "/v1/health", timeout=1) as r:
                    if r.status == 200:
                        return self
            except OSError:
                time.sleep(0.1)
        raise AssertionError("the service did not come up")

    def kill9(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def _client_module():
    spec = importlib.util.spec_from_file_location("cell_client", ROOT / "examples" / "cell_client.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["cell_client"] = mod
    spec.loader.exec_module(mod)
    return mod


def _attempts(plan: dict) -> list[tuple]:
    return [(a["task"], a["operator"], a["start"], a["end"], a["outcome"], a["decided_by"]) for a in plan["attempts"]]


def test_kill_9_mid_episode_loses_nothing_and_the_plan_equals_one_without_the_crash(tmp_path):
    cc = _client_module()
    product = load_product(METER_CSV.encode(), "meter")
    settings = cc.CellSettings(variable_times=True, failures=True)
    svc = Service(f"sqlite:///{tmp_path / 'cells.sqlite'}").start()
    try:
        def player(seed, patience=60.0):
            http = cc.HttpCell(svc.base, patience=patience)
            http.create(METER_CSV, method="copilot")
            return http, cc.Player(http, cc.SimulatedCell(product, settings, seed, deviation=0.2))

        ref_http, ref = player(5)                                  # the episode played without a crash
        ref.run()
        reference = ref_http.plan()
        idle = []                                                  # cells that wait at some version
        for n in (0, 1, 3):
            http, p = player(10 + n)
            p.run(max_events=n)
            idle.append((http, p.state["version"]))

        http, p = player(5)
        watch = RunStore(svc.store_url)
        errors = []

        def play():
            try:
                p.run()
            except Exception as exc:  # noqa: BLE001 - reported by the test
                errors.append(exc)
        t = threading.Thread(target=play)
        t.start()
        live_key = watch.get_cell(http.cell_id).live_key
        while watch.live_version(live_key) < 8:                    # mid-episode: the client is sending
            time.sleep(0.002)
        svc.kill9()
        at_kill = watch.live_version(live_key)
        assert at_kill < 30, "the episode was over before the kill"
        svc.start()                                                # the same store, a new process
        for h, version in idle:
            assert h.state()["version"] == version                 # every cell back at its version
        t.join(60)
        assert not t.is_alive() and not errors, errors
        assert http.retries > 0                                    # the client did meet the dead service
        crashed = http.plan()
        assert _attempts(crashed) == _attempts(reference) and crashed["kpis"] == reference["kpis"]
        log = watch.cell_events(http.cell_id)
        assert [e["version"] for e in log] == list(range(2, p.state["version"] + 1))   # none lost, none twice
        assert p.deviations == ref.deviations > 0
        watch.close()
    finally:
        svc.stop()


def test_the_cell_client_plays_an_episode_against_the_service(tmp_path, capsys):
    cc = _client_module()
    svc = Service(f"sqlite:///{tmp_path / 'cells.sqlite'}").start()
    try:
        out = tmp_path / "plan.json"
        code = cc.main([str(DATA / "hard_disk_drive.csv"), "--url", svc.base, "--variable-times", "--failures",
                        "--seed", "3", "--out", str(out), "--quiet"])
        assert code == 0
        plan = json.loads(out.read_text())
        assert validate_plan(Plan.from_dict(plan), load_product(DISK_CSV.encode(), "disk")) == []
        assert json.loads(capsys.readouterr().out) == plan["kpis"]
    finally:
        svc.stop()


def test_a_cobot_stop_interrupts_its_task_until_the_restart(client):
    cell = _new(client, METER_CSV)
    st = cell["state"]
    for n in range(40):                                            # until the cobot works
        if st["assignments"]["cobot"] is not None:
            break
        st = _post(client, cell, _event(st, f"w{n}", op="human")).json()
    task = st["assignments"]["cobot"]
    assert task is not None
    stop = {"event_id": "stop", "version": st["version"], "operator": "cobot", "type": "stop", "time": st["time"] + 0.5}
    stopped = _post(client, cell, stop).json()
    assert stopped["cobot_stopped"] and stopped["assignments"]["cobot"] is None
    assert stopped["reasons"]["cobot"].startswith("Stopped")
    again = _post(client, cell, {**stop, "event_id": "stop2", "version": stopped["version"]})
    assert again.status_code == 422 and again.json()["field"] == "type"
    restart = {**stop, "event_id": "restart", "type": "restart", "version": stopped["version"],
               "time": stop["time"] + 1.0}
    back = _post(client, cell, restart).json()
    assert not back["cobot_stopped"] and back["version"] == stopped["version"] + 1
    plan = client.get(f"/v1/cells/{cell['cell_id']}/plan", headers=_auth(cell)).json()
    assert any(a["task"] == task and a["outcome"] == "interrupted" for a in plan["attempts"])
    assert _finish(client, cell, back)["finished"]
