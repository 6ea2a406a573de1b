"""The cell service over HTTP (SPEC §9): a FastAPI app over a :class:`~hrc_core.service.cells.CellRegistry`.

``create_app(store)`` builds it; ``python -m hrc_core serve`` runs it with uvicorn beside the OPC UA
server. OpenAPI at ``/docs`` (and ``/openapi.json``). Answers:

- ``201``/``200``: the STATE (:func:`hrc_core.sessions.cell_state`), or the plan, or the new cell.
- ``401`` no key or token (``WWW-Authenticate: Bearer``), ``403`` a wrong one, ``404`` no such cell.
- ``409`` ``{"detail", "state"}``: the version is not the cell's, or it is held, finished or closed.
- ``413`` a body over its bound (read no further).
- ``422`` ``{"detail", "field"}``: bad input, the field named; nothing was changed.
- ``500``/``503`` ``{"detail"}``: no stack trace; the details go to the service's log.

Every body is bounded before it is read in full (by its Content-Length, :class:`ContentLength`, or as
the bytes arrive, FastAPI's ``max_body_size`` of each route that reads one): :data:`CREATE_MAX_BYTES` for a new cell, whose product CSV is at most
:data:`hrc_core.product.MAX_BYTES`, :data:`EVENT_MAX_BYTES` for the rest.
CORS is off unless origins are given. TLS is the reverse proxy's (docs/service.md).
"""
from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import logging
import os
from typing import Any, Literal, Union

from fastapi import Depends, FastAPI, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, ConfigDict, Field, StrictInt, StrictStr
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..product import MAX_BYTES
from ..sessions import EVENT_TYPES
from .cells import METHODS, CellRegistry, ServiceError, Unauthorized

log = logging.getLogger("hrc_core.service")

TOKEN_ENV = "HRC_API_TOKEN"
CREATE_MAX_BYTES = 2 * MAX_BYTES + 65_536
"""A new cell's body: the product CSV (at most MAX_BYTES) as a JSON string, where escaping may double
it, and the other fields."""
EVENT_MAX_BYTES = 65_536
"""Any other body (an event is a few hundred bytes)."""
STREAM_POLL_SECONDS = 1.0
"""How often a state stream checks the store for changes made elsewhere (the Live cell page)."""
STREAM_KEY_SECONDS = 5.0
"""How long a stream without an Authorization header waits for its first message, the key."""
STREAM_QUEUE = 256


# ---------------------------------------------------------------- the bodies (OpenAPI documents them)
class Weights(BaseModel):
    model_config = ConfigDict(extra="forbid")
    economic: float | None = Field(None, ge=0, le=100, allow_inf_nan=False)
    social: float | None = Field(None, ge=0, le=100, allow_inf_nan=False)
    environmental: float | None = Field(None, ge=0, le=100, allow_inf_nan=False)


class CellCreate(BaseModel):
    """A new cell: a product and settings, or a stored run (its product and settings)."""
    model_config = ConfigDict(extra="forbid")
    product_csv: str | None = Field(None, description="The product's CSV text (SPEC §1), at most "
                                                      f"{MAX_BYTES:,} bytes in UTF-8.")
    weights: Weights | None = Field(None, description="Pillar importances, 0-100 each (default 50 each).")
    skill: Literal["acceptable", "medium", "high"] | None = Field(None, description="Default medium.")
    method: Literal[METHODS] | None = Field(None, description="Who dispatches (default best: the planning "
                                                              "path, which may train agents for a while).")
    run_id: StrictInt | None = Field(None, description="A stored run: its product and settings (then no "
                                                      "product_csv, weights or skill).")


class CellEvent(BaseModel):
    """What happened in the cell (SPEC §9)."""
    model_config = ConfigDict(extra="forbid")
    event_id: StrictStr = Field(..., min_length=1, max_length=128,
                                description="The client's unique id: the same id again is answered as the "
                                            "first time and changes nothing.")
    version: StrictInt = Field(..., description="The cell's version the client acts on (409 when it is not "
                                                "the cell's).")
    operator: Literal["human", "cobot"]
    type: Literal[EVENT_TYPES]
    task: Union[StrictStr, StrictInt, None] = Field(None, description="The component's id (not for stop and "
                                                                      "restart).")
    time: float | None = Field(None, ge=0, allow_inf_nan=False,
                               description="The cell's clock, in the product's time unit (default: a "
                                           "report's nominal end, an override's last event time).")


