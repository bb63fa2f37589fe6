"""rehabctl — constrained physical human–robot interaction for rehabilitation robots.

The short public API (see the README for the math and an example)::

    import rehabctl as rc
    ctrl = rc.VirtualConstraintController(
        rc.MassDamper([10, 10, 10], [15, 15, 15]),
        rc.constraints.Ellipse(center=(0, -0.45), semi_axes=(0.15, 0.20)),
        gains=(25.0, 10.0), strength=1.0)
    theta, dtheta = ctrl.step(theta, dtheta, tau, dt=1e-3)
"""

from . import constraints, control, dynamics, kernels
from .constraints import Constraint
from .control import LawTerms, LinearTransversal, NonlinearTransversal, VirtualConstraintController
from .dynamics import MassDamper, RigidBody, VirtualBounds
from .errors import (
    CompilerUnavailableWarning,
    KernelError,
    NonFiniteInputError,
    NumericalError,
    ParameterError,
    RehabctlError,
)

__version__ = "0.1.0"

# Heavier subpackages (MuJoCo models, simulation, experiments) load on first use.
_LAZY = ("bench", "experiments", "paths", "placement", "robots", "safety", "sim")


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'rehabctl' has no attribute {name!r}")


__all__ = [
    "CompilerUnavailableWarning",
    "Constraint",
    "KernelError",
    "LawTerms",
    "LinearTransversal",
    "MassDamper",
    "NonFiniteInputError",
    "NonlinearTransversal",
    "NumericalError",
    "ParameterError",
    "RehabctlError",
    "RigidBody",
    "VirtualBounds",
    "VirtualConstraintController",
    "__version__",
    "constraints",
    "control",
    "dynamics",
    "kernels",
]
