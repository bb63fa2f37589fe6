"""Scalar CasADi SX arithmetic for :mod:`rehabctl.robots.kinematics` that multiplies only by
structural non-zeros: entries are Python floats (constants) or SX scalars, products with 0 are
skipped, with ±1 become copies or signs, and numbers are folded, so the symbolic forward
kinematics stays compact (see the kinematics module's notes)."""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

Num = float | ca.SX


def _is_num(x: Num) -> bool:
    return isinstance(x, float)


def _lincomb(plus: Sequence[tuple[Num, Num]], minus: Sequence[tuple[Num, Num]] = ()) -> Num:
    """Σ aᵢbᵢ (``plus``) − Σ aⱼbⱼ (``minus``), skipping zero products, copying ±1 factors and
    folding numbers; negation only when every symbolic term is subtracted."""
    const = 0.0
    terms: list[tuple[bool, ca.SX]] = []
    for sign, pairs in ((1.0, plus), (-1.0, minus)):
        for a, b in pairs:
            if _is_num(a) and _is_num(b):
                const += sign * a * b
                continue
            if _is_num(a):
                a, b = b, a
            if _is_num(b):
                if b == 0.0:
                    continue
                terms.append((sign * b > 0.0, a if abs(b) == 1.0 else a * abs(b)))
            else:
                terms.append((sign > 0.0, a * b))
    terms.sort(key=lambda t: not t[0])  # positive terms first
    out: Num | None = None
    for positive, e in terms:
        if out is None:
            out = e if positive else -e
        else:
            out = out + e if positive else out - e
    if out is None:
        return float(const)
    return out + const if const != 0.0 else out


def _to_sx(entries: Sequence[Num]) -> ca.SX:
    return ca.vertcat(*[ca.SX(e) for e in entries])


def _sum3(*vectors: Sequence[Num]) -> list[Num]:
    out = list(vectors[0])
    for vec in vectors[1:]:
        out = [_add(out[i], vec[i]) for i in range(3)]
    return out


def _add(a: Num, b: Num) -> Num:
    if _is_num(a) and _is_num(b):
        return a + b
    if _is_num(a) and a == 0.0:
        return b
    if _is_num(b) and b == 0.0:
        return a
    return a + b


def _cross(a: Sequence[Num], b: Sequence[Num]) -> list[Num]:
    return [
        _lincomb([(a[1], b[2])], [(a[2], b[1])]),
        _lincomb([(a[2], b[0])], [(a[0], b[2])]),
        _lincomb([(a[0], b[1])], [(a[1], b[0])]),
    ]
