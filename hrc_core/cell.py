"""The one event-driven simulator of the two-operator cell (SPEC §2–§3).

:class:`Cell` holds a product under a run's settings with every per-component
fact worked out once (classes, outcomes, rewards, time scales). An
:class:`Episode` is one run through it: at t = 0 the person picks a task,
then the cobot; whenever an operator finishes (ties: the person first) the
outcome is applied and every free operator picks again from what is
eligible and open to it. Any *policy* drives it: a callable
``policy(episode, operator, candidates) -> (task, decided_by)`` that picks one
of ``candidates`` (component indices) for ``operator`` (``HUMAN`` or ``COBOT``),
or returns None to let the operator wait for the next event (where waiting would leave nobody
working, :func:`waiting_stalls`, the cell stalls: :class:`CellStuck`).

The learned agents, the copilot, greedy, random, the exact planner's replay
and the live dispatcher all use this module; none re-implements its rules.
"""
from __future__ import annotations

import random
from typing import Callable, Iterable, NamedTuple

from .outcomes import COBOT, HUMAN, OPERATORS, outcome_tables
from .product import CLASS_NAMES, LOW, Eligibility, Product, ProductError, bits, classify, completion_problems
from .rewards import NOT_COMPLETED_REWARD, cobot_reward, cycle_cost, human_reward
from .settings import CellSettings

__all__ = ["Cell", "Episode", "Attempt", "CellStuck", "HUMAN", "COBOT", "OPERATORS", "Policy",
           "waiting_stalls"]

INF = float("inf")


class Attempt(NamedTuple):
    """One attempt of one operator at one task, as it happened: the one attempt record of the project.

    The simulator's (an :class:`Episode`'s ``attempts``) names the task by its component index and the
    operator by ``HUMAN``/``COBOT``; a plan's (:class:`hrc_core.plan.Plan` ``attempts``, SPEC §5) is the
    same record written with the component's id and ``"human"``/``"cobot"`` (:func:`hrc_core.plan.plan_attempts`).
    """

    task: int | str
    """Component index (``cell.product.components[task].id`` is its id); in a plan, the id."""
    operator: int | str
    """``HUMAN`` (0) or ``COBOT`` (1); in a plan, ``"human"`` or ``"cobot"``."""
    start: float
    end: float
    completed: bool
    outcome: str
    """``done``, ``infeasible``, ``failed`` or ``interrupted`` (SPEC §5, §3.3)."""
    quality: float
    reward: float
    tool_change: bool
    decided_by: str
    difficulty_class: str | None = None
    """The component's class as it turned out (``Low``, ``Medium``, ``High``; SPEC §3.3 ``condition``): set
    on a cell with that disturbance on, where it may be one class harder than the table's; None otherwise."""

    @property
    def duration(self) -> float:
        return self.end - self.start


def _written_classes(cell: "Cell") -> tuple[str, ...] | None:
    """The class names an attempt records on a cell with the ``condition`` disturbance (None without it)."""
    return tuple(CLASS_NAMES[k] for k in cell.difficulty_class) if cell.settings.condition > 0 else None


Policy = Callable[["Episode", int, list], tuple]


class CellStuck(RuntimeError):
    """No operator can go on although tasks remain (a bug: validation should prevent it)."""


