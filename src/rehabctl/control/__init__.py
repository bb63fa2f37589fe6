"""Control laws built symbolically: VCAC (paper 000 eq. 12) and its transversal laws; the
guiding virtual fixture (paper 002 eq. 5–8, 24–27) and the Cartesian impedance of a redundant
arm (paper 002 eq. 9–15, 30–32)."""

from .fixture import ElasticTerms, FixtureOutput, GuidingFixture, Storage, saturation_radius
from .impedance import (
    CartesianImpedance,
    FixtureImpedanceController,
    ImpedanceGains,
    SenseOutput,
    joint_range_objective,
)
from .transversal import LinearTransversal, NonlinearTransversal
from .vcac import LawTerms, VirtualConstraintController

__all__ = [
    "CartesianImpedance",
    "ElasticTerms",
    "FixtureImpedanceController",
    "FixtureOutput",
    "GuidingFixture",
    "ImpedanceGains",
    "LawTerms",
    "LinearTransversal",
    "NonlinearTransversal",
    "SenseOutput",
    "Storage",
    "VirtualConstraintController",
    "joint_range_objective",
    "saturation_radius",
]
