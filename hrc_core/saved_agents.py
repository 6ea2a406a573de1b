"""The saved-agents file (``hrc-agents/1``): what :meth:`hrc_core.training.TrainedAgents.save` writes, and
how a file from anywhere is read (issue 11 item 1, issue 26).

A saved-agents file is what ``torch.save`` writes: a zip archive of records, one pickle (``data.pkl``)
that describes the payload and one record per tensor's storage. A file from elsewhere is read in four
steps, each bounded before the next builds anything, so that no file costs more time or memory than its
size warrants and every refusal is an :class:`AgentsError` with a short message:

1. the bytes: at most :data:`MAX_BYTES` of them, read up to one byte past the limit;
2. the archive: at most :data:`MAX_RECORDS` records, no name twice, every record under one folder; the
   records' declared inflated sizes are added up and refused above :data:`INFLATE_RATIO` times the file
   (or :data:`MAX_BYTES`) *before* any is inflated, and each is then read in chunks, never past its
   declared size, its CRC checked;
3. the pickle, read as opcodes without running it: only the opcodes and the five globals a saved-agents
   file holds (tensors of float, long and bool storage, ``OrderedDict``); each storage's declared size must
   be the size of its record; and the value it describes, counted as a tree (shared parts counted each time
   they are used, as printing, comparing or hashing the value would visit them), has at most
   :data:`MAX_NODES` parts and :data:`MAX_DEPTH` levels, and no cycle. A value of nested lists that share
   their sublists (2**60 parts in 1.8 KB) is refused here, before ``torch.load`` (which hashes dictionary
   keys) or any message sees it;
4. the payload, checked against the product before any agent is built: the format, the product's sha256
   and size, the settings, and for each agent the sizes the product needs (its state and action counts),
   its layers' shapes, every tensor of the shape its header declares and backed by its own record
   (no stride-0 view of a small storage), float32 and finite (weights at most :data:`MAX_WEIGHT`), its
   counters and random state; the anchor's lists name components of the product, each once, and its
   bonus is finite. Only then are the agents allocated, so what they allocate is the size of what the
   file holds.

Messages quote a value from the file only when it is a short scalar (:func:`quote`); a refusal never
formats a nested value.
"""
from __future__ import annotations

import io
import math
import pickletools
import warnings
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, Problem

AGENTS_FORMAT = "hrc-agents/1"
MAX_BYTES = 256_000_000
"""The largest saved-agents file read. A product of 2,000 components (the product limit) with the default
replay memory of 500 saves about 60 MB."""
INFLATE_RATIO = 4
"""The records of a file may inflate to at most this many times the file's size (``torch.save`` stores
them uncompressed: a real file inflates to its own size)."""
MAX_RECORDS = 1_000
"""Records in the archive (a saved-agents file has 48)."""
MAX_PICKLE_BYTES = 1_000_000
"""The payload's description (``data.pkl``; about 6.4 KB in a saved-agents file, whatever the product)."""
MAX_NODES = 100_000
"""Parts of the payload counted as a tree (a saved-agents file has about 1,200)."""
MAX_DEPTH = 32
"""Levels of nesting of the payload (a saved-agents file has 7)."""
MAX_WEIGHT = 1e6
"""The largest weight or bias accepted (trained weights are below 100)."""
CHUNK = 1 << 20

_GLOBALS = {"torch._utils _rebuild_tensor_v2": "rebuild", "collections OrderedDict": "OrderedDict",
            "torch FloatStorage": 4, "torch LongStorage": 8, "torch BoolStorage": 1}
"""The globals a saved-agents file names; the storages with their element sizes."""
_ATOMS = {"NONE", "NEWTRUE", "NEWFALSE", "BININT", "BININT1", "BININT2", "BINFLOAT", "BINUNICODE",
          "SHORT_BINSTRING", "LONG1"}
_TENSOR_DTYPES = {"float32", "int64", "bool"}


class AgentsError(InputError):
    def __init__(self, problems, title: str = "the saved agents were refused"):
        super().__init__(problems, title)


def _refuse(message: str, column: str = "") -> AgentsError:
    return AgentsError(Problem("", column, message))


