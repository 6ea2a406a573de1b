"""``python -m hrc_core serve``: the HTTP service and the OPC UA server in one asyncio loop (SPEC §9).

Both drive one :class:`~hrc_core.service.cells.CellRegistry` over the run store
(``--store`` any SQLAlchemy URL; default ``$HRC_DATABASE_URL`` or the SQLite
file ``runs.sqlite``). At start every open cell of the store is loaded (its
events replayed), so a restarted service has every cell where it was.
uvicorn stops on SIGINT/SIGTERM; OPC UA stops with it.
"""
from __future__ import annotations

import asyncio
import gc
import logging
import os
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
    app = create_app(registry=registry, cors_origins=args.cors_origin or None, restore=False)
    opc = None
    if args.opcua_port:
        from .opcua import OpcUaCells
        opc = OpcUaCells(registry, args.host, args.opcua_port, args.opcua_cert, args.opcua_key, args.opcua_trust)
        await opc.start()
        print(f"OPC UA: {opc.endpoint}", file=sys.stderr)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level=args.log_level, lifespan="on",
                            server_header=False, proxy_headers=True)
    server = uvicorn.Server(config)
    freeze_what_lives()
    print(f"HTTP: http://{args.host}:{args.port} (OpenAPI at /docs)", file=sys.stderr)
    try:
        await server.serve()
    except SystemExit:          # uvicorn exits when it cannot bind its port (it has said why)
        raise OSError(f"the HTTP port {args.port} on {args.host} could not be opened (see above)") from None
    finally:
        if opc is not None:
            await opc.stop()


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