class Cell:
    """A product under one run's settings, ready to simulate."""

    def __init__(self, product: Product, settings: CellSettings = CellSettings()):
        problems = completion_problems(product, settings.difficulty_weights, settings.thresholds)
        if problems:
            raise ProductError(problems, "the product cannot be run with these settings")
        self.product = product
        self.settings = settings
        self.n = n = product.n
        th = settings.thresholds
        comps = product.components
        self.difficulty = product.difficulties(settings.difficulty_weights)
        self.difficulty_class = tuple(classify(d, th.TD1, th.TD2) for d in self.difficulty)
        self.written_class = _written_classes(self)
        self.outcomes = outcome_tables(product, settings)
        self.alphas = al = settings.alphas

        if product.has_nominal_times:
            self.scale = ([c.human_time for c in comps], [c.cobot_time for c in comps])
        else:
            self.scale = ([1.0] * n, [1.0] * n)
        self.time_unit = product.time_unit

        tool_codes: dict[str, int] = {}
        self.tool = [tool_codes.setdefault(c.tool, len(tool_codes)) for c in comps]
        self.hazardous = [c.hazardous for c in comps]
        self.ergonomic = [c.ergonomic_risk for c in comps]
        self.cobot_feasibility = [c.cobot_feasibility for c in comps]
        ho, co = self.outcomes
        self.completes = (ho.completed, co.completed)
        self.units = (ho.units, co.units)
        self.quality = (ho.quality, co.quality)
        self.fixed_reward = (ho.fixed_reward, co.fixed_reward)
        self.role = (ho.role, co.role)
        # Algorithm 2: the cobot works while an open eligible task is Low difficulty and cobot-feasible
        self.cobot_starter = sum(1 << i for i in range(n)
                                 if self.difficulty_class[i] == LOW
                                 and classify(comps[i].cobot_feasibility, th.TF1, th.TF2) != LOW)
        self.human_can = sum(1 << i for i in range(n) if ho.completed[i])
        self.max_attempts = 50 * n + 10
        self._raised: "Cell | None" = None

    @property
    def raised(self) -> "Cell":
        """The same product with every component one difficulty class harder where it can be
        (SPEC §3.3 ``condition``; :func:`hrc_core.outcomes.raised_difficulties`): its tables give
        the outcomes of a component whose condition turned out worse. Built on first use."""
        if self._raised is None:
            from .outcomes import raised_difficulties
            r = object.__new__(Cell)
            r.__dict__.update(self.__dict__)
            th = self.settings.thresholds
            r.difficulty = raised_difficulties(self.product, self.settings)
            r.difficulty_class = tuple(classify(d, th.TD1, th.TD2) for d in r.difficulty)
            r.written_class = _written_classes(r)
            r.outcomes = ho, co = outcome_tables(self.product, self.settings, raised=True)
            r.completes = (ho.completed, co.completed)
            r.units = (ho.units, co.units)
            r.quality = (ho.quality, co.quality)
            r.fixed_reward = (ho.fixed_reward, co.fixed_reward)
            r.role = (ho.role, co.role)
            r._raised = r
            self._raised = r
        return self._raised

    @property
    def raisable(self) -> int:
        """Bit mask of the components a worse condition can make harder (§3.3)."""
        r = self.raised
        return sum(1 << i for i in range(self.n) if r.difficulty_class[i] != self.difficulty_class[i])

    def mean_duration(self) -> float:
        """The mean nominal duration of a completed attempt, over components and the operators who
        can complete them, in the product's time unit (the scale of the realistic preset)."""
        d = [self.nominal_duration(op, i) for i in range(self.n) for op in (HUMAN, COBOT) if self.completes[op][i]]
        return sum(d) / len(d) if d else 1.0

    def episode(self, seed: int = 0, draw: bool = True) -> "Episode":
        return Episode(self, seed, draw)

    def run(self, policy: Policy, seed: int = 0) -> "Episode":
        """Play one whole episode with ``policy`` for both operators."""
        ep = Episode(self, seed)
        ep.offer(policy)
        while not ep.done:
            if ep.advance() is None:
                raise CellStuck(ep.stuck_reason())
            ep.offer(policy)
        return ep

    def nominal_duration(self, op: int, i: int) -> float:
        return self.scale[op][i] * self.units[op][i]

    def completed_reward(self, op: int, i: int, duration: float, tool_change: bool = False) -> float:
        """The reward of ``op`` completing ``i`` in ``duration`` (eqs. 7.10/7.11, in :mod:`rewards`);
        ``cell.raised.completed_reward`` for a component found in worse condition."""
        t = duration / self.time_unit
        if op == HUMAN:
            return human_reward(self.alphas, self.quality[HUMAN][i], t, self.hazardous[i], self.ergonomic[i],
                                tool_change, self.role[HUMAN][i])
        return cobot_reward(self.alphas, self.quality[COBOT][i], t, self.role[COBOT][i])

    def expected_reward(self, ep: "Episode", op: int, i: int) -> float:
        """The reward an attempt of ``op`` at ``i`` earns now at nominal time, without failures."""
        if not self.completes[op][i]:
            return self.fixed_reward[op][i]
        tc = op == HUMAN and ep.last_tool is not None and self.tool[i] != ep.last_tool
        return self.completed_reward(op, i, self.nominal_duration(op, i), tc)

    def cycle_cost(self, makespan: float) -> float:
        """What a makespan costs an episode under the run's objective (SPEC §2.6)."""
        return cycle_cost(self.alphas, makespan, self.time_unit)

    def task_id(self, i: int) -> str:
        return self.product.components[i].id


