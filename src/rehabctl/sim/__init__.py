"""Closed loops in simulation: simulated operators, virtual-only rollouts, MuJoCo robots."""

from .operator import BandLimitedNoise, EllipseIntent, ImpedanceOperator, Intent
from .virtual import Trace, TraceRecorder, VirtualLoop

__all__ = [
    "BandLimitedNoise",
    "EllipseIntent",
    "ImpedanceOperator",
    "Intent",
    "Trace",
    "TraceRecorder",
    "VirtualLoop",
]
