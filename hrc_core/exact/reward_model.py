"""Stage 1, the reward: the phase / slot / key model of the best sequence (the package's docstring
has the argument), its warm start and its size."""
from __future__ import annotations

from ortools.sat.python import cp_model

from ..cell import COBOT, HUMAN
from .problem import _Problem
from .sequences import _person_phases, _phases


def _reward_model_size(P: _Problem, runs_cap: int) -> int:
    """The task-in-slot literals :class:`_RewardModel` would create (its largest family), counted
    without building it."""
    cap = _person_phases(P)
    slots = {q: (min(c, runs_cap) if P.tool_change_scaled > 0 else min(c, 1)) for q, c in cap.items()}
    return sum(slots[q] for i in range(P.n) if P.completes[0][i] for q in P.phases_of(i))


class _RewardModel:
    """Phase / slot / key model of the best sequence (module docstring), one method per
    constraint family; the warm start is :func:`_hint_reward_model`."""

    def __init__(self, P: _Problem, runs_cap: int):
        self.P = P
        self.m = cp_model.CpModel()
        self.tasks_in_phase = {q: [] for q in range(1, P.top_level + 2)}
        for i in range(P.n):
            for q in P.phases_of(i):
                self.tasks_in_phase[q].append(i)
        self._assignment()
        self._tool_slots(runs_cap)
        self._tool_boundaries()
        self._sequence_keys()
        self._objective()

    def _assignment(self) -> None:
        """Who does each task (``to_person``), and whether it is early (``early``)."""
        P, m = self.P, self.m
        self.to_person = [m.new_bool_var(f"to_person{i}") if P.both_can[i]
                          else m.new_constant(1 if P.completes[0][i] else 0) for i in range(P.n)]
        self.early = [m.new_bool_var(f"early{i}") if P.may_be_early[i] else m.new_constant(0)
                      for i in range(P.n)]

    def _tool_slots(self, runs_cap: int) -> None:
        """The person's tasks of each phase in slots (runs of one tool, consecutive slots differ)."""
        P, m = self.P, self.m
        to_person, early = self.to_person, self.early
        tools_on = P.tool_change_scaled > 0
        self.slots_in_phase = {}
        for q in range(1, P.top_level + 1):
            cap = sum(1 for i in self.tasks_in_phase[q] if P.completes[0][i])
            self.slots_in_phase[q] = min(cap, runs_cap) if tools_on else min(cap, 1)
        slots = self.slots_in_phase
        self.max_slots = max(1, max(slots.values()))
        in_slot = self.in_slot = {}          # (task, phase, slot): the person's task there
        for i in range(P.n):
            if not P.completes[0][i]:
                continue
            l = P.level[i]
            for q in P.phases_of(i):
                for k in range(slots[q]):
                    in_slot[i, q, k] = m.new_bool_var(f"in_slot{i}_{q}_{k}")
            on = [in_slot[i, l, k] for k in range(slots[l])]
            late = [in_slot[i, l + 1, k] for k in range(slots.get(l + 1, 0)) if (i, l + 1, k) in in_slot]
            m.add(sum(on) + sum(late) == to_person[i])
            if P.may_be_early[i]:
                m.add(sum(late) <= early[i])
                m.add(sum(on) <= 1 - early[i])
        slot_tool = self.slot_tool = {}      # (phase, slot, tool): the slot uses that tool
        slot_used = self.slot_used = {}      # (phase, slot): the slot holds a task
        self.person_tools_in_phase = {}
        for q in range(1, P.top_level + 1):
            tools = sorted({P.tool[i] for i in self.tasks_in_phase[q] if P.completes[0][i]})
            self.person_tools_in_phase[q] = tools
            for k in range(slots[q]):
                slot_used[q, k] = m.new_bool_var(f"slot_used{q}_{k}")
                members = [in_slot[i, q, k] for i in self.tasks_in_phase[q] if (i, q, k) in in_slot]
                m.add(slot_used[q, k] <= sum(members))
                if k > 0:
                    m.add_implication(slot_used[q, k], slot_used[q, k - 1])
                if not tools_on:
                    for v in members:
                        m.add_implication(v, slot_used[q, k])
                    continue
                for t in tools:
                    slot_tool[q, k, t] = m.new_bool_var(f"slot_tool{q}_{k}_{t}")
                m.add(sum(slot_tool[q, k, t] for t in tools) == slot_used[q, k])
                for i in self.tasks_in_phase[q]:
                    if (i, q, k) in in_slot:
                        m.add_implication(in_slot[i, q, k], slot_tool[q, k, P.tool[i]])
                if k > 0:
                    for t in tools:
                        m.add_bool_or([slot_tool[q, k, t].negated(), slot_tool[q, k - 1, t].negated()])

    def _tool_boundaries(self) -> None:
        """First and last person tool of each phase (a phase without person tasks passes one
        on), the tool carried over a phase boundary, and the person's runs."""
        P, m = self.P, self.m
        slots, slot_used, slot_tool, in_slot = self.slots_in_phase, self.slot_used, self.slot_tool, self.in_slot
        first, last, carried = self.first_tool, self.last_tool, self.tool_carried = {}, {}, {}
        self.tool_used = {}
        if P.tool_change_scaled <= 0:
            self.person_runs = 1
            return
        T = P.n_tools
        for q in range(1, P.top_level + 1):
            for t in range(T):
                first[q, t] = m.new_bool_var(f"first_tool{q}_{t}")
                last[q, t] = m.new_bool_var(f"last_tool{q}_{t}")
            m.add_exactly_one([first[q, t] for t in range(T)])
            m.add_exactly_one([last[q, t] for t in range(T)])
            if slots[q] == 0:
                for t in range(T):
                    m.add(first[q, t] == last[q, t])
                continue
            nonempty = slot_used[q, 0]
            for t in range(T):
                if (q, 0, t) in slot_tool:
                    m.add(first[q, t] == slot_tool[q, 0, t]).only_enforce_if(nonempty)
                else:
                    m.add(first[q, t] == 0).only_enforce_if(nonempty)
                m.add(first[q, t] == last[q, t]).only_enforce_if(nonempty.negated())
                for k in range(slots[q]):
                    if (q, k, t) in slot_tool:
                        if k + 1 < slots[q]:
                            m.add_bool_or([slot_tool[q, k, t].negated(), slot_used[q, k + 1], last[q, t]])
                        else:
                            m.add_implication(slot_tool[q, k, t], last[q, t])
            # redundant: every tool the person uses in the phase needs a slot of its own
            for t in self.person_tools_in_phase[q]:
                members = [in_slot[i, q, k] for i in self.tasks_in_phase[q] for k in range(slots[q])
                           if (i, q, k) in in_slot and P.tool[i] == t]
                used = self.tool_used[q, t] = m.new_bool_var(f"tool_used{q}_{t}")
                m.add_bool_or(members).only_enforce_if(used)
                for v in members:
                    m.add_implication(v, used)
            m.add(sum(slot_used[q, k] for k in range(slots[q]))
                  >= sum(self.tool_used[q, t] for t in self.person_tools_in_phase[q]))
        for q in range(2, P.top_level + 1):
            for t in range(T):
                carried[q, t] = m.new_bool_var(f"tool_carried{q}_{t}")
                m.add_implication(carried[q, t], last[q, t])
                m.add_implication(carried[q, t], first[q - 1, t])
        self.person_runs = (sum(slot_used.values())
                            + sum((1 - slot_used[q, 0]) if slots[q] else 1 for q in range(1, P.top_level + 1))
                            - sum(carried.values()))

    def _sequence_keys(self) -> None:
        """The ordering key ``(phase descending, slot, depth)``; an early task comes after one of
        its supporters, a task after its explicit predecessors."""
        P, m = self.P, self.m
        top, to_person, early = P.top_level, self.to_person, self.early
        need = set()
        for i in range(P.n):
            if P.may_be_early[i]:
                need.add(i)
                need.update(P.early_supporters[i])
            if P.uses_precedence:
                need.add(i)
                need.update(P.predecessors[i])
        depth_range = 1
        for q in range(1, top + 1):
            depth_range = max(depth_range, 1 + sum(1 for i in self.tasks_in_phase[q]
                                                   if P.uses_precedence or (P.may_be_early[i] and P.level[i] == q - 1)))
        self.depth_range, self.slot_weight, self.phase_weight = depth_range, depth_range, self.max_slots * depth_range
        self.slot_of, self.depth, self.key = {}, {}, {}
        for i in sorted(need):
            slot = m.new_int_var(0, self.max_slots - 1, f"slot_of{i}")
            depth = m.new_int_var(0, depth_range - 1, f"depth{i}")
            if P.completes[0][i]:
                m.add(slot == sum(k * self.in_slot[i, q, k] for q in P.phases_of(i)
                                  for k in range(self.slots_in_phase[q]))).only_enforce_if(to_person[i])
            if not P.uses_precedence:
                m.add(depth == 0).only_enforce_if(early[i].negated())   # an on-time task can always go first
            self.slot_of[i], self.depth[i] = slot, depth
            self.key[i] = (top - P.level[i] - early[i]) * self.phase_weight + slot * self.slot_weight + depth
        key = self.key
        self.supported_by = {}
        for i in range(P.n):
            if P.may_be_early[i]:
                lits = []
                for j in P.early_supporters[i]:
                    s = m.new_bool_var(f"supported_by{i}_{j}")
                    m.add(key[j] + 1 <= key[i]).only_enforce_if(s)
                    m.add_implication(s, early[i])
                    self.supported_by[i, j] = s
                    lits.append(s)
                m.add_bool_or(lits).only_enforce_if(early[i])
            for j in P.predecessors[i]:
                m.add(key[j] + 1 <= key[i])

    def _objective(self) -> None:
        """The attempts' reward less α_tool per tool change."""
        P, to_person = self.P, self.to_person
        self.value = P.assignment_reward(to_person, range(P.n))
        self.objective = self.value - P.tool_change_scaled * (self.person_runs - 1)
        self.m.maximize(self.objective)

    # ------------------------------------------------------------ reading a solution
    def sequence(self, solver: cp_model.CpSolver):
        P = self.P
        items = []
        for i in range(P.n):
            xi = solver.value(self.to_person[i]) if P.both_can[i] else int(P.completes[0][i])
            op = HUMAN if xi else COBOT
            if i in self.key:
                k = solver.value(self.key[i])
            else:
                ph = P.level[i] + (solver.value(self.early[i]) if P.may_be_early[i] else 0)
                slot = 0
                if xi:
                    slot = next(k for q in P.phases_of(i) for k in range(self.slots_in_phase[q])
                                if solver.value(self.in_slot[i, q, k]))
                k = (P.top_level - ph) * self.phase_weight + slot * self.slot_weight
            items.append((k, i, op))
        items.sort()
        return [(i, op) for _, i, op in items]


