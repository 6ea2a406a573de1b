"""The cell service over OPC UA (SPEC §9): the registry's cells as objects of an asyncua server.

Endpoint ``opc.tcp://HOST:4840/hrc``, namespace ``urn:hrc-disassembly``. Under
``Objects/Cells`` one object per open cell, named by its ``cell_id`` (node ids
``ns=<urn:hrc-disassembly>;s=<cell_id>`` and ``s=<cell_id>.<Name>``), with:

- variables (read-only): ``Version`` (Int64), ``HumanTask`` and ``CobotTask``
  (String; empty while the operator waits), ``HumanReason`` and ``CobotReason``
  (String, in words), ``State`` (String: ``Idle``, ``Execute``, ``Held``,
  ``Complete``, after PackML) and ``LastError`` (String: why this session's
  last call on the cell was refused, empty after one that was taken);
- methods: ``Report(Operator, Type, Task, EventId[, Time])`` (the events of
  :data:`hrc_core.sessions.EVENT_TYPES`; ``Time`` the cell's clock, optional:
  below 0 or left out means a report's nominal end) returning the new
  ``Version``; ``Hold()`` and ``Unhold()``.

A cell appears when it is created (over HTTP or restored at startup) and goes
when it is closed; a finished cell stays with ``State`` ``Complete`` until
then. Every change of a cell (an event here, over HTTP, or on the Live cell
page, noticed by polling the store each second) is written to its variables,
so subscriptions see it.

Access: the session's user name is a ``cell_id`` and its password that cell's
key (anonymous sessions are refused). A session reads and calls its own cell
only: reads and subscriptions of another cell's variables and calls of its
methods are refused with ``BadUserAccessDenied``; browsing (names, node
classes) shows every cell. With a folder of trusted client certificates
(``trust``; needs the server's certificate and key), a session may instead
present a certificate (OPC UA's X509 identity token, with the signature that
proves it holds the private key): one whose DER equals a file of the folder
is a *deployment certificate* and reaches every cell (a cell computer or MES
that runs many cells, as ``HRC_API_TOKEN`` creates them); any other is
refused with ``BadUserAccessDenied``. The folder is read again at every
session's activation, so removing a file revokes it for the next session.

A refused call's status: ``BadInvalidArgument`` (bad input, the HTTP 422),
``BadInvalidState`` (held, finished, closed or changed meanwhile: the HTTP
409), ``BadResourceUnavailable`` (the store failed), with the words in
``LastError``. Messages are encrypted (Basic256Sha256) when the server is given
a certificate and private key; without them the endpoint has no security and
the password crosses the network in clear: use it on a closed cell network only.
"""
from __future__ import annotations

import asyncio
import contextvars
import hashlib
import logging
import math
from datetime import datetime, timezone
from pathlib import Path

from asyncua import Server, ua
from asyncua.crypto import uacrypto
from asyncua.crypto.permission_rules import User, UserRole
from asyncua.server.internal_server import InternalServer
from asyncua.server.internal_session import InternalSession
from asyncua.server.user_managers import UserManager

from .cells import BadInput, CellRegistry, Conflict, Forbidden, NotFound, ServiceError, Unavailable

log = logging.getLogger("hrc_core.service.opcua")

NAMESPACE = "urn:hrc-disassembly"
PATH = "/hrc"
DEFAULT_PORT = 4840
POLL_SECONDS = 1.0
VARIABLES = ("Version", "HumanTask", "CobotTask", "HumanReason", "CobotReason", "State", "LastError")

CERTIFICATE_USER = "certificate:"
"""The user name of a session opened by a trusted certificate begins so (then its SHA-256, in hex); a
cell_id is hex, so no cell's user name can."""
TRUSTED_SUFFIXES = (".der", ".pem", ".crt", ".cer")

_caller: contextvars.ContextVar[str | None] = contextvars.ContextVar("hrc_opcua_caller", default=None)
"""The user name of the session whose request is being served (set around a method call): a cell_id, or
:data:`CERTIFICATE_USER` and the certificate's fingerprint."""


def _reaches(user_name: str | None, cell_id: str) -> bool:
    """May the session of this user read and call this cell?"""
    return user_name is not None and (user_name == cell_id or user_name.startswith(CERTIFICATE_USER))


def _cell_of(nodeid: ua.NodeId, ns: int) -> str | None:
    """The cell a node of ours belongs to (None: not a cell's node)."""
    if nodeid.NamespaceIndex != ns or not isinstance(nodeid.Identifier, str):
        return None
    ident = nodeid.Identifier
    return None if ident == "Cells" else ident.split(".", 1)[0]


