"""The exact planner (issues 4, 12): the best plan of the crisp, deterministic model, with OR-Tools CP-SAT.

Objectives (SPEC §2.6): under ``thesis`` the reward is the attempts' sum, solved as below;
under ``cycle`` (the default) it is that sum less α_c · makespan_u, and after stage 1 (which
then only bounds the reward part) one scheduling model maximises the whole. Every plan obeys
the cobot's mode rule (Algorithm 2), which only the scheduling models know; stage 1 is the
relaxation without it. docs/exact.md, "The cobot's mode and the cycle", has the model.

What it solves
--------------
With the crisp outcome model, no variable times and no failures, every
attempt's outcome is known in advance. A plan (SPEC §5) gives every task to an
operator who completes it (an attempt that does not complete only costs), no
operator's attempts overlap, and each attempt starts when its task is
eligible (levels, SPEC §1.2, or explicit precedence, §1.3). Its reward is the
sum of the attempts' rewards (§2.4). The planner maximises that reward and,
among the plans of the best reward, minimises the makespan (lexicographic:
two solves, the second with the reward fixed at the best found).

Why it decomposes
-----------------
A completed attempt of operator ``op`` at task ``i`` earns
``cell.completed_reward(op, i, duration)`` (eqs. 7.10/7.11; a constant: the
duration is fixed), less ``α_tool`` for the person when the tool differs
from the person's previous completed task. So the reward depends only on the
assignment and on the *order* of the person's tasks, never on the times.

Order, not time. Eligibility only grows as components come off, so a valid
schedule listed by start time is a valid *sequence* (one task at a time),
and a valid sequence played one task at a time is a valid schedule: the
valid person orders are those of valid sequences. Stage 1 therefore
optimises over sequences, with no durations and no resource constraints.

Phases. Let ``L`` be the largest level among the components not yet removed
(it only falls). Call the value of ``L`` when a task starts its *phase*: a
task of level ``l`` has phase ``l`` ("on time": every component of level
``l+1`` is gone) or ``l+1`` ("early": it needs a removed neighbour). A
sequence is valid exactly when it is sorted by phase, highest first, and
every early task comes after one of its neighbours (of level ``l+1``, or an
early one of level ``l``). So a sequence is: for each phase from the top, the
tasks of that phase in an order where each early task has a neighbour before
it.

Stage 1 (reward): per phase, the person's tasks are split into *slots*
(maximal runs of one tool; consecutive slots of a phase use different tools),
and each task gets a key ``(phase descending, slot, depth)`` that orders the
sequence; an early task must have a neighbour of smaller key. The person's
tool changes are the slots minus one, less the phase boundaries where the last
tool of a phase is the first of the next one (a phase where the person has
nothing passes the tool on). A phase has at most as many slots as tasks that
may fall in it, and at most as many as the runs of any plan at least as good
as the greedy policy's, so the slot count never cuts off an optimum. The
model is exact both ways (docs/exact.md has the argument): every solution is
a valid sequence whose reward is at least the objective, and every valid
plan is a solution with the objective equal to its reward. CP-SAT's
core-based search proves it optimal in seconds up to 100 components.

Stage 2 (makespan): a scheduling model with optional intervals per operator,
the level rule on start and end times (per-level latest ends; an early task
needs one neighbour ended), the person's tool runs as ordered time windows,
and the reward held at the stage-1 value or better. It is warm-started from
stage 1's sequence scheduled as early as possible.

Every returned plan is replayed through the simulator (``Episode.resolve``
for rewards and tool changes) and checked with ``plan.validate_plan``.
Explicit-precedence products use the same models with a single phase and the
precedence as key (stage 1) and start/end (stage 2) constraints.

Rewards and durations are made integers by the smallest factor of the form
``a·10^k`` that makes them exact; when none up to 10^6 does (α values from
unequal pillar weights, nominal times), they are rounded at 10^-6 and the reported bound
includes the rounding slack.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from ortools.sat.python import cp_model

from .cell import COBOT, HUMAN, Attempt, Cell
from .plan import Plan, make_plan, validate_plan
from .policies import make_policy
from .product import Eligibility

__all__ = ["ExactResult", "solve", "optimal_lists", "STATUSES"]

STATUSES = ("OPTIMAL", "FEASIBLE", "INFEASIBLE", "UNKNOWN")
STAGE1_SHARE = 0.5
"""Share of the time limit stage 1 may use; what it leaves goes to stage 2."""


@dataclass
class ExactResult:
    """What :func:`solve` found.

    ``status`` is ``OPTIMAL`` when the reward is proven best *and* the makespan
    proven least among the plans of that reward; ``FEASIBLE`` otherwise (see
    ``reward_status`` and ``makespan_status`` for each stage). ``bound`` is an
    upper bound on the reward of any valid plan, ``gap`` = (bound − reward) / |bound|.
    """

    status: str
    reward: float
    bound: float
    makespan: float
    makespan_bound: float | None
    gap: float
    wall_seconds: float
    plan: Plan
    attempts: list[Attempt]
    reward_status: str = "UNKNOWN"
    makespan_status: str = "UNKNOWN"
    stats: dict = field(default_factory=dict)


# ---------------------------------------------------------------- the problem
def _integer_scale(values) -> tuple[int, bool]:
    """The smallest factor a·10^k (a in 1, 2, 4, 5, 8; k <= 6) making every value an integer
    (up to float noise), and True; else 10^6 and False (the values are then rounded)."""
    for s in sorted({a * 10 ** k for a in (1, 2, 4, 5, 8) for k in range(7)}):
        if all(abs(v * s - round(v * s)) <= 1e-6 + 1e-13 * abs(v * s) for v in values):
            return s, True
    return 10 ** 6, False


class _Problem:
    """The cell's facts the models need, taken from the Cell's precomputed arrays."""

    def __init__(self, cell: Cell):
        p = cell.product
        n = self.n = p.n
        self.cell = cell
        self.prec = p.uses_precedence
        self.nbrs = [sorted(p.index(nb) for nb in p.graph.neighbors(c.id)) for c in p.components]
        self.preds = [sorted({p.index(q) for q in c.predecessors}) for c in p.components]
        self.level = [1] * n if self.prec else list(p.levels)
        self.top = max(self.level)
        self.can = [[bool(cell.completes[op][i]) for i in range(n)] for op in (HUMAN, COBOT)]
        self.both = [self.can[0][i] and self.can[1][i] for i in range(n)]
        self.dur = [[cell.nominal_duration(op, i) for i in range(n)] for op in (HUMAN, COBOT)]
        # a completed attempt's reward less the tool-change term (as Episode.resolve computes it)
        self.r = [[cell.completed_reward(op, i, self.dur[op][i]) if self.can[op][i] else None
                   for i in range(n)] for op in (HUMAN, COBOT)]
        self.tool = list(cell.tool)
        self.ntools = max(self.tool) + 1
        self.alpha_tool = cell.alphas.tool
        # durations as integers (the scheduling model's time step is 1 / TS)
        self.TS, self.t_exact = _integer_scale([d for row in self.dur for d in row])
        self.pd = [[max(1, round(self.dur[op][i] * self.TS)) for i in range(n)] for op in (HUMAN, COBOT)]
        # the cycle's cost per time step (SPEC §2.6, rewards.cycle_cost): 0 under objective thesis
        self.c_step = cell.cycle_cost(1.0) / self.TS
        values = [v for row in self.r for v in row if v is not None] + [self.alpha_tool, self.c_step]
        self.S, self.exact = _integer_scale(values)
        self.ri = [[round(v * self.S) if v is not None else None for v in row] for row in self.r]
        self.ai = round(self.alpha_tool * self.S)
        self.ci = round(self.c_step * self.S)
        self.err_c = abs(self.c_step * self.S - self.ci) / self.S   # per time step of makespan
        # Algorithm 2: tasks whose openness lets the cobot work
        self.starter = [bool(cell.cobot_starter >> i & 1) for i in range(n)]
        err = sum(max(abs(v * self.S - round(v * self.S)) for v in (self.r[0][i], self.r[1][i]) if v is not None)
                  for i in range(n))
        self.err_tasks = err / self.S          # rounding error of the assignment part, at most
        self.err_tool = abs(self.alpha_tool * self.S - self.ai) / self.S
        self.best_free_i = sum(max(v for v in (self.ri[0][i], self.ri[1][i]) if v is not None) for i in range(n))
        # which tasks may be early: connected, through their own level, to a node with a neighbour one level up
        self.early_ok = [False] * n
        self.supp = [[] for _ in range(n)]
        if not self.prec:
            lv = self.level
            for l in range(1, self.top):
                roots = [i for i in range(n) if lv[i] == l and any(lv[j] == l + 1 for j in self.nbrs[i])]
                seen, stack = set(roots), list(roots)
                while stack:
                    i = stack.pop()
                    for j in self.nbrs[i]:
                        if lv[j] == l and j not in seen:
                            seen.add(j)
                            stack.append(j)
                for i in seen:
                    self.early_ok[i] = True
            for i in range(n):
                if self.early_ok[i]:
                    self.supp[i] = [j for j in self.nbrs[i]
                                    if lv[j] == lv[i] + 1 or (lv[j] == lv[i] and self.early_ok[j])]

    def phases_of(self, i: int) -> list[int]:
        return [self.level[i]] + ([self.level[i] + 1] if self.early_ok[i] else [])

    def mode_supporters(self) -> dict[int, list[int]]:
        """For each task the cobot may complete that is not a starter itself, the starters that
        can be eligible at the same instant (levels within one; under precedence, neither an
        ancestor of the other): the cobot may start it only while one of them is open."""
        n = self.n
        anc = [0] * n
        if self.prec:
            order = list(range(n))
            changed = True
            while changed:       # transitive closure of the (acyclic) precedence
                changed = False
                for i in order:
                    m = anc[i]
                    for j in self.preds[i]:
                        m |= (1 << j) | anc[j]
                    if m != anc[i]:
                        anc[i], changed = m, True
        out = {}
        for i in range(n):
            if not self.can[1][i] or self.starter[i]:
                continue
            if self.prec:
                js = [j for j in range(n) if self.starter[j] and j != i
                      and not (anc[i] >> j & 1) and not (anc[j] >> i & 1)]
            else:
                js = [j for j in range(n) if self.starter[j] and j != i and abs(self.level[j] - self.level[i]) <= 1]
            out[i] = js
        return out

    def eligible_from(self, end: dict) -> dict[int, float]:
        """Each starter's earliest instant of eligibility given every task's end (SPEC §1.2/§1.3)."""
        out = {}
        for j in range(self.n):
            if not self.starter[j]:
                continue
            if self.prec:
                out[j] = max((end[k] for k in self.preds[j]), default=0)
                continue
            l = self.level[j]
            a = max((end[k] for k in range(self.n) if self.level[k] >= l + 2), default=0)
            if l + 1 <= self.top:
                b = min([max(end[k] for k in range(self.n) if self.level[k] == l + 1)]
                        + [end[k] for k in self.nbrs[j] if self.level[k] in (l, l + 1)])
            else:
                b = 0
            out[j] = max(a, b)
        return out


# ---------------------------------------------------------------- sequences
def _phases(P: _Problem, seq) -> dict[int, int]:
    """Check that ``seq`` [(task, operator)] is a valid one-at-a-time order; the phase of each task."""
    el = Eligibility(P.cell.product)
    phase = {}
    for i, op in seq:
        if not P.can[op][i]:
            raise AssertionError(f"operator {op} cannot complete task {i}")
        if not el.mask & (1 << i):
            raise AssertionError(f"task {i} is not eligible at its turn")
        phase[i] = 1 if P.prec else el.level
        el.remove(i)
    if not el.done or len(seq) != P.n:
        raise AssertionError("the sequence does not remove every component once")
    return phase


def _changes(P: _Problem, seq) -> int:
    last, ch = None, 0
    for i, op in seq:
        if op == HUMAN:
            if last is not None and P.tool[i] != last:
                ch += 1
            last = P.tool[i]
    return ch


def _scaled_reward(P: _Problem, seq) -> int:
    return sum(P.ri[op][i] for i, op in seq) - P.ai * _changes(P, seq)


def _greedy_sequence(cell: Cell):
    ep = cell.run(make_policy("greedy", cell))
    done = sorted((a for a in ep.attempts if a.completed), key=lambda a: (a.start, a.operator))
    return [(a.task, a.operator) for a in done], ep.total_reward


def _runs_cap(P: _Problem, lower_scaled: int) -> int:
    """Most person runs a plan of scaled reward >= lower_scaled can have."""
    person_tasks = max(1, sum(P.can[0]))   # never more runs than the person has tasks
    if P.ai <= 0:
        return person_tasks
    return min(person_tasks, max(1, int(math.floor((P.best_free_i - lower_scaled) / P.ai + 1e-9)) + 1))


def _list_schedule(P: _Problem, seq, dur):
    """Start times for a valid sequence: each operator in sequence order, each task as early as
    it is eligible given the tasks before it in the sequence. Returns (start, end) dicts."""
    free = [0, 0]
    start, end = {}, {}
    bylevel: dict[int, list[int]] = {}
    for i in range(P.n):
        bylevel.setdefault(P.level[i], []).append(i)
    before = set()
    for i, op in seq:
        l = P.level[i]
        if P.prec:
            t = max((end[j] for j in P.preds[i]), default=0)
        else:
            t_hi = max((end[j] for lv, js in bylevel.items() if lv >= l + 2 for j in js), default=0)
            up = bylevel.get(l + 1, [])
            opts = []
            if all(j in before for j in up):
                opts.append(max((end[j] for j in up), default=0))
            nb = [end[j] for j in P.nbrs[i] if j in before]
            if nb:
                opts.append(min(nb))
            if not opts:
                raise AssertionError(f"task {i} has no way to become eligible")
            t = max(t_hi, min(opts))
        s = max(free[op], t)
        start[i], end[i] = s, s + dur[op][i]
        free[op] = end[i]
        before.add(i)
    return start, end


# ---------------------------------------------------------------- stage 1: the reward
class _RewardModel:
    """Phase / slot / key model of the best sequence (module docstring)."""

    def __init__(self, P: _Problem, runs_cap: int):
        self.P = P
        n, top = P.n, P.top
        m = self.m = cp_model.CpModel()
        self.inph = {q: [] for q in range(1, top + 2)}
        for i in range(n):
            for q in P.phases_of(i):
                self.inph[q].append(i)
        self.x = [m.NewBoolVar(f"x{i}") if P.both[i] else m.NewConstant(1 if P.can[0][i] else 0)
                  for i in range(n)]
        self.e = [m.NewBoolVar(f"e{i}") if P.early_ok[i] else m.NewConstant(0) for i in range(n)]
        x, e = self.x, self.e
        tools_on = P.ai > 0
        self.Kq = {}
        for q in range(1, top + 1):
            cap = sum(1 for i in self.inph[q] if P.can[0][i])
            self.Kq[q] = min(cap, runs_cap) if tools_on else min(cap, 1)
        Kq = self.Kq
        self.Kmax = Kmax = max(1, max(Kq.values()))
        # person task i in phase q, slot k
        z = self.z = {}
        for i in range(n):
            if not P.can[0][i]:
                continue
            l = P.level[i]
            for q in P.phases_of(i):
                for k in range(Kq[q]):
                    z[i, q, k] = m.NewBoolVar(f"z{i}_{q}_{k}")
            on = [z[i, l, k] for k in range(Kq[l])]
            early = [z[i, l + 1, k] for k in range(Kq.get(l + 1, 0)) if (i, l + 1, k) in z]
            m.Add(sum(on) + sum(early) == x[i])
            if P.early_ok[i]:
                m.Add(sum(early) <= e[i])
                m.Add(sum(on) <= 1 - e[i])
        T = P.ntools
        b = self.b = {}
        u = self.u = {}
        self.tools_q = {}
        for q in range(1, top + 1):
            tq = sorted({P.tool[i] for i in self.inph[q] if P.can[0][i]})
            self.tools_q[q] = tq
            for k in range(Kq[q]):
                u[q, k] = m.NewBoolVar(f"u{q}_{k}")
                members = [z[i, q, k] for i in self.inph[q] if (i, q, k) in z]
                m.Add(u[q, k] <= sum(members))
                if k > 0:
                    m.AddImplication(u[q, k], u[q, k - 1])
                if not tools_on:
                    for v in members:
                        m.AddImplication(v, u[q, k])
                    continue
                for t in tq:
                    b[q, k, t] = m.NewBoolVar(f"b{q}_{k}_{t}")
                m.Add(sum(b[q, k, t] for t in tq) == u[q, k])
                for i in self.inph[q]:
                    if (i, q, k) in z:
                        m.AddImplication(z[i, q, k], b[q, k, P.tool[i]])
                if k > 0:
                    for t in tq:
                        m.AddBoolOr([b[q, k, t].Not(), b[q, k - 1, t].Not()])
        # first and last person tool of each phase; a phase without person tasks passes one on
        F, G, w = self.F, self.G, self.w = {}, {}, {}
        self.U = {}
        if tools_on:
            for q in range(1, top + 1):
                for t in range(T):
                    F[q, t] = m.NewBoolVar(f"F{q}_{t}")
                    G[q, t] = m.NewBoolVar(f"G{q}_{t}")
                m.AddExactlyOne([F[q, t] for t in range(T)])
                m.AddExactlyOne([G[q, t] for t in range(T)])
                if Kq[q] == 0:
                    for t in range(T):
                        m.Add(F[q, t] == G[q, t])
                    continue
                ne = u[q, 0]
                for t in range(T):
                    if (q, 0, t) in b:
                        m.Add(F[q, t] == b[q, 0, t]).OnlyEnforceIf(ne)
                    else:
                        m.Add(F[q, t] == 0).OnlyEnforceIf(ne)
                    m.Add(F[q, t] == G[q, t]).OnlyEnforceIf(ne.Not())
                    for k in range(Kq[q]):
                        if (q, k, t) in b:
                            if k + 1 < Kq[q]:
                                m.AddBoolOr([b[q, k, t].Not(), u[q, k + 1], G[q, t]])
                            else:
                                m.AddImplication(b[q, k, t], G[q, t])
                # redundant: every tool the person uses in the phase needs a slot of its own
                for t in self.tools_q[q]:
                    mem = [z[i, q, k] for i in self.inph[q] for k in range(Kq[q])
                           if (i, q, k) in z and P.tool[i] == t]
                    used = self.U[q, t] = m.NewBoolVar(f"U{q}_{t}")
                    m.AddBoolOr(mem).OnlyEnforceIf(used)
                    for v in mem:
                        m.AddImplication(v, used)
                m.Add(sum(u[q, k] for k in range(Kq[q])) >= sum(self.U[q, t] for t in self.tools_q[q]))
            for q in range(2, top + 1):
                for t in range(T):
                    w[q, t] = m.NewBoolVar(f"w{q}_{t}")
                    m.AddImplication(w[q, t], G[q, t])
                    m.AddImplication(w[q, t], F[q - 1, t])
            self.runs = (sum(u.values()) + sum((1 - u[q, 0]) if Kq[q] else 1 for q in range(1, top + 1))
                         - sum(w.values()))
        else:
            self.runs = 1
        # ordering keys
        need = set()
        for i in range(n):
            if P.early_ok[i]:
                need.add(i)
                need.update(P.supp[i])
            if P.prec:
                need.add(i)
                need.update(P.preds[i])
        D = 1
        for q in range(1, top + 1):
            D = max(D, 1 + sum(1 for i in self.inph[q]
                               if P.prec or (P.early_ok[i] and P.level[i] == q - 1)))
        self.D, self.W2, self.W1 = D, D, Kmax * D
        self.sig, self.dep, self.key = {}, {}, {}
        for i in sorted(need):
            sig = m.NewIntVar(0, Kmax - 1, f"sig{i}")
            dep = m.NewIntVar(0, D - 1, f"d{i}")
            if P.can[0][i]:
                m.Add(sig == sum(k * z[i, q, k] for q in P.phases_of(i) for k in range(Kq[q]))
                      ).OnlyEnforceIf(x[i])
            if not P.prec:
                m.Add(dep == 0).OnlyEnforceIf(e[i].Not())   # an on-time task can always go first
            self.sig[i], self.dep[i] = sig, dep
            self.key[i] = (top - P.level[i] - e[i]) * self.W1 + sig * self.W2 + dep
        key = self.key
        self.s = {}
        for i in range(n):
            if P.early_ok[i]:
                lits = []
                for j in P.supp[i]:
                    s = m.NewBoolVar(f"s{i}_{j}")
                    m.Add(key[j] + 1 <= key[i]).OnlyEnforceIf(s)
                    m.AddImplication(s, e[i])
                    self.s[i, j] = s
                    lits.append(s)
                m.AddBoolOr(lits).OnlyEnforceIf(e[i])
            for j in P.preds[i]:
                m.Add(key[j] + 1 <= key[i])
        self.value = sum(P.ri[0][i] * x[i] + P.ri[1][i] * (1 - x[i]) if P.both[i]
                         else (P.ri[0][i] if P.can[0][i] else P.ri[1][i]) for i in range(n))
        self.objective = self.value - P.ai * (self.runs - 1)
        m.Maximize(self.objective)

    # ------------------------------------------------------------ hint from a sequence
    def hint(self, seq) -> bool:
        """Warm start from a valid sequence; False (no hint) when it does not fit the slots."""
        P, m = self.P, self.m
        top = P.top
        phase = _phases(P, seq)
        op_of = {i: op for i, op in seq}
        slot, cur, last_tool = {}, {}, {}
        sigma = {}
        for i, op in seq:
            q = phase[i]
            if op == HUMAN:
                if q not in cur:
                    cur[q] = 0
                elif P.ai > 0 and P.tool[i] != last_tool[q]:
                    cur[q] += 1
                last_tool[q] = P.tool[i]
                if cur[q] >= self.Kq[q]:
                    return False
                slot[i] = cur[q]
            sigma[i] = slot[i] if op == HUMAN else cur.get(q, 0)
        depth, rank = {}, {}
        for i, op in seq:
            g = (phase[i], sigma[i])
            if P.prec or phase[i] != P.level[i]:
                rank[g] = rank.get(g, 0 if P.prec else 1)
                depth[i] = rank[g]
                rank[g] += 1
            else:
                depth[i] = 0
        vals = {}
        for i in range(P.n):
            if P.both[i]:
                vals[self.x[i]] = 1 if op_of[i] == HUMAN else 0
            if P.early_ok[i]:
                vals[self.e[i]] = phase[i] - P.level[i]
        for (i, q, k), v in self.z.items():
            vals[v] = int(op_of[i] == HUMAN and phase[i] == q and slot[i] == k)
        used = {}
        for q in range(1, top + 1):
            used[q] = [P.tool[i] for i, op in seq if op == HUMAN and phase[i] == q]
        slots_tools = {}
        for q in range(1, top + 1):
            st = []
            for i, op in seq:
                if op == HUMAN and phase[i] == q and (not st or slot[i] >= len(st)):
                    st.append(P.tool[i])
            slots_tools[q] = st
            for k in range(self.Kq[q]):
                vals[self.u[q, k]] = int(k < len(st))
                for t in self.tools_q[q]:
                    if (q, k, t) in self.b:
                        vals[self.b[q, k, t]] = int(k < len(st) and st[k] == t)
        for (q, t), v in self.U.items():
            vals[v] = int(t in used[q])
        if P.ai > 0:
            # first / last tools, virtual ones passed on through phases without person tasks
            first = {q: st[0] for q, st in slots_tools.items() if st}
            last = {q: st[-1] for q, st in slots_tools.items() if st}
            carry = next((first[q] for q in range(top, 0, -1) if q in first), 0)
            for q in range(top, 0, -1):
                if q in first:
                    fq, gq = first[q], last[q]
                    carry = gq
                else:
                    fq = gq = carry
                for t in range(P.ntools):
                    vals[self.F[q, t]] = int(t == fq)
                    vals[self.G[q, t]] = int(t == gq)
            for q in range(2, top + 1):
                for t in range(P.ntools):
                    vals[self.w[q, t]] = int(vals[self.G[q, t]] and vals[self.F[q - 1, t]])
        for i in self.key:
            vals[self.sig[i]] = sigma[i]
            vals[self.dep[i]] = depth[i]
        keyv = {i: (top - phase[i]) * self.W1 + sigma[i] * self.W2 + depth[i] for i in range(P.n)}
        pos = {i: k for k, (i, _) in enumerate(seq)}
        for (i, j), s in self.s.items():
            vals[s] = 0
        for i in range(P.n):
            if P.early_ok[i] and phase[i] != P.level[i]:
                j = min((j for j in P.supp[i] if pos[j] < pos[i]), key=lambda j: pos[j])
                assert keyv[j] < keyv[i]
                vals[self.s[i, j]] = 1
        for v, val in vals.items():
            m.AddHint(v, val)
        return True

    # ------------------------------------------------------------ reading a solution
    def sequence(self, solver: cp_model.CpSolver):
        P = self.P
        items = []
        for i in range(P.n):
            xi = solver.Value(self.x[i]) if P.both[i] else int(P.can[0][i])
            op = HUMAN if xi else COBOT
            if i in self.key:
                k = solver.Value(self.key[i])
            else:
                ph = P.level[i] + (solver.Value(self.e[i]) if P.early_ok[i] else 0)
                sig = 0
                if xi:
                    sig = next(k for q in P.phases_of(i) for k in range(self.Kq[q])
                               if solver.Value(self.z[i, q, k]))
                k = (P.top - ph) * self.W1 + sig * self.W2
            items.append((k, i, op))
        items.sort()
        return [(i, op) for _, i, op in items]


# ---------------------------------------------------------------- stage 2: the makespan
class _TimeModel:
    """Start times, no overlap, eligibility in time, the person's tool runs as time windows."""

    def __init__(self, P: _Problem, horizon: int, runs_cap: int, best_scaled: int | None = None,
                 reward_ub: int | None = None):
        """``best_scaled`` given: least makespan among plans of at least that (scaled) reward.
        None: the weighted objective ``W·(reward − ci·makespan) − makespan``, W = horizon + 1,
        that is the best reward less the cycle's cost and, among those, the least makespan;
        ``reward_ub`` (a bound on the reward part, from stage 1) is added as a cut."""
        self.P = P
        n = P.n
        m = self.m = cp_model.CpModel()
        H = self.H = horizon
        self.pd = pd = P.pd
        self.x = x = [m.NewBoolVar(f"x{i}") if P.both[i] else m.NewConstant(1 if P.can[0][i] else 0)
                      for i in range(n)]
        self.S = S = [m.NewIntVar(0, H, f"S{i}") for i in range(n)]
        self.E = E = [m.NewIntVar(0, H, f"E{i}") for i in range(n)]
        ivs = [[], []]
        for i in range(n):
            for op in (HUMAN, COBOT):
                if not P.can[op][i]:
                    continue
                if P.both[i]:
                    lit = x[i] if op == HUMAN else x[i].Not()
                    ivs[op].append(m.NewOptionalIntervalVar(S[i], pd[op][i], E[i], lit, f"I{op}_{i}"))
                else:
                    ivs[op].append(m.NewIntervalVar(S[i], pd[op][i], E[i], f"I{op}_{i}"))
        m.AddNoOverlap(ivs[0])
        m.AddNoOverlap(ivs[1])
        self.e, self.s = {}, {}
        self.ME, self.SM = {}, {}
        if P.prec:
            for i in range(n):
                for j in P.preds[i]:
                    m.Add(S[i] >= E[j])
        else:
            top = P.top
            for l in range(1, top + 1):
                self.ME[l] = m.NewIntVar(0, H, f"ME{l}")
                m.AddMaxEquality(self.ME[l], [E[j] for j in range(n) if P.level[j] == l])
            for l in range(top, 0, -1):
                v = m.NewIntVar(0, H, f"SM{l}")
                m.AddMaxEquality(v, [self.ME[l]] + ([self.SM[l + 1]] if l < top else []))
                self.SM[l] = v
            for i in range(n):
                l = P.level[i]
                if l + 2 <= top:
                    m.Add(S[i] >= self.SM[l + 2])
                if l + 1 > top:
                    continue
                if not P.early_ok[i]:
                    m.Add(S[i] >= self.ME[l + 1])
                    continue
                e = self.e[i] = m.NewBoolVar(f"e{i}")
                m.Add(S[i] >= self.ME[l + 1]).OnlyEnforceIf(e.Not())
                lits = []
                for j in P.supp[i]:
                    s = self.s[i, j] = m.NewBoolVar(f"s{i}_{j}")
                    m.Add(S[i] >= E[j]).OnlyEnforceIf(s)
                    m.AddImplication(s, e)
                    lits.append(s)
                m.AddBoolOr(lits).OnlyEnforceIf(e)
        # the cobot's mode (Algorithm 2): it starts a task that is not a starter only while some
        # starter is eligible and not yet started (one the person starts at that instant counts)
        self.EL, self.y = {}, {}
        sup = self.supporters = P.mode_supporters()
        for j in sorted({j for js in sup.values() for j in js}):
            if P.prec:
                parts = [E[k] for k in P.preds[j]]
            else:
                l = P.level[j]
                parts = [self.SM[l + 2]] if l + 2 <= P.top else []
                if l + 1 <= P.top:
                    b = m.NewIntVar(0, H, f"EB{j}")
                    m.AddMinEquality(b, [self.ME[l + 1]] + [E[k] for k in P.nbrs[j] if P.level[k] in (l, l + 1)])
                    parts.append(b)
            if parts:
                v = m.NewIntVar(0, H, f"EL{j}")
                m.AddMaxEquality(v, parts)
            else:
                v = m.NewConstant(0)
            self.EL[j] = v
        for i, js in sup.items():
            lit = x[i].Not() if P.both[i] else None
            ys = []
            for j in js:
                y = self.y[i, j] = m.NewBoolVar(f"y{i}_{j}")
                m.Add(S[j] >= S[i]).OnlyEnforceIf(y)
                m.Add(self.EL[j] <= S[i]).OnlyEnforceIf(y)
                if lit is not None:
                    m.AddImplication(y, lit)
                ys.append(y)
            if not ys:
                if lit is None:
                    m.Add(S[i] < 0)          # the cobot can never start it: no plan obeys the rule
                else:
                    m.Add(x[i] == 1)
            elif lit is None:
                m.AddBoolOr(ys)
            else:
                m.AddBoolOr(ys).OnlyEnforceIf(lit)
        # the person's tool runs: ordered time windows, one tool each
        self.z = {}
        R = self.R = runs_cap if P.ai > 0 else 0
        if R:
            T = P.ntools
            self.A = A = [m.NewIntVar(0, H, f"A{k}") for k in range(R)]
            self.B = B = [m.NewIntVar(0, H, f"B{k}") for k in range(R)]
            self.u = u = [m.NewBoolVar(f"u{k}") for k in range(R)]
            self.b = b = [[m.NewBoolVar(f"b{k}_{t}") for t in range(T)] for k in range(R)]
            m.Add(u[0] == 1)
            for k in range(R):
                m.Add(A[k] <= B[k])
                m.Add(sum(b[k]) == u[k])
                if k:
                    m.Add(A[k] >= B[k - 1])
                    m.AddImplication(u[k], u[k - 1])
                    for t in range(T):
                        m.AddBoolOr([b[k][t].Not(), b[k - 1][t].Not()])
            for i in range(n):
                if not P.can[0][i]:
                    continue
                zs = []
                for k in range(R):
                    v = self.z[i, k] = m.NewBoolVar(f"z{i}_{k}")
                    m.AddImplication(v, b[k][P.tool[i]])
                    m.Add(S[i] >= A[k]).OnlyEnforceIf(v)
                    m.Add(E[i] <= B[k]).OnlyEnforceIf(v)
                    zs.append(v)
                m.Add(sum(zs) == x[i])
            changes = sum(u) - 1
        else:
            changes = 0
        value = sum(P.ri[0][i] * x[i] + P.ri[1][i] * (1 - x[i]) if P.both[i]
                    else (P.ri[0][i] if P.can[0][i] else P.ri[1][i]) for i in range(n))
        self.value = value - P.ai * changes
        self.M = M = m.NewIntVar(0, H, "makespan")
        m.AddMaxEquality(M, E)
        for op in (HUMAN, COBOT):   # redundant: each operator's load
            load = []
            for i in range(n):
                if P.can[op][i]:
                    load.append(pd[op][i] * (x[i] if op == HUMAN else 1 - x[i]) if P.both[i] else pd[op][i])
            if load:
                m.Add(M >= sum(load))
        if not P.prec:
            # redundant: levels >= l are all over before any task of level <= l - 2 starts
            def load(op, keep):
                return sum((pd[op][i] * (x[i] if op == HUMAN else 1 - x[i]) if P.both[i] else pd[op][i])
                           for i in range(n) if P.can[op][i] and keep(P.level[i]))
            for l in range(3, P.top + 1):
                for op in (HUMAN, COBOT):
                    m.Add(self.SM[l] >= load(op, lambda lv: lv >= l))
                    m.Add(M >= self.SM[l] + load(op, lambda lv: lv <= l - 2))
        self.W = H + 1
        if best_scaled is not None:
            m.Add(self.value >= best_scaled)
            m.Minimize(M)
        else:
            if reward_ub is not None:
                m.Add(self.value <= reward_ub)
            m.Maximize(self.W * (self.value - P.ci * M) - M)

    def hint(self, seq, start: dict | None = None) -> None:
        """Warm start from a sequence, scheduled as given (``start``, in time steps) or as early
        as possible (which may break the cobot's mode rule: CP-SAT then repairs the hint)."""
        P, m = self.P, self.m
        if start is None:
            start, end = _list_schedule(P, seq, self.pd)
        else:
            op_of = dict(seq)
            end = {i: start[i] + self.pd[op_of[i]][i] for i in start}
        op_of = dict(seq)
        vals = {}
        for i in range(P.n):
            vals[self.S[i]] = start[i]
            vals[self.E[i]] = end[i]
            if P.both[i]:
                vals[self.x[i]] = int(op_of[i] == HUMAN)
        if not P.prec:
            for l, v in self.ME.items():
                vals[v] = max(end[j] for j in range(P.n) if P.level[j] == l)
            for l, v in self.SM.items():
                vals[v] = max(end[j] for j in range(P.n) if P.level[j] >= l)
            for i, e in self.e.items():
                l = P.level[i]
                on_time = start[i] >= vals[self.ME[l + 1]]
                vals[e] = int(not on_time)
                chosen = None
                if not on_time:
                    chosen = min((j for j in P.supp[i] if end[j] <= start[i]), key=lambda j: end[j])
                for j in P.supp[i]:
                    vals[self.s[i, j]] = int(j == chosen)
        if self.R:
            person = sorted((i for i, op in seq if op == HUMAN), key=lambda i: start[i])
            runs = []
            for i in person:
                if runs and P.tool[runs[-1][-1]] == P.tool[i]:
                    runs[-1].append(i)
                else:
                    runs.append([i])
            if len(runs) > self.R:
                return
            last_b = 0
            for k in range(self.R):
                if k < len(runs):
                    a, bb = start[runs[k][0]], end[runs[k][-1]]
                    last_b = bb
                    tool = P.tool[runs[k][0]]
                else:
                    a = bb = last_b
                    tool = None
                vals[self.A[k]], vals[self.B[k]] = a, bb
                vals[self.u[k]] = int(k < len(runs) or k == 0)
                for t in range(P.ntools):
                    vals[self.b[k][t]] = int(t == tool) if (k < len(runs) or k) else int(t == 0)
            member = {i: k for k, run in enumerate(runs) for i in run}
            for (i, k), v in self.z.items():
                vals[v] = int(member.get(i) == k)
        vals[self.M] = max(end.values())
        el = P.eligible_from(end)
        for j, v in self.EL.items():
            vals[v] = el[j]
        op_of = dict(seq)
        for i, js in self.supporters.items():
            chosen = None
            if op_of[i] == COBOT:
                chosen = next((j for j in js if el[j] <= start[i] <= start[j]), None)
            for j in js:
                vals[self.y[i, j]] = int(j == chosen)
        for v, val in vals.items():
            m.AddHint(v, val)

    def schedule(self, solver: cp_model.CpSolver) -> dict[int, int]:
        """Each task's start, in time steps."""
        return {i: solver.Value(self.S[i]) for i in range(self.P.n)}

    def sequence(self, solver: cp_model.CpSolver):
        P = self.P
        items = []
        for i in range(P.n):
            xi = solver.Value(self.x[i]) if P.both[i] else int(P.can[0][i])
            items.append((solver.Value(self.S[i]), 0 if xi else 1, i))
        items.sort()
        return [(i, HUMAN if o == 0 else COBOT) for _, o, i in items]


