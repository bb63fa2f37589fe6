"""The order in which a participant meets the conditions.

* ``fixed`` — the same sequence for everyone (paper 002's study: the listed order);
* ``latin`` — counterbalanced by a balanced Latin square (Williams, *Experimental designs
  balanced for the estimation of residual effects of treatments*, Aust. J. Sci. Res. A 2,
  1949): every condition takes every position equally often *and* every condition
  immediately follows every other equally often, so a first-order carry-over (learning,
  fatigue, contrast) is balanced too. For n conditions the square has n rows when n is even;
  for odd n no single square can do it, and the design is the square plus its mirror image,
  2n rows. Participant k (enrolment order, from 0) takes row k mod rows, so full balance needs
  a multiple of that many participants (the report says when it is not);
* ``random`` — a uniformly random permutation per participant, seeded from the protocol's
  seed and the participant's code (:func:`rehabctl.engine.task_seed`), so it never depends on
  the order participants enrol.

No well-kept Python library builds Williams designs (pyDOE and friends offer factorial and
response-surface designs); the construction is the classic one in a few lines, and the tests
check the balance properties themselves, for every n up to 12.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..engine import task_seed
from ..errors import ParameterError

DESIGNS = ("fixed", "latin", "random")


def williams(n: int) -> list[list[int]]:
    """The rows of a Williams design for ``n`` conditions (module doc): n rows for even n, 2n
    for odd n; each row a permutation of range(n).

    First row 0, 1, n−1, 2, n−2, 3, …; row r adds r (mod n) to it; for odd n the reversed rows
    follow.

    Args:
        n: the number of conditions, >= 1.

    Returns:
        The rows, each a list of condition indices.

    Raises:
        ParameterError: ``n`` is not an integer >= 1.
    """
    if not isinstance(n, int) or n < 1:
        raise ParameterError(f"'conditions' must be an integer >= 1, got {n!r}")
    first, lo, hi = [0], 1, n - 1
    for j in range(1, n):
        if j % 2:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def order_for(
    design: str,
    conditions: list[str],
    *,
    sequence_index: int,
    participant: str,
    seed: int = 0,
    sequence: list[str] | None = None,
) -> list[str]:
    """Condition ids in the order participant number ``sequence_index`` (code
    ``participant``) meets them (module doc).

    Args:
        design: ``"fixed"``, ``"latin"`` or ``"random"``.
        conditions: the condition ids, in the protocol's order.
        sequence_index: the participant's enrolment number, from 0 (``latin``: the row is
            this mod the number of rows).
        participant: the participant's code (``random``: seeds the permutation).
        seed: the protocol's order seed (``random``).
        sequence: the fixed order; None: ``conditions`` as listed (``fixed``).

    Returns:
        The condition ids in the participant's order.

    Raises:
        ParameterError: an unknown design.
    """
    if design not in DESIGNS:
        raise ParameterError(f"order 'design' must be one of {DESIGNS}, got {design!r}")
    n = len(conditions)
    if design == "fixed":
        return list(sequence or conditions)
    if design == "latin":
        rows = williams(n)
        return [conditions[i] for i in rows[int(sequence_index) % len(rows)]]
    rng = np.random.default_rng(task_seed(int(seed), f"order/{participant}"))
    return [conditions[i] for i in rng.permutation(n)]


def balance(orders: list[list[str]]) -> dict:
    """How balanced a set of orders is: per condition the count at each position, per ordered
    pair the count of immediate successions, and whether both are uniform.

    Args:
        orders: the participants' orders, each a permutation of the same condition ids.

    Returns:
        ``positions`` (condition → count at each position), ``successions`` (``"a->b"`` →
        count), ``positions_balanced`` and ``carryover_balanced`` (bools).
    """
    if not orders:
        return {"positions": {}, "successions": {}, "positions_balanced": True,
                "carryover_balanced": True}  # fmt: skip
    conds = sorted(orders[0])
    n = len(conds)
    pos = {c: [0] * n for c in conds}
    succ = {f"{a}->{b}": 0 for a in conds for b in conds if a != b}
    for o in orders:
        for k, c in enumerate(o):
            pos[c][k] += 1
        for a, b in itertools.pairwise(o):
            succ[f"{a}->{b}"] += 1
    return {
        "positions": pos,
        "successions": succ,
        "positions_balanced": len({v for counts in pos.values() for v in counts}) == 1,
        "carryover_balanced": len(set(succ.values())) <= 1,
    }
