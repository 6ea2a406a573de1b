"""A product: its component table, checked, and its graph (SPEC §1).

``load_product`` reads the CSV form, refuses bad input with every problem
listed (row id and column named), and returns a frozen :class:`Product`. The
table's columns and limits, and the checks of its cells, are
:mod:`hrc_core.product_table`'s (re-exported here); the checks of the graphs
and of who can complete each task are made here.
Difficulty (eq. 4.5), the difficulty and feasibility classes (§2.1) and the
eligibility rule (levels, Algorithm 1, or explicit precedence) live here too:
they are facts about the product under a run's settings, and the simulator,
the plan validator and the exact planner all ask this module for them.
"""
from __future__ import annotations

import csv
import hashlib
import io
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import networkx as nx

from .csvio import CsvError, iter_rows, read_file, safe_cell
from .errors import InputError, Problem
from .product_table import (ALL_COLUMNS, BINARY_COLUMNS, ERGONOMIC_LABELS, ERGONOMIC_LEVELS, MAX_BYTES,
                            MAX_COLUMNS, MAX_FEATURE, MAX_ID_LENGTH, MAX_LINKS, MAX_PROBLEMS, MAX_ROWS, MAX_TIME,
                            MAX_UNKNOWN_LISTED, NUMBER_COLUMNS, OPTIONAL_COLUMNS, REQUIRED_COLUMNS, check_ids,
                            checked_rows, column_problems, links_problem, origin_problems, read_rows)

__all__ = [
    # the model
    "Component", "Product", "ProductError", "DifficultyWeights", "Thresholds", "LOW", "MEDIUM", "HIGH",
    "CLASS_NAMES", "classify", "difficulty_classes", "completable", "completion_problems",
    "Eligibility", "bits",
    # reading, checking and writing
    "load_product", "parse_product", "cycle_problems", "MAX_CYCLES_LISTED", "product_csv",
    "spreadsheet_safe_csv", "with_ergonomic_risks", "ID_LIST_COLUMNS",
    # the table's columns and limits (hrc_core.product_table), re-exported
    "MAX_BYTES", "MAX_ROWS", "MAX_ID_LENGTH", "MAX_COLUMNS", "MAX_FEATURE", "MAX_TIME", "MAX_LINKS",
    "MAX_PROBLEMS", "MAX_UNKNOWN_LISTED", "NUMBER_COLUMNS", "BINARY_COLUMNS", "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS", "ALL_COLUMNS", "ERGONOMIC_LEVELS", "ERGONOMIC_LABELS",
]


class ProductError(InputError):
    """A product file that breaks a rule of SPEC §1; ``.problems`` lists them all."""

    def __init__(self, problems, title: str = "the product was refused"):
        super().__init__(problems, title)


# ---------------------------------------------------------------- settings that shape a product
@dataclass(frozen=True)
class DifficultyWeights:
    """The w1..w7 of eq. 4.5; all 1 by default."""

    strength: float = 1.0
    weight: float = 1.0
    size: float = 1.0
    destructive: float = 1.0
    positioning: float = 1.0
    accessibility: float = 1.0
    liaison: float = 1.0

    def __post_init__(self):
        for name, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"difficulty weight {name!r} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class Thresholds:
    """Class boundaries of §2.1 (defaults from §7.6)."""

    TD1: float = 14.9
    TD2: float = 19.0
    TF1: float = 1.0
    TF2: float = 5.0

    def __post_init__(self):
        for name, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"threshold {name} must be a finite number, got {value!r}")
        if self.TD1 > self.TD2:
            raise ValueError(f"threshold TD1 ({self.TD1}) must not exceed TD2 ({self.TD2})")
        if self.TF1 > self.TF2:
            raise ValueError(f"threshold TF1 ({self.TF1}) must not exceed TF2 ({self.TF2})")


LOW, MEDIUM, HIGH = 0, 1, 2
CLASS_NAMES = ("Low", "Medium", "High")


def classify(value: float, lower: float, upper: float) -> int:
    """Low if value < lower, Medium if lower <= value < upper, High otherwise."""
    return LOW if value < lower else (MEDIUM if value < upper else HIGH)


