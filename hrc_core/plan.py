"""The plan (SPEC §5): its dataclass, the ``hrc-plan/2`` JSON both ways (``hrc-plan/1`` read
as objective ``thesis``), a CSV export, the KPIs, and a validator that replays a plan through
the cell's own rules.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field

from .cell import COBOT, HUMAN, OPERATORS, Attempt, Cell, Episode
from .csvio import safe_cell
from .errors import InputError, Problem
from .product import Product
from .rewards import cycle_cost
from .settings import CellSettings

SCHEMA = "hrc-plan/2"
SCHEMA_V1 = "hrc-plan/1"
"""Plans written before the cycle objective (SPEC §2.6): read as objective ``thesis``."""
SCHEMAS = (SCHEMA_V1, SCHEMA)
DECIDERS = ("rl", "fuzzy", "random", "greedy", "optimal", "person")
OUTCOMES = ("done", "infeasible", "failed", "interrupted")
"""``interrupted``: a cobot attempt cut short by a cobot stop (SPEC §3.3)."""
CLASS_NAMES = ("Low", "Medium", "High")
"""``difficulty_class`` of an attempt (SPEC §3.3), by class index."""
KPI_KEYS = ("makespan", "total_time", "quality", "tool_changes", "cobot_tasks",
            "human_hazardous", "human_ergonomic", "failures", "episode_reward")
KPI_KEYS_V2 = ("cycle_cost", "human_idle", "cobot_idle")
"""The KPIs ``hrc-plan/2`` adds (SPEC §2.6)."""
KPI_KEYS_DISTURBED = ("interrupted", "deviations")
"""The KPIs of a disturbed cell (SPEC §3.3): cobot attempts cut by a stop, the person's own choices.
Written by this version on every plan; checked when present."""
ATTEMPT_KEYS = ("task", "operator", "start", "end", "completed", "outcome", "quality",
                "reward", "tool_change", "decided_by")
TOLERANCE = 1e-6


class PlanError(InputError):
    """A plan file that cannot be read; ``.problems`` lists what is wrong."""

    def __init__(self, problems, title: str = "the plan file was refused"):
        super().__init__(problems, title)


PlanAttempt = Attempt
"""A plan's attempt is the cell's :class:`~hrc_core.cell.Attempt` record, written with ids: ``task`` the
component's id (a string) and ``operator`` ``"human"`` or ``"cobot"`` (SPEC §5; :func:`plan_attempts` writes
them). The name is kept for code that imported it."""


@dataclass
class Plan:
    """A plan: the product it is for, the settings, the attempts, the KPIs."""

    product: dict
    settings: dict
    attempts: list[Attempt]
    kpis: dict
    training: dict | None = None
    schema: str = SCHEMA
    extra: dict = field(default_factory=dict)

    # ---------------------------------------------------------------- JSON
    def to_dict(self) -> dict:
        d = {"schema": self.schema, "product": self.product, "settings": self.settings,
             "attempts": [{k: v for k, v in a._asdict().items() if v is not None or k != "difficulty_class"}
                          for a in self.attempts], "kpis": self.kpis,
             "training": self.training}
        d.update(self.extra)
        return d

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str | bytes) -> "Plan":
        try:
            d = json.loads(text)
        except (ValueError, UnicodeDecodeError) as exc:
            raise PlanError(Problem("", "", f"not a JSON file: {exc}")) from None
        return cls.from_dict(d)

    @classmethod
    def from_dict(cls, d) -> "Plan":
        problems = []
        if not isinstance(d, dict):
            raise PlanError(Problem("", "", "the JSON is not an object"))
        if d.get("schema") not in SCHEMAS:
            problems.append(Problem("", "schema", f"expected {SCHEMA!r} (or {SCHEMA_V1!r}), "
                                    f"got {d.get('schema')!r}"))
        for key in ("product", "settings", "kpis"):
            if not isinstance(d.get(key), dict):
                problems.append(Problem("", key, "missing or not an object"))
        raw = d.get("attempts")
        if not isinstance(raw, list):
            problems.append(Problem("", "attempts", "missing or not a list"))
            raw = []
        attempts = []
        for k, a in enumerate(raw, start=1):
            where = f"attempt {k}"
            if not isinstance(a, dict):
                problems.append(Problem(where, "", "not an object"))
                continue
            missing = [key for key in ATTEMPT_KEYS if key not in a]
            if missing:
                problems.extend(Problem(where, key, "missing") for key in missing)
                continue
            bad = False
            for key in ("start", "end", "quality", "reward"):
                v = a[key]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    problems.append(Problem(where, key, f"must be a finite number, got {v!r}"))
                    bad = True
            for key in ("completed", "tool_change"):
                if not isinstance(a[key], bool):
                    problems.append(Problem(where, key, f"must be true or false, got {a[key]!r}"))
                    bad = True
            if a["operator"] not in OPERATORS:
                problems.append(Problem(where, "operator", f"must be human or cobot, got {a['operator']!r}"))
                bad = True
            if a["outcome"] not in OUTCOMES:
                problems.append(Problem(where, "outcome", f"must be one of {', '.join(OUTCOMES)}, got {a['outcome']!r}"))
                bad = True
            if a["decided_by"] not in DECIDERS:
                problems.append(Problem(where, "decided_by", f"must be one of {', '.join(DECIDERS)}, got {a['decided_by']!r}"))
                bad = True
            dc = a.get("difficulty_class")
            if dc is not None and dc not in CLASS_NAMES:
                problems.append(Problem(where, "difficulty_class", f"must be one of {', '.join(CLASS_NAMES)}, got {dc!r}"))
                bad = True
            if not bad:
                attempts.append(Attempt(task=str(a["task"]), operator=a["operator"],
                                        start=float(a["start"]), end=float(a["end"]),
                                        completed=a["completed"], outcome=a["outcome"],
                                        quality=float(a["quality"]), reward=float(a["reward"]),
                                        tool_change=a["tool_change"], decided_by=a["decided_by"],
                                        difficulty_class=dc))
        if problems:
            raise PlanError(problems)
        known = {"schema", "product", "settings", "attempts", "kpis", "training"}
        settings = d["settings"]
        if d["schema"] == SCHEMA_V1:
            settings = {**settings, "objective": "thesis"}   # the thesis's model, whatever it says
        return cls(product=d["product"], settings=settings, attempts=attempts, kpis=d["kpis"],
                   training=d.get("training"), schema=d["schema"],
                   extra={k: v for k, v in d.items() if k not in known})

    # ---------------------------------------------------------------- CSV
    def to_csv(self, product: Product | None = None) -> str:
        """One row per attempt; text a spreadsheet would run as a formula is neutralised.

        ``idle_before`` (hrc-plan/2's idle times, per attempt) is how long the operator waited
        before this attempt since its previous one ended (since 0 for its first); with the wait
        after its last attempt until the makespan, an operator's rows sum to its idle KPI."""
        names = {c.id: c.name for c in product.components} if product else {}
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["task", "name", "operator", "start", "end", "duration", "completed", "outcome",
                    "quality", "reward", "tool_change", "decided_by", "idle_before"])
        free = {op: 0.0 for op in OPERATORS}     # when each operator's previous attempt ended
        idle = {}
        for k in sorted(range(len(self.attempts)), key=lambda k: (self.attempts[k].start, self.attempts[k].end)):
            a = self.attempts[k]
            idle[k] = a.start - free.get(a.operator, 0.0)
            free[a.operator] = a.end
        for k, a in enumerate(self.attempts):
            w.writerow([safe_cell(a.task), safe_cell(names.get(a.task, "")), a.operator, _num(a.start),
                        _num(a.end), _num(a.duration), a.completed, a.outcome, _num(a.quality),
                        _num(a.reward), a.tool_change, a.decided_by, _num(idle[k])])
        return buf.getvalue()