class State(BaseModel):
    """A cell's state (SPEC §9 STATE, and this project's additions)."""
    cell_id: str
    version: int
    assignments: dict[str, str | None]
    reasons: dict[str, str]
    done: list[str]
    in_progress: dict[str, str | None]
    finished: bool
    kpis: dict[str, Any]
    packml: Literal["Idle", "Execute", "Held", "Complete", "Stopped"]
    held: bool
    status: Literal["open", "finished", "closed"]
    time: float
    method: str
    open: dict[str, list[str]]
    attempts: int
    cobot_stopped: bool


class NewCell(BaseModel):
    cell_id: str
    key: str = Field(..., description="The cell's secret key (shown once; only its hash is stored).")
    live: str = Field(..., description="The Live cell page shows this cell at ?live=<live>.")
    state: State


class Problem(BaseModel):
    detail: str
    field: str | None = None
    state: State | None = None


ERRORS = {401: {"model": Problem}, 403: {"model": Problem}, 404: {"model": Problem}, 409: {"model": Problem},
          413: {"model": Problem}, 422: {"model": Problem}}


# ---------------------------------------------------------------- bounded bodies
class ContentLength:
    """ASGI middleware: a body whose Content-Length is over its route's bound is refused at once, with a
    JSON 413 (FastAPI's ``max_body_size`` stops the others as their bytes arrive)."""

    def __init__(self, app, create_limit: int = CREATE_MAX_BYTES, limit: int = EVENT_MAX_BYTES):
        self.app, self.create_limit, self.limit = app, create_limit, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            limit = self.create_limit if scope.get("path", "").rstrip("/") == "/v1/cells" else self.limit
            for name, value in scope.get("headers", []):
                if name == b"content-length" and (not value.isdigit() or int(value) > limit):
                    body = json.dumps({"detail": f"the request body is larger than {limit:,} bytes"}).encode()
                    await send({"type": "http.response.start", "status": 413,
                                "headers": [(b"content-type", b"application/json"),
                                            (b"content-length", str(len(body)).encode()), (b"connection", b"close")]})
                    await send({"type": "http.response.body", "body": body})
                    return
        await self.app(scope, receive, send)