# ---------------------------------------------------------------- the product
@dataclass(frozen=True)
class Component:
    """One row of the component table, checked."""

    id: str
    name: str
    strength: float
    weight: float
    size: float
    positioning: float
    accessibility: float
    destructive: int
    liaison_score: float
    liaison_property: float
    hazardous: int
    ergonomic_risk: float
    human_feasibility: float
    cobot_feasibility: float
    tool: str
    connections: tuple[str, ...]
    origin: bool
    predecessors: tuple[str, ...] = ()
    human_time: float | None = None
    cobot_time: float | None = None
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def ergonomic_label(self) -> str:
        return ERGONOMIC_LABELS[self.ergonomic_risk]


@dataclass(frozen=True)
class Product:
    """A validated product. Build it with :func:`load_product` or :func:`parse_product`."""

    name: str
    components: tuple[Component, ...]
    sha256: str
    columns: tuple[str, ...]
    graph: nx.Graph = field(compare=False, repr=False)
    levels: tuple[int, ...] = field(compare=False, repr=False)
    uses_precedence: bool = False

    @property
    def n(self) -> int:
        return len(self.components)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(c.id for c in self.components)

    def index(self, component_id: str) -> int:
        """The position of a component, by id (ids are strings)."""
        try:
            return self._index[str(component_id)]
        except KeyError:
            raise KeyError(f"unknown component id {component_id!r}") from None

    @property
    def _index(self) -> dict[str, int]:
        cached = self.__dict__.get("_index_cache")
        if cached is None:
            cached = {c.id: i for i, c in enumerate(self.components)}
            object.__setattr__(self, "_index_cache", cached)
        return cached

    @property
    def degrees(self) -> tuple[int, ...]:
        return tuple(self.graph.degree(c.id) for c in self.components)

    @property
    def has_nominal_times(self) -> bool:
        return self.components[0].human_time is not None

    @property
    def time_unit(self) -> float:
        """The scale of the reward's time terms (SPEC §2.3, §2.6): the mean nominal time of
        both operators over every component when the product gives times, else 1."""
        if not self.has_nominal_times:
            return 1.0
        return sum(c.human_time + c.cobot_time for c in self.components) / (2 * len(self.components))

    def difficulties(self, weights: DifficultyWeights = DifficultyWeights()) -> tuple[float, ...]:
        """d_i of eq. 4.5 for every component."""
        w = weights
        return tuple(
            w.strength * c.strength + w.weight * c.weight + w.size * c.size
            + w.destructive * c.destructive + w.positioning * c.positioning
            + w.accessibility * c.accessibility
            + w.liaison * (c.liaison_score * c.liaison_property * deg)
            for c, deg in zip(self.components, self.degrees))

    def to_csv(self) -> str:
        """The product in its CSV form (the columns it was read with, extras kept)."""
        return product_csv(self)


def difficulty_classes(product: Product, weights: DifficultyWeights, th: Thresholds) -> tuple[int, ...]:
    return tuple(classify(d, th.TD1, th.TD2) for d in product.difficulties(weights))


def completable(product: Product, weights: DifficultyWeights, th: Thresholds,
                classes: tuple[int, ...] | None = None) -> tuple[tuple[bool, bool], ...]:
    """For each component: (the person can complete it, the cobot can complete it).

    The person completes any task whose human feasibility is not Low (Table
    4.5); the cobot one whose cobot feasibility is not Low and whose difficulty
    is not High (Tables 4.5, 7.4). ``classes``: difficulty classes to use instead of the
    table's (a component's revealed condition, SPEC §3.3).
    """
    dcls = difficulty_classes(product, weights, th) if classes is None else classes
    return tuple((classify(c.human_feasibility, th.TF1, th.TF2) != LOW,
                  classify(c.cobot_feasibility, th.TF1, th.TF2) != LOW and dc != HIGH)
                 for c, dc in zip(product.components, dcls))


