"""The cell service under load (issue 27): many simulated cells playing whole episodes at once.

``python -m hrc_core serve`` runs in a subprocess (HTTP and OPC UA on free ports, a fresh SQLite run
store in a temporary folder, a deployment token); the simulated cells run in this process, one thread
and one HTTP connection (httpx2) each, as many cell controllers would. Each plays the project's
simulator (``examples/cell_client.py``: variable times, cobot failures) against its cell (method
``copilot``: no solve or training at creation) and sends its next event after an exponential pause of
mean ``--interval`` seconds (0.5: 2 events/s a cell, 200 events/s offered by 100 cells). Phases, in
one run:

1. **create**: the cells (``POST /v1/cells``, ``--create-at-once`` at a time; a creation is not sent twice).
2. **baseline**: the same threads send ``GET /v1/health`` at the same rate (no store, no session): the
   latency this machine and this client give a request that does nothing, measured in the same run.
3. **load**: every cell plays its whole episode, all at once, to the end: the event latency (send to
   answer read, p50, p99, max), the events/s achieved against the offered, the service's resident
   memory (VmRSS of its process sampled every 0.5 s, and its peak VmHWM), and the check that no event
   was lost or applied twice: each cell's stored log (``GET /v1/cells/{id}/events``) must hold exactly
   the event_ids the client got an answer for, in order, each once, with versions 2, 3, ... without a
   gap. Each cell's events follow its own schedule (exponential gaps); a cell whose answer comes after
   its next send time sends at once, and has one event outstanding at most, so a slow service is
   offered less than the nominal rate (the achieved rate is printed beside it).
4. **saturation**: as many new cells; the offered rate stepped up (``--rates`` events/s in all, each
   step ``--step-seconds``; a cell that finishes is replaced) until p99 passes ``--target-ms``.
5. **OPC UA**: ``--opcua-cells`` cells (created over HTTP) played through ``Report`` (asyncua's
   client, user = cell id, password = key) at the same pace: the round trip of ``Report`` (p50, p99),
   and of a read of ``Version`` beside it.

The machine is shared, so each phase prints the load average and how busy the two cores were
(``/proc/stat``), with the CPU seconds of the service's process and of this one.

    python benchmarks/cell_load.py --out benchmarks/results/cell_load.txt
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import random
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import httpx2 as httpx   # the pinned test client (requirements-dev.txt), httpx's API

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from hrc_core.product import load_product  # noqa: E402
from hrc_core.settings import CellSettings  # noqa: E402

_spec = importlib.util.spec_from_file_location("cell_client", ROOT / "examples" / "cell_client.py")
cc = importlib.util.module_from_spec(_spec)
sys.modules["cell_client"] = cc
_spec.loader.exec_module(cc)

LINES: list[str] = []


def say(text: str = "") -> None:
    print(text, flush=True)
    LINES.append(text)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, max(0, int(round(q / 100 * len(v) + 0.5)) - 1))]


def ms(values: list[float]) -> str:
    return (f"p50 {pct(values, 50) * 1000:6.1f} ms  p99 {pct(values, 99) * 1000:6.1f} ms  "
            f"max {max(values) * 1000:6.1f} ms  ({len(values)} requests)") if values else "no requests"


# ---------------------------------------------------------------- the machine
def proc_status(pid: int, field: str) -> float:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith(field + ":")) / 1024


def proc_cpu(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def machine_busy() -> tuple[float, float]:
    with open("/proc/stat") as f:
        cpu = [int(x) for x in f.readline().split()[1:]]
    idle = cpu[3] + cpu[4]
    return sum(cpu) - idle, sum(cpu)


class Meter:
    """What the machine did during a phase: load average, busy cores, CPU of the service and of us."""

    def __init__(self, service_pid: int):
        self.pid = service_pid

    def __enter__(self):
        self.t0 = time.monotonic()
        self.busy0 = machine_busy()
        self.svc0 = proc_cpu(self.pid)
        self.me0 = time.process_time()
        self.rss: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self):
        while not self._stop.wait(0.5):
            try:
                self.rss.append(proc_status(self.pid, "VmRSS"))
            except (OSError, StopIteration):
                return

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(2)
        self.seconds = time.monotonic() - self.t0
        b1 = machine_busy()
        ncpu = os.cpu_count() or 1
        self.cores_busy = (b1[0] - self.busy0[0]) / max(1, b1[1] - self.busy0[1]) * ncpu
        self.svc_cpu = proc_cpu(self.pid) - self.svc0
        self.me_cpu = time.process_time() - self.me0
        self.load = os.getloadavg()

    def line(self) -> str:
        ncpu = os.cpu_count() or 1
        others = max(0.0, self.cores_busy - (self.svc_cpu + self.me_cpu) / self.seconds)
        return (f"  machine: load average {self.load[0]:.1f} / {self.load[1]:.1f} / {self.load[2]:.1f} "
                f"(1/5/15 min) on {ncpu} cores; cores busy {self.cores_busy:.2f} of {ncpu}: "
                f"service {self.svc_cpu / self.seconds:.2f}, this client {self.me_cpu / self.seconds:.2f}, "
                f"other processes {others:.2f}")


# ---------------------------------------------------------------- the service
class Service:
    def __init__(self, store_url: str, token: str, opcua: bool = True):
        self.port, self.opcua_port = free_port(), free_port()
        self.token = token
        env = {**os.environ, "PYTHONPATH": str(ROOT), "HRC_API_TOKEN": token}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hrc_core", "serve", "--port", str(self.port), "--opcua-port",
             str(self.opcua_port) if opcua else "0", "--store", store_url, "--log-level", "warning"],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        self.base = f"http://127.0.0.1:{self.port}"
        self.opcua = f"opc.tcp://127.0.0.1:{self.opcua_port}/hrc"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(self.proc.stderr.read().decode()[-2000:])
            try:
                if httpx.get(self.base + "/v1/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        else:
            raise RuntimeError("the service did not come up")
        time.sleep(1.0)                      # OPC UA starts beside it

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()


# ---------------------------------------------------------------- a cell controller
class TimeUp(Exception):
    pass


CREATING = threading.BoundedSemaphore(4)
"""How many cells the clients create at once (``--create-at-once``)."""


class HttpCellLoad:
    """One cell controller over HTTP (the transport :class:`cell_client.Player` plays through): paced
    events, each timed, retried with the same event_id on a transport error."""

    def __init__(self, base: str, token: str, interval: float, deadline: float, rng: random.Random):
        self.http = httpx.Client(base_url=base, timeout=300.0)
        self.token, self.interval, self.deadline, self.rng = token, interval, deadline, rng
        self.latencies: list[float] = []
        self.sent: list[float] = []                      # when each event of latencies was sent (monotonic)
        self.create_latencies: list[float] = []
        self.accepted: list[tuple[str, int]] = []        # (event_id, version after) of every answered event
        self.retries = self.stale = 0
        self.why: dict[str, int] = {}                   # the retries' causes
        self.cell_id = self.key = None
        self.next_at = time.monotonic()

    def _pace(self) -> None:
        self.next_at = max(self.next_at + self.rng.expovariate(1.0 / self.interval), time.monotonic())
        if self.next_at >= self.deadline:
            raise TimeUp
        time.sleep(max(0.0, self.next_at - time.monotonic()))

    def _request(self, method: str, path: str, body=None, auth=None, once: bool = False) -> httpx.Response:
        """The request, sent again after a transport error (the same body: an event's event_id makes that
        harmless); ``once``: again only when it was not sent (a connection refused or reset before it)."""
        headers = {"Authorization": f"Bearer {auth or self.key}"}
        for attempt in range(20):
            try:
                return self.http.request(method, path, json=body, headers=headers)
            except httpx.TransportError as exc:
                if once and not isinstance(exc, (httpx.ConnectError, httpx.RemoteProtocolError)):
                    raise
                self.retries += 1
                self.why[type(exc).__name__] = self.why.get(type(exc).__name__, 0) + 1
                time.sleep(0.05 * (attempt + 1))
        raise RuntimeError(f"{method} {path}: no answer after 20 tries")

    def create(self, product_csv: str, method: str) -> None:
        """A new cell (not sent twice once it may have arrived: a creation is not idempotent). At most
        :data:`CREATING` at once, as cells are set up in turn, not all in one second."""
        with CREATING:
            t0 = time.perf_counter()
            r = self._request("POST", "/v1/cells", {"product_csv": product_csv, "method": method,
                                                    "weights": {"economic": 50, "social": 50,
                                                                "environmental": 50}},
                              auth=self.token, once=True)
        self.create_latencies.append(time.perf_counter() - t0)
        r.raise_for_status()
        new = r.json()
        self.cell_id, self.key = new["cell_id"], new["key"]
        self.accepted = []

    def state(self) -> dict:
        r = self._request("GET", f"/v1/cells/{self.cell_id}")
        r.raise_for_status()
        return r.json()

    def event(self, operator, kind, task, time_, version) -> dict:
        self._pace()
        event_id = uuid.uuid4().hex
        body = {"event_id": event_id, "version": version, "operator": operator, "type": kind, "time": time_,
                **({"task": task} if task is not None else {})}
        self.sent.append(time.monotonic())
        t0 = time.perf_counter()
        r = self._request("POST", f"/v1/cells/{self.cell_id}/events", body)
        self.latencies.append(time.perf_counter() - t0)
        payload = r.json()
        if r.status_code == 409 and "state" in payload:
            self.stale += 1
            raise cc.Stale(payload["state"])
        if r.status_code != 200:
            raise cc.ServiceError(r.status_code, payload)
        self.accepted.append((event_id, payload["version"]))
        return payload

    def health(self) -> None:
        self._pace()
        t0 = time.perf_counter()
        r = self._request("GET", "/v1/health")
        self.latencies.append(time.perf_counter() - t0)
        r.raise_for_status()

    def check_log(self) -> list[str]:
        """What is wrong with the cell's stored log against what this client was answered (empty: nothing)."""
        r = self._request("GET", f"/v1/cells/{self.cell_id}/events")
        r.raise_for_status()
        log = [(e["event_id"], e["version"]) for e in r.json()]
        problems = []
        ids = [e for e, _ in log]
        if len(set(ids)) != len(ids):
            problems.append(f"cell {self.cell_id}: an event_id stored twice")
        if [v for _, v in log] != list(range(2, len(log) + 2)):
            problems.append(f"cell {self.cell_id}: versions {[v for _, v in log][:5]}... not 2, 3, ... without gaps")
        if log != self.accepted:
            lost = {e for e, _ in self.accepted} - set(ids)
            extra = set(ids) - {e for e, _ in self.accepted}
            problems.append(f"cell {self.cell_id}: {len(lost)} answered event(s) not in the log, {len(extra)} "
                            f"logged event(s) never answered")
        return problems


