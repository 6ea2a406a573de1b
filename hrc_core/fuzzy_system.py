"""One way to evaluate a scikit-fuzzy control system: on whole arrays, one thread at a time.

The copilot and the fuzzy outcome model (:mod:`hrc_core.fuzzy`) and the
ergonomic risk (:mod:`hrc_core.ergonomics`) all build their systems once and
evaluate them here.

Why a lock: scikit-fuzzy 0.5 keeps a run's inputs, rule strengths and outputs
on the system's shared antecedents, rules and terms, keyed by the
simulation's ``unique_id``; with array inputs that key never changes from its
initial value, so every simulation of one system shares it, and ``compute()``
clears it. Two threads evaluating one cached system (the training thread and
another session, say) overwrite each other's inputs and results, or fail
("All antecedents must have input values!"); ``tests/test_fuzzy_system.py``
shows it. Silencing the library's DeprecationWarning also changes
process-wide filters. So every evaluation of every system holds one lock;
systems are evaluated once per product or assessment, never per decision.
"""
from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from skfuzzy import control as ctrl

#: One lock for every system (see the module's docstring).
_LOCK = threading.Lock()


class _Simulation(ctrl.ControlSystemSimulation):
    """A simulation on arrays of ``size`` inputs that keeps the rule
    strengths and the output terms' accumulated degrees, which ``compute()``
    clears in array mode once it has defuzzified."""

    def __init__(self, system: ctrl.ControlSystem, size: int):
        super().__init__(system)
        self.size = size
        self.firing: list[np.ndarray] = []
        self.degrees: dict[str, np.ndarray] = {}

    def _array(self, value: object) -> np.ndarray:
        return np.broadcast_to(np.asarray(0.0 if value is None else value, dtype=float),
                               (self.size,)).copy()

    def defuzz_consequents(self):  # compute() calls this before clearing its state
        self.firing = [self._array(rule.aggregate_firing[self]) for rule in self.ctrl.rules]
        self.degrees = {label: self._array(term.membership_value[self])
                        for c in self.ctrl.consequents for label, term in c.terms.items()}
        return super().defuzz_consequents()


@dataclass(frozen=True)
class FuzzyOutcome:
    """Results of one array evaluation, per input: each output's centroid
    (0 where no rule fired), the strength of each rule (rule order) and the
    degree of each output term."""

    outputs: dict[str, np.ndarray]
    firing: list[np.ndarray]
    degrees: dict[str, np.ndarray]


class FuzzySystem:
    """A scikit-fuzzy control system, evaluated on whole arrays of inputs
    (one ``compute()`` for all), safe across threads."""

    def __init__(self, rules: Sequence[ctrl.Rule]):
        self._system = ctrl.ControlSystem(list(rules))

    @property
    def rules(self) -> list[ctrl.Rule]:
        """The rules, in order."""
        return list(self._system.rules)

    def run(self, inputs: Mapping[str, Sequence[float]]) -> FuzzyOutcome:
        """Evaluate for arrays of inputs (by antecedent label), all of one length."""
        arrays = {name: np.asarray(values, dtype=float).reshape(-1) for name, values in inputs.items()}
        n = len(next(iter(arrays.values())))
        with _LOCK:
            sim = _Simulation(self._system, n)
            for name, values in arrays.items():
                sim.input[name] = values
            with warnings.catch_warnings():  # scikit-fuzzy 0.5 calls np.maximum in a deprecated way
                warnings.simplefilter("ignore", DeprecationWarning)
                sim.compute()
            outputs = {c.label: sim._array(sim.output.get(c.label)) for c in self._system.consequents}
            return FuzzyOutcome(outputs, sim.firing, sim.degrees)