# ---------------------------------------------------------------- the app
def create_app(store=None, *, registry: CellRegistry | None = None, api_token: str | None = None,
               cors_origins: list[str] | None = None, restore: bool = True) -> FastAPI:
    """The HTTP face of the cell service over ``store`` (a :class:`hrc_core.store.RunStore`) or an existing
    ``registry`` (the one the OPC UA server shares). ``api_token``: the token that creating a cell needs
    (default ``$HRC_API_TOKEN``; none: anyone may create). ``cors_origins``: browser origins allowed to
    call it (default none: CORS off). ``restore``: load the store's open cells at startup."""
    if registry is None:
        if store is None:
            from ..store import open_store
            store = open_store()
        registry = CellRegistry(store)
    token = os.environ.get(TOKEN_ENV, "").strip() if api_token is None else api_token

    @contextlib.asynccontextmanager
    async def lifespan(_app):
        if restore:
            await run_in_threadpool(registry.restore)
        yield

    app = FastAPI(lifespan=lifespan, title="HRC disassembly cell service", version="1",
                  description="A cell controller's way in to the live dispatcher (SPEC §9). Events are taken "
                              "exactly once per event_id and stored before they are answered.")
    app.state.registry = registry
    bearer = HTTPBearer(auto_error=False)
    _error_handlers(app)
    may_create, cell_key = _guards(registry, token, bearer)

    @app.get("/v1/health", tags=["service"])
    def health() -> dict:
        """Up or not (no authentication, nothing about the cells)."""
        return {"status": "ok"}

    _cell_routes(app, registry, may_create, cell_key)
    _stream_route(app, registry)
    if cors_origins:
        from fastapi.middleware.cors import CORSMiddleware
        app.add_middleware(CORSMiddleware, allow_origins=list(cors_origins), allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Authorization", "Content-Type"])
    app.add_middleware(ContentLength)
    return app


def _problem(status: int, detail: str, field: str | None = None, state: dict | None = None,
             headers: dict | None = None) -> JSONResponse:
    """An error answer: ``{"detail", "field"?, "state"?}``."""
    body: dict = {"detail": detail}
    if field is not None:
        body["field"] = field
    if state is not None:
        body["state"] = state
    return JSONResponse(body, status_code=status, headers=headers)


def _error_handlers(app: FastAPI) -> None:
    """The error answers: a service error as it is, bad input as a 422 naming the field, an HTTP error as
    ``{"detail"}``, anything else as a 500 without a stack trace (the details go to the log)."""
    @app.exception_handler(ServiceError)
    async def _service_error(_request, exc: ServiceError):
        headers = {"WWW-Authenticate": "Bearer"} if isinstance(exc, Unauthorized) else None
        return _problem(exc.status, exc.message, exc.field, exc.state, headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_request, exc: RequestValidationError):
        errors = exc.errors()
        first = errors[0] if errors else {}
        loc = [str(p) for p in first.get("loc", ()) if p != "body"]
        field = ".".join(p for p in loc if not p.isdigit() and p not in ("str", "int")) or None
        if first.get("type") == "json_invalid" or not loc:
            return _problem(422, "the body must be a JSON object (Content-Type: application/json)", None)
        msg = first.get("msg", "invalid input")
        if first.get("type") == "extra_forbidden":
            msg = "no such field"
        elif first.get("type") == "missing":
            msg = "this field is required"
        return _problem(422, f"{field}: {msg}" if field else msg, field)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request, exc: StarletteHTTPException):
        return _problem(exc.status_code, str(exc.detail), headers=getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _crash(_request, exc: Exception):
        log.exception("internal error", exc_info=exc)
        return _problem(500, "internal error: nothing is known to have changed; see the service's log")


def _key_of(creds: HTTPAuthorizationCredentials | None) -> str | None:
    return creds.credentials if creds is not None else None


def _guards(registry: CellRegistry, token: str, bearer: HTTPBearer):
    """The two security dependencies: ``may_create`` (the deployment's token, when there is one, compared
    in constant time) and ``cell_key`` (the cell's key; the cell's id when it opens it)."""
    def may_create(creds: HTTPAuthorizationCredentials | None = Depends(bearer)) -> None:
        if not token:
            return
        given = _key_of(creds)
        if not given:
            raise Unauthorized(f"creating a cell needs the deployment's token: Authorization: Bearer <{TOKEN_ENV}>")
        if not hmac.compare_digest(given.encode(), token.encode()):
            from .cells import Forbidden
            raise Forbidden("that is not the deployment's token")

    async def cell_key(cell_id: str, creds: HTTPAuthorizationCredentials | None = Depends(bearer)) -> str:
        # a loaded cell's key is checked in memory, on the loop; only a cell read from the store takes a thread
        if registry.is_loaded(cell_id):
            registry.authorize(cell_id, _key_of(creds))
        else:
            await run_in_threadpool(registry.authorize, cell_id, _key_of(creds))
        return cell_id

    return may_create, cell_key


def _cell_routes(app: FastAPI, registry: CellRegistry, may_create, cell_key) -> None:
    """The cells' routes: create (``may_create``), then read, report to, hold and close one (``cell_key``)."""
    @app.post("/v1/cells", status_code=201, response_model=NewCell, responses=ERRORS, tags=["cells"],
              max_body_size=CREATE_MAX_BYTES)
    def create_cell(body: CellCreate, _ok: None = Depends(may_create)):
        """A new cell, started: its id, its secret key (keep it: only its hash is stored) and its STATE."""
        weights = body.weights.model_dump(exclude_none=True) if body.weights is not None else None
        new = registry.create(product_csv=body.product_csv, weights=weights, skill=body.skill, method=body.method,
                              run_id=body.run_id)
        return {"cell_id": new.cell_id, "key": new.key, "live": new.live, "state": new.state}

    @app.get("/v1/cells/{cell_id}", response_model=State, responses=ERRORS, tags=["cells"])
    async def get_cell(cell_id: str = Depends(cell_key)):
        """The cell's STATE: the assignments with their reasons in words, what is done and in progress."""
        # on the loop, as an event (below)
        return JSONResponse(registry.state(cell_id))

    @app.post("/v1/cells/{cell_id}/events", response_model=State, responses=ERRORS, tags=["cells"],
              max_body_size=EVENT_MAX_BYTES)
    async def post_event(body: CellEvent, cell_id: str = Depends(cell_key)):
        """What happened: stored, then answered with the new STATE. The same event_id again: the same
        answer, no second effect."""
        # the STATE is built by cell_state (its fields are the model's): answered as it is, not validated again.
        # Applied on the event loop, not in a worker thread: an event takes 1.3-1.8 ms of CPU (its store write
        # included; benchmarks/registry_cpu.py), and the hand-offs between the loop and up to 40 threads under one interpreter lock cost
        # more than that: 3.8 ms of service CPU an event against 5.6, p99 while all 100 cells play 47 ms against
        # 430-1,481 ms in the same hour (benchmarks/results/cell_load_steps/ 11, 13, 15; docs/service.md)
        return JSONResponse(registry.event(cell_id, event_id=body.event_id, operator=body.operator, type=body.type,
                                           task=body.task, time=body.time, version=body.version))

    @app.get("/v1/cells/{cell_id}/plan", responses=ERRORS, tags=["cells"])
    def get_plan(cell_id: str = Depends(cell_key)) -> dict:
        """The hrc-plan/2 of what has happened so far (SPEC §5)."""
        return registry.plan(cell_id)

    @app.get("/v1/cells/{cell_id}/events", responses=ERRORS, tags=["cells"])
    def get_events(cell_id: str = Depends(cell_key)) -> list[dict]:
        """The cell's stored event log: each accepted event, its version after and the answer it was given."""
        return registry.events(cell_id)

    @app.post("/v1/cells/{cell_id}/hold", response_model=State, responses=ERRORS, tags=["cells"],
              max_body_size=EVENT_MAX_BYTES)
    def hold(cell_id: str = Depends(cell_key)):
        """Hold the cell (PackML Held): it takes no events until unheld (OPC UA's Hold)."""
        return registry.hold(cell_id, True)

    @app.post("/v1/cells/{cell_id}/unhold", response_model=State, responses=ERRORS, tags=["cells"],
              max_body_size=EVENT_MAX_BYTES)
    def unhold(cell_id: str = Depends(cell_key)):
        """Unhold the cell (OPC UA's Unhold)."""
        return registry.hold(cell_id, False)

    @app.delete("/v1/cells/{cell_id}", response_model=State, responses=ERRORS, tags=["cells"])
    def close_cell(cell_id: str = Depends(cell_key)):
        """Close the cell; it is kept in the store (the Live cell page can still show it)."""
        return registry.close(cell_id)


def _stream_route(app: FastAPI, registry: CellRegistry) -> None:
    """The state stream's WebSocket route (:func:`_stream`)."""
    @app.websocket("/v1/cells/{cell_id}/stream")
    async def stream(ws: WebSocket, cell_id: str):
        """Every new STATE as it happens (the current one first). The key: an ``Authorization: Bearer``
        header, or, without one, the first message ``{"key": "..."}`` within 5 s."""
        await _stream(ws, cell_id, registry)


async def _stream(ws: WebSocket, cell_id: str, registry: CellRegistry) -> None:
    header = ws.headers.get("authorization", "")
    key = header[7:].strip() if header.lower().startswith("bearer ") else None
    try:
        await run_in_threadpool(registry._load, cell_id)
    except ServiceError:
        await ws.close(code=1008, reason="no such cell")
        return
    if key is not None and not await run_in_threadpool(registry.key_opens, cell_id, key):
        await ws.close(code=1008, reason="that is not this cell's key")
        return
    await ws.accept()
    if key is None:
        try:
            first = await asyncio.wait_for(ws.receive_text(), STREAM_KEY_SECONDS)
            key = json.loads(first).get("key") if first.startswith("{") else None
        except (asyncio.TimeoutError, WebSocketDisconnect, ValueError, AttributeError, KeyError, RuntimeError):
            key = None
        if not (isinstance(key, str) and await run_in_threadpool(registry.key_opens, cell_id, key)):
            await ws.close(code=1008, reason="this stream needs the cell's key")
            return
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue = asyncio.Queue(STREAM_QUEUE)

    def put(state: dict) -> None:
        if queue.full():
            queue.get_nowait()          # a slow reader gets the newest states
        queue.put_nowait(state)

    def on_change(cid: str, state: dict) -> None:
        if cid == cell_id:
            loop.call_soon_threadsafe(put, state)
    stop = registry.listen(on_change)

    async def reader():
        try:
            while True:
                await ws.receive_text()
        except (WebSocketDisconnect, RuntimeError):
            return

    reading = asyncio.create_task(reader())
    last = -1
    try:
        put(await run_in_threadpool(registry.state, cell_id))
        while not reading.done():
            try:
                state = await asyncio.wait_for(queue.get(), STREAM_POLL_SECONDS)
            except asyncio.TimeoutError:
                try:
                    await run_in_threadpool(registry.state, cell_id)   # changes made elsewhere come as notices
                except ServiceError:
                    pass
                continue
            if state["version"] <= last:
                continue
            last = state["version"]
            await ws.send_json(state)
            if state["status"] != "open":
                await ws.close(code=1000, reason=f"the cell is {state['status']}")
                return
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        stop()
        reading.cancel()