class Tally:
    def __init__(self):
        self.lock = threading.Lock()
        self.latencies: list[float] = []
        self.sent: list[float] = []
        self.last_sends: list[float] = []                # each cell's last event in the phase
        self.creates: list[float] = []
        self.events = self.episodes = self.cells = self.retries = self.stale = self.checked = 0
        self.problems: list[str] = []
        self.errors: list[str] = []
        self.why: dict[str, int] = {}

    def add(self, t: HttpCellLoad) -> None:
        with self.lock:
            self.latencies += t.latencies
            self.sent += t.sent
            if t.sent:
                self.last_sends.append(t.sent[-1])
            self.creates += t.create_latencies
            self.retries += t.retries
            self.stale += t.stale
            for k, v in t.why.items():
                self.why[k] = self.why.get(k, 0) + v
        t.latencies, t.sent, t.create_latencies, t.retries, t.stale, t.why = [], [], [], 0, 0, {}

    def all_playing(self) -> tuple[float, list[float]]:
        """The events sent while every cell was still playing (up to the first cell's last event): their
        rate and latencies."""
        if not self.sent:
            return 0.0, []
        start, end = min(self.sent), min(self.last_sends)
        inside = [lat for at, lat in zip(self.sent, self.latencies) if at <= end]
        return len(inside) / max(end - start, 1e-9), inside