# ---------------------------------------------------------------- solving
def _solver(time_limit: float, workers: int, seed: int, stage: int) -> cp_model.CpSolver:
    """CP-SAT with the portfolio each stage proves best with (docs/exact.md has the measurements):
    stage 1 the core-based search (its objective is a sum of Boolean terms), stage 2 the LP
    with the full linearisation."""
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.max_time_in_seconds = max(0.001, float(time_limit))
    prm.num_workers = workers
    prm.random_seed = seed
    first = ["core", "max_lp"] if stage == 1 else ["max_lp", "default_lp"]
    if workers == 1:
        if stage == 1:
            prm.optimize_with_core = True
        else:
            prm.linearization_level = 2
    else:
        others = ["default_lp", "quick_restart", "reduced_costs", "pseudo_costs", "lb_tree_search",
                  "probing", "fixed", "core", "max_lp", "no_lp", "quick_restart_no_lp"]
        names = first + [o for o in others if o not in first]
        prm.subsolvers.extend(names[:workers])
    return solver


def _check(cell: Cell) -> None:
    s = cell.settings
    problems = []
    if s.outcome_model != "crisp":
        problems.append(f"outcome model {s.outcome_model!r} (needs 'crisp')")
    if s.variable_times:
        problems.append("variable times on")
    if s.failures:
        problems.append("cobot failures on")
    if problems:
        raise ValueError("the exact planner solves the deterministic crisp model only; these settings have "
                         + ", ".join(problems))
    if cell.alphas.tool < 0:
        raise ValueError(f"the exact planner needs alpha_tool >= 0, got {cell.alphas.tool}")
    if cell.alphas.c < 0:
        raise ValueError(f"the exact planner needs alpha_c >= 0, got {cell.alphas.c}")