class _Session(InternalSession):
    """A session that may read and call its own cell only (its user's name is the cell_id)."""

    ns: int = -1

    def _forbidden(self, nodeid: ua.NodeId) -> bool:
        cell = _cell_of(nodeid, self.ns)
        return cell is not None and not _reaches(self.user.name if self.user is not None else None, cell)

    async def read(self, params: ua.ReadParameters) -> list[ua.DataValue]:
        """Reads of another cell's values answer BadUserAccessDenied; the rest (names, node classes) are
        read as usual."""
        wanted = list(params.NodesToRead)

        def denied_(r) -> bool:
            return r.AttributeId == ua.AttributeIds.Value and self._forbidden(r.NodeId)
        if not any(denied_(r) for r in wanted):
            return await super().read(params)
        mine = [r for r in wanted if not denied_(r)]
        values = iter(await super().read(ua.ReadParameters(NodesToRead=mine)) if mine else [])
        denied = ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
        return [ua.DataValue(StatusCode=denied) if denied_(r) else next(values) for r in wanted]

    async def create_monitored_items(self, params: ua.CreateMonitoredItemsParameters):
        if any(self._forbidden(item.ItemToMonitor.NodeId) for item in params.ItemsToCreate):
            raise ua.uaerrors.BadUserAccessDenied()
        return await super().create_monitored_items(params)

    async def call(self, params: list[ua.CallMethodRequest]) -> list[ua.CallMethodResult]:
        token = _caller.set(self.user.name if self.user is not None else None)
        try:
            return await super().call(params)
        finally:
            _caller.reset(token)


class _Server(InternalServer):
    def create_session(self, name: str, user: User = User(role=UserRole.Anonymous), external: bool = False):
        return _Session(self, self.aspace, self.subscription_service, name, user=user, external=external)


def _der(data: bytes) -> bytes | None:
    """The DER of the first certificate in ``data`` (DER or PEM; None: not a certificate)."""
    try:
        if data.lstrip().startswith(b"-----BEGIN"):
            return uacrypto.der_from_x509(uacrypto.x509.load_pem_x509_certificate(data))
        return uacrypto.der_from_x509(uacrypto.x509_from_der(data))
    except Exception:  # noqa: BLE001 - not a certificate: trusted by nobody
        return None


def trusted_certificates(folder: str | Path) -> set[bytes]:
    """The DER of every certificate file (.der, .pem, .crt, .cer) in ``folder``; files that are not
    certificates are skipped (and logged)."""
    found = set()
    for f in sorted(Path(folder).iterdir()):
        if f.suffix.lower() not in TRUSTED_SUFFIXES or not f.is_file():
            continue
        try:
            der = _der(f.read_bytes())
        except OSError:
            der = None
        if der is None:
            log.warning("%s in the trusted certificates' folder is not a certificate: skipped", f.name)
        else:
            found.add(der)
    return found


class _Users(UserManager):
    """User name = cell_id, password = the cell's key; or (with ``trust``) an X509 identity token whose
    certificate is one of the folder's; anything else is refused."""

    def __init__(self, registry: CellRegistry, trust: str | Path | None = None):
        self.registry = registry
        self.trust = trust

    def get_user(self, iserver, username=None, password=None, certificate=None):
        if not username and certificate is not None:
            return self._certificate_user(certificate)
        if not username or not password:
            return None
        if isinstance(password, bytes):
            try:
                password = password.decode("utf-8")
            except UnicodeDecodeError:
                return None
        if not self.registry.key_opens(str(username), str(password)):
            return None
        return User(role=UserRole.User, name=str(username))

    def _certificate_user(self, certificate: bytes) -> User | None:
        """asyncua has checked the token's signature (the client holds the certificate's key); here: is
        the certificate trusted? (Called only for an X509 identity token: a user name session's
        certificate argument is its secure channel's, and a user name is checked above; anonymous tokens
        are not offered, so asyncua refuses them before asking.)"""
        if self.trust is None:
            return None
        der = _der(bytes(certificate))
        if der is not None:
            cert = uacrypto.x509_from_der(der)
            now = datetime.now(timezone.utc)
            if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
                log.warning("an OPC UA session with a certificate out of its validity was refused")
                return None
        try:
            trusted = der is not None and der in trusted_certificates(self.trust)
        except OSError:
            log.exception("the trusted certificates' folder could not be read")
            return None
        if not trusted:
            log.warning("an OPC UA session with an untrusted certificate was refused")
            return None
        return User(role=UserRole.User, name=CERTIFICATE_USER + hashlib.sha256(der).hexdigest())


def _arg(name: str, vtype: ua.VariantType, text: str) -> ua.Argument:
    a = ua.Argument()
    a.Name = name
    a.DataType = ua.NodeId(vtype.value)
    a.ValueRank = -1
    a.ArrayDimensions = []
    a.Description = ua.LocalizedText(text)
    return a