def play_cells(svc: Service, product, product_csv: str, args, interval: float, seconds: float,
               cells: list[HttpCellLoad] | None, n: int, seed: int, whole: bool = False
               ) -> tuple[Tally, list[HttpCellLoad]]:
    """``n`` threads each play episodes on its cell for ``seconds`` (cells: ones created before, reused);
    ``whole``: each plays its cell's episode to the end and stops (``seconds`` is then a cap)."""
    tally = Tally()
    deadline = time.monotonic() + seconds
    settings = CellSettings(variable_times=True, failures=True)
    if cells is None:
        cells = [HttpCellLoad(svc.base, svc.token, interval, deadline, random.Random(seed + i)) for i in range(n)]
    for c in cells:
        c.interval, c.deadline, c.next_at = interval, deadline, time.monotonic() + c.rng.uniform(0, interval)

    def run(i: int, c: HttpCellLoad) -> None:
        sim_seed = seed * 1000 + i
        try:
            while time.monotonic() < deadline:
                if c.cell_id is None:
                    c.create(product_csv, args.method)
                    with tally.lock:
                        tally.cells += 1
                player = cc.Player(c, cc.SimulatedCell(product, settings, seed=sim_seed))
                try:
                    final = player.run()
                except TimeUp:
                    final = None
                sim_seed += 7919
                with tally.lock:
                    tally.events += len(c.accepted)
                    tally.checked += 1
                    tally.problems += c.check_log()
                if final is None:
                    return                      # the cell stays open, where it is (the next phase goes on)
                with tally.lock:
                    tally.episodes += 1
                c.cell_id = None                # finished: the next episode on a new cell
                if whole:
                    return
        except Exception as exc:  # noqa: BLE001 - said in the report
            with tally.lock:
                tally.errors.append(f"{type(exc).__name__}: {exc}"[:300])
        finally:
            tally.add(c)

    threads = [threading.Thread(target=run, args=(i, c), daemon=True) for i, c in enumerate(cells)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(seconds + 120)
    return tally, cells


def health_at(svc: Service, cells: list[HttpCellLoad], interval: float, seconds: float) -> list[float]:
    deadline = time.monotonic() + seconds
    out: list[float] = []
    lock = threading.Lock()
    for c in cells:
        c.interval, c.deadline, c.next_at = interval, deadline, time.monotonic() + c.rng.uniform(0, interval)

    def run(c):
        try:
            while True:
                c.health()
        except TimeUp:
            pass
        with lock:
            out.extend(c.latencies)
        c.latencies = []
    threads = [threading.Thread(target=run, args=(c,), daemon=True) for c in cells]
    for t in threads:
        t.start()
    for t in threads:
        t.join(seconds + 60)
    return out


# ---------------------------------------------------------------- OPC UA
class OpcUaCellLoad(cc.OpcUaCell):
    """The cell client's OPC UA transport, paced, with Report's round trip timed."""

    def __init__(self, url, cell_id, key, interval, deadline, rng):
        super().__init__(url, cell_id, key)
        self.interval, self.deadline, self.rng = interval, deadline, rng
        self.next_at = time.monotonic() + rng.uniform(0, interval)
        self.reports: list[float] = []
        self.reads: list[float] = []

    def _read(self, name):
        t0 = time.perf_counter()
        v = super()._read(name)
        if name == "Version":
            self.reads.append(time.perf_counter() - t0)
        return v

    def event(self, operator, kind, task, time_, version) -> dict:
        self.next_at = max(self.next_at + self.rng.expovariate(1.0 / self.interval), time.monotonic())
        if self.next_at >= self.deadline:
            raise TimeUp
        time.sleep(max(0.0, self.next_at - time.monotonic()))
        t0 = time.perf_counter()
        try:
            self.obj.call_method(self.ua.QualifiedName("Report", self.ns), operator, kind, task or "",
                                 uuid.uuid4().hex, float(time_))
        except Exception as exc:  # noqa: BLE001
            raise cc.ServiceError(422, {"detail": f"{type(exc).__name__}: {self._read('LastError')}"}) from None
        self.reports.append(time.perf_counter() - t0)
        self.time = max(self.time, float(time_))
        return self.state()


def opcua_phase(svc: Service, product, product_csv: str, args) -> tuple[list[float], list[float], int, list[str]]:
    settings = CellSettings(variable_times=True, failures=True)
    deadline = time.monotonic() + args.opcua_seconds
    reports: list[float] = []
    reads: list[float] = []
    errors: list[str] = []
    episodes = [0]
    lock = threading.Lock()

    def run(i: int) -> None:
        maker = HttpCellLoad(svc.base, svc.token, args.interval, deadline, random.Random(i))
        t = None
        seed = 5000 + i
        try:
            while time.monotonic() < deadline:
                maker.create(product_csv, args.method)
                t = OpcUaCellLoad(svc.opcua, maker.cell_id, maker.key, args.interval, deadline, random.Random(i))
                try:
                    cc.Player(t, cc.SimulatedCell(product, settings, seed=seed)).run()
                    with lock:
                        episodes[0] += 1
                except TimeUp:
                    pass
                seed += 7919
                with lock:
                    reports.extend(t.reports)
                    reads.extend(t.reads)
                t.close()
                t = None
        except Exception as exc:  # noqa: BLE001
            with lock:
                errors.append(f"{type(exc).__name__}: {exc}"[:300])
            if t is not None:
                t.close()

    threads = [threading.Thread(target=run, args=(i,), daemon=True) for i in range(args.opcua_cells)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(args.opcua_seconds + 120)
    return reports, reads, episodes[0], errors


def create_all(svc: Service, cells: list[HttpCellLoad], product_csv: str, method: str) -> tuple[list[float], Meter]:
    with Meter(svc.proc.pid) as m:
        ts = [threading.Thread(target=c.create, args=(product_csv, method)) for c in cells]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    creates = [x for c in cells for x in c.create_latencies]
    for c in cells:
        c.create_latencies = []
    return creates, m


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--product", default=str(ROOT / "data" / "electric_meter.csv"))
    p.add_argument("--method", default="copilot", choices=["copilot", "repair", "rolling"])
    p.add_argument("--cells", type=int, default=100)
    p.add_argument("--interval", type=float, default=0.5, help="mean pause between a cell's events (s)")
    p.add_argument("--cap", type=float, default=240, help="the load phase's longest time (s)")
    p.add_argument("--baseline-seconds", type=float, default=20)
    p.add_argument("--rates", default="5,10,25,50,100,200",
                   help="the saturation steps' offered events/s in all, tried in turn until p99 passes the target")
    p.add_argument("--step-seconds", type=float, default=20)
    p.add_argument("--opcua-cells", type=int, default=10)
    p.add_argument("--no-opcua-server", action="store_true",
                   help="serve without OPC UA (--opcua-port 0; give --opcua-cells 0 too): what the mirror costs")
    p.add_argument("--opcua-seconds", type=float, default=40)
    p.add_argument("--target-ms", type=float, default=50)
    p.add_argument("--create-at-once", type=int, default=4, help="cells created at the same time")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", help="write the report here too")
    args = p.parse_args(argv)
    global CREATING
    CREATING = threading.BoundedSemaphore(max(1, args.create_at_once))
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))       # stop the service on the way out
    import logging
    logging.getLogger("asyncua").setLevel(logging.ERROR)
    target = args.target_ms / 1000
    product = load_product(args.product)
    product_csv = Path(args.product).read_text(encoding="utf-8")
    started = time.monotonic()
    verdicts: list[str] = []

    with tempfile.TemporaryDirectory() as tmp:
        svc = Service(f"sqlite:///{Path(tmp) / 'cells.sqlite'}", secrets.token_urlsafe(24), not args.no_opcua_server)
        try:
            say(f"cell_load: {args.cells} cells, product {Path(args.product).name} "
                f"({len(product.components)} components), method {args.method}, one event every "
                f"{args.interval} s a cell on average (exponential pauses), SQLite run store (WAL), "
                f"python {sys.version.split()[0]}, {os.cpu_count()} cores")
            say(f"  service at start: VmRSS {proc_status(svc.proc.pid, 'VmRSS'):.0f} MB")

            say(f"\n[create] {args.cells} cells, {args.create_at_once} at a time")
            cells = [HttpCellLoad(svc.base, svc.token, args.interval, 0, random.Random(args.seed + i))
                     for i in range(args.cells)]
            creates, m = create_all(svc, cells, product_csv, args.method)
            say(f"  {len(creates)} cells created in {m.seconds:.1f} s; POST /v1/cells {ms(creates)}")
            say(m.line())

            say(f"\n[baseline] GET /v1/health from the same {args.cells} threads at the same rate, "
                f"{args.baseline_seconds:.0f} s")
            with Meter(svc.proc.pid) as m:
                base = health_at(svc, cells, args.interval, args.baseline_seconds)
            say(f"  {len(base) / m.seconds:.0f} requests/s; {ms(base)}")
            say(m.line())

            say(f"\n[load] the {args.cells} cells play their whole episodes at once, to the end "
                f"(at most {args.cap:.0f} s)")
            with Meter(svc.proc.pid) as m:
                tally, _ = play_cells(svc, product, product_csv, args, args.interval, args.cap, cells,
                                      args.cells, args.seed, whole=True)
            peak = proc_status(svc.proc.pid, "VmHWM")
            rate = len(tally.latencies) / m.seconds
            p99 = pct(tally.latencies, 99)
            say(f"  {m.seconds:.0f} s, {rate:.0f} events/s (offered {args.cells / args.interval:.0f}/s); "
                f"events {ms(tally.latencies)}")
            why = ", ".join(f"{k} {v}" for k, v in sorted(tally.why.items()))
            all_rate, all_lat = tally.all_playing()
            say(f"  while all {args.cells} cells played (to the first one's last event): {all_rate:.0f} events/s, "
                f"events {ms(all_lat)}")
            say(f"  {tally.episodes} of {args.cells} episodes finished, {tally.retries} retries with the same "
                f"event_id{f' ({why})' if why else ''}, {tally.stale} stale (409)")
            say(f"  stored logs checked: {tally.checked} cells, {tally.events} events answered; "
                f"problems: {len(tally.problems)}" + "".join(f"\n    {x}" for x in tally.problems[:10]))
            if tally.errors:
                say(f"  client errors: {len(tally.errors)}" + "".join(f"\n    {x}" for x in tally.errors[:5]))
            say(f"  service memory: VmRSS max {max(m.rss or [0]):.0f} MB during the phase, peak VmHWM {peak:.0f} MB")
            say(m.line())
            per_event = m.svc_cpu / max(1, len(tally.latencies))
            say(f"  service CPU per event: {per_event * 1000:.1f} ms (its CPU seconds in the phase / events), so "
                f"one free core takes at most about {1 / per_event:.0f} events/s (the service is one Python "
                f"process: one core at most for its Python work)")
            verdicts.append(f"capacity estimate, independent of the other processes: {per_event * 1000:.1f} ms of "
                            f"service CPU an event, at most about {1 / per_event:.0f} events/s on one free core "
                            f"(200 events/s would take {200 * per_event:.1f} cores' worth, and the service's "
                            f"Python work runs on one at a time)")
            verdicts.append(f"p99 event latency, {args.cells} cells at {rate:.0f} events/s achieved "
                            f"({args.cells / args.interval:.0f}/s offered): {p99 * 1000:.1f} ms "
                            f"({'met' if p99 <= target and tally.episodes == args.cells else 'NOT met'}, "
                            f"target <= {args.target_ms:.0f} ms at about 200/s; "
                            f"baseline GET /v1/health p99 {pct(base, 99) * 1000:.1f} ms)")
            verdicts.append(f"p99 event latency while all {args.cells} cells played, at {all_rate:.0f} events/s: "
                            f"{pct(all_lat, 99) * 1000:.1f} ms "
                            f"({'met' if pct(all_lat, 99) <= target else 'NOT met'}, target <= {args.target_ms:.0f} ms)")
            ok = not tally.problems and not tally.errors and tally.events > 0
            verdicts.append(f"no event lost or applied twice: {'met' if ok else 'NOT met'} "
                            f"({tally.events} events in {tally.checked} stored logs, "
                            f"{len(tally.problems)} problems, {len(tally.errors)} client errors)")

            say(f"\n[saturation] {args.cells} new cells; the offered rate stepped up, {args.step_seconds:.0f} s "
                f"a step (a cell that finishes is replaced by a new one)")
            cells = [HttpCellLoad(svc.base, svc.token, 1, 0, random.Random(args.seed + 1000 + i))
                     for i in range(args.cells)]
            creates, m = create_all(svc, cells, product_csv, args.method)
            say(f"  {len(creates)} cells created in {m.seconds:.1f} s")
            within = beyond = None
            steps = []
            for k, offered in enumerate(float(x) for x in args.rates.split(",")):
                with Meter(svc.proc.pid) as m:
                    st, cells = play_cells(svc, product, product_csv, args, args.cells / offered,
                                           args.step_seconds, cells, args.cells, args.seed + 100 * (k + 1))
                r, q = len(st.latencies) / m.seconds, pct(st.latencies, 99)
                steps.append((offered, r, q))
                say(f"  offered {offered:.0f}/s: {r:.0f} events/s; {ms(st.latencies)}; new cells {st.cells}, "
                    f"log problems {len(st.problems)}, errors {len(st.errors)}; service CPU per event "
                    f"{m.svc_cpu / max(1, len(st.latencies)) * 1000:.1f} ms")
                say(m.line())
                tally.problems += st.problems
                tally.errors += st.errors
                if q <= target:
                    within = (r, q)
                else:
                    beyond = (r, q)
                    break
            peak = proc_status(svc.proc.pid, "VmHWM")
            if beyond and within:
                verdicts.append(f"saturation: p99 passes {args.target_ms:.0f} ms between {within[0]:.0f} events/s "
                                f"(p99 {within[1] * 1000:.1f} ms) and {beyond[0]:.0f} events/s "
                                f"(p99 {beyond[1] * 1000:.1f} ms)")
            elif beyond:
                verdicts.append(f"saturation: p99 passes {args.target_ms:.0f} ms already at the first step, "
                                f"{beyond[0]:.0f} events/s (p99 {beyond[1] * 1000:.1f} ms)")
            else:
                verdicts.append(f"saturation: not reached; p99 within {args.target_ms:.0f} ms up to "
                                f"{within[0]:.0f} events/s (the last step)")
            verdicts.append(f"service memory: peak VmHWM {peak:.0f} MB over the HTTP phases "
                            f"({'met' if peak <= 1024 else 'NOT met'}, target <= 1 GB)")

            say(f"\n[OPC UA] {args.opcua_cells} cells (created over HTTP) played through Report, one event every "
                f"{args.interval} s a cell, {args.opcua_seconds:.0f} s (the HTTP cells idle)")
            with Meter(svc.proc.pid) as m:
                reports, reads, eps, errs = opcua_phase(svc, product, product_csv, args)
            say(f"  Report round trip: {ms(reports)}; {eps} whole episodes")
            say(f"  read of Version beside it (baseline): {ms(reads)}")
            if errs:
                say(f"  client errors: {len(errs)}" + "".join(f"\n    {x}" for x in errs[:5]))
            say(m.line())
            q = pct(reports, 99)
            verdicts.append(f"OPC UA Report round trip p99 with {args.opcua_cells} cells: {q * 1000:.1f} ms "
                            f"({'met' if q <= target and not errs else 'NOT met'}, target <= "
                            f"{args.target_ms:.0f} ms; a read of Version p99 {pct(reads, 99) * 1000:.1f} ms)")
        finally:
            svc.stop()

    say(f"\n[targets] (whole run {time.monotonic() - started:.0f} s)")
    for v in verdicts:
        say(f"  {v}")
    if args.out:
        Path(args.out).write_text("\n".join(LINES) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