def _replay(cell: Cell, seq, start: dict, dur) -> list[Attempt]:
    """The attempts of a schedule, through the simulator (rewards and tool changes from
    Episode.resolve); raises AssertionError when a start breaks eligibility or the cobot's mode."""
    ep = cell.episode()
    events = []
    for i, op in seq:
        s, e = start[i], start[i] + dur[op][i]
        events.append((s, 1, op, i, e))
        events.append((e, 0, op, i, e))
    events.sort(key=lambda ev: (ev[0], ev[1], ev[2]))
    out, pending = [], {}
    for t, kind, op, i, e in events:
        ep.time = t
        if kind == 1:
            if not ep.open_mask(op) & (1 << i) or ep.current[op] is not None:
                raise AssertionError(f"task {cell.task_id(i)} cannot start at {t}")
            if op == COBOT and not ep.cobot_collaborative():
                raise AssertionError(f"the cobot is inactive at {t}: task {cell.task_id(i)} cannot start")
            att = ep.resolve(op, i, True, "done", t, e, "optimal")
            ep.begin(att)
            pending[i] = att
            out.append(att)
        else:
            ep.finish(op, pending.pop(i))
    if not ep.done:
        raise AssertionError("the schedule leaves components")
    return out


def _play_orders(cell: Cell, seq) -> list[Attempt] | None:
    """Each operator's tasks of ``seq`` in that order, through the simulator: a free operator
    starts its next task as soon as the cell lets it (eligible, open, the cobot in
    collaborative mode), else waits. None when the cell would stall."""
    lists = {op: [i for i, o in seq if o == op] for op in (HUMAN, COBOT)}
    pos = [0, 0]

    def policy(ep, op, cands):
        if pos[op] < len(lists[op]) and lists[op][pos[op]] in cands:
            pos[op] += 1
            return lists[op][pos[op] - 1], "optimal"
        return None

    ep = cell.episode()
    ep.offer(policy)
    while not ep.done:
        if ep.advance() is None:
            return None
        ep.offer(policy)
    if not all(a.completed for a in ep.attempts):
        return None
    return ep.attempts


