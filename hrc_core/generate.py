"""Random valid products, for tests, benchmarks and scaling studies.

Feature values are drawn from the values the thesis's case studies use, the
graph is a random tree grown from the origin plus a few extra liaisons, and
a task nobody could complete is given a person's feasibility, so every
generated product passes validation. Seeded: one seed, one product.
"""
from __future__ import annotations

import csv
import io
import random

from .product import Product, Thresholds, parse_product

_STRENGTH = (1, 1, 2, 2, 4)
_WEIGHT = (2, 2, 2.2, 2.4, 4)
_SIZE = (2, 2, 3, 3.5, 4)
_POSITIONING = (1, 1.2, 1.2, 1.9, 2, 5)
_ACCESSIBILITY = (1, 1.6, 1.9, 2)
_LIAISON = (2, 2, 3, 4, 6, 10)


def generate_product_csv(n: int, seed: int = 0, extra_edges: float = 0.15, precedence: bool = False,
                         nominal_times: bool = False, tools: int = 3) -> bytes:
    """The CSV bytes of a random valid product of ``n`` components."""
    if n < 1:
        raise ValueError("a product needs at least one component")
    rng = random.Random(seed)
    parent = [None] + [rng.randrange(max(0, k - 6), k) if k > 1 else 0 for k in range(1, n)]
    nbrs: list[set[int]] = [set() for _ in range(n)]
    for k in range(1, n):
        nbrs[k].add(parent[k])
        nbrs[parent[k]].add(k)
    for _ in range(int(extra_edges * n)):
        a, b = rng.randrange(n), rng.randrange(n)
        if a != b:
            nbrs[a].add(b)
            nbrs[b].add(a)
    th = Thresholds()
    rows = []
    for k in range(n):
        row = {
            "id": str(k + 1), "name": f"part {k + 1}",
            "strength": rng.choice(_STRENGTH), "weight": rng.choice(_WEIGHT), "size": rng.choice(_SIZE),
            "positioning": rng.choice(_POSITIONING), "accessibility": rng.choice(_ACCESSIBILITY),
            "destructive": int(rng.random() < 0.15), "liaison_score": rng.choice(_LIAISON),
            "liaison_property": round(rng.uniform(1.0, 2.0), 1),
            "hazardous": int(rng.random() < 0.2),
            "ergonomic_risk": rng.choices(("Low", "Medium", "High"), (0.7, 0.15, 0.15))[0],
            "human_feasibility": rng.choice((0, 2, 10, 13, 15, 19)) if rng.random() < 0.9 else 0,
            "cobot_feasibility": rng.choice((0, 0, 3, 4, 10, 16, 19)),
            "tool": str(rng.randint(1, tools)),
            "connections": ";".join(str(j + 1) for j in sorted(nbrs[k])),
            "origin": int(k == 0),
        }
        d = (row["strength"] + row["weight"] + row["size"] + row["destructive"] + row["positioning"]
             + row["accessibility"] + row["liaison_score"] * row["liaison_property"] * len(nbrs[k]))
        cobot_ok = row["cobot_feasibility"] >= th.TF1 and d < th.TD1
        if row["human_feasibility"] < th.TF1 and not cobot_ok:
            row["human_feasibility"] = rng.choice((2, 10, 19))
        if precedence:
            # a random DAG: later components must come off before earlier ones
            later = [j for j in range(k + 1, n)]
            row["predecessors"] = ";".join(str(j + 1) for j in rng.sample(later, min(len(later), rng.randint(0, 2))))
        if nominal_times:
            row["human_time"] = round(rng.uniform(5, 40), 1)
            row["cobot_time"] = round(rng.uniform(5, 40), 1)
        rows.append(row)
    if precedence and n > 1 and not any(r["predecessors"] for r in rows):
        rows[0]["predecessors"] = str(n)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue().encode("utf-8")


def generate_product(n: int, seed: int = 0, **kwargs) -> Product:
    """A random valid :class:`Product` of ``n`` components (see :func:`generate_product_csv`)."""
    return parse_product(generate_product_csv(n, seed, **kwargs), name=f"generated-{n}-{seed}")
