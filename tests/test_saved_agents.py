"""Hostile saved-agents files (issue 26): each refused as AgentsError with a short message, in bounded time and
memory, before anything is built from it. Every file is made here, small, from a real save of a 4-component
product; the bounds are proven by where the refusal happens (before the agents are allocated, before a
record is inflated), not by allocating gigabytes."""
from __future__ import annotations

import io
import pickle
import json
import math
import struct
import subprocess
import sys
import time
import zipfile
import zlib
from pathlib import Path

import pytest
import torch

from conftest import DATA, MINI_ROWS, csv_bytes
from hrc_core import saved_agents
from hrc_core.agents import DQNAgent, ReplayMemory
from hrc_core.cell import Cell
from hrc_core.product import load_product, parse_product
from hrc_core.training import AgentsError, StateEncoder, TrainedAgents, TrainingSettings

ROOT = Path(__file__).resolve().parent.parent
MINI = parse_product(csv_bytes(MINI_ROWS), "mini")


def _trained(product=MINI, **settings) -> TrainedAgents:
    """Untrained agents of ``product`` (what a save holds, without the time training takes)."""
    cell = Cell(product)
    ts = TrainingSettings(**settings)
    enc = StateEncoder(cell, ts.tool_state, ts.wait_action)
    return TrainedAgents(cell, ts, DQNAgent(enc.dims[0], enc.n_actions, ts.human, seed=1),
                         DQNAgent(enc.dims[1], enc.n_actions, ts.cobot, seed=2))


def _payload(product=MINI) -> dict:
    return saved_agents.payload(_trained(product))


def _save(payload: dict) -> bytes:
    buf = io.BytesIO()
    torch.save(payload, buf)
    return buf.getvalue()


def _refused(data, match: str, product=MINI) -> str:
    with pytest.raises(AgentsError, match=match) as info:
        TrainedAgents.load(data, product)
    return str(info.value)


def _nested(depth: int = 60) -> list:
    """2**depth parts in a few hundred bytes: every level is the level below, twice."""
    x: list = []
    for _ in range(depth):
        x = [x, x]
    return x


def test_a_real_file_still_loads_and_plays_the_same():
    trained = _trained()
    again = TrainedAgents.load(trained.to_bytes(), MINI)
    assert again.settings == trained.settings
    assert (again.agents[0]._theta == trained.agents[0]._theta).all()


# ---------------------------------------------------------------- HIGH 1: values that never end as text
CHILD = r"""
import io, sys, time
sys.path.insert(0, {root!r})
import torch
from conftest import MINI_ROWS, csv_bytes
from hrc_core.product import parse_product
from hrc_core.training import AgentsError, TrainedAgents
mini = parse_product(csv_bytes(MINI_ROWS), "mini")
for path in sys.argv[1:]:
    t0 = time.process_time()
    try:
        TrainedAgents.load(open(path, "rb").read(), mini)
        print("LOADED", path)
    except AgentsError as exc:
        print("REFUSED", round(time.process_time() - t0, 3), len(str(exc)), str(exc).splitlines()[-1][:150])
"""


def _tuple_bomb_pickle(depth: int = 60) -> bytes:
    """A pickle of ``{t: 1}`` where ``t`` nests 2**depth empty tuples (a hash that never ends), by hand:
    pickle's own writer would walk it."""
    out = bytearray(b"\x80\x02}q\x01)q\x00")
    out += b"h\x00\x86q\x00" * depth                  # BINGET 0, TUPLE2, BINPUT 0: t = (t, t)
    out += b"K\x01s."                                  # the value 1, SETITEM, STOP
    return bytes(out)


def _with_pickle(pkl: bytes) -> bytes:
    """A saved-agents archive whose payload description is ``pkl``."""
    src = zipfile.ZipFile(io.BytesIO(_trained().to_bytes()))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for i in src.infolist():
            z.writestr(i.filename, pkl if i.filename.endswith("data.pkl") else src.read(i))
    return out.getvalue()