def _num(v: float) -> str:
    return f"{v:.10g}"


# ---------------------------------------------------------------- building
def compute_kpis(product: Product, attempts: list[Attempt], settings: CellSettings | None = None) -> dict:
    """The SPEC §5 KPIs over a plan's attempts, and those of §2.6 (cycle cost, idle times).

    ``settings`` gives α_c (the objective); ``None`` is ``CellSettings()``, objective ``cycle``.
    """
    settings = CellSettings() if settings is None else settings
    comps = {c.id: c for c in product.components}
    person = sorted((a for a in attempts if a.operator == "human" and a.completed), key=lambda a: a.start)
    changes, last = 0, None
    for a in person:
        tool = comps[a.task].tool if a.task in comps else None
        if last is not None and tool != last:
            changes += 1
        last = tool
    makespan = max((a.end for a in attempts), default=0.0)
    cost = cycle_cost(settings.alphas, makespan, product.time_unit)
    busy = {op: sum(a.end - a.start for a in attempts if a.operator == op) for op in OPERATORS}
    return {
        "makespan": makespan,
        "total_time": sum(a.end - a.start for a in attempts),
        "quality": sum(a.quality for a in attempts if a.completed),
        "tool_changes": changes,
        "cobot_tasks": sum(1 for a in attempts if a.operator == "cobot" and a.completed),
        "human_hazardous": sum(comps[a.task].hazardous for a in person if a.task in comps),
        "human_ergonomic": sum(comps[a.task].ergonomic_risk for a in person if a.task in comps),
        "failures": sum(1 for a in attempts if a.outcome == "failed"),
        "episode_reward": sum(a.reward for a in attempts) - cost,
        "cycle_cost": cost,
        "human_idle": makespan - busy["human"],
        "cobot_idle": makespan - busy["cobot"],
        "interrupted": sum(1 for a in attempts if a.outcome == "interrupted"),
        "deviations": sum(1 for a in attempts if a.decided_by == "person"),
    }


