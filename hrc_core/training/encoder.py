"""The agents' states, action masks and reward prior (:class:`StateEncoder`, Fig. 7.4)."""
from __future__ import annotations

import numpy as np

from ..cell import COBOT, HUMAN, Cell, Episode, waiting_stalls


class StateEncoder:
    """Turns an episode into each agent's state vector and action mask."""

    def __init__(self, cell: Cell, tool_state: bool, wait_action: bool = False, failure_prior: bool = False):
        comps = cell.product.components
        n = cell.n
        self.n = n
        self.wait = n if wait_action else None
        """The index of the wait action, or None."""
        self.n_actions = n + 1 if wait_action else n
        d = np.asarray(cell.difficulty, float)
        hf = np.asarray([c.human_feasibility for c in comps], float)
        cf = np.asarray([c.cobot_feasibility for c in comps], float)

        def scaled(x):
            top = np.max(np.abs(x))
            return x / top if top > 0 else x

        haz = np.asarray(cell.hazardous, float)
        ergo = np.asarray(cell.ergonomic, float)
        self.human_base = np.stack([scaled(d), scaled(hf), haz, ergo]).astype(np.float32)   # 4 x n
        self.cobot_base = np.stack([scaled(d), scaled(cf)]).astype(np.float32)              # 2 x n
        self.n_tools = (max(cell.tool) + 1) if tool_state else 0
        self.dims = (4 * n + self.n_tools, 2 * n)
        # What completing each task is worth at best, by whichever operator completes it best
        # (nominal, no tool change). Every component is completed exactly once, so taking it off
        # every completion's reward shifts each episode's return by the same constant: the best
        # plans stay the best, and a task's shaped reward says how much worse than the best
        # operator this one does it -- so "wait" (worth 0) means "leave it to the one who does it
        # better", and waiting always beats an attempt that completes nothing (its fixed reward
        # is negative and carries no baseline).
        self.baseline = [max(cell.completed_reward(o, i, cell.nominal_duration(o, i))
                             for o in (HUMAN, COBOT) if cell.completes[o][i]) for i in range(n)]
        self._nbytes = (n + 7) // 8
        # The prior of every (operator, task), worked out once: an attempt's expected reward depends
        # on the episode only through the person's tool change, so each task has two values for the
        # person (same tool, other tool) and one for the cobot; prior() then only picks.
        def shaped_expected(op, i, tc):
            if not cell.completes[op][i]:
                return cell.fixed_reward[op][i]
            return cell.completed_reward(op, i, cell.nominal_duration(op, i), tc) - self.baseline[i]

        self._prior_same = [np.array([shaped_expected(o, i, False) for i in range(n)], np.float32)
                            for o in (HUMAN, COBOT)]
        self._prior_change = np.array([shaped_expected(HUMAN, i, True) for i in range(n)], np.float32)
        self._tools = np.asarray(cell.tool)
        if failure_prior and cell.settings.uncertain:
            self._uncertain_priors(cell)

    def _uncertain_priors(self, cell: Cell) -> None:
        """The prior as the attempt's expected shaped reward under the cell's uncertainty
        (``TrainingSettings.failure_prior``). Durations at their expected value (the reward is
        linear in time). Giving task ``i`` to the cobot is worth, with ``p`` the failure probability
        of the Beta model (``u · d / f > θ``), ``(1 - p) · R_c + p · (-10 - lost + R_h)``: a failure
        earns -10, wastes its time (``lost``: half of its clock cost, as each operator pays half the
        clock) and leaves the task to the person (``R_h``); where only the cobot can do it, it retries
        (``p / (1 - p)`` failures expected). The baseline becomes the best of these expected values
        per task (still one constant per task, so the best plans stay the best), so a risky task is
        worth less to the cobot than to the person where the person then does it better."""
        from scipy.special import betainc
        st = cell.settings
        extra = float(np.mean(st.time_variations)) if st.variable_times else 0.0
        n = self.n

        def expected_duration(op, i):
            return cell.scale[op][i] * (cell.units[op][i] + extra)

        def completion(op, i, tc):
            return cell.completed_reward(op, i, expected_duration(op, i), tc)

        def value(op, i, tc):
            """The expected reward (unshaped) of giving ``i`` to ``op`` now; None if it completes nothing."""
            if not cell.completes[op][i]:
                return None
            v = completion(op, i, tc)
            if op == COBOT and st.failures:
                x = st.failure_theta * cell.cobot_feasibility[i] / cell.difficulty[i]
                p = float(1.0 - betainc(st.failure_a, st.failure_b, x)) if x < 1.0 else 0.0
                lost = -10.0 - cell.cycle_cost(expected_duration(op, i)) / 2
                if cell.completes[HUMAN][i]:
                    v = (1 - p) * v + p * (lost + completion(HUMAN, i, False))
                else:
                    v = v + lost * min(p / (1 - p), 1e3) if p < 1 else lost
            return v

        self.baseline = [max(v for v in (value(o, i, False) for o in (HUMAN, COBOT)) if v is not None)
                         for i in range(n)]

        def shaped(op, i, tc):
            v = value(op, i, tc)
            return cell.fixed_reward[op][i] if v is None else v - self.baseline[i]

        self._prior_same = [np.array([shaped(o, i, False) for i in range(n)], np.float32) for o in (HUMAN, COBOT)]
        self._prior_change = np.array([shaped(HUMAN, i, True) for i in range(n)], np.float32)

    def alive(self, ep: Episode) -> np.ndarray:
        removed = np.unpackbits(np.frombuffer(ep.removed.to_bytes(self._nbytes, "little"), np.uint8),
                                bitorder="little")[: self.n]
        return (1 - removed).astype(np.float32)

    def state(self, ep: Episode, op: int, alive: np.ndarray | None = None) -> np.ndarray:
        alive = self.alive(ep) if alive is None else alive
        if op == COBOT:
            return (self.cobot_base * alive).ravel()
        s = (self.human_base * alive).ravel()
        if self.n_tools:
            tools = np.zeros(self.n_tools, np.float32)
            if ep.last_tool is not None:
                tools[ep.last_tool] = 1.0
            s = np.concatenate([s, tools])
        return s

    def can_wait(self, ep: Episode, op: int) -> bool:
        """The wait action is offered unless waiting would stall the cell
        (:func:`hrc_core.cell.waiting_stalls`): while the other operator works, or, for the person
        (offered first), while the free cobot has a task it can start now. The cobot, offered
        second, waits only while the person works."""
        return self.wait is not None and not waiting_stalls(ep, op)

    def mask(self, cands: list[int], can_wait: bool = False) -> np.ndarray:
        m = np.zeros(self.n_actions, bool)
        m[cands] = True
        if can_wait:
            m[self.wait] = True
        return m

    def prior(self, ep: Episode, op: int, cands: list[int]) -> np.ndarray:
        """The expected immediate shaped reward of each candidate (0 elsewhere, and for waiting).
        The cycle's cost (objective ``cycle``) is not in it: the agents learn it (docs/training.md)."""
        p = np.zeros(self.n_actions, np.float32)
        idx = np.asarray(cands, np.intp)
        if op == HUMAN and ep.last_tool is not None:      # as Cell.expected_reward, worked out in __init__
            p[idx] = np.where(self._tools[idx] != ep.last_tool, self._prior_change[idx], self._prior_same[HUMAN][idx])
        else:
            p[idx] = self._prior_same[op][idx]
        return p

    def shaped(self, attempt) -> float:
        """An attempt's reward less its task's baseline when it completed the task."""
        return attempt.reward - (self.baseline[attempt.task] if attempt.completed else 0.0)
