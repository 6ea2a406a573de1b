"""How often cobot attempts fail on the electric meter, for several θ (SPEC §3.1).

The default θ (hrc_core.settings.FAILURE_THETA) is chosen from this table so
that about one cobot attempt in ten fails under the default settings.
Run: python benchmarks/failure_rate.py
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hrc_core import Cell, CellSettings, load_product  # noqa: E402
from hrc_core.policies import make_policy  # noqa: E402
from hrc_core.settings import FAILURE_THETA  # noqa: E402

DATA = Path(__file__).resolve().parent.parent / "data"


def failure_rate(product, theta: float, episodes: int = 300, policy: str = "greedy") -> tuple[float, int]:
    cell = Cell(product, CellSettings(failures=True, failure_theta=theta))
    pol = make_policy(policy, cell)
    tried = failed = 0
    for seed in range(episodes):
        ep = cell.run(pol, seed=seed)
        for a in ep.attempts:
            if a.operator == 1 and cell.completes[1][a.task]:
                tried += 1
                failed += a.outcome == "failed"
    return failed / tried, tried


def main() -> None:
    product = load_product(DATA / "electric_meter.csv")
    print(f"electric meter, greedy policy, 300 seeded episodes; default theta = {FAILURE_THETA}")
    print("theta  failure rate of completable cobot attempts  (attempts)")
    for theta in (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0):
        rate, n = failure_rate(product, theta)
        mark = "  <- default" if theta == FAILURE_THETA else ""
        print(f"{theta:5.2f}  {rate:6.3f}  ({n}){mark}")
    for policy in ("random", "fuzzy"):
        rate, n = failure_rate(product, FAILURE_THETA, policy=policy)
        print(f"default theta with the {policy} policy: {rate:.3f} ({n} attempts)")


if __name__ == "__main__":
    main()