def _value(cell: Cell, attempts) -> float:
    """The episode reward of the run's objective (SPEC §2.6) of completed attempts."""
    return sum(a.reward for a in attempts) - cell.cycle_cost(max((a.end for a in attempts), default=0.0))


def _real_starts(P: _Problem, seq, start: dict[int, int]) -> dict[int, float]:
    """Starts in time steps as real times, each equal to the real (float) end of any attempt
    that ends at that step, so that a finish and a start at one instant stay in that order."""
    op_of = dict(seq)
    ends: dict[int, float] = {}
    out = {}
    for i in sorted(start, key=lambda i: start[i]):
        t = ends.get(start[i], start[i] / P.TS)
        out[i] = t
        e_step = start[i] + P.pd[op_of[i]][i]
        ends[e_step] = max(ends.get(e_step, -math.inf), t + P.dur[op_of[i]][i])
    return out


def _steps(P: _Problem, attempts) -> tuple[list, dict[int, int]]:
    """A plan's sequence and its starts in time steps."""
    seq = [(a.task, a.operator) for a in sorted(attempts, key=lambda a: (a.start, a.operator))]
    return seq, {a.task: round(a.start * P.TS) for a in attempts}


def solve(cell: Cell, time_limit: float = 20.0, workers: int = 2, seed: int = 0,
          warm_start=()) -> ExactResult:
    """The plan of highest episode reward under the run's objective and, among those, of least makespan.

    Every plan obeys the cobot's mode rule (SPEC §2.6, §3). Objective ``thesis`` (α_c = 0):
    stage 1 proves the best reward of the plans without the mode rule (a bound), stage 2 the
    least makespan at that reward with the rule; when the rule makes that reward unreachable,
    a weighted scheduling model finds the best reward with the rule. Objective ``cycle``:
    stage 1 the same bound on the attempts' rewards, then one scheduling model maximises
    the reward less α_c · makespan_u (and, at equal value, the least makespan).
    ``time_limit`` (seconds) is for the whole call: stage 1 may use half of it, the
    scheduling model the rest. ``workers`` and ``seed`` go to CP-SAT. The plan is replayed
    through the simulator and checked with ``validate_plan``; when a stage finds nothing in
    time the best plan known so far (at worst the greedy policy's) is returned as FEASIBLE.
    ``warm_start``: further plans known to be playable on ``cell`` (each a list of its
    :class:`Attempt` objects, as an episode's, e.g. the trained agents' plan): each one that
    completes every attempt joins the greedy plan among the known plans, so the result is never
    worse than the best of them, and the best one hints the scheduling model.
    Raises ValueError for settings other than the deterministic crisp model (fuzzy outcomes,
    variable times, failures) and for a negative ``α_tool`` or ``α_c``.
    """
    t0 = time.perf_counter()
    _check(cell)
    if workers < 1:
        raise ValueError("workers must be at least 1")
    P = _Problem(cell)
    stats: dict = {}
    cycle = P.ci > 0

    def left() -> float:
        return time_limit - (time.perf_counter() - t0)

    greedy_ep = cell.run(make_policy("greedy", cell))
    greedy_seq = [(a.task, a.operator) for a in sorted((a for a in greedy_ep.attempts if a.completed),
                                                       key=lambda a: (a.start, a.operator))]
    _phases(P, greedy_seq)
    stats["greedy_reward"] = greedy_ep.total_reward
    g_scaled = _scaled_reward(P, greedy_seq)
    # plans known to obey every rule, best first: (value, attempts)
    known = []
    if all(a.completed for a in greedy_ep.attempts):
        known.append((greedy_ep.total_reward, [a._replace(decided_by="optimal") for a in greedy_ep.attempts]))
    for attempts in warm_start:
        attempts = list(attempts)
        if attempts and all(a.completed for a in attempts) and len(attempts) == cell.n:
            known.append((_value(cell, attempts), [a._replace(decided_by="optimal") for a in attempts]))
    stats["warm_starts"] = len(known)

    # ---- stage 1: the attempts' reward, without the mode rule (a bound)
    t1 = time.perf_counter()
    rm = _RewardModel(P, _runs_cap(P, g_scaled))
    rm.m.Add(rm.objective >= g_scaled)
    stats["hinted"] = rm.hint(greedy_seq)
    solver = _solver(left() * STAGE1_SHARE, workers, seed, stage=1)
    st = solver.Solve(rm.m) if left() > 0 else cp_model.UNKNOWN
    stats["stage1_seconds"] = time.perf_counter() - t1
    stats["stage1_status"] = stage1_status = solver.StatusName(st)
    if st in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        seq1 = rm.sequence(solver)
        _phases(P, seq1)
        best1 = _scaled_reward(P, seq1)
        bound1 = solver.BestObjectiveBound()
        if st == cp_model.OPTIMAL and best1 != round(solver.ObjectiveValue()):
            # the model is exact: at its optimum its objective is the plan's reward
            raise AssertionError(f"stage 1 claims {solver.ObjectiveValue()}, its plan earns {best1}")
        played = _play_orders(cell, seq1)
        if played is not None:
            known.append((_value(cell, played), played))
    else:
        seq1, best1, bound1 = greedy_seq, g_scaled, P.best_free_i
    bound1 = int(math.floor(max(best1, min(bound1, P.best_free_i)) + 1e-9))
    stats["relaxed_reward_bound"] = bound1 / P.S
    known.sort(key=lambda k: (-k[0], max(a.end for a in k[1])))

    # ---- stage 2: scheduling with the mode rule
    t2 = time.perf_counter()
    H = max([sum(max(P.pd[op][i] for op in (HUMAN, COBOT) if P.can[op][i]) for i in range(P.n))]
            + [round(max(a.end for a in k[1]) * P.TS) for k in known])
    load_lb = -(-sum(min(P.pd[op][i] for op in (HUMAN, COBOT) if P.can[op][i]) for i in range(P.n)) // 2)
    m_status, weighted = "UNKNOWN", cycle
    sol = None                      # (sequence, starts in steps) of the scheduling model
    w_bound = None                  # bound on the scaled value from the weighted model
    ms_bound = None                 # proven least makespan (steps)
    # least makespan among the plans of the stage-1 reward, if the mode rule allows that reward
    # (objective thesis: the answer; objective cycle: the first candidate, value V0)
    tm = _TimeModel(P, H, _runs_cap(P, best1), best_scaled=best1)
    hint_att = next((k[1] for k in known if _scaled_reward(P, _steps(P, k[1])[0]) >= best1), None)
    tm.hint(*(_steps(P, hint_att) if hint_att else (seq1, None)))
    solver2 = _solver(left() * (STAGE1_SHARE if cycle else 1.0), workers, seed, stage=2)
    st2 = solver2.Solve(tm.m) if left() > 0 else cp_model.UNKNOWN
    m_status = solver2.StatusName(st2)
    if st2 in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        sol = (tm.sequence(solver2), tm.schedule(solver2))
        ms_bound = (round(solver2.ObjectiveValue()) if st2 == cp_model.OPTIMAL
                    else math.ceil(solver2.BestObjectiveBound() - 1e-9))
    elif st2 == cp_model.INFEASIBLE:
        weighted = True         # the mode rule cuts off the relaxed best reward
        stats["relaxed_reward_cut"] = True
    if cycle and st2 == cp_model.OPTIMAL and stage1_status == "OPTIMAL" and P.t_exact:
        # A plan better on the cycle objective than this one (reward at most the stage-1 best,
        # makespan M1) must be shorter: search only those, with the value at least V0.
        weighted = False
        M1 = ms_bound
        V0 = _scaled_reward(P, sol[0]) - P.ci * M1
        m_status = "OPTIMAL"
        w_bound = V0
        stats["shorter_than"] = M1 / P.TS
        if M1 - 1 >= load_lb and left() > 0:
            person_tasks = max(1, sum(P.can[0]))
            cap = person_tasks if P.ai <= 0 else min(person_tasks, max(1, int(math.floor(
                (P.best_free_i - P.ci * load_lb - V0) / P.ai + 1e-9)) + 1))
            t3 = _TimeModel(P, M1 - 1, cap, reward_ub=bound1)
            t3.m.Add(t3.value - P.ci * t3.M >= V0)
            solver3 = _solver(left(), workers, seed, stage=2)
            st3 = solver3.Solve(t3.m)
            stats["stage3_status"] = solver3.StatusName(st3)
            if st3 in (cp_model.OPTIMAL, cp_model.FEASIBLE):
                sol = (t3.sequence(solver3), t3.schedule(solver3))
            if st3 == cp_model.OPTIMAL:
                obj = round(solver3.ObjectiveValue())
                ms_bound = (-obj) % t3.W
                w_bound = (obj + ms_bound) // t3.W
            elif st3 == cp_model.FEASIBLE:
                m_status = "FEASIBLE"
                w_bound = max(V0, int(math.floor((solver3.BestObjectiveBound() + t3.H) / t3.W + 1e-9)))
                ms_bound = None
            elif st3 != cp_model.INFEASIBLE:
                m_status, w_bound, ms_bound = "UNKNOWN", None, None
    elif cycle:
        weighted = True
    if weighted:
        hint_att = known[0][1] if known else None
        v_hint = None
        if hint_att:
            hseq, hstart = _steps(P, hint_att)
            v_hint = _scaled_reward(P, hseq) - P.ci * round(max(a.end for a in hint_att) * P.TS)
        lower = v_hint if v_hint is not None else g_scaled - P.ci * H
        person_tasks = max(1, sum(P.can[0]))
        cap = person_tasks if P.ai <= 0 else min(person_tasks, max(1, int(math.floor(
            (P.best_free_i - P.ci * load_lb - lower) / P.ai + 1e-9)) + 1))
        tm = _TimeModel(P, H, cap, reward_ub=bound1)
        tm.hint(*((hseq, hstart) if hint_att else (seq1, None)))
        solver2 = _solver(left(), workers, seed, stage=2)
        st2 = solver2.Solve(tm.m) if left() > 0 else cp_model.UNKNOWN
        m_status = solver2.StatusName(st2)
        if st2 in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            sol = (tm.sequence(solver2), tm.schedule(solver2))
            W = tm.W
            w_bound = int(math.floor((solver2.BestObjectiveBound() + H) / W + 1e-9))
            if st2 == cp_model.OPTIMAL:
                obj = round(solver2.ObjectiveValue())
                ms_bound = (-obj) % W      # W·value − M with 0 <= M < W
        elif st2 == cp_model.INFEASIBLE:
            w_bound = -math.inf if not known else None
    stats["stage2_seconds"] = time.perf_counter() - t2
    stats["stage2_status"] = m_status
    stats["objective"] = cell.settings.objective

    # ---- the plan, through the simulator
    attempts = None
    if sol is not None:
        seq2, start2 = sol
        _phases(P, seq2)
        if P.t_exact:
            attempts = _replay(cell, seq2, _real_starts(P, seq2, start2), P.dur)
        else:
            attempts = _play_orders(cell, seq2)
        if attempts is not None:
            known.append((_value(cell, attempts), attempts))
    if not known:
        raise AssertionError("the exact planner found no plan that obeys the cobot's mode rule")
    known.sort(key=lambda k: (-k[0], max(a.end for a in k[1])))
    if attempts is None or _value(cell, attempts) < known[0][0] - 1e-9:
        attempts = known[0][1]
    plan = make_plan(cell, attempts, {"policy": "optimal", "time_limit": time_limit, "workers": workers,
                                      "seed": seed})
    problems = validate_plan(plan, cell.product)
    if problems:
        raise AssertionError(f"the exact planner built an invalid plan: {problems[:5]}")
    reward = plan.kpis["episode_reward"]
    makespan = plan.kpis["makespan"]
    slack = 0.0 if P.exact else P.err_tasks + P.err_tool * P.n + P.err_c * H
    # bounds on the objective's value, scaled: stage 1's reward bound less the least cycle cost,
    # and the scheduling model's own
    bounds = [bound1 - P.ci * load_lb]
    if w_bound is not None:
        bounds.append(w_bound)
    raw = min(bounds) / P.S
    bound = max(reward, raw + slack)
    if bound:
        gap = max(0.0, (bound - reward) / abs(bound))
    else:
        gap = 0.0 if reward >= bound else math.inf
    makespan_bound = ms_bound / P.TS if (ms_bound is not None and P.t_exact) else None
    if makespan_bound is not None and makespan < makespan_bound - 1e-6 * max(1.0, makespan) and not (cycle or weighted):
        raise AssertionError(f"stage 2 claims a least makespan of {makespan_bound}, its plan takes {makespan}")
    proven = raw - reward <= slack + 1e-9 * max(1.0, abs(reward))
    if cycle or weighted:
        reward_status = "OPTIMAL" if (m_status == "OPTIMAL" and proven and P.t_exact) else "FEASIBLE"
        makespan_status = reward_status
    else:
        reward_status = "OPTIMAL" if (stage1_status == "OPTIMAL" and proven) else "FEASIBLE"
        makespan_status = m_status
    m_ok = (makespan_status == "OPTIMAL" and makespan_bound is not None
            and makespan <= makespan_bound + 1e-6 * max(1.0, makespan))
    if makespan_status == "OPTIMAL" and not m_ok:
        makespan_status = "FEASIBLE"
    status = "OPTIMAL" if (reward_status == "OPTIMAL" and m_ok) else "FEASIBLE"
    stats.update(time_scale=P.TS, reward_scale=P.S, exact_scale=P.exact, weighted=weighted, rounding_slack=slack)
    stats["stage2_status"] = m_status
    return ExactResult(status=status, reward=reward, bound=bound, makespan=makespan,
                       makespan_bound=makespan_bound, gap=gap, wall_seconds=time.perf_counter() - t0,
                       plan=plan, attempts=attempts, reward_status=reward_status,
                       makespan_status=makespan_status, stats=stats)


def optimal_lists(result: ExactResult) -> dict[int, list[int]]:
    """Each operator's tasks (component indices) in start order: ``{HUMAN: [...], COBOT: [...]}``."""
    out = {HUMAN: [], COBOT: []}
    for a in sorted(result.attempts, key=lambda a: (a.start, a.operator)):
        out[a.operator].append(a.task)
    return out