def plan_attempts(cell: Cell, attempts: list[Attempt]) -> list[Attempt]:
    """The cell's attempt records written with ids (a plan's), in order of start (the person first on ties)."""
    ids = cell.product.ids
    ordered = sorted(attempts, key=lambda a: (a.start, a.operator, a.end))
    return [a._replace(task=ids[a.task], operator=OPERATORS[a.operator], start=float(a.start), end=float(a.end),
                       completed=bool(a.completed), quality=float(a.quality), reward=float(a.reward),
                       tool_change=bool(a.tool_change))
            for a in ordered]


def make_plan(cell: Cell, attempts: list[Attempt], run: dict | None = None,
              training: dict | None = None) -> Plan:
    """A plan from a cell and its attempts. ``run`` adds settings such as
    ``exploration``, ``episodes``, ``seed``, ``policy`` (SPEC §5)."""
    pa = plan_attempts(cell, attempts)
    settings = cell.settings.to_dict()
    settings.update(run or {})
    p = cell.product
    return Plan(product={"name": p.name, "sha256": p.sha256, "components": p.n},
                settings=settings, attempts=pa, kpis=compute_kpis(p, pa, cell.settings), training=training)


def episode_plan(ep: Episode, run: dict | None = None, training: dict | None = None) -> Plan:
    """The plan of an episode; the cobot's stops (SPEC §3.3), if any, in ``stops``."""
    plan = make_plan(ep.cell, ep.attempts, run, training)
    if ep.stops:
        plan.extra["stops"] = [[a, b if math.isfinite(b) else None] for a, b in ep.stops]
    return plan


