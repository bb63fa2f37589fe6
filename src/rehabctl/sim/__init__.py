"""Closed loops in simulation: simulated operators, virtual-only rollouts, MuJoCo robots."""

from .operator import BandLimitedNoise, EllipseIntent, ImpedanceOperator, Intent
from .virtual import VirtualLoop

__all__ = ["BandLimitedNoise", "EllipseIntent", "ImpedanceOperator", "Intent", "VirtualLoop"]
