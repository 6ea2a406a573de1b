"""``python -m hrc_core serve``: the HTTP service and the OPC UA server in one asyncio loop (SPEC §9).

Both drive one :class:`~hrc_core.service.cells.CellRegistry` over the run store
(``--store`` any SQLAlchemy URL; default ``$HRC_DATABASE_URL`` or the SQLite
file ``runs.sqlite``). At start every open cell of the store is loaded (its
events replayed), so a restarted service has every cell where it was.
uvicorn stops on SIGINT/SIGTERM; OPC UA stops with it.

With ``--workers N`` (Linux) the HTTP API runs in N processes on the one port (``SO_REUSEPORT``: the kernel
hands each new connection to one of them, and a cell controller's kept-alive connection stays with it), each
with its own :class:`CellRegistry` over the one store; this process is the first and also runs OPC UA. A cell
acted on by another process is brought up to its stored version before an event is applied
(:meth:`CellRegistry._fresh`), and the store takes each ``event_id`` and each version once, so the rules of
SPEC §9 hold whichever process answers. The other workers end with this one (also on kill -9).
"""
from __future__ import annotations

import asyncio
import gc
import logging
import os
import signal
import socket
import sys

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8600
DEFAULT_OPCUA_PORT = 4840


def add_parser(sub) -> None:
    """The ``serve`` command's arguments (:mod:`hrc_core.cli`)."""
    p = sub.add_parser("serve", help="the cell service: HTTP (OpenAPI at /docs) and OPC UA over the run store")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}; 0.0.0.0 for every interface)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"HTTP port (default {DEFAULT_PORT})")
    p.add_argument("--opcua-port", type=int, default=DEFAULT_OPCUA_PORT,
                   help=f"OPC UA port (default {DEFAULT_OPCUA_PORT}; 0: no OPC UA)")
    p.add_argument("--store", metavar="URL", help="the run store's SQLAlchemy URL (default $HRC_DATABASE_URL or "
                                                  "sqlite:///runs.sqlite)")
    p.add_argument("--cors-origin", action="append", default=[], metavar="ORIGIN",
                   help="a browser origin allowed to call the HTTP API (repeatable; default: none, CORS off)")
    p.add_argument("--opcua-cert", metavar="FILE", help="the OPC UA server's certificate (PEM or DER): with "
                                                       "--opcua-key, messages are signed and encrypted")
    p.add_argument("--opcua-key", metavar="FILE", help="the private key of --opcua-cert")
    p.add_argument("--opcua-trust", metavar="DIR", help="a folder of trusted client certificates (.der, .pem, "
                                                      ".crt, .cer; needs --opcua-cert): a session that presents "
                                                      "one of them reaches every cell")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="HTTP worker processes on the one port (default 1; Linux): each holds the sessions of the "
                        "cells its connections act on, over the one store; OPC UA runs in the first")
    p.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])


def freeze_what_lives() -> int:
    """Take what lives as long as the service out of the cyclic garbage collector's sight: the libraries'
    modules (those a cell needs too: the fuzzy copilot's scikit-fuzzy and SciPy, the exact planner's
    OR-Tools, imported here for that) and the cells restored so far. A full collection then scans only
    what came later: with 100 cells, 36 ms where a collection over all of it held every request in
    flight for 239 ms (``benchmarks/gc_pause.py``). Returns the number of objects frozen."""
    from .. import exact, fuzzy  # noqa: F401 - imported before the freeze, not by the first cell after it
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def check_args(args) -> str | None:
    """What is wrong with the arguments, in words (None: nothing)."""
    for name in ("port", "opcua_port"):
        v = getattr(args, name)
        if not 0 <= v <= 65535 or (name == "port" and v == 0):
            return f"--{name.replace('_', '-')} must be a port number from {1 if name == 'port' else 0} to 65535"
    workers = getattr(args, "workers", 1)
    if not (isinstance(workers, int) and 1 <= workers <= 64):
        return "--workers must be a whole number from 1 to 64"
    if workers > 1 and not hasattr(socket, "SO_REUSEPORT"):
        return "--workers above 1 needs SO_REUSEPORT (Linux); run one worker per port behind a proxy instead"
    if bool(args.opcua_cert) != bool(args.opcua_key):
        return "--opcua-cert and --opcua-key go together"
    for f in (args.opcua_cert, args.opcua_key):
        if f and not os.path.isfile(f):
            return f"cannot read {f}: no such file"
    if args.opcua_trust:
        if not args.opcua_cert:
            return ("--opcua-trust needs --opcua-cert and --opcua-key (a certificate is checked over an "
                    "encrypted channel)")
        if not os.path.isdir(args.opcua_trust):
            return f"--opcua-trust {args.opcua_trust}: no such folder"
    return None