def _hint_reward_model(rm: _RewardModel, seq) -> bool:
    """Warm start the reward model from a valid sequence; False (no hint) when it does not fit the slots."""
    P, m = rm.P, rm.m
    phase = _phases(P, seq)
    op_of = {i: op for i, op in seq}
    slots = _hint_slots(rm, seq, phase)
    if slots is None:
        return False
    slot, slot_of = slots
    depth = _hint_depths(P, seq, phase, slot_of)
    vals = {}
    for i in range(P.n):
        if P.both_can[i]:
            vals[rm.to_person[i]] = 1 if op_of[i] == HUMAN else 0
        if P.may_be_early[i]:
            vals[rm.early[i]] = phase[i] - P.level[i]
    for (i, q, k), v in rm.in_slot.items():
        vals[v] = int(op_of[i] == HUMAN and phase[i] == q and slot[i] == k)
    slots_tools = _hint_tool_slots(rm, seq, phase, slot, vals)
    if P.tool_change_scaled > 0:
        _hint_tool_boundaries(rm, slots_tools, vals)
    for i in rm.key:
        vals[rm.slot_of[i]] = slot_of[i]
        vals[rm.depth[i]] = depth[i]
    _hint_supports(rm, seq, phase, slot_of, depth, vals)
    for v, val in vals.items():
        m.add_hint(v, val)
    return True