def test_values_that_never_end_as_text_are_refused_at_once(tmp_path):
    """HIGH 1: a 2**60-part value of shared sublists in every field a message could quote, and as a dictionary key
    (hashed while torch unpickles it). Before the fix, turning it into text (or hashing it) never ended."""
    files = []
    for field in ("product_sha256", "components", "cell_settings"):
        p = _payload()
        if field == "cell_settings":
            p["cell_settings"] = dict(p["cell_settings"], skill=_nested())
        else:
            p[field] = _nested()
        files.append(_save(p))
    p = _payload()
    p["human"]["config"] = dict(p["human"]["config"], hidden=_nested())
    files.append(_save(p))
    files.append(_with_pickle(_tuple_bomb_pickle()))
    assert all(len(f) < 200_000 for f in files)
    paths = []
    for k, data in enumerate(files):
        paths.append(tmp_path / f"bomb{k}.pt")
        paths[-1].write_bytes(data)
    proc = subprocess.run([sys.executable, "-c", CHILD.format(root=str(ROOT)), *map(str, paths)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT / "tests")
    lines = proc.stdout.splitlines()
    assert len(lines) == len(files), proc.stderr[-2000:]
    for line in lines:
        status, seconds, length, message = line.split(" ", 3)
        assert status == "REFUSED" and float(seconds) < 0.5 and int(length) < 600, line
        assert "more than 100,000 parts" in message or "another product" in message, line


def test_a_deep_or_cyclic_value_is_refused():
    deep = bytearray(b"\x80\x02")
    deep += b"]" * 5000 + b"a" * 4999 + b"."           # 5,000 lists, each inside the one before
    _refused(_with_pickle(bytes(deep)), "nested more than 32 levels")
    p = _payload()
    loop: list = []
    loop.append(loop)
    p["cell_settings"] = dict(p["cell_settings"], skill=loop)
    _refused(_save(p), "contains itself")


def test_a_global_other_than_a_tensors_is_refused_unread():
    """torch's weights_only reader allows bytearray(n) and FloatTensor(n): a file could ask for any size."""
    pkl = b"\x80\x02c__builtin__\nbytearray\nJ\x00\x00\x00\x7f\x85R."   # bytearray(2**31 - 2**24) -> 2 GB
    _refused(_with_pickle(pkl), "refused unread")


# ---------------------------------------------------------------- HIGH 2: sizes checked before allocating
@pytest.fixture
def allocations(monkeypatch) -> list:
    """Every agent and replay memory built while the test runs (none may be built for a refused file)."""
    built: list = []
    original_agent, original_memory = DQNAgent._build, ReplayMemory.__init__

    def build(self, config):
        built.append(("agent", self.state_dim, config.hidden))
        return original_agent(self, config)

    def memory(self, capacity, state_dim, n_actions):
        built.append(("memory", capacity, state_dim))
        return original_memory(self, capacity, state_dim, n_actions)

    monkeypatch.setattr(DQNAgent, "_build", build)
    monkeypatch.setattr(ReplayMemory, "__init__", memory)
    return built


def test_declared_widths_and_sizes_are_refused_before_any_allocation(allocations):
    """HIGH 2: a hidden width of 20,000 (before the fix 3.4 GB were allocated and filled before the refusal),
    a replay memory of 10**9, and a state size that is not the product's."""
    cases = []
    p = _payload()
    p["human"]["config"] = dict(p["human"]["config"], hidden=(20_000, 20_000))
    cases.append((p, "layers its settings give|layer 1 weights"))
    p = _payload()
    p["cobot"]["config"] = dict(p["cobot"]["config"], memory_size=10**9)
    cases.append((p, "replay memory does not match"))
    p = _payload()
    p["human"]["state_dim"] = 10**6
    cases.append((p, "takes 1000000 inputs"))
    files = [(_save(payload), match) for payload, match in cases]
    allocations.clear()
    for data, match in files:
        _refused(data, match)
    assert allocations == []


def test_swapped_agents_and_another_products_agents_relabelled_are_refused(allocations):
    p = _payload()
    p["human"], p["cobot"] = p["cobot"], p["human"]
    meter = load_product(DATA / "electric_meter.csv")
    q = _payload(meter)
    q["product_sha256"], q["components"] = MINI.sha256, MINI.n      # relabelled as the mini product's
    swapped, relabelled = _save(p), _save(q)
    allocations.clear()
    message = _refused(swapped, "agents swapped")
    assert "the person's agent takes 8 inputs" in message
    _refused(relabelled, "trained for another product or with other settings")
    assert allocations == []


def test_a_stride_0_view_or_shared_data_is_refused(allocations):
    """A tensor of the declared shape made of one number repeated costs nothing in the file and its full size
    once copied: every tensor must be backed by data of its own."""
    p = _payload()
    states = p["human"]["memory"]["states"]
    p["human"]["memory"]["states"] = torch.zeros(1).expand(*states.shape)
    q = _payload()
    q["human"]["target"] = q["human"]["prediction"]
    view, shared = _save(p), _save(q)
    allocations.clear()
    _refused(view, "not backed by data of its own")
    _refused(shared, "shares its data")
    assert allocations == []


# ---------------------------------------------------------------- HIGH 3: a zip bomb
def _records(data: bytes) -> dict[str, bytes]:
    z = zipfile.ZipFile(io.BytesIO(data))
    return {i.filename: z.read(i) for i in z.infolist()}


def _zip(records: dict, deflated: dict | None = None, lie: dict | None = None) -> bytes:
    """An archive of ``records`` (stored), with ``deflated`` records as raw deflate streams whose inflated size
    is declared as given (``lie`` declares another)."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for name, body in records.items():
            z.writestr(name, body)
    data = out.getvalue()
    for name, (stream, size, crc) in (deflated or {}).items():
        data = _append_deflated(data, name, stream, (lie or {}).get(name, size), crc)
    return data


def _append_deflated(data: bytes, name: str, stream: bytes, size: int, crc: int) -> bytes:
    """``data`` (a zip) with one more record ``name``: ``stream`` (raw deflate) declared to inflate to ``size``."""
    z = zipfile.ZipFile(io.BytesIO(data))
    end = z.start_dir
    central = data[end:data.rindex(b"PK\x05\x06")]
    n = len(z.infolist())
    fn = name.encode()
    local = struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 20, 0, 8, 0, 0, crc, len(stream), size, len(fn), 0) + fn
    entry = struct.pack("<4sHHHHHHIIIHHHHHII", b"PK\x01\x02", 20, 20, 0, 8, 0, 0, crc, len(stream), size,
                        len(fn), 0, 0, 0, 0, 0, end) + fn
    body = data[:end] + local + stream
    cd = central + entry
    eocd = struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, n + 1, n + 1, len(cd), len(body), 0)
    return body + cd + eocd


def _zeros_deflated(size: int) -> tuple[bytes, int]:
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    chunk = bytes(1 << 20)
    parts, crc = [], 0
    for _ in range(size // len(chunk)):
        parts.append(c.compress(chunk))
        crc = zlib.crc32(chunk, crc)
    parts.append(c.flush())
    return b"".join(parts), crc


def test_a_zip_bomb_is_refused_before_any_record_is_inflated(monkeypatch):
    """HIGH 3: a record that inflates to 64 MB in a file of 100 KB is refused from the sizes the archive declares,
    before inflating (before the fix torch inflated a 1.9 GB record, +1.95 GB, before the refusal); a record
    that declares less than it inflates to is read only up to what it declares, and refused."""
    records = _records(_trained().to_bytes())
    stream, crc = _zeros_deflated(64 << 20)
    name = next(n for n in records if n.endswith("/data/14"))
    del records[name]
    inflated: list = []
    original = zipfile.ZipFile.open

    def counted(self, info, *a, **k):
        inflated.append(getattr(info, "filename", info))
        return original(self, info, *a, **k)

    bomb = _zip(records, {name: (stream, 64 << 20, crc)})
    liar = _zip(records, {name: (stream, 64 << 20, crc)}, lie={name: 4000})
    assert len(bomb) < 200_000
    monkeypatch.setattr(zipfile.ZipFile, "open", counted)
    t0 = time.process_time()
    _refused(bomb, r"inflate to 67,[\d,]+ bytes, more than .* refused before inflating")
    assert inflated == [] and time.process_time() - t0 < 0.5
    t0 = time.process_time()
    _refused(liar, "checksum|damaged")
    assert time.process_time() - t0 < 0.5


def test_a_record_with_a_wrong_crc_is_refused():
    data = bytearray(_trained().to_bytes())
    z = zipfile.ZipFile(io.BytesIO(bytes(data)))
    info = next(i for i in z.infolist() if i.filename.endswith("/data/0"))
    local_extra = struct.unpack("<H", data[info.header_offset + 28:info.header_offset + 30])[0]
    start = info.header_offset + 30 + len(info.filename.encode()) + local_extra
    data[start] ^= 0xFF
    _refused(bytes(data), "checksum")


def test_a_file_above_the_limit_is_refused_unread(tmp_path):
    path = tmp_path / "big.pt"
    with open(path, "wb") as f:                          # sparse: nothing is written, nothing is read
        f.truncate(saved_agents.MAX_BYTES + 1)
    _refused(path, f"the limit is {saved_agents.MAX_BYTES:,} bytes")
    with pytest.raises(AgentsError, match="more than 1,000 bytes"):
        saved_agents.read_bytes(io.BytesIO(bytes(5000)), 1000)


# ---------------------------------------------------------------- MEDIUM: values and shapes
@pytest.mark.parametrize("value", [math.nan, math.inf, 1e30])
def test_nan_infinite_or_huge_weights_are_refused(value):
    p = _payload()
    w = p["human"]["prediction"]["0.weight"].clone()
    w[0, 0] = value
    p["human"]["prediction"]["0.weight"] = w
    _refused(_save(p), "NaN or infinite|values above")


def test_complex_weights_are_refused():
    p = _payload()
    w = p["cobot"]["target"]["2.weight"]
    p["cobot"]["target"]["2.weight"] = torch.complex(w, w)
    _refused(_save(p), "tensors of a kind saved agents never have .'ComplexFloatStorage'.: only float32")


def _anchored(**anchor) -> bytes:
    p = _payload()
    p["anchor"] = {"human": [0, 1], "cobot": [2, 3], "bonus": 20.0, **anchor}
    return _save(p)


@pytest.mark.parametrize("bonus", [math.nan, math.inf, -1.0])
def test_a_bad_anchor_bonus_is_refused(bonus):
    _refused(_anchored(bonus=bonus), "anchor's bonus")


@pytest.mark.parametrize("human, match", [([0, 99], "component 99 that the product does not have"),
                                          (["a"], "component 'a' that the product does not have"),
                                          ([0, 2], "component 2 twice")])
def test_anchor_ids_not_in_the_product_are_refused(human, match):
    _refused(_anchored(human=human), match)


def test_an_anchored_file_still_loads():
    agents = TrainedAgents.load(_anchored(), MINI)
    assert agents.anchor_bonus == 20.0


def test_an_empty_file_and_garbage_are_refused():
    _refused(b"", "empty")
    _refused(b"PK\x03\x04garbage", "damaged or incomplete")
    _refused(json.dumps({"format": "hrc-agents/1"}).encode(), "not an archive")


def test_messages_quote_only_short_scalars():
    p = _payload()
    p["product_sha256"] = "![x](https://example.invalid/a.png)" * 1000
    message = _refused(_save(p), "another product")
    assert len(message) < 300
    assert saved_agents.quote([1, 2]) == "a list" and saved_agents.quote("x" * 100).endswith("...")
    assert saved_agents.quote(10**400) == "a very large integer"


@pytest.mark.parametrize("value", [1.5, "agents", None])
def test_a_payload_of_one_bare_value_is_refused_in_words(value):
    # it used to end in a TypeError from the size check, not in an AgentsError the user is shown
    _refused(_with_pickle(pickle.dumps(value, protocol=2)), "not a saved-agents file")