UNREAD = (f"not a saved-agents file ({AGENTS_FORMAT}): it holds something other than tensors, numbers and "
          "text, and was refused unread (loading Python objects from a file could run code)")


def quote(value, limit: int = 40) -> str:
    """A value from a file as a message may show it: a short scalar, truncated; otherwise its kind only."""
    if value is None or isinstance(value, bool):
        return repr(value)
    if isinstance(value, int):
        return repr(value) if abs(value) < 10**15 else "a very large integer"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return repr(value[:limit]) + ("..." if len(value) > limit else "")
    kind = {list: "a list", tuple: "a list", dict: "a table", bytes: "bytes"}.get(type(value))
    return kind or f"a {type(value).__name__}"


# ---------------------------------------------------------------- 1. the bytes
def read_bytes(source, max_bytes: int = MAX_BYTES) -> bytes:
    """The file's bytes (``source``: bytes, a path or a binary file object), at most ``max_bytes``."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
    elif isinstance(source, (str, Path)):
        from .csvio import CsvError, read_file
        try:
            data = read_file(source, max_bytes)
        except CsvError as exc:
            raise AgentsError(exc.problems) from None
    elif hasattr(source, "read"):
        data = source.read(max_bytes + 1)
    else:
        raise _refuse(f"cannot read saved agents from {type(source).__name__}")
    if len(data) > max_bytes:
        raise _refuse(f"the file is more than {max_bytes:,} bytes; the limit is {max_bytes:,} bytes")
    if not data:
        raise _refuse("the file is empty: not a saved-agents file")
    return data


# ---------------------------------------------------------------- 2. the archive
def read_archive(data: bytes, max_bytes: int = MAX_BYTES) -> tuple[str, dict[str, bytes]]:
    """(the records' folder, name -> inflated bytes) of a saved-agents archive, refused clearly."""
    if not data.startswith(b"PK"):
        if data[:1] == b"\x80":                       # a bare pickle (torch's legacy format): never run
            raise _refuse(UNREAD)
        raise _refuse(f"not a saved-agents file ({AGENTS_FORMAT}): it is not an archive written by "
                      "the planner (torch.save)")
    limit = min(max_bytes, INFLATE_RATIO * len(data))
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            infos = z.infolist()
            if not infos:
                raise _refuse("not a saved-agents file: the archive is empty")
            if len(infos) > MAX_RECORDS:
                raise _refuse(f"the archive has {len(infos):,} records; a saved-agents file has at most "
                              f"{MAX_RECORDS:,}")
            names = [i.filename for i in infos]
            if len(set(names)) != len(names):
                raise _refuse("the archive names a record twice: not a file written by the planner")
            folder = names[0].split("/", 1)[0]
            if not all(n.startswith(folder + "/") for n in names):
                raise _refuse("the archive's records are not in one folder: not a file written by the planner")
            declared = sum(i.file_size for i in infos)
            if declared > limit:
                raise _refuse(f"the archive's records inflate to {declared:,} bytes, more than {limit:,} "
                              f"(the file is {len(data):,} bytes): refused before inflating them")
            for i in infos:
                if i.flag_bits & 0x1:
                    raise _refuse("the archive is encrypted: not a saved-agents file")
                if i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                    raise _refuse("the archive uses a compression the planner never writes")
            records, total = {}, 0
            for i in infos:
                parts = []
                with z.open(i) as f:
                    while True:
                        chunk = f.read(CHUNK)
                        if not chunk:
                            break
                        total += len(chunk)
                        if total > limit:
                            raise _refuse(f"the archive's records inflate to more than {limit:,} bytes")
                        parts.append(chunk)
                records[i.filename] = b"".join(parts)
                if len(records[i.filename]) != i.file_size:
                    raise _refuse(f"the record {quote(i.filename)} is shorter than the archive says: "
                                  "the file is damaged")
    except AgentsError:
        raise
    except zipfile.BadZipFile as exc:
        text = str(exc)
        if "CRC" in text:
            raise _refuse("a record's checksum (CRC) does not match its data: the file is damaged") from None
        raise _refuse("not a saved-agents file: the archive is damaged or incomplete") from None
    except (zlib.error, EOFError, OSError, ValueError, NotImplementedError, RuntimeError, KeyError):
        raise _refuse("not a saved-agents file: the archive is damaged or incomplete") from None
    if f"{folder}/data.pkl" not in records:
        raise _refuse("not a saved-agents file: the archive has no payload (data.pkl)")
    return folder, records


# ---------------------------------------------------------------- 3. the pickle, unrun
class _Node:
    __slots__ = ("kind", "value", "children")

    def __init__(self, kind: str, value=None, children=None):
        self.kind = kind
        self.value = value
        self.children = children
        """The parts inside (None for a number or a string)."""


def scan_pickle(pkl: bytes, folder: str, records: dict[str, bytes]) -> None:
    """Refuse a payload description that is not what a saved-agents file holds, without running it.

    Mirrors the opcodes ``torch.load(weights_only=True)`` reads, allowing only the globals of a
    saved-agents file; checks each storage against its record; and bounds the described value's
    size as a tree (:data:`MAX_NODES`) and depth (:data:`MAX_DEPTH`), cycles refused.
    """
    if len(pkl) > MAX_PICKLE_BYTES:
        raise _refuse(f"the payload's description is {len(pkl):,} bytes; a saved-agents file's is at most "
                      f"{MAX_PICKLE_BYTES:,}")
    m = _Machine()
    stack, marks, memo = m.stack, m.marks, m.memo
    root = None
    try:
        for op, arg, _ in pickletools.genops(pkl):
            name = op.name
            if name in _ATOMS:
                stack.append(_Node("atom", arg))
            elif name in ("BINPUT", "LONG_BINPUT"):
                if not stack:
                    raise ValueError("memo of nothing")
                memo[arg] = stack[-1]
            elif name in ("BINGET", "LONG_BINGET"):
                stack.append(memo[arg])
            elif name == "MARK":
                marks.append(len(stack))
            elif name in _CONTAINER_OPS:
                m.collect(name)
            elif name == "GLOBAL":
                stack.append(_global(arg))
            elif name == "REDUCE":
                args = m.pop()
                func = m.top("global")
                if args.kind != "tuple" or _GLOBALS[func.value] not in ("rebuild", "OrderedDict"):
                    raise ValueError("a call that is not a tensor's or a table's")
                stack[-1] = _Node("call", func.value, [args])
            elif name == "BINPERSID":
                stack.append(_storage(m.pop(), folder, records))
            elif name == "PROTO":
                if arg != 2:
                    raise ValueError("pickle protocol")
            elif name == "STOP":
                root = m.pop()
                break
            else:
                raise AgentsError(Problem("", "", UNREAD))
    except AgentsError:
        raise
    except Exception:  # noqa: BLE001 - a malformed description: truncated, unbalanced, an unknown memo
        raise _refuse("not a saved-agents file: its payload's description is damaged") from None
    if root is None or root.children is None:       # nothing, or one number or string: not the agents' dict
        raise _refuse("not a saved-agents file: its payload's description is incomplete")
    _measure(root)


_CONTAINER_OPS = {"EMPTY_LIST", "EMPTY_DICT", "EMPTY_TUPLE", "APPEND", "APPENDS", "SETITEM", "SETITEMS",
                  "TUPLE", "TUPLE1", "TUPLE2", "TUPLE3"}
"""The opcodes that make or fill a list, a table or a tuple (:meth:`_Machine.collect`)."""


class _Machine:
    """The pickle machine's stack, marks and memo, of :class:`_Node` s, as :func:`scan_pickle` runs the
    opcodes on them; a malformed description raises (ValueError, IndexError), never builds a value."""

    def __init__(self):
        self.stack: list[_Node] = []
        self.marks: list[int] = []
        self.memo: dict[int, _Node] = {}

    def pop(self) -> _Node:
        if not self.stack or (self.marks and len(self.stack) <= self.marks[-1]):
            raise ValueError("stack underflow")
        return self.stack.pop()

    def pop_mark(self) -> list[_Node]:
        start = self.marks.pop()
        items = self.stack[start:]
        del self.stack[start:]
        return items

    def top(self, kind: str) -> _Node:
        if not self.stack or self.stack[-1].kind != kind or (self.marks and len(self.stack) <= self.marks[-1]):
            raise ValueError(f"not a {kind}")
        return self.stack[-1]

    def collect(self, name: str) -> None:
        """Run one of :data:`_CONTAINER_OPS`."""
        if name in ("EMPTY_LIST", "EMPTY_DICT", "EMPTY_TUPLE"):
            self.stack.append(_Node(name[6:].lower(), children=[]))
        elif name == "APPEND":
            x = self.pop()
            self.top("list").children.append(x)
        elif name == "APPENDS":
            items = self.pop_mark()
            self.top("list").children.extend(items)
        elif name == "SETITEM":
            v, k = self.pop(), self.pop()
            self.top("dict").children.extend((k, v))
        elif name == "SETITEMS":
            items = self.pop_mark()
            self.top("dict").children.extend(items)
        elif name == "TUPLE":
            self.stack.append(_Node("tuple", children=self.pop_mark()))
        else:                                       # TUPLE1, TUPLE2, TUPLE3
            n = int(name[-1])
            items = [self.pop() for _ in range(n)][::-1]
            self.stack.append(_Node("tuple", children=items))


def _global(arg: str) -> _Node:
    """A GLOBAL's node; refused unless one of :data:`_GLOBALS` (another kind of storage is named as such)."""
    if arg not in _GLOBALS:
        kind = arg.split(" ")[-1]
        if arg.startswith("torch ") and kind.endswith("Storage"):
            raise _refuse(f"the file holds tensors of a kind saved agents never have ({quote(kind)}): "
                          "only float32, int64 and bool")
        raise AgentsError(Problem("", "", UNREAD))
    return _Node("global", arg)


def _storage(pid: _Node, folder: str, records: dict[str, bytes]) -> _Node:
    """A storage's persistent id, ``('storage', <Storage>, key, 'cpu', numel)``, checked against its record."""
    parts = pid.children if pid.kind == "tuple" else None
    if not parts or len(parts) != 5 or parts[0].value != "storage" or parts[1].kind != "global" \
            or not isinstance(_GLOBALS.get(parts[1].value), int):
        raise AgentsError(Problem("", "", UNREAD))
    key, location, numel = parts[2].value, parts[3].value, parts[4].value
    if not (isinstance(key, str) and isinstance(location, str) and isinstance(numel, int) and numel >= 0):
        raise _refuse("not a saved-agents file: a tensor's storage is described wrongly")
    record = records.get(f"{folder}/data/{key}")
    if record is None:
        raise _refuse(f"the file names a tensor's data {quote(key)} that it does not hold: the file is damaged")
    if numel * _GLOBALS[parts[1].value] != len(record):
        raise _refuse(f"a tensor declares {quote(numel)} elements but its data holds "
                      f"{len(record) // _GLOBALS[parts[1].value]:,}: the file is damaged")
    return _Node("storage", children=[pid])


def _measure(root: _Node) -> None:
    """Refuse a value of more than MAX_NODES parts (as a tree) or MAX_DEPTH levels, or with a cycle."""
    done: dict[int, tuple[int, int]] = {}
    entered: set[int] = set()
    todo: list[tuple[_Node, bool]] = [(root, False)]
    while todo:
        node, finish = todo.pop()
        k = id(node)
        if finish:
            size, depth = 1, 0
            for ch in node.children:
                s, d = done.get(id(ch), (1, 0))
                size += s
                depth = max(depth, d)
            depth += 1
            if size > MAX_NODES:
                raise _refuse(f"the payload has more than {MAX_NODES:,} parts (counting each shared part every "
                              "time it is used): not a saved-agents file")
            if depth > MAX_DEPTH:
                raise _refuse(f"the payload is nested more than {MAX_DEPTH} levels deep: not a saved-agents file")
            done[k] = (size, depth)
            entered.discard(k)
            continue
        if k in done:
            continue
        if k in entered:
            raise _refuse("the payload contains itself (a cycle): not a saved-agents file")
        entered.add(k)
        todo.append((node, True))
        todo.extend((ch, False) for ch in node.children if ch.children is not None)


def load_payload(source, max_bytes: int = MAX_BYTES) -> dict:
    """The payload of a saved-agents file, read within the bounds above (steps 1 to 3)."""
    data = read_bytes(source, max_bytes)
    folder, records = read_archive(data, max_bytes)
    scan_pickle(records[f"{folder}/data.pkl"], folder, records)
    clean = io.BytesIO()                           # torch reads exactly the records checked above
    with zipfile.ZipFile(clean, "w", zipfile.ZIP_STORED) as z:
        for name, body in records.items():
            z.writestr(name, body)
    del records, data
    clean.seek(0)
    import pickle

    import torch
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # torch warns about pickle protocols of hand-made files
            payload = torch.load(clean, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError:
        raise _refuse(UNREAD) from None
    except Exception:  # noqa: BLE001 - any unreadable file is bad input
        raise _refuse("not a saved-agents file: torch could not read it") from None
    if not isinstance(payload, dict) or payload.get("format") != AGENTS_FORMAT:
        raise _refuse(f"not a saved-agents file (expected {AGENTS_FORMAT})", "format")
    return payload


# ---------------------------------------------------------------- 4. the payload against the product
@dataclass
class SavedAgents:
    """A checked payload: what :meth:`hrc_core.training.TrainedAgents.load` builds the agents from."""

    cell_settings: Any
    training: Any
    human: dict
    cobot: dict
    anchor: dict | None
    """``{0: [...], 1: [...]}`` (HUMAN, COBOT) or None."""
    anchor_bonus: float | None


WHO = {"human": "the person's", "cobot": "the cobot's"}


def check_payload(d: dict, product) -> SavedAgents:
    """The payload checked against ``product`` (step 4), before any agent is built."""
    from .cell import COBOT, HUMAN, Cell
    from .settings import CellSettings
    from .training import StateEncoder, TrainingSettings
    sha, n = d.get("product_sha256"), d.get("components")
    if not (isinstance(sha, str) and isinstance(n, int)) or isinstance(n, bool) \
            or sha != product.sha256 or n != product.n:
        said = (f"{n:,} components" if isinstance(n, int) and not isinstance(n, bool) and abs(n) < 10**15
                else "components not given")
        said += f", sha256 {sha[:12]}..." if isinstance(sha, str) else ", no sha256"
        raise _refuse(f"these agents were trained for another product ({said}), not {product.name} "
                      f"({product.n} components, {product.sha256[:12]}...)", "product")
    extra = set(d) - {"format", "product_sha256", "components", "cell_settings", "training", "anchor",
                      "human", "cobot"}
    if extra:
        raise _refuse("the file holds parts a saved-agents file does not have: not a file written by the planner")
    for key in ("cell_settings", "training", "human", "cobot"):
        if not isinstance(d.get(key), dict):
            raise _refuse(f"the saved-agents file is damaged or incomplete: its {key} are missing")
    try:
        cell_settings = CellSettings.from_dict(d["cell_settings"])
    except Exception as exc:  # noqa: BLE001 - bounded by step 3; the first line, truncated
        raise _refuse(f"the cell settings in the file cannot be used: {_first_line(exc)}") from None
    try:
        training = TrainingSettings.from_dict(d["training"])
    except Exception as exc:  # noqa: BLE001
        raise _refuse(f"the training settings in the file cannot be used: {_first_line(exc)}") from None
    try:
        cell = Cell(product, cell_settings)
        enc = StateEncoder(cell, training.tool_state, training.wait_action, False)
    except Exception as exc:  # noqa: BLE001
        raise _refuse(f"the settings in the file do not fit {product.name}: {_first_line(exc)}") from None
    storages: set[int] = set()
    for who, op in (("human", HUMAN), ("cobot", COBOT)):
        check_agent(d[who], who, enc.dims[op], enc.n_actions, product.name, storages)
    anchor, bonus = None, None
    if "anchor" in d:
        anchor, bonus = check_anchor(d["anchor"], product.n, training.anchoring.bonus)
        anchor = {HUMAN: anchor[0], COBOT: anchor[1]}
    return SavedAgents(cell_settings, training, d["human"], d["cobot"], anchor, bonus)


def _first_line(exc: Exception) -> str:
    text = str(exc).splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


def check_anchor(a, n: int, default_bonus: float) -> tuple[tuple[list[int], list[int]], float]:
    """The anchor's lists (components of the product, each at most once) and a finite bonus."""
    if not isinstance(a, dict) or not isinstance(a.get("human"), list) or not isinstance(a.get("cobot"), list):
        raise _refuse("the anchored plan in the file is not two lists of components")
    lists, seen = [], set()
    for who in ("human", "cobot"):
        ids = a[who]
        for i in ids:
            if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < n:
                raise _refuse(f"the anchored plan names a component {quote(i)} that the product does not have "
                              f"(it has components 0 to {n - 1})")
            if i in seen:
                raise _refuse(f"the anchored plan gives component {i} twice")
            seen.add(i)
        lists.append([int(i) for i in ids])
    bonus = a.get("bonus", default_bonus)
    if isinstance(bonus, bool) or not isinstance(bonus, (int, float)) or not math.isfinite(bonus) \
            or not 0 <= bonus <= 1e6:
        raise _refuse(f"the anchor's bonus must be a number from 0 to 1e6, got {quote(bonus)}")
    return (lists[0], lists[1]), float(bonus)


def _int(v, lo: int = 0, hi: int = 2**63 - 1) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def check_agent(state, who: str, state_dim: int, n_actions: int, product_name: str,
                storages: set[int] | None = None) -> None:
    """One agent's saved state (:meth:`hrc_core.agents.DQNAgent.state_dict`) checked against the sizes the
    product needs, every tensor of its declared shape, backed by data of its own (a storage no other tensor
    of ``storages`` uses), float32 and finite."""
    storages = set() if storages is None else storages
    from .agents import _STATE_FORMAT, DQNConfig
    whose = WHO[who]
    if state.get("format") != _STATE_FORMAT:
        raise _refuse(f"{whose} agent is not a saved DQN agent")
    sd, na = state.get("state_dim"), state.get("n_actions")
    if not (_int(sd) and _int(na)) or sd != state_dim or na != n_actions:
        raise _refuse(f"{whose} agent takes {quote(sd)} inputs and {quote(na)} actions; on {product_name} "
                      f"{whose} agent needs {state_dim} and {n_actions} (agents swapped, or trained for "
                      "another product or with other settings)")
    config = state.get("config")
    if not isinstance(config, dict) or not all(isinstance(k, str) for k in config):
        raise _refuse(f"{whose} agent's settings are missing")
    try:
        c = DQNConfig(**config)
    except Exception as exc:  # noqa: BLE001
        raise _refuse(f"{whose} agent's settings cannot be used: {_first_line(exc)}") from None
    if not _int(state.get("seed")):
        raise _refuse(f"{whose} agent's seed is not an integer >= 0")
    sizes = (state_dim, *c.hidden, n_actions)
    n_params = 0
    for net in ("prediction", "target"):
        layers = state.get(net)
        if not isinstance(layers, dict) or len(layers) != 2 * (len(sizes) - 1):
            raise _refuse(f"{whose} {net} network does not have the {len(sizes) - 1} layers its settings give "
                          f"(hidden {list(c.hidden)})")
        n_params = 0
        for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
            _tensor(layers.get(f"{2 * k}.weight"), (o, i), "float32", f"{whose} {net} layer {k + 1} weights", who,
                    storages, bound=MAX_WEIGHT)
            _tensor(layers.get(f"{2 * k}.bias"), (o,), "float32", f"{whose} {net} layer {k + 1} biases", who,
                    storages, bound=MAX_WEIGHT)
            n_params += i * o + o
    opt = state.get("optimizer")
    if not isinstance(opt, dict) or not _int(opt.get("step")):
        raise _refuse(f"{whose} agent's optimiser state is missing")
    _tensor(opt.get("exp_avg"), (n_params,), "float32", f"{whose} optimiser state", who, storages)
    _tensor(opt.get("exp_avg_sq"), (n_params,), "float32", f"{whose} optimiser state", who, storages,
            nonnegative=True)
    counters = state.get("counters")
    if not isinstance(counters, dict) or not all(_int(counters.get(k)) for k in
                                                 ("n_stored", "n_updates", "next_update_at")):
        raise _refuse(f"{whose} agent's counters are missing or not integers >= 0")
    mem = state.get("memory")
    cap = c.memory_size
    if not isinstance(mem, dict) or mem.get("capacity") != cap or not _int(mem.get("size"), 0, cap) \
            or not _int(mem.get("pos"), 0, cap - 1):
        raise _refuse(f"{whose} replay memory does not match its settings (memory_size {cap})")
    for name, shape, dtype in (("states", (cap, state_dim), "float32"), ("actions", (cap,), "int64"),
                               ("rewards", (cap,), "float32"), ("next_states", (cap, state_dim), "float32"),
                               ("next_masks", (cap, n_actions), "bool"), ("dones", (cap,), "bool"),
                               ("next_priors", (cap, n_actions), "float32")):
        if name == "next_priors" and name not in mem:
            continue                                # saved before the priors were kept
        arr = _tensor(mem.get(name), shape, dtype, f"{whose} replay memory ({name})", who, storages)
        if name == "actions" and arr.size and (arr.min() < 0 or arr.max() >= n_actions):
            raise _refuse(f"{whose} replay memory holds an action the agent does not have")
    try:
        rng = np.random.default_rng()
        rng.bit_generator.state = state.get("rng")
    except Exception:  # noqa: BLE001
        raise _refuse(f"{whose} agent's random state is not a numpy PCG64 state") from None


def _tensor(t, shape: tuple, dtype: str, what: str, who: str, storages: set[int], bound: float | None = None,
            nonnegative: bool = False) -> np.ndarray:
    """``t`` as numpy, refused unless a dense CPU tensor of ``shape`` and ``dtype`` backed by data of its own
    (a storage not in ``storages``, then added), with finite values (at most ``bound`` in size)."""
    import torch
    if not isinstance(t, torch.Tensor) or t.layout != torch.strided or t.device.type != "cpu" \
            or t.requires_grad or type(t) is not torch.Tensor:
        raise _refuse(f"{what}: missing, or not a plain tensor")
    if str(t.dtype).removeprefix("torch.") != dtype:
        raise _refuse(f"{what}: {str(t.dtype).removeprefix('torch.')} values, expected {dtype}")
    if tuple(t.shape) != shape:
        raise _refuse(f"{what}: shape {_shape(t.shape)}, expected {_shape(shape)}")
    if not t.is_contiguous() or t.untyped_storage().nbytes() < (t.storage_offset() + t.numel()) * t.element_size():
        raise _refuse(f"{what}: not backed by data of its own in the file")
    ptr = t.untyped_storage().data_ptr()
    if ptr in storages and t.numel():
        raise _refuse(f"{what}: shares its data with another tensor of the file")
    storages.add(ptr)
    arr = t.numpy()
    if dtype == "float32" and arr.size:
        if not np.isfinite(arr).all():
            raise _refuse(f"{what}: NaN or infinite values")
        if bound is not None and float(np.abs(arr).max()) > bound:
            raise _refuse(f"{what}: values above {bound:g} in size")
        if nonnegative and float(arr.min()) < 0:
            raise _refuse(f"{what}: negative values where none can be")
    return arr


def _shape(s) -> str:
    s = tuple(s)
    return "(" + ", ".join(f"{int(x):,}" for x in s[:4]) + (", ..." if len(s) > 4 else "") + ")"


def payload(trained) -> dict:
    """What :meth:`hrc_core.training.TrainedAgents.save` writes (``torch.save`` of this dict)."""
    from .cell import COBOT, HUMAN
    return {"format": AGENTS_FORMAT, "product_sha256": trained.cell.product.sha256,
            "components": trained.cell.n, "cell_settings": trained.cell.settings.to_dict(),
            "training": trained.settings.to_dict(),
            **({"anchor": {"human": trained.anchor.lists[HUMAN], "cobot": trained.anchor.lists[COBOT],
                           "bonus": float(trained.anchor_bonus)}}
               if trained.anchor is not None else {}),
            "human": trained.agents[HUMAN].state_dict(), "cobot": trained.agents[COBOT].state_dict()}