def completion_problems(product: Product, weights: DifficultyWeights = DifficultyWeights(),
                        th: Thresholds = Thresholds()) -> list[Problem]:
    """Tasks that no operator can be relied on to complete (SPEC §3).

    A task the person cannot complete must be one the cobot completes *and*
    of Low difficulty: the cobot works only while an eligible task of Low
    difficulty is open to it (Algorithm 2), so a Medium task left to the
    cobot alone could wait for ever once it is the last one eligible.
    """
    problems = []
    dcls = difficulty_classes(product, weights, th)
    for c, (human, cobot), dc in zip(product.components, completable(product, weights, th), dcls):
        if human:
            continue
        if not cobot:
            why = ("its difficulty is High" if dc == HIGH
                   else f"its cobot_feasibility {c.cobot_feasibility:g} is Low (< TF1 = {th.TF1:g})")
            problems.append(Problem(c.id, "human_feasibility",
                                    f"no operator can complete this task: human_feasibility "
                                    f"{c.human_feasibility:g} is Low (< TF1 = {th.TF1:g}) and, for the cobot, {why}"))
        elif dc != LOW:
            problems.append(Problem(c.id, "human_feasibility",
                                    f"only the cobot can complete this task (human_feasibility "
                                    f"{c.human_feasibility:g} < TF1 = {th.TF1:g}), but its difficulty is "
                                    f"{CLASS_NAMES[dc]} and the cobot only works while a Low-difficulty task "
                                    "is open to it, so the task could be left undone"))
    return problems


# ---------------------------------------------------------------- eligibility
class Eligibility:
    """Which components may be taken next, given those removed (SPEC §1.2, §1.3).

    Components are bits of Python ints (bit i = component i). ``reset`` then
    ``remove(i)`` as components come off; ``mask`` is the set of eligible
    components that are not removed (tasks in progress are the caller's).
    """

    __slots__ = ("n", "precedence", "level_masks", "neighbours", "pred_count",
                 "successors", "removed", "touched", "level", "ready", "_full", "_counts", "_mask")

    def __init__(self, product: Product):
        n = product.n
        self.n = n
        self.precedence = product.uses_precedence
        idx = product._index
        self.neighbours = [0] * n
        for i, c in enumerate(product.components):
            for nb in product.graph.neighbors(c.id):
                self.neighbours[i] |= 1 << idx[nb]
        top = max(product.levels)
        self.level_masks = [0] * (top + 2)
        for i, lv in enumerate(product.levels):
            self.level_masks[lv] |= 1 << i
        self.pred_count = [len(set(c.predecessors)) for c in product.components]
        self.successors = [[] for _ in range(n)]
        for i, c in enumerate(product.components):
            for p in set(c.predecessors):
                self.successors[idx[p]].append(i)
        self._full = (1 << n) - 1
        self.reset()

    def reset(self) -> None:
        self.removed = 0
        self.touched = 0
        self.level = len(self.level_masks) - 2
        self.ready = sum(1 << i for i, k in enumerate(self.pred_count) if k == 0)
        self._counts = None
        self._mask = self._eligible()

    def copy(self) -> "Eligibility":
        """An independent copy (the static tables shared)."""
        c = object.__new__(Eligibility)
        for name in self.__slots__:
            setattr(c, name, getattr(self, name))
        if self._counts is not None:
            c._counts = list(self._counts)
        return c

    def remove(self, i: int) -> None:
        bit = 1 << i
        if self.removed & bit:
            raise ValueError(f"component {i} removed twice")
        self.removed |= bit
        if self.precedence:
            if self._counts is None:
                self._counts = list(self.pred_count)
            for j in self.successors[i]:
                self._counts[j] -= 1
                if self._counts[j] == 0:
                    self.ready |= 1 << j
        else:
            self.touched |= self.neighbours[i]
            while self.level > 0 and not (self.level_masks[self.level] & ~self.removed):
                self.level -= 1
        self._mask = self._eligible()

    @property
    def done(self) -> bool:
        return self.removed == self._full

    @property
    def mask(self) -> int:
        """The eligible components not removed (kept as they come off: read at every decision)."""
        return self._mask

    def _eligible(self) -> int:
        if self.precedence:
            return self.ready & ~self.removed
        L = self.level
        if L <= 0:
            return 0
        return (self.level_masks[L] | (self.level_masks[L - 1] & self.touched)) & ~self.removed


_BITS_LOOP = 16
"""Up to this many set bits :func:`bits` loops in Python; above, numpy unpacks the int's bytes."""