def _hint_slots(rm: _RewardModel, seq, phase: dict) -> tuple[dict, dict] | None:
    """The slot of each person task in its phase (a new one at each tool change), and the slot of every
    task's key (a cobot task: its phase's current slot); None when a phase runs out of slots."""
    P = rm.P
    slot, cur, last_tool = {}, {}, {}
    slot_of = {}
    for i, op in seq:
        q = phase[i]
        if op == HUMAN:
            if q not in cur:
                cur[q] = 0
            elif P.tool_change_scaled > 0 and P.tool[i] != last_tool[q]:
                cur[q] += 1
            last_tool[q] = P.tool[i]
            if cur[q] >= rm.slots_in_phase[q]:
                return None
            slot[i] = cur[q]
        slot_of[i] = slot[i] if op == HUMAN else cur.get(q, 0)
    return slot, slot_of


def _hint_depths(P: _Problem, seq, phase: dict, slot_of: dict) -> dict:
    """Each task's depth: its rank in its (phase, slot) among those that need one, in sequence order."""
    depth, rank = {}, {}
    for i, op in seq:
        g = (phase[i], slot_of[i])
        if P.uses_precedence or phase[i] != P.level[i]:
            rank[g] = rank.get(g, 0 if P.uses_precedence else 1)
            depth[i] = rank[g]
            rank[g] += 1
        else:
            depth[i] = 0
    return depth


