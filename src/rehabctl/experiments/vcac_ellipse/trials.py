"""The vcac-ellipse trials: the controller, the simulated operator and the virtual closed loop (perfect tracking)."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from ... import constraints
from ...control import LinearTransversal, VirtualConstraintController
from ...dynamics import MassDamper
from ...sim.operator import BandLimitedNoise, EllipseIntent, ImpedanceOperator
from ...sim.virtual import Trace, VirtualLoop
from .config import EllipseConfig


def build_controller(cfg: EllipseConfig, backend: str = "auto") -> VirtualConstraintController:
    """The VCAC controller of the reproduction: the 3-D mass–damper on the constraint ellipse with the linear transversal law.

    Args:
        cfg: The configuration (mass, damping, ellipse, ωₙ, ζ, correction bound).
        backend: The kernels' backend (:func:`rehabctl.kernels.build`).

    Returns:
        The VCAC controller on the constraint ellipse.
    """
    gains = LinearTransversal.from_natural_frequency(cfg.omega_n, cfg.zeta, 2).gains
    return VirtualConstraintController(
        MassDamper([cfg.mass] * 3, [cfg.damping] * 3),
        constraints.Ellipse(cfg.center, cfg.constraint_axes),
        gains,
        strength=1.0,
        max_correction=cfg.max_correction,
        backend=backend,
    )


def build_operator(cfg: EllipseConfig) -> ImpedanceOperator:
    """The simulated operator: an impedance towards the target ellipse, with band-limited force noise.

    Args:
        cfg: The configuration (target ellipse, operator parameters).

    Returns:
        The operator.
    """
    o = cfg.operator
    return ImpedanceOperator(
        EllipseIntent(cfg.center, cfg.target_axes, period=o.period, phase=np.pi),
        stiffness=o.stiffness,
        damping=o.damping,
        max_force=o.max_force,
        noise=BandLimitedNoise(o.noise_std, o.noise_cutoff_hz),
    )


@functools.lru_cache(maxsize=4)
def _loop(cfg: EllipseConfig) -> VirtualLoop:
    """The compiled closed loop of a configuration (its seed only selects the noise, so the
    loop is built once per process for every seed: call with ``seed = 0``)."""
    return VirtualLoop(build_controller(cfg), build_operator(cfg), cfg.dt)


def virtual_trials(
    cfg: EllipseConfig, ctrl: VirtualConstraintController | None = None
) -> dict[float, Trace]:
    """One virtual trial per γ (perfect tracking), all on the same operator noise (cfg.seed).

    ``ctrl`` (default :func:`build_controller`) lets a test run a modified law.

    Args:
        cfg: The configuration (γ values, duration, start, seed).
        ctrl: The controller (default :func:`build_controller`).

    Returns:
        γ → trace.
    """
    loop = (
        _loop(replace(cfg, seed=0))
        if ctrl is None
        else VirtualLoop(ctrl, build_operator(cfg), cfg.dt)
    )
    return {g: loop.run(cfg.start, cfg.duration, g, seed=cfg.seed) for g in cfg.gammas}
