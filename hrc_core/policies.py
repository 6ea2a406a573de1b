"""Built-in policies that drive the cell without learning (SPEC §6 ``simulate``).

A policy is a callable ``policy(episode, operator, candidates) -> (task, decided_by)``;
ties go to the candidate listed first (the product's row order).
"""
from __future__ import annotations

import random

from .cell import COBOT, HUMAN, Cell, Episode
from .fuzzy import copilot_effectiveness

POLICIES = ("random", "greedy", "fuzzy")


class RandomPolicy:
    """A random eligible task (its own seeded generator, apart from the cell's)."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.rng = random.Random(f"policy-{seed}")

    def __call__(self, ep: Episode, op: int, cands: list[int]) -> tuple[int, str]:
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


def make_policy(name: str, cell: Cell, seed: int = 0):
    """A built-in policy by name: ``random``, ``greedy`` or ``fuzzy``."""
    if name == "random":
        return RandomPolicy(seed)
    if name == "greedy":
        return GreedyPolicy()
    if name == "fuzzy":
        return Copilot(cell)
    raise ValueError(f"unknown policy {name!r}; choose from {', '.join(POLICIES)}")