# ---------------------------------------------------------------- checking
def validate_plan(plan: Plan, product: Product, check_durations: bool | None = None) -> list[Problem]:
    """Every way ``plan`` is not a valid plan of ``product`` (SPEC §5); empty when valid.

    The plan is replayed through the cell's own rules (:class:`Episode`):
    eligibility at each start, no overlap, closures after infeasible or
    failed attempts, rewards and tool changes, then the KPIs (``episode_reward``
    less the cycle's cost of the plan's objective, SPEC §2.6). An ``hrc-plan/2``
    plan must also obey the cobot's mode rule (§3, Algorithm 2): the cobot starts a
    task only while some open eligible task has Low difficulty and a cobot
    feasibility above Low, as in the simulator (``hrc-plan/1`` plans predate the rule).
    ``check_durations`` compares each duration with the outcome model; by
    default it is on, except for the log of a real cell (``settings.measured``),
    whose times were measured and where either operator may report a failure.
    """
    measured = bool(plan.settings.get("measured"))
    if check_durations is None:
        check_durations = not measured
    problems = _product_problems(plan, product)
    try:
        settings = CellSettings.from_dict(plan.settings)
        cell = Cell(product, settings)
    except (ValueError, TypeError, InputError) as exc:
        return problems + [Problem("", "settings", f"cannot be used: {exc}")]
    v2 = plan.schema != SCHEMA_V1
    mode_rule = v2 and not measured   # what happened on the floor is the truth
    records = _attempt_records(plan, product, problems)
    if problems:
        return problems
    raised = _raised_components(cell, records, settings, measured, problems)
    problems.extend(_stop_problems(plan, records, settings, measured))
    if problems:
        return problems

    ep = cell.episode(draw=False)      # what happened is in the attempts: nothing is drawn
    ep.raised = raised
    plan_attempt = {k: a for k, a, i, op in records}

    def refused(k, start, reason):
        a = plan_attempt[k]
        if reason.startswith("the "):
            problems.append(Problem(f"attempt {k}", "start", f"{reason} at {start:g}"))
        else:
            problems.append(Problem(f"attempt {k}", "start", f"task {a.task} cannot start at {start:g}: {reason}"))

    def started(k, exp):
        a, where, i, op = plan_attempt[k], f"attempt {k}", exp.task, exp.operator
        if mode_rule and op == COBOT and not ep.cobot_collaborative():
            problems.append(Problem(where, "start", f"the cobot cannot start task {a.task} at {a.start:g}: "
                                    "no open eligible task has Low difficulty and a cobot feasibility "
                                    "above Low, so the cobot is inactive (SPEC §3, Algorithm 2)"))
        problems.extend(_check_outcome(cell.raised if raised >> i & 1 else cell, a, i, op, where, settings,
                                       check_durations, measured))
        if a.tool_change != exp.tool_change:
            problems.append(Problem(where, "tool_change", f"is {a.tool_change}, the sequence gives {exp.tool_change}"))
        if not _close(a.reward, exp.reward):
            problems.append(Problem(where, "reward", f"is {a.reward:g}, the model gives {exp.reward:g}"))

    ep.replay([(k, op, i, a.start, a.end, a.completed, a.outcome, a.decided_by) for k, a, i, op in records],
              on_start=started, on_refused=refused, mode_rule=False)
    if problems:
        return problems
    left = [cell.task_id(i) for i in range(cell.n) if not ep.removed & (1 << i)]
    if left:
        problems.append(Problem("", "attempts", f"{len(left)} component(s) never completed: {', '.join(left[:20])}"))
    problems.extend(_kpi_problems(plan, product, settings, v2))
    return problems


def _product_problems(plan: Plan, product: Product) -> list[Problem]:
    """The plan's ``product`` against the product: the number of components and the file's sha256."""
    problems: list[Problem] = []
    if plan.product.get("components") != product.n:
        problems.append(Problem("", "product.components",
                                f"the plan has {plan.product.get('components')!r} components, the product {product.n}"))
    if plan.product.get("sha256") != product.sha256:
        problems.append(Problem("", "product.sha256", "the plan was made for another product file (sha256 differs)"))
    return problems