def bits(mask: int) -> list[int]:
    """The indices of the set bits of ``mask`` (>= 0), ascending."""
    if mask.bit_count() > _BITS_LOOP:
        import numpy as np
        raw = np.frombuffer(mask.to_bytes((mask.bit_length() + 7) // 8, "little"), np.uint8)
        return np.flatnonzero(np.unpackbits(raw, bitorder="little")).tolist()
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


# ---------------------------------------------------------------- reading
def load_product(source, name: str | None = None) -> Product:
    """Read and check a product CSV from a path or its bytes.

    Raises :class:`ProductError` listing every problem found.
    """
    if isinstance(source, (bytes, bytearray)):
        data = bytes(source)
        name = name or "product"
    else:
        path = Path(source)
        name = name or path.stem
        try:
            data = read_file(path, MAX_BYTES)
        except CsvError as exc:
            raise ProductError(exc.problems) from None
    return parse_product(data, name)


def parse_product(data: bytes, name: str = "product") -> Product:
    """Check a product CSV's bytes and build the :class:`Product` (SPEC §1)."""
    rows, header, problems = read_rows(data)
    if problems:
        raise ProductError(problems)
    problems = column_problems(header)
    header_set = set(header)
    if any(c not in header_set for c in REQUIRED_COLUMNS):
        raise ProductError(problems)
    ids, known = check_ids(rows, problems)
    links = links_problem(rows, ids, header_set)
    if links:
        raise ProductError(problems + [links])
    extras = [h for h in header if h not in ALL_COLUMNS]
    comps = [_component(row, rid, vals, extras)
             for row, rid, vals in checked_rows(rows, ids, known, header, problems)]
    problems.extend(origin_problems(rows, ids))
    if problems:
        raise ProductError(problems)

    graph, dist, problems = _connection_graph(comps)
    uses_precedence = "predecessors" in header_set and any(c.predecessors for c in comps)
    if uses_precedence:
        problems.extend(_precedence_problems(comps))
    if problems:
        raise ProductError(problems)

    product = Product(name=name, components=tuple(comps), sha256=hashlib.sha256(data).hexdigest(),
                      columns=tuple(header), graph=graph,
                      levels=tuple(1 + dist[c.id] for c in comps), uses_precedence=uses_precedence)
    problems = completion_problems(product)
    if problems:
        raise ProductError(problems)
    return product


def _component(row: dict, rid: str, vals: dict, extras: list[str]) -> Component:
    """The component of a row whose cells passed (``vals``: :func:`~hrc_core.product_table.cell_values`);
    the columns outside SPEC §1 (``extras``) kept as their text."""
    return Component(id=rid, name=row.get("name", "").strip() or rid, **{**vals, "origin": bool(vals["origin"])},
                     extra={h: row[h] for h in extras})


def _connection_graph(comps: list[Component]) -> tuple[nx.Graph, dict[str, int], list[Problem]]:
    """The graph of the connections, each component's distance from the origin through it, and a
    problem for each component the origin does not reach."""
    graph = nx.Graph()
    graph.add_nodes_from(c.id for c in comps)
    for c in comps:
        graph.add_edges_from((c.id, other) for other in c.connections)
    origin = next(c.id for c in comps if c.origin)
    dist = nx.single_source_shortest_path_length(graph, origin)
    problems = [Problem(c.id, "connections", f"not reachable from the origin {origin!r} through the connections")
                for c in comps if c.id not in dist]
    return graph, dist, problems


def _precedence_problems(comps: list[Component]) -> list[Problem]:
    """The precedence cycles of the ``predecessors`` column (:func:`cycle_problems`)."""
    dag = nx.DiGraph()
    dag.add_nodes_from(c.id for c in comps)
    dag.add_edges_from((p, c.id) for c in comps for p in c.predecessors)
    return cycle_problems(dag)


MAX_CYCLES_LISTED = 10
"""Precedence cycles named for one file (one per group of components on cycles)."""


def cycle_problems(dag: nx.DiGraph, limit: int = MAX_CYCLES_LISTED) -> list[Problem]:
    """One precedence cycle per group of components that wait for each other, for the first ``limit`` groups.

    Linear in the size of the graph: the groups are its strongly connected
    components with more than one member (a self-reference is refused
    earlier), and one cycle of each is found by a depth-first search; cycles
    are never enumerated (their number can grow exponentially).
    """
    groups = [g for g in nx.strongly_connected_components(dag) if len(g) > 1]
    order = {node: k for k, node in enumerate(dag.nodes)}
    groups.sort(key=lambda g: min(order[x] for x in g))
    problems = []
    for group in groups[:limit]:
        start = min(group, key=order.__getitem__)
        edges = nx.find_cycle(dag.subgraph(group), source=start)
        cycle = [u for u, _ in edges]
        shown = " -> ".join(cycle + [cycle[0]]) if len(cycle) <= 20 else (
            " -> ".join(cycle[:20]) + f" -> ... ({len(cycle):,} components) -> {cycle[0]}")
        more = f" ({len(group):,} components wait for each other here)" if len(group) > len(cycle) else ""
        problems.append(Problem(cycle[0], "predecessors", "precedence cycle: " + shown + more))
    if len(groups) > limit:
        problems.append(Problem("", "predecessors", f"... and {len(groups) - limit:,} more groups of "
                                "components on precedence cycles"))
    return problems



# ---------------------------------------------------------------- writing
def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:g}" if v == int(v) or abs(v) >= 1e-4 else repr(v)
    return str(v)


def product_csv(product: Product) -> str:
    """The CSV form of a product: its own columns, extras kept, labels for ergonomic risk."""
    buf = io.StringIO()
    cols = list(product.columns)
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for c in product.components:
        row = []
        for col in cols:
            if col in ("connections", "predecessors"):
                row.append(";".join(getattr(c, col)))
            elif col == "ergonomic_risk":
                row.append(c.ergonomic_label)
            elif col == "origin":
                row.append("1" if c.origin else "0")
            elif col in c.extra:
                row.append(c.extra[col])
            else:
                row.append(_fmt(getattr(c, col)))
        w.writerow(row)
    return buf.getvalue()


ID_LIST_COLUMNS = ("connections", "predecessors")


def spreadsheet_safe_csv(data: bytes) -> bytes:
    """A product CSV's bytes made safe to open in a spreadsheet, for a download.

    Every cell a spreadsheet would run as a formula gets a leading ``'``
    (:func:`hrc_core.csvio.safe_cell`); in ``connections`` and
    ``predecessors`` each id gets it the way its own ``id`` cell does, so the
    file still reads back as the same graph. Bytes with no such cell are
    returned unchanged (the same sha256).
    """
    text = bytes(data).decode("utf-8-sig")
    rows = [fields for _, fields in iter_rows(text)]
    if not rows:
        return bytes(data)
    header = [h.strip() for h in rows[0]]
    lists = {k for k, h in enumerate(header) if h in ID_LIST_COLUMNS}
    changed = False
    out = []
    for n, fields in enumerate(rows):
        new = []
        for k, cell in enumerate(fields):
            if n and k in lists and ";" in cell:
                parts = [part.strip() for part in cell.split(";")]
                safe = ";".join(safe_cell(part) for part in parts)
                value = safe if safe != ";".join(parts) else cell
            else:
                value = safe_cell(cell)
            changed |= value != cell
            new.append(value)
        out.append(new)
    if not changed:
        return bytes(data)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(out)
    return buf.getvalue().encode("utf-8")


def with_ergonomic_risks(product: Product, levels: dict[str, str]) -> tuple[Product, list[tuple[str, str, str]]]:
    """The product with ``ergonomic_risk`` set from ``levels`` ({component id: Low/Medium/High}).

    Returns the new product and the changes as (id, old, new) for the
    components whose level differs; nothing else in the product changes.
    Ids in ``levels`` that are not components are refused with a problem each.
    """
    known = set(product.ids)
    problems = [Problem(str(cid), "task", "not a component id of this product") for cid in levels if str(cid) not in known]
    for cid, lv in levels.items():
        if str(lv).lower() not in ERGONOMIC_LEVELS:
            problems.append(Problem(str(cid), "ergonomic_risk", f"must be Low, Medium or High, got {lv!r}"))
    if problems:
        raise ProductError(problems, "the ergonomic risks cannot be applied")
    new = {str(k): ERGONOMIC_LEVELS[str(v).lower()] for k, v in levels.items()}
    changes = [(c.id, c.ergonomic_label, ERGONOMIC_LABELS[new[c.id]])
               for c in product.components if c.id in new and new[c.id] != c.ergonomic_risk]
    comps = tuple(replace(c, ergonomic_risk=new.get(c.id, c.ergonomic_risk)) for c in product.components)
    text = product_csv(replace(product, components=comps))
    return parse_product(text.encode("utf-8"), product.name), changes
