"""The built-in policies that need no solver (SPEC §6 ``simulate``): random, greedy, the fuzzy
copilot, and a plan's per-operator lists played with repair (:class:`FixedListPolicy`).

A policy is a callable ``policy(episode, operator, candidates) -> (task, decided_by)``;
ties go to the candidate listed first (the product's row order). The exact planner
(:mod:`hrc_core.exact`) plays its plans with these; the policies that solve the exact model
(``repair``, ``rolling``, ``lookahead``) and :func:`hrc_core.policies.make_policy` are in
:mod:`hrc_core.policies`, above both (so that data flows one way: policies -> exact -> these).
"""
from __future__ import annotations

import random

from .cell import COBOT, HUMAN, Cell, Episode, waiting_stalls


class RandomPolicy:
    """A random eligible task (its own seeded generator, apart from the cell's)."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = seed
        self.rng = random.Random(f"policy-{seed}")
        self._episode: Episode | None = None

    def __call__(self, ep: Episode, op: int, cands: list[int]) -> tuple[int, str]:
        if ep is not self._episode:          # each episode draws as a fresh policy would
            self.rng = random.Random(f"policy-{self.seed}")
            self._episode = ep
        return cands[self.rng.randrange(len(cands))], "random"


class GreedyPolicy:
    """The task of highest immediate (nominal) reward for this operator."""

    name = "greedy"

    def __call__(self, ep: Episode, op: int, cands: list[int]) -> tuple[int, str]:
        cell = ep.cell
        best, best_r = cands[0], cell.expected_reward(ep, op, cands[0])
        for i in cands[1:]:
            r = cell.expected_reward(ep, op, i)
            if r > best_r:
                best, best_r = i, r
        return best, "greedy"


class Copilot:
    """The fuzzy copilot alone (§7.5.3): the eligible task of highest effectiveness.

    Effectiveness is evaluated once per component and operator when the
    copilot is built, never per decision.
    """

    name = "fuzzy"

    def __init__(self, cell: Cell):
        from .fuzzy import copilot_effectiveness  # scikit-fuzzy only once a copilot is built
        th = cell.settings.thresholds
        td, tf = (th.TD1, th.TD2), (th.TF1, th.TF2)
        comps = cell.product.components
        self.effectiveness = (
            copilot_effectiveness("human", cell.difficulty, [c.human_feasibility for c in comps], td, tf),
            copilot_effectiveness("cobot", cell.difficulty, [c.cobot_feasibility for c in comps], td, tf),
        )
        self._eff = (self.effectiveness[HUMAN].tolist(), self.effectiveness[COBOT].tolist())

    def choose(self, op: int, cands: list[int]) -> int:
        eff = self._eff[op]
        best = cands[0]
        for i in cands[1:]:
            if eff[i] > eff[best]:
                best = i
        return best

    def __call__(self, ep: Episode, op: int, cands: list[int]) -> tuple[int, str]:
        return self.choose(op, cands), "fuzzy"


def repair_failure(lists: dict[int, list[int]], attempt, human_can: int) -> bool:
    """Repair's rule for one ended attempt, applied to ``lists`` in place: a task the cobot failed
    goes to the front of the person's list, or, where only the cobot can do it, to the front of the
    cobot's (it tries again first). True when it moved to the person's list (a repair)."""
    if attempt.operator != COBOT or attempt.outcome != "failed":
        return False
    i = attempt.task
    if i in lists[COBOT]:
        lists[COBOT].remove(i)
    if not human_can & (1 << i):
        lists[COBOT].insert(0, i)
        return False
    if i in lists[HUMAN]:
        return False
    lists[HUMAN].insert(0, i)
    return True


def list_choice(lists: dict[int, list[int]], ep: Episode, op: int, cands: list[int]) -> tuple[int, int] | None:
    """Repair's choice for ``op`` now: ``(task, the operator whose list holds it)``, or None (wait).
    The first task of ``op``'s list open to it; when it has none and waiting would stall the cell
    (:func:`hrc_core.cell.waiting_stalls`: the idle other operator has no task of its own list open
    either; whether it has decided already is not asked), the first open task of the other's."""
    open_ = set(cands)
    for i in lists[op]:
        if i in open_:
            return i, op
    other = 1 - op
    if waiting_stalls(ep, op, other_decided=False, other_tasks=lists[other]):
        for i in lists[other]:
            if i in open_:
                return i, other
    return None


class FixedListPolicy:
    """A plan made beforehand, executed as fixed per-operator lists with repair.

    ``lists`` maps ``HUMAN``/``COBOT`` to task indices in the planned order.
    Repair (:func:`repair_failure`, :func:`list_choice`): a free operator takes the first task of
    its list that is open to it now, or waits; a task the cobot failed moves to the front of the
    person's list (unless only the cobot can do it: then to the front of the cobot's); when an
    operator has nothing of its own list open and the other operator, idle, has nothing of its own
    either (the cell would stall, :func:`hrc_core.cell.waiting_stalls`), it takes the first open
    task of the other's list. A task leaves its list when it is started; one handed out but not started (the person chose another, a deviation of
    SPEC §3.3) goes back to the front of its list, one a cobot stop cut short to the front of
    the cobot's, and one found infeasible (a worse condition) to the front of the other's. Counted in ``repairs``: tasks moved to the person, tasks taken from the
    other's list.
    """

    name = "fixed"

    def __init__(self, lists: dict[int, list[int]], decided_by: str = "optimal"):
        self.planned = {op: list(v) for op, v in lists.items()}
        self.decided_by = decided_by
        self.reset()

    def reset(self) -> None:
        self.lists = {op: list(v) for op, v in self.planned.items()}
        self.repairs = 0
        self._seen = 0
        self._episode = None
        self._given: list[tuple[int, int, int, int]] = []

    def _update(self, ep: Episode) -> None:
        """Apply repair's rule to the attempts that ended since the last decision (a new episode
        starts again from the planned lists: the policy can be played on any number of episodes)."""
        if ep is not self._episode:
            if self._episode is not None:
                self.reset()
            self._episode = ep
        for a in ep.attempts[self._seen:]:
            self.repairs += repair_failure(self.lists, a, ep.cell.human_can)
            listed = a.task in self.lists[HUMAN] or a.task in self.lists[COBOT]
            if a.outcome == "interrupted" and not listed:   # a cobot stop cut it: the cobot's again, first
                self.lists[COBOT].insert(0, a.task)
            elif a.outcome == "infeasible" and not listed:
                self.lists[1 - a.operator].insert(0, a.task)   # harder than the table said (§3.3)
        self._seen = len(ep.attempts)
        # a task handed out that its operator did not start (the person chose another, SPEC §3.3)
        # goes back to the front of the list it came from
        for op, task, owner, n in self._given:
            cur = ep.current[op]
            if not ((cur is not None and cur.task == task) or any(
                    a.operator == op and a.task == task for a in ep.attempts[n:])):
                self.lists[owner].insert(0, task)
        self._given = []

    def __call__(self, ep: Episode, op: int, cands: list[int]):
        self._update(ep)
        pick = list_choice(self.lists, ep, op, cands)
        if pick is None:
            return None
        task, owner = pick
        self.lists[owner].remove(task)
        self.repairs += owner != op
        self._given.append((op, task, owner, len(ep.attempts)))
        return task, self.decided_by
