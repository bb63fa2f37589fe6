"""``rehabctl soak``'s targets: the safety layer's own (:mod:`rehabctl.safety.fuzz`) and the two
that need an experiment or the simulator — the bimanual relative pose and paper 002's fixture on
the Panda in MuJoCo (:mod:`rehabctl.bench.cobot_soak`)."""

from __future__ import annotations

from collections.abc import Sequence

from ..safety import fuzz

#: Every soak target, in the order ``rehabctl soak`` runs them.
TARGETS = (
    "filter",
    "ellipse",
    "ellipse-mp",
    "box-exp",
    "sine14",
    "relpose14",
    "cobot-filter",
    "cobot",
)


def make_target(name: str) -> fuzz.Target:
    """A soak target by name.

    The bimanual relative pose (closed-form kinematic derivatives; random starts reach relative
    rotations near the log chart's singularity at π, a half turn from the snapshot) and paper
    002's fixture + Cartesian impedance on the Panda in MuJoCo (``cobot``) are built here; the
    others by :func:`rehabctl.safety.fuzz.make_target`.

    Args:
        name: One of :data:`TARGETS`.

    Returns:
        The target, ready for :func:`rehabctl.safety.fuzz.soak`.

    Raises:
        ValueError: For a name not in :data:`TARGETS`.
    """
    if name == "cobot":  # paper 002's controller on the Panda in MuJoCo
        from .cobot_soak import cobot_target

        return cobot_target()
    if name == "relpose14":
        from ..safety import presets
        from .cases import relpose14

        case = relpose14()
        lo, hi = case.controller.dynamics.bounds.lower, case.controller.dynamics.bounds.upper
        cfg = presets.sine14(lower=lo, upper=hi)
        return fuzz._controller_target(name, case.controller, cfg, [case.theta])
    if name not in TARGETS:
        raise ValueError(f"unknown fuzz target {name!r}; known: {TARGETS}")
    return fuzz.make_target(name)


def run_soak(
    steps: int, targets: Sequence[str], seed: int = 0, console=None
) -> list[fuzz.SoakResult]:
    """:func:`rehabctl.safety.fuzz.run_soak` with every target of :data:`TARGETS`.

    Args:
        steps: Fuzzed cycles in total, shared evenly between the targets.
        targets: Names of the targets, in order.
        seed: Seed of the first target.
        console: A rich console for a progress bar (None: no output).

    Returns:
        One result per target, in order.
    """
    return fuzz.run_soak(steps, targets, seed, console, make=make_target)
