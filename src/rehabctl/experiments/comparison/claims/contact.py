"""The claims on the contact sweep: VCAC holds the stiff rail stably and the sampled penalty
wall turns unstable where the linear discrete-time analysis predicts."""

from __future__ import annotations

import math

from ...results import Claim, Source
from ..aggregate import stability_limit
from ..config import ComparisonConfig
from ..measures import penalty_zoh_threshold
from ..tasks import OPERATOR
from .common import OWN, _fmt


def stiff_contact(cells: dict, cfg: ComparisonConfig) -> Claim:
    """VCAC at γ = 1 (default gains and ``vcac-1-K``) holds the rigid rail stably at every wall
    stiffness of the contact sweep, for every integrator.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.
        cfg: The study's configuration.

    Returns:
        The claim; its figure is the number of VCAC cells (variant × integrator × K) with an
        unstable seed.
    """
    text = (
        "Stiff contact ('does not suffer from instability of contacting high-stiffness "
        "objects'): VCAC at γ = 1 holds the rigid rail stably at 1 kHz at every wall "
        f"stiffness of the sweep ({min(cfg.contact.stiffnesses):g}–"
        f"{max(cfg.contact.stiffnesses):g} N/m), with its default gains and with its "
        "transversal stiffness m ωₙ² set to K, for both integrators"
    )
    parts, unstable, missing, nan = [], 0, [], []
    for m in ("vcac-1", "vcac-1-K"):
        for integ in cfg.contact.integrators:
            lim = stability_limit(cells, m, integ)
            if not lim["stiffnesses"]:
                missing.append(f"{m} ({integ})")
                continue
            nan += _nan_growth(cells, m, integ)
            fu = lim["first_unstable_N_per_m"]
            unstable += sum(f > 0 for f in lim["unstable_fraction"])
            parts.append(
                f"{m} ({integ}): "
                + ("stable at every K" if fu is None else f"unstable from K = {fu:g} N/m")
            )
    others = []
    for m in ("penalty", "nearest-point", "tunnel", "proxy"):
        for integ in cfg.contact.integrators:
            lim = stability_limit(cells, m, integ)
            if lim["stiffnesses"]:
                fu = lim["first_unstable_N_per_m"]
                others.append(
                    f"{m} ({integ}) " + ("stable" if fu is None else f"unstable ≥ {fu:g}")
                )
    why = (
        "the contact task is not in the configuration"
        if "contact" not in cfg.tasks
        else "no contact cells for " + ", ".join(missing)
        if missing
        else "the energy growth rate is NaN for " + ", ".join(nan)
        if nan
        else ""
    )
    return Claim(
        "stiff_contact",
        text,
        not why and unstable == 0,
        "; ".join(parts)
        + ". Others: "
        + (", ".join(others) or "—")
        + (
            f". Fails: {unstable} VCAC cell(s) (variant × integrator × K) with an unstable seed"
            if unstable
            else ""
        ),
        Source.paper("000", "§V-A.2"),
        None if why else unstable,
        "cells",
        "= 0 VCAC cells with an unstable seed",
        why,
    )


def _nan_growth(cells: dict, method: str, integrator: str) -> list[str]:
    """The trials ("<cell> seed <s>") of ``method`` and ``integrator`` in the contact sweep
    whose energy growth rate is NaN: :func:`~..measures.contact_stability` calls such a trial
    stable (growth > threshold is False for NaN), so a claim must not count it so."""
    out = []
    for name, c in cells.items():
        k = c["key"]
        if k["task"] != "contact" or k["method"] != method or k["integrator"] != integrator:
            continue
        growth = c.get("per_seed", {}).get("energy_growth_per_s")
        if growth is not None:
            out += [
                f"{name} seed {s}" for s, g in zip(c["seeds"], growth, strict=True) if math.isnan(g)
            ]
    return out


def penalty_prediction(cells: dict, cfg: ComparisonConfig) -> Claim:
    """The sampled penalty wall's measured threshold against the linear discrete-time one.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.
        cfg: The study's configuration.

    Returns:
        The claim; its figure is the predicted K [N/m] (:func:`~..measures.penalty_zoh_threshold`
        at the detection threshold), to lie between the largest stable and the first unstable
        K of the ``zoh`` sweep.
    """
    text = (
        "The sampled penalty wall (force held over the tick) loses stability where the linear "
        "discrete-time analysis of the wall + hand + mass–damper predicts: its energy grows "
        f"faster than the detection threshold ({cfg.contact.growth_threshold:g}/s) from the "
        "predicted K on"
    )
    lim = stability_limit(cells, "penalty", "zoh")
    if "contact" not in cfg.tasks or "zoh" not in cfg.contact.integrators:
        why = "no contact sweep with the 'zoh' integrator in the configuration"
        return Claim("penalty_prediction", text, False, why, OWN, why_not=why)
    if not lim["stiffnesses"]:
        why = "no penalty cell of the contact sweep"
        return Claim("penalty_prediction", text, False, why, OWN, why_not=why)
    nan = _nan_growth(cells, "penalty", "zoh")
    g = cfg.gains
    hand = (OPERATOR.stiffness, OPERATOR.damping)  # K_h, B_h of the operator pressing the rail
    args = (g.mass, g.damping, g.normal_damping, hand, cfg.dt)
    K_marginal = penalty_zoh_threshold(*args)
    K_pred = penalty_zoh_threshold(*args, growth=cfg.contact.growth_threshold)
    lo, hi = lim["largest_stable_N_per_m"], lim["first_unstable_N_per_m"]
    ok = (lo is None or lo < K_pred) and (hi is None or K_pred <= hi)
    return Claim(
        "penalty_prediction",
        text,
        ok,
        f"predicted: growth > {cfg.contact.growth_threshold:g}/s from K = {K_pred:.3g} N/m "
        f"(spectral radius > 1 from {K_marginal:.3g} N/m, growing too slowly below the first "
        f"to be told from noise in a trial); measured: largest stable {_fmt(lo, ' N/m')}, "
        f"first unstable {_fmt(hi, ' N/m')}",
        OWN,
        K_pred,
        "N/m",
        f"largest stable ({_fmt(lo, ' N/m')}) < predicted K ≤ first unstable ({_fmt(hi, ' N/m')})",
        "the energy growth rate is NaN for " + ", ".join(nan) if nan else "",
    )
