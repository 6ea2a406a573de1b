"""Random valid products: valid, seeded, with and without precedence."""
from __future__ import annotations

from hrc_core.generate import generate_product, generate_product_csv


def test_seeded():
    assert generate_product_csv(50, seed=4) == generate_product_csv(50, seed=4)
    assert generate_product_csv(50, seed=4) != generate_product_csv(50, seed=5)


def test_sizes_and_options():
    for n in (1, 2, 15, 200):
        assert generate_product(n, seed=n).n == n
    assert generate_product(30, seed=1, precedence=True).uses_precedence
    assert generate_product(30, seed=1, nominal_times=True).has_nominal_times