def _attempt_records(plan: Plan, product: Product, problems: list) -> list[tuple[int, Attempt, int, int]]:
    """(k, attempt, component index, operator index) of each attempt that names a component, ends
    after it starts and whose ``completed`` agrees with its outcome; the others add a problem."""
    index = {c.id: i for i, c in enumerate(product.components)}
    records = []
    for k, a in enumerate(plan.attempts, start=1):
        where = f"attempt {k}"
        if a.task not in index:
            problems.append(Problem(where, "task", f"unknown component {a.task!r}"))
            continue
        if a.end < a.start or a.start < 0:
            problems.append(Problem(where, "end", f"ends at {a.end:g} before it starts at {a.start:g}"))
            continue
        if a.completed != (a.outcome == "done"):
            problems.append(Problem(where, "completed", f"completed={a.completed} but outcome={a.outcome!r}"))
            continue
        records.append((k, a, index[a.task], OPERATORS.index(a.operator)))
    return records


def _kpi_problems(plan: Plan, product: Product, settings: CellSettings, v2: bool) -> list[Problem]:
    """Each KPI the plan states that its attempts do not give (those of ``hrc-plan/2`` when ``v2``,
    those of a disturbed cell when present)."""
    kpis = compute_kpis(product, plan.attempts, settings)
    present = tuple(k for k in KPI_KEYS_DISTURBED if k in plan.kpis)
    problems = []
    for key in KPI_KEYS + (KPI_KEYS_V2 if v2 else ()) + present:
        got = plan.kpis.get(key)
        if not isinstance(got, (int, float)) or isinstance(got, bool) or not _close(got, kpis[key]):
            problems.append(Problem("", f"kpis.{key}", f"is {got!r}, the attempts give {kpis[key]:g}"))
    return problems


def _check_outcome(cell: Cell, a: Attempt, i: int, op: int, where: str, settings: CellSettings,
                   check_durations: bool, measured: bool = False) -> list[Problem]:
    out = []
    can = cell.completes[op][i]
    if measured:
        pass  # what happened on the floor is the truth
    elif a.outcome == "done" and not can:
        out.append(Problem(where, "outcome", f"the {a.operator} cannot complete task {a.task} under these settings"))
    elif a.outcome == "infeasible" and can:
        out.append(Problem(where, "outcome", f"the {a.operator} completes task {a.task}: 'infeasible' is wrong"))
    elif a.outcome == "failed" and (op != COBOT or not can or not settings.failures):
        out.append(Problem(where, "outcome", "only a cobot attempt it can complete may fail, with failures on"))
    elif a.outcome == "interrupted" and (op != COBOT or not settings.stops):
        out.append(Problem(where, "outcome", "only a cobot attempt may be interrupted, with cobot stops on "
                           "(cobot_mtbf and cobot_mttr above 0)"))
    if a.outcome == "interrupted":
        if not measured and (a.reward != 0 or a.quality != 0):
            out.append(Problem(where, "reward", "an interrupted attempt earns 0 and recovers nothing"))
        return out                       # cut short: its length is the stop's, not the model's
    if a.completed and not measured and not _close(a.quality, cell.quality[op][i]):
        out.append(Problem(where, "quality", f"is {a.quality:g}, the model gives {cell.quality[op][i]:g}"))
    if check_durations:
        units = (a.end - a.start) / cell.scale[op][i]
        extra = units - cell.units[op][i]
        allowed = set(settings.time_variations) if settings.variable_times else {0}
        if not any(_close(extra, x) for x in allowed):
            out.append(Problem(where, "end", f"lasts {a.end - a.start:g}; the model gives "
                               f"{cell.units[op][i] * cell.scale[op][i]:g}"
                               + (" plus a time variation" if settings.variable_times else "")))
    return out