def _value(v):
    return v.Value if isinstance(v, ua.Variant) else v


def _status(exc: ServiceError) -> ua.StatusCode:
    if isinstance(exc, BadInput):
        code = ua.StatusCodes.BadInvalidArgument
    elif isinstance(exc, Conflict):
        code = ua.StatusCodes.BadInvalidState
    elif isinstance(exc, (Forbidden, NotFound)):
        code = ua.StatusCodes.BadUserAccessDenied
    elif isinstance(exc, Unavailable):
        code = ua.StatusCodes.BadResourceUnavailable
    else:
        code = ua.StatusCodes.BadInternalError
    return ua.StatusCode(code)


class OpcUaCells:
    """The OPC UA face of a :class:`CellRegistry` (see the module's text). ``await start()`` in a running
    loop, ``await stop()`` at the end; ``certificate``/``private_key``: PEM or DER files that turn on
    Basic256Sha256 (sign and encrypt); ``trust``: a folder of trusted client certificates (deployment
    certificates, every cell), with them only."""

    def __init__(self, registry: CellRegistry, host: str = "0.0.0.0", port: int = DEFAULT_PORT,
                 certificate: str | None = None, private_key: str | None = None, trust: str | None = None):
        if trust is not None and not (certificate and private_key):
            raise ValueError("trusted client certificates need the server's certificate and private key")
        self.trust = trust
        self.registry = registry
        self.endpoint = f"opc.tcp://{host}:{int(port)}{PATH}"
        self.certificate, self.private_key = certificate, private_key
        self.server: Server | None = None
        self.ns = -1
        self._nodes: dict[str, dict[str, object]] = {}
        self._shown: dict[str, dict[str, object]] = {}   # each cell's values as last written
        self._queue: asyncio.Queue | None = None
        self._tasks: list[asyncio.Task] = []
        self._stop_listening = None

    async def start(self) -> None:
        server = Server(iserver=_Server(user_manager=_Users(self.registry, self.trust)))
        await server.init()
        server.set_endpoint(self.endpoint)
        server.set_server_name("HRC disassembly cell service")
        await server.set_application_uri(f"{NAMESPACE}:service")
        policies = [ua.SecurityPolicyType.NoSecurity]
        if self.certificate and self.private_key:
            await server.load_certificate(self.certificate)
            await server.load_private_key(self.private_key)
            policies = [ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt]
        server.set_security_policy(policies)
        server.set_identity_tokens([ua.UserNameIdentityToken, ua.X509IdentityToken] if self.trust
                                   else [ua.UserNameIdentityToken])
        self.ns = await server.register_namespace(NAMESPACE)
        _Session.ns = self.ns
        self.folder = await server.nodes.objects.add_folder(ua.NodeId("Cells", self.ns),
                                                            ua.QualifiedName("Cells", self.ns))
        self.server = server
        loop = asyncio.get_running_loop()
        self._queue = asyncio.Queue()
        self._stop_listening = self.registry.listen(
            lambda cid, state: loop.call_soon_threadsafe(self._queue.put_nowait, (cid, state)))
        for cell_id in self.registry.cell_ids():
            try:
                state = await asyncio.to_thread(self.registry.state, cell_id)
            except ServiceError:
                continue
            await self._show(cell_id, state)
        await server.start()
        self._tasks = [asyncio.create_task(self._apply_changes()), asyncio.create_task(self._poll())]
        log.info("OPC UA at %s", self.endpoint)

    async def stop(self) -> None:
        if self._stop_listening is not None:
            self._stop_listening()
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            try:
                await t
            except (asyncio.CancelledError, Exception):  # noqa: BLE001
                pass
        if self.server is not None:
            await self.server.stop()
            self.server = None

    # ---------------------------------------------------------------- the address space
    async def _add(self, cell_id: str) -> dict:
        ns = self.ns
        obj = await self.folder.add_object(ua.NodeId(cell_id, ns), ua.QualifiedName(cell_id, ns))
        nodes: dict[str, object] = {"object": obj}
        for name in VARIABLES:
            vtype = ua.VariantType.Int64 if name == "Version" else ua.VariantType.String
            nodes[name] = await obj.add_variable(ua.NodeId(f"{cell_id}.{name}", ns), ua.QualifiedName(name, ns),
                                                 ua.Variant(0 if name == "Version" else "", vtype))
        await obj.add_method(
            ua.NodeId(f"{cell_id}.Report", ns), ua.QualifiedName("Report", ns), self._report(cell_id),
            [_arg("Operator", ua.VariantType.String, "human or cobot"),
             _arg("Type", ua.VariantType.String, "started, done, failed, infeasible, override, stop or restart"),
             _arg("Task", ua.VariantType.String, "the component's id (empty for stop and restart)"),
             _arg("EventId", ua.VariantType.String, "the client's unique id of this event"),
             _arg("Time", ua.VariantType.Double, "the cell's clock (optional; below 0: a report's nominal end)")],
            [_arg("Version", ua.VariantType.Int64, "the cell's version after the event")])
        await obj.add_method(ua.NodeId(f"{cell_id}.Hold", ns), ua.QualifiedName("Hold", ns),
                             self._hold(cell_id, True), [], [_arg("Version", ua.VariantType.Int64, "")])
        await obj.add_method(ua.NodeId(f"{cell_id}.Unhold", ns), ua.QualifiedName("Unhold", ns),
                             self._hold(cell_id, False), [], [_arg("Version", ua.VariantType.Int64, "")])
        self._nodes[cell_id] = nodes
        return nodes

    async def _show(self, cell_id: str, state: dict) -> None:
        nodes = self._nodes.get(cell_id)
        if state.get("status") == "closed":
            if nodes is not None:
                del self._nodes[cell_id]
                self._shown.pop(cell_id, None)
                await self.server.delete_nodes([nodes["object"]], recursive=True)
            return
        if nodes is None:
            nodes = await self._add(cell_id)
        shown = self._shown.setdefault(cell_id, {})
        if int(state["version"]) < int(shown.get("Version", -1)):
            return                                   # an older state than the one on show (a late listener call)
        a, r = state["assignments"], state["reasons"]
        values = {"HumanTask": a.get("human") or "", "CobotTask": a.get("cobot") or "",
                  "HumanReason": r.get("human", ""), "CobotReason": r.get("cobot", ""), "State": state["packml"],
                  "Version": int(state["version"])}   # Version last: a client that sees it sees the rest
        for name, v in values.items():
            if shown.get(name) == v:
                continue                              # a write costs; most events change two or three values
            vtype = ua.VariantType.Int64 if name == "Version" else ua.VariantType.String
            await nodes[name].write_value(ua.Variant(v, vtype))
            shown[name] = v

    async def _error(self, cell_id: str, message: str) -> None:
        nodes = self._nodes.get(cell_id)
        if nodes is not None and self._shown.setdefault(cell_id, {}).get("LastError", "") != message:
            await nodes["LastError"].write_value(ua.Variant(message, ua.VariantType.String))
            self._shown[cell_id]["LastError"] = message

    async def _apply_changes(self) -> None:
        while True:
            cell_id, state = await self._queue.get()
            newest = {cell_id: state}
            while not self._queue.empty():           # a burst: only each cell's newest state matters
                cid, st = self._queue.get_nowait()
                if cid not in newest or st["version"] >= newest[cid]["version"]:
                    newest[cid] = st
            for cid, st in newest.items():
                try:
                    await self._show(cid, st)
                except Exception:  # noqa: BLE001 - one cell's trouble must not stop the others
                    log.exception("cell %s could not be shown over OPC UA", cid)

    async def _poll(self) -> None:
        while True:
            await asyncio.sleep(POLL_SECONDS)
            try:
                await asyncio.to_thread(self.registry.poll)
            except Exception:  # noqa: BLE001
                log.exception("polling the store failed")

    # ---------------------------------------------------------------- methods
    def _mine(self, cell_id: str) -> bool:
        return _reaches(_caller.get(), cell_id)

    def _report(self, cell_id: str):
        async def report(_parent, operator=None, kind=None, task=None, event_id=None, time=None):
            if not self._mine(cell_id):
                return ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
            operator, kind, task, event_id, time = map(_value, (operator, kind, task, event_id, time))
            if isinstance(time, (int, float)) and not isinstance(time, bool) and (time < 0 or not math.isfinite(time)):
                time = None
            return await self._call(cell_id, self.registry.event, cell_id, event_id=event_id, operator=operator,
                                    type=kind, task=task or None, time=time)
        return report

    def _hold(self, cell_id: str, held: bool):
        async def hold(_parent):
            if not self._mine(cell_id):
                return ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
            return await self._call(cell_id, self.registry.hold, cell_id, held)
        return hold

    async def _call(self, cell_id: str, action, *args, **kwargs):
        """Run one of the registry's actions on the loop (as the HTTP service does: cheaper than a thread's
        hand-off); show the new state, or the refusal in ``LastError`` and its status code; the answer is
        the cell's version."""
        try:
            state = action(*args, **kwargs)
        except ServiceError as exc:
            await self._error(cell_id, exc.message)
            return _status(exc)
        await self._show(cell_id, state)
        await self._error(cell_id, "")
        return [ua.Variant(int(state["version"]), ua.VariantType.Int64)]