class Episode:
    """One run of a :class:`Cell`: the state of the cell and what has happened."""

    __slots__ = ("cell", "time", "elig", "busy", "closed", "current", "end", "last_tool",
                 "attempts", "last", "rng", "_tv", "_fail", "raised", "revealed", "down", "stops",
                 "deviations", "_dev", "_stop_rng", "_next_stop", "_restart")

    def __init__(self, cell: Cell, seed: int = 0, draw: bool = True):
        """``draw``: draw the disturbances of SPEC §3.3 from ``seed`` (False: they come from
        outside, a live cell's reports or a plan being checked)."""
        self.cell = cell
        self.time = 0.0
        self.elig = Eligibility(cell.product)
        self.busy = 0
        self.closed = [0, 0]
        self.current: list[Attempt | None] = [None, None]
        self.end = [INF, INF]
        self.last_tool: int | None = None
        self.attempts: list[Attempt] = []
        self.last: list[Attempt | None] = [None, None]
        self.rng = random.Random(seed)
        s = cell.settings
        self._tv = s.time_variations if s.variable_times else None
        self._fail = (s.failure_a, s.failure_b, s.failure_theta) if s.failures else None
        # SPEC §3.3, each disturbance from a generator of its own, so that one does not shift another's
        # draws and the draws of variable times and failures stay those of an undisturbed cell
        self.raised = 0
        """Components whose condition is worse than the table's (known to the policies only once
        ``revealed``, at their first attempt)."""
        self.revealed = 0
        self.down = False
        """True while the cobot is stopped."""
        self.stops: list[list[float]] = []
        """``[stop, restart]`` of each cobot stop (restart ``inf`` while it lasts)."""
        self.deviations = 0
        self._dev = random.Random(f"{seed}:deviation") if draw and s.deviation > 0 else None
        self._next_stop = self._restart = INF
        self._stop_rng = None
        if draw and s.condition > 0:
            rc, can = random.Random(f"{seed}:condition"), cell.raisable
            for i in range(cell.n):
                if rc.random() < s.condition and can >> i & 1:
                    self.raised |= 1 << i
        if draw and s.stops:
            self._stop_rng = random.Random(f"{seed}:stops")
            self._next_stop = self._stop_rng.expovariate(1 / s.cobot_mtbf)

    # ---------------------------------------------------------------- reading
    @property
    def done(self) -> bool:
        return self.elig.done

    @property
    def removed(self) -> int:
        """Bit mask of the components removed so far."""
        return self.elig.removed

    def open_mask(self, op: int) -> int:
        """Eligible tasks not in progress and not closed to ``op`` (the cobot's mode aside)."""
        return self.elig.mask & ~self.busy & ~self.closed[op]

    def candidates(self, op: int) -> list[int]:
        """What ``op`` may pick now; empty when it must wait (the cobot in inactive mode too)."""
        m = self.elig.mask & ~self.busy & ~self.closed[op]
        if op == COBOT and (self.down or not self.cobot_collaborative()):
            return []
        return bits(m)

    def cobot_collaborative(self) -> bool:
        """Algorithm 2: the cobot works while an open eligible task has Low difficulty and a
        cobot feasibility above Low. Both operators decide on the state of one instant: a task
        the person started at this very instant still counts as open (docs/model.md)."""
        m = self.open_mask(COBOT)
        h = self.current[HUMAN]
        if h is not None and h.start == self.time:
            m |= (1 << h.task) & ~self.closed[COBOT]
        # a component found harder than the table (revealed) is no longer a Low task
        return bool(m & self.cell.cobot_starter & ~(self.raised & self.revealed))

    def open_tasks(self, op: int) -> list[int]:
        """What a person may give ``op`` now instead (an override): eligible, not in progress by
        the other operator, not closed to ``op``, and not ``op``'s own current task."""
        return bits(self.open_mask(op))

    def why_not_start(self, op: int, i: int, mode_rule: bool = True) -> str | None:
        """None when ``op`` may start task ``i`` now; else the reason, in words."""
        bit = 1 << i
        if self.current[op] is not None:
            return f"the {OPERATORS[op]} is still busy with task {self.cell.task_id(self.current[op].task)}"
        if op == COBOT and self.down:
            return "the cobot is stopped"
        if not self.open_mask(op) & bit:
            return ("already completed" if self.removed & bit else
                    "in progress by the other operator" if self.busy & bit else
                    "closed to this operator after an earlier attempt" if self.closed[op] & bit else
                    "not eligible yet (precedence)")
        if mode_rule and op == COBOT and not self.cobot_collaborative():
            return ("no open eligible task has Low difficulty and a cobot feasibility above Low, so the "
                    "cobot is inactive (SPEC §3, Algorithm 2)")
        return None

    def fork(self, cell: "Cell | None" = None) -> "Episode":
        """The rest of this episode as a plan made now can know it, on ``cell`` (the nominal cell,
        :meth:`CellSettings.nominal`; default this one's): the same past and state, every attempt in
        progress ending at its nominal time and completing, the components revealed harder kept
        harder, a stopped cobot back after the mean stop length, and nothing drawn from here on.
        Playing a policy on it to the end scores a plan from now (``rolling``, SPEC §3.2)."""
        cell = cell or self.cell
        f = Episode(cell, 0, draw=False)
        f.time, f.elig, f.busy, f.closed = self.time, self.elig.copy(), 0, list(self.closed)
        f.last_tool, f.attempts, f.last = self.last_tool, list(self.attempts), list(self.last)
        f.raised, f.revealed = self.raised & self.revealed, self.revealed
        f.deviations = self.deviations
        f._tv = f._fail = None
        for op in (HUMAN, COBOT):
            att = self.current[op]
            if att is not None:
                c = cell.raised if f.raised >> att.task & 1 else cell
                end = max(self.time, att.start + c.nominal_duration(op, att.task))
                c_ok = c.completes[op][att.task]
                f.begin(f.resolve(op, att.task, c_ok, "done" if c_ok else "infeasible", att.start, end,
                                  att.decided_by))
        if self.down:
            f.down = True
            f.stops = [list(s) for s in self.stops]
            f._restart = self.time + max(self.cell.settings.cobot_mttr, 0.0)
        return f

    # ---------------------------------------------------------------- acting
    def move_clock(self, t: float) -> None:
        """Set the cell's clock to ``t`` (a reported or replayed event); never backwards."""
        if t < self.time:
            raise ValueError(f"time {t:g} is before the last event ({self.time:g})")
        self.time = t

    def cancel(self, op: int) -> Attempt | None:
        """Drop ``op``'s current attempt unrecorded (a person gives it other work); returns it."""
        att = self.current[op]
        if att is not None:
            self.busy &= ~(1 << att.task)
            self.current[op] = None
            self.end[op] = INF
        return att

    def replay(self, records, on_start=None, on_refused=None, mode_rule: bool = True) -> dict:
        """Play attempts whose times and outcomes are known (a plan, a schedule) through the cell.

        ``records``: ``(key, op, i, start, end, completed, outcome, decided_by)``. Events go in
        time order, at equal times finishes before starts, the person first; a zero-length
        attempt finishes right after its own start. A start the cell refuses calls
        ``on_refused(key, start, reason)`` and is skipped; an accepted one is resolved (reward,
        tool change), passed to ``on_start(key, attempt)`` and begun. Returns {key: attempt}."""
        events = []
        for rec in records:
            key, op, i, start, end = rec[:5]
            events.append(((start, 1, op, key, 0), True, rec))
            events.append((((end, 1, op, key, 1) if end == start else (end, 0, op, key, 0)), False, rec))
        events.sort(key=lambda e: e[0])
        begun: dict = {}
        for order, is_start, (key, op, i, start, end, completed, outcome, decided_by) in events:
            self.move_clock(order[0])
            if is_start:
                reason = self.why_not_start(op, i, mode_rule)
                if reason is not None:
                    if on_refused is not None:
                        on_refused(key, start, reason)
                    continue
                att = self.resolve(op, i, completed, outcome, start, end, decided_by)
                if on_start is not None:
                    on_start(key, att)
                self.begin(att)
                begun[key] = att
            elif key in begun and self.current[op] is begun[key]:
                self.finish(op, begun[key])
        return begun

    def offer(self, policy: Policy) -> None:
        """Let every free operator pick, the person first. A policy that returns
        None lets that operator wait for the next event (fixed plans do)."""
        for op in (HUMAN, COBOT):
            if self.current[op] is None:
                cands = self.candidates(op)
                if cands:
                    choice = policy(self, op, cands)
                    if choice is not None:
                        if op == HUMAN and self._dev is not None:
                            choice = self._deviate(choice, cands)
                        self.start(op, *choice)

    def _deviate(self, choice: tuple, cands: list[int]) -> tuple:
        """SPEC §3.3 ``deviation``: with its probability the person starts another open task than
        the one assigned, drawn uniformly among the others (``decided_by: person``)."""
        rng = self._dev
        if rng.random() >= self.cell.settings.deviation or len(cands) < 2:
            return choice
        others = [i for i in cands if i != choice[0]]
        self.deviations += 1
        return others[rng.randrange(len(others))], "person"

    def start(self, op: int, i: int, decided_by: str) -> Attempt:
        """``op`` starts task ``i`` now; its outcome is drawn at once (seeded)."""
        if self.current[op] is not None:
            raise ValueError(f"the {OPERATORS[op]} is busy")
        bit = 1 << i
        if not (self.elig.mask & ~self.busy & ~self.closed[op] & bit):
            raise ValueError(f"task {self.cell.task_id(i)} is not open to the {OPERATORS[op]} now")
        c = self.cell.raised if self.raised >> i & 1 else self.cell
        units = c.units[op][i]
        if self._tv is not None:
            units += self.rng.choice(self._tv)
        completed = c.completes[op][i]
        outcome = "done" if completed else "infeasible"
        if completed and op == COBOT and self._fail is not None:
            a, b, theta = self._fail
            if self.rng.betavariate(a, b) * c.difficulty[i] / c.cobot_feasibility[i] > theta:
                completed, outcome = False, "failed"
        att = self.resolve(op, i, completed, outcome, self.time, self.time + c.scale[op][i] * units, decided_by)
        self.begin(att)
        if len(self.attempts) >= self.cell.max_attempts:
            raise CellStuck(f"more than {c.max_attempts} attempts: the episode does not end")
        return att

    def begin(self, att: Attempt) -> None:
        """Put an attempt whose outcome is already known in progress (replays, live dispatch)."""
        self.current[att.operator] = att
        self.end[att.operator] = att.end
        self.busy |= 1 << att.task
        self.revealed |= 1 << att.task

    def resolve(self, op: int, i: int, completed: bool, outcome: str, start: float, end: float,
                decided_by: str) -> Attempt:
        """The attempt record, its reward and tool change worked out (SPEC §2.4); a component in
        worse condition (``raised``) with the harder class's outcomes (§3.3)."""
        c = self.cell.raised if self.raised >> i & 1 else self.cell
        dc = None if c.written_class is None else c.written_class[i]
        if completed:
            tc = op == HUMAN and self.last_tool is not None and c.tool[i] != self.last_tool
            reward = c.completed_reward(op, i, end - start, tc)
            return Attempt(i, op, start, end, True, "done", c.quality[op][i], reward, tc, decided_by, dc)
        reward = (NOT_COMPLETED_REWARD if outcome == "failed" else 0.0 if outcome == "interrupted"
                  else c.fixed_reward[op][i])
        return Attempt(i, op, start, end, False, outcome, 0.0, reward, False, decided_by, dc)

    def advance(self) -> int | None:
        """Move time to the next event and apply it: a finish (the person first on ties), or a
        cobot stop or restart drawn from the seed (SPEC §3.3; a finish at the same instant first).

        Returns the operator whose event it was, or None when nothing can happen any more
        (nobody working and the cobot not stopped).
        """
        e0, e1 = self.end
        nxt = self._restart if self.down else self._next_stop
        if e0 == INF and e1 == INF and nxt == INF:
            return None
        op = HUMAN if e0 <= e1 else COBOT
        if nxt < self.end[op]:
            if self.down:
                self.restart_cobot(nxt)
            else:
                self.stop_cobot(nxt)
            return COBOT
        self.time = self.end[op]
        self.finish(op)
        return op

    def stop_cobot(self, t: float | None = None) -> Attempt | None:
        """The cobot stops at ``t`` (now if None): a task in progress is interrupted (its work is
        lost: outcome ``interrupted``, reward 0, its time counted) and goes back to the pool; the
        cobot takes nothing until :meth:`restart_cobot`. Returns the interrupted attempt."""
        if self.down:
            raise ValueError("the cobot is already stopped")
        if t is not None:
            self.move_clock(t)
        att = self.current[COBOT]
        cut = None
        if att is not None:
            self.cancel(COBOT)
            cut = att._replace(end=self.time, completed=False, outcome="interrupted", quality=0.0,
                               reward=0.0, tool_change=False)
            self.attempts.append(cut)
            self.last[COBOT] = cut
        self.down = True
        self.stops.append([self.time, INF])
        if self._stop_rng is not None:
            self._restart = self.time + self._stop_rng.expovariate(1 / self.cell.settings.cobot_mttr)
        return cut

    def restart_cobot(self, t: float | None = None) -> None:
        """The cobot works again at ``t`` (now if None) and may be given a task."""
        if not self.down:
            raise ValueError("the cobot is not stopped")
        if t is not None:
            self.move_clock(t)
        self.down = False
        self.stops[-1][1] = self.time
        self._restart = INF
        if self._stop_rng is not None:
            self._next_stop = self.time + self._stop_rng.expovariate(1 / self.cell.settings.cobot_mtbf)

    def finish(self, op: int, attempt: Attempt | None = None) -> Attempt:
        """Apply the end of ``op``'s current attempt (or of ``attempt``, which replaces it)."""
        att = attempt or self.current[op]
        if att is None:
            raise ValueError(f"the {OPERATORS[op]} has no task in progress")
        i = att.task
        bit = 1 << i
        self.busy &= ~bit
        self.current[op] = None
        self.end[op] = INF
        if att.completed:
            self.elig.remove(i)
            if op == HUMAN:
                self.last_tool = self.cell.tool[i]
        elif att.outcome == "interrupted":
            pass                          # back to the pool, open to both
        elif att.outcome == "failed":
            # a failed cobot task goes to the person, unless only the cobot can do it;
            # a failed attempt of the person (reported from a real cell) stays open to both
            if op == COBOT and (self.cell.human_can & bit):
                self.closed[op] |= bit
        else:
            self.closed[op] |= bit
        self.attempts.append(att)
        self.last[op] = att
        return att

    def stuck_reason(self) -> str:
        left = [self.cell.task_id(i) for i in bits(((1 << self.cell.n) - 1) & ~self.elig.removed)]
        return (f"no operator can go on at t = {self.time:g}; left: {', '.join(left[:20])}"
                f"; eligible: {[self.cell.task_id(i) for i in bits(self.elig.mask)]}")

    @property
    def makespan(self) -> float:
        """The latest end of the attempts finished so far."""
        return max((a.end for a in self.attempts), default=0.0)

    @property
    def attempts_reward(self) -> float:
        """The sum of the attempts' rewards (eqs. 7.10/7.11), without the cycle's cost."""
        return sum(a.reward for a in self.attempts)

    @property
    def cycle_cost(self) -> float:
        """α_c · makespan_u (SPEC §2.6); 0 under objective ``thesis``."""
        return self.cell.cycle_cost(self.makespan)

    @property
    def total_reward(self) -> float:
        """The episode reward of the run's objective: the attempts' rewards less the cycle's cost."""
        return self.attempts_reward - self.cycle_cost

    def rewards_by_operator(self) -> tuple[float, float]:
        h = sum(a.reward for a in self.attempts if a.operator == HUMAN)
        return h, sum(a.reward for a in self.attempts) - h


def waiting_stalls(ep: Episode, op: int, other_decided: bool | None = None,
                   other_tasks: Iterable[int] | None = None) -> bool:
    """The rule that the cell must not stall (SPEC §3): True when ``op`` waiting now would leave
    nobody working, so a policy that would let ``op`` wait must give it a task instead.

    That is when the other operator is idle and starts nothing at this instant, because it has
    decided already (``other_decided``; default: ``op`` is the cobot, which :meth:`Episode.offer`
    offers after the person) or has nothing to start: none of its candidates
    (:meth:`Episode.candidates`, the cobot's mode and stops included), or, where it plays a list
    (``other_tasks``, :func:`hrc_core.base_policies.list_choice`), none of that list's tasks among them.
    The other operator working means an event is coming: ``op`` may wait."""
    other = 1 - op
    if ep.current[other] is not None:
        return False
    if other_decided is None:
        other_decided = op == COBOT
    if other_decided:
        return True
    cands = ep.candidates(other)
    if other_tasks is None:
        return not cands
    open_ = set(cands)
    return not any(i in open_ for i in other_tasks)