def _raised_components(cell: Cell, records, settings: CellSettings, measured: bool, problems: list) -> int:
    """The components whose attempts say they turned out harder than the table (SPEC §3.3), as a bit
    mask; a class that is neither the table's nor the one above, or two classes for one component,
    or a raise without ``condition`` on, is a problem."""
    raised, seen = 0, {}
    for k, a, i, op in records:
        if a.difficulty_class is None:
            continue
        where = f"attempt {k}"
        cls = CLASS_NAMES.index(a.difficulty_class)
        if seen.setdefault(i, cls) != cls:
            problems.append(Problem(where, "difficulty_class", f"task {a.task} was {CLASS_NAMES[seen[i]]} "
                                    f"in an earlier attempt, {a.difficulty_class} here"))
        elif cls != cell.difficulty_class[i]:
            if cls != cell.raised.difficulty_class[i] or cls == cell.difficulty_class[i]:
                problems.append(Problem(where, "difficulty_class", f"task {a.task} is "
                                        f"{CLASS_NAMES[cell.difficulty_class[i]]} in the table; a worse "
                                        f"condition makes it {CLASS_NAMES[cell.raised.difficulty_class[i]]}, "
                                        f"not {a.difficulty_class}"))
            elif not (settings.condition > 0 or measured):
                problems.append(Problem(where, "difficulty_class", "a component found harder than the "
                                        "table needs the condition disturbance on (settings.disturbances)"))
            else:
                raised |= 1 << i
    return raised


def _stop_problems(plan: Plan, records, settings: CellSettings, measured: bool) -> list[Problem]:
    """The cobot's stops (``stops``, SPEC §3.3): ordered, apart, with no cobot attempt starting
    or running through one, and every interrupted attempt ending where a stop starts."""
    raw = plan.extra.get("stops")
    if raw is None:
        if any(a.outcome == "interrupted" for k, a, i, op in records):
            return [Problem("", "stops", "the plan has interrupted attempts but no cobot stops")]
        return []
    out = []
    if not isinstance(raw, list):
        return [Problem("", "stops", "must be a list of [stop, restart] pairs")]
    stops = []
    for n, st in enumerate(raw, start=1):
        ok = (isinstance(st, list) and len(st) == 2 and all(
              v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)) for v in st)
              and st[0] is not None)
        if not ok or (st[1] is not None and st[1] < st[0]) or (stops and st[0] < stops[-1][1]):
            return [Problem(f"stop {n}", "stops", f"must be [stop, restart] after the previous one, got {str(st)[:60]}")]
        stops.append((float(st[0]), math.inf if st[1] is None else float(st[1])))
    if stops and not (settings.stops or measured):
        return [Problem("", "stops", "cobot stops need cobot_mtbf and cobot_mttr above 0 in the settings")]
    starts = {s0 for s0, _ in stops}
    for k, a, i, op in records:
        if op != COBOT:
            continue
        for s0, s1 in stops:
            if s0 < a.end and a.start < s1 or a.start == s0:
                if a.outcome == "interrupted" and _close(a.end, s0):
                    continue
                out.append(Problem(f"attempt {k}", "start", f"the cobot works on task {a.task} from "
                                   f"{a.start:g} to {a.end:g}, while it was stopped ({s0:g} to {s1:g})"))
                break
        if a.outcome == "interrupted" and not any(_close(a.end, s0) for s0 in starts):
            out.append(Problem(f"attempt {k}", "end", f"an interrupted attempt ends where a cobot stop starts, "
                               f"not at {a.end:g}"))
    return out


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= TOLERANCE * max(1.0, abs(a), abs(b))


__all__ = ["Plan", "PlanAttempt", "PlanError", "SCHEMA", "SCHEMA_V1", "SCHEMAS", "KPI_KEYS_V2", "KPI_KEYS_DISTURBED", "compute_kpis", "make_plan", "episode_plan",
           "validate_plan", "safe_cell", "KPI_KEYS", "HUMAN", "COBOT"]
