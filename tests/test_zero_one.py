"""The zero-one pass: golden before/after and a property test on random graphs."""

from hypothesis import given, settings

from graphs import exact_outputs, random_graphs, total
from golden import run_golden, golden_cases
from calcgraph.passes.zero_one import ZeroOne

import pytest


@pytest.mark.parametrize("path", golden_cases("zero-one"), ids=lambda p: p.stem)
def test_golden(path):
    run_golden(path, "zero-one")


@settings(max_examples=150, deadline=None)
@given(random_graphs())
def test_never_changes_an_output_nor_raises_a_count(g):
    before, cost = exact_outputs(g), total(g)
    ZeroOne().run(g)
    g.verify()
    assert exact_outputs(g) == before
    assert total(g) <= cost
