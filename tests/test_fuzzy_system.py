"""The one scikit-fuzzy helper: array evaluation, and the same results from many threads at once."""
from __future__ import annotations

import sys
import threading

import numpy as np
import pytest
from skfuzzy import control as ctrl

from hrc_core import ergonomics as E
from hrc_core.fuzzy import copilot_effectiveness, fuzzy_outcomes
from hrc_core.fuzzy_system import FuzzySystem

TD, TF = (14.9, 19.0), (1.0, 5.0)


def _fuzzy_case(k: int):
    # the same ranges for every k, hence the same cached system; different values inside
    d = np.array([5.0, 5.0 + 3.5 * (k % 10), 40.0])
    f = np.array([0.0, 1.9 * (k % 10), 19.0])
    return (copilot_effectiveness("cobot", d, f, TD, TF).tolist(),
            copilot_effectiveness("human", d, f, TD, TF).tolist(),
            [a.tolist() for a in fuzzy_outcomes("medium", d, f, TD, TF)])


def _ergonomics_case(k: int):
    postures = [E.LEVELS[(k + i) % 3] for i in range(4)]
    loads = [(7.0 * k + 11.0 * i) % 100 for i in range(4)]
    after = E.after_load_many(postures, loads)
    share = (k % 10) / 20
    return [(a.level, a.score) for a in after], [c.score for c in E.cumulative_risks([(share, 0.3, 0.2)])]


def _in_threads(work, n: int):
    results: list = [None] * n
    errors: list = []

    def run(k):
        try:
            results[k] = work(k)
        except Exception as exc:  # noqa: BLE001 - a failure in a thread is a finding
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(n)]
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)   # switch threads as often as possible
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    return results, errors


@pytest.mark.parametrize("work", [_fuzzy_case, _ergonomics_case], ids=["copilot+outcomes", "ergonomics"])
def test_threads_sharing_cached_systems_get_the_single_threaded_results(work):
    n = 30
    expected = [work(k) for k in range(n)]
    assert len({repr(e) for e in expected}) > 1          # the cases differ, so a mix-up shows
    for _ in range(2):
        results, errors = _in_threads(work, n)
        assert errors == []
        assert results == expected


def _two_rule_system():
    x = ctrl.Antecedent(np.linspace(0, 1, 11), "x")
    y = ctrl.Consequent(np.linspace(0, 1, 11), "y")
    x.automf(names=["lo", "hi"])
    y.automf(names=["lo", "hi"])
    return FuzzySystem([ctrl.Rule(x["lo"], y["lo"], label="a"), ctrl.Rule(x["hi"], y["hi"], label="b")])


def test_run_gives_outputs_firing_and_degrees_per_input():
    system = _two_rule_system()
    out = system.run({"x": [0.0, 0.5, 1.0]})
    assert [r.label for r in system.rules] == ["a", "b"]
    assert out.outputs["y"].shape == (3,) and out.outputs["y"][0] < 0.5 < out.outputs["y"][2]
    assert out.firing[0].tolist() == [1.0, 0.5, 0.0] and out.firing[1].tolist() == [0.0, 0.5, 1.0]
    assert set(out.degrees) == {"lo", "hi"} and out.degrees["hi"].tolist() == [0.0, 0.5, 1.0]
