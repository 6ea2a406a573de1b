"""Which allocation method the product recommends for a run's settings, and why (issue 13).

The figures come from the committed output of ``benchmarks/robustness.py``
(``hrc_core/results/robustness.json``), never from numbers written here: one line for the
Plan and Live cell pages. A deterministic cell (crisp outcomes, no variable times, no failures)
needs no real-time policy: the exact planner proves the optimum there.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..settings import CellSettings

RESULTS = Path(__file__).resolve().parents[1] / "results" / "robustness.json"
LABELS = {"greedy": "greedy", "fuzzy": "the fuzzy copilot alone", "repair": "repair (the nominal optimum, repaired)",
          "rolling": "rolling re-optimisation", "trained": "the trained agents", "untrained": "the untrained agents"}
CASE_STUDIES = {"hard disk drive": "hdd", "electric meter": "meter"}


def _key(product_name: str, n: int, rows: list[dict]) -> str | None:
    name = product_name.lower()
    for label, key in CASE_STUDIES.items():
        if label in name.replace("_", " "):
            return key
    generated = sorted({(r["n"], r["product"]) for r in rows if r["product"].startswith("gen")})
    if not generated:
        return None
    return min(generated, key=lambda g: (abs(g[0] - n), g[0]))[1]


def recommendation(product_name: str, n: int, settings: CellSettings, results: Path = RESULTS) -> str | None:
    """One line: the method to use for these settings and the measured figures behind it; None
    when no measurement covers them (no results file, or an objective that was not measured)."""
    if settings.outcome_model == "crisp" and not (settings.variable_times or settings.failures):
        return ("Recommended: the exact planner (Optimal plan). The cell is deterministic, so a plan made "
                "beforehand holds and the exact planner proves it best; learning cannot beat it here.")
    try:
        data = json.loads(Path(results).read_text())
    except (OSError, ValueError):
        return None
    rows = [r for r in data.get("rows", []) if r.get("objective") == settings.objective]
    key = _key(product_name, n, rows)
    mine = [r for r in rows if r["product"] == key]
    if not mine:
        return None
    best = max(mine, key=lambda r: r["mean_reward"])
    others = ", ".join(f"{r['policy']} {r['mean_reward']:.1f}" for r in sorted(mine, key=lambda r: -r["mean_reward"])
                       if r is not best)
    names = {v: k for k, v in CASE_STUDIES.items()}
    where = f"the {names[key]}" if key in names else f"a generated product of {best['n']} components"
    return (f"Recommended under uncertainty: {LABELS.get(best['policy'], best['policy'])} — mean episode reward "
            f"{best['mean_reward']:.1f} against {others}, decision p95 {best['decision_p95_s']:.3g} s "
            f"({data['episodes']} episodes with {data['uncertainty']} on {where}, objective {settings.objective}; "
            f"benchmarks/robustness.py).")
