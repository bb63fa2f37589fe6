"""Condition orders: the Williams design's balance (positions and first-order carry-over),
fixed and seeded random orders."""

from __future__ import annotations

import itertools

import pytest

from rehabctl.errors import ParameterError
from rehabctl.study.design import balance, order_for, williams


@pytest.mark.parametrize("n", range(2, 13))
def test_williams_design_balances_positions_and_immediate_successions(n):
    rows = williams(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    reps = len(rows) // n
    for col in zip(*rows, strict=True):  # every condition equally often at every position
        assert sorted(col) == sorted(list(range(n)) * reps)
    succ = {}
    for row in rows:
        for a, b in itertools.pairwise(row):
            succ[(a, b)] = succ.get((a, b), 0) + 1
    # every ordered pair a → b (a ≠ b) exactly once (even n) or twice (odd n, square + mirror)
    assert set(succ) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(succ.values()) == {reps}


def test_williams_six_is_the_classic_square_and_bad_sizes_are_refused():
    assert williams(6)[0] == [0, 1, 5, 2, 4, 3]
    assert williams(1) == [[0], [0]]
    with pytest.raises(ParameterError):
        williams(0)


def test_orders_per_design():
    conds = ["A", "B", "C", "D"]
    fixed = [order_for("fixed", conds, sequence_index=i, participant=f"p{i}") for i in range(3)]
    assert fixed == [conds] * 3
    latin = [order_for("latin", conds, sequence_index=i, participant=f"p{i}") for i in range(8)]
    assert latin[:4] == latin[4:]  # row k mod 4
    b = balance(latin[:4])
    assert b["positions_balanced"] and b["carryover_balanced"]
    assert not balance(latin[:3])["positions_balanced"]
    r1 = order_for("random", conds, sequence_index=0, participant="P-1", seed=3)
    assert r1 == order_for("random", conds, sequence_index=7, participant="P-1", seed=3)
    draws = {
        tuple(order_for("random", conds, sequence_index=0, participant=f"P-{i}", seed=3))
        for i in range(40)
    }
    assert len(draws) > 10  # different participants, different permutations (24 possible)
    with pytest.raises(ParameterError, match="design"):
        order_for("shuffled", conds, sequence_index=0, participant="x")