async def serve(args, store) -> None:
    import uvicorn

    from .cells import CellRegistry
    from .http import TOKEN_ENV, create_app

    registry = CellRegistry(store)
    restored = await asyncio.to_thread(registry.restore)
    print(f"cell service: {len(restored)} open cell(s) restored from the store", file=sys.stderr)
    if not os.environ.get(TOKEN_ENV, "").strip():
        print(f"warning: {TOKEN_ENV} is not set, so anyone who reaches the service can create cells",
              file=sys.stderr)
    workers = getattr(args, "workers", 1)
    app = create_app(registry=registry, cors_origins=args.cors_origin or None, restore=False,
                     worker=1 if workers > 1 else None)
    opc = None
    if args.opcua_port:
        from .opcua import OpcUaCells
        opc = OpcUaCells(registry, args.host, args.opcua_port, args.opcua_cert, args.opcua_key, args.opcua_trust)
        await opc.start()
        print(f"OPC UA: {opc.endpoint}", file=sys.stderr)
    sockets = [listening_socket(args.host, args.port, shared=True)] if workers > 1 else None
    others = start_workers(args, store.url, workers) if workers > 1 else []
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level=args.log_level, lifespan="on",
                            server_header=False, proxy_headers=True)
    server = uvicorn.Server(config)
    freeze_what_lives()
    print(f"HTTP: http://{args.host}:{args.port} (OpenAPI at /docs)"
          + (f", {workers} worker processes" if workers > 1 else ""), file=sys.stderr)
    try:
        await server.serve(sockets=sockets)
    except SystemExit:          # uvicorn exits when it cannot bind its port (it has said why)
        raise OSError(f"the HTTP port {args.port} on {args.host} could not be opened (see above)") from None
    finally:
        for p in others:
            p.terminate()
        for p in others:
            p.join(10)
        if opc is not None:
            await opc.stop()


def listening_socket(host: str, port: int, shared: bool) -> socket.socket:
    """The HTTP port's listening socket; ``shared``: with ``SO_REUSEPORT``, so that each worker binds its own
    and the kernel spreads new connections over them. OSError names the port when it cannot be opened."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if shared:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise OSError(f"the HTTP port {port} on {host} could not be opened: {exc.strerror or exc}") from None
    sock.listen(2048)
    return sock


def start_workers(args, store_url: str, workers: int) -> list:
    """Workers 2 .. ``workers``: processes (spawned, not forked: this one runs threads) that serve HTTP on the
    same port over the same store, and end with this process."""
    import multiprocessing
    ctx = multiprocessing.get_context("spawn")
    out = []
    for number in range(2, workers + 1):
        p = ctx.Process(target=http_worker, name=f"hrc-http-{number}", daemon=True,
                        args=(args.host, args.port, store_url, args.log_level, args.cors_origin or None, number))
        p.start()
        out.append(p)
    return out


def http_worker(host: str, port: int, store_url: str, log_level: str, cors_origins, number: int) -> None:
    """One more HTTP worker (``serve --workers``): its own registry over the store, its cells loaded from the
    store when a request first names them; OPC UA stays with the first worker."""
    _end_with_parent()
    import uvicorn

    from ..store import RunStore
    from .cells import CellRegistry
    from .http import create_app
    logging.basicConfig(level=log_level.upper(), format=f"%(asctime)s %(levelname)s worker {number} %(name)s: "
                                                         "%(message)s")
    store = RunStore(store_url)
    app = create_app(registry=CellRegistry(store), cors_origins=cors_origins, restore=False, worker=number)
    sock = listening_socket(host, port, shared=True)
    server = uvicorn.Server(uvicorn.Config(app, log_level=log_level, lifespan="on", server_header=False,
                                           proxy_headers=True))
    freeze_what_lives()
    try:
        asyncio.run(server.serve(sockets=[sock]))
    finally:
        store.close()


def _end_with_parent() -> None:
    """Linux: have the kernel send this process SIGTERM when the process that started it ends, however it ends
    (a worker left over after a kill -9 would go on answering on the port with its own, stale sessions)."""
    parent = os.getppid()
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)     # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:          # the parent ended before the request took effect
        sys.exit(0)


def run(args) -> int:
    """The ``serve`` command: 0 after a clean stop, 2 on bad arguments or a port or store it cannot open."""
    from ..store import RunStore, database_url
    problem = check_args(args)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("asyncua").setLevel(logging.WARNING)
    url = args.store or database_url()
    try:
        store = RunStore(url)
    except Exception as exc:  # noqa: BLE001 - a bad URL or an unreachable database is the user's to fix
        print(f"error: the store {url.split('@')[-1]!r} cannot be opened: {type(exc).__name__}: "
              f"{str(exc).splitlines()[0][:200] if str(exc) else ''}", file=sys.stderr)
        return 2
    try:
        asyncio.run(serve(args, store))
    except OSError as exc:
        print(f"error: cannot listen: {exc}", file=sys.stderr)
        return 2
    finally:
        store.close()
    return 0