def _hint_tool_slots(rm: _RewardModel, seq, phase: dict, slot: dict, vals: dict) -> dict:
    """Hints the slots used, their tools and the tools used per phase; the tool of each used slot of
    each phase."""
    P, top = rm.P, rm.P.top_level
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
        for k in range(rm.slots_in_phase[q]):
            vals[rm.slot_used[q, k]] = int(k < len(st))
            for t in rm.person_tools_in_phase[q]:
                if (q, k, t) in rm.slot_tool:
                    vals[rm.slot_tool[q, k, t]] = int(k < len(st) and st[k] == t)
    for (q, t), v in rm.tool_used.items():
        vals[v] = int(t in used[q])
    return slots_tools


def _hint_tool_boundaries(rm: _RewardModel, slots_tools: dict, vals: dict) -> None:
    """Hints the first / last tools, virtual ones passed on through phases without person tasks, and
    the tools carried over the phase boundaries."""
    P, top = rm.P, rm.P.top_level
    first = {q: st[0] for q, st in slots_tools.items() if st}
    last = {q: st[-1] for q, st in slots_tools.items() if st}
    carry = next((first[q] for q in range(top, 0, -1) if q in first), 0)
    for q in range(top, 0, -1):
        if q in first:
            fq, gq = first[q], last[q]
            carry = gq
        else:
            fq = gq = carry
        for t in range(P.n_tools):
            vals[rm.first_tool[q, t]] = int(t == fq)
            vals[rm.last_tool[q, t]] = int(t == gq)
    for q in range(2, top + 1):
        for t in range(P.n_tools):
            vals[rm.tool_carried[q, t]] = int(vals[rm.last_tool[q, t]] and vals[rm.first_tool[q - 1, t]])


def _hint_supports(rm: _RewardModel, seq, phase: dict, slot_of: dict, depth: dict, vals: dict) -> None:
    """Hints which supporter each early task comes after: of those before it, the first in the sequence."""
    P, top = rm.P, rm.P.top_level
    keyv = {i: (top - phase[i]) * rm.phase_weight + slot_of[i] * rm.slot_weight + depth[i] for i in range(P.n)}
    pos = {i: k for k, (i, _) in enumerate(seq)}
    for s in rm.supported_by.values():
        vals[s] = 0
    for i in range(P.n):
        if P.may_be_early[i] and phase[i] != P.level[i]:
            j = min((j for j in P.early_supporters[i] if pos[j] < pos[i]), key=lambda j: pos[j])
            assert keyv[j] < keyv[i]
            vals[rm.supported_by[i, j]] = 1
