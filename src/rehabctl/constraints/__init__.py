"""Constraints h(θ) = 0 as CasADi expressions (paper 000 §II-B, eq. 20, 28, §V-C.4).

Every constraint states only h(θ; p); J = ∂h/∂θ and the drift term come from automatic
differentiation. Shapes: :class:`Affine`, :class:`Plane`, :class:`Sphere`, :class:`Circle`,
:class:`Ellipse`; regions: :class:`Interval`, :class:`Box`; paths: :class:`Segment`; any user
expression: :class:`Implicit`; several at once: :class:`Stack` (or ``c1 & c2``).
"""

from .base import Constraint, Implicit, Stack, directional_derivatives, stack
from .regions import Box, Interval, Segment, interval_function
from .shapes import Affine, Circle, Ellipse, Plane, Sphere

__all__ = [
    "Affine",
    "Box",
    "Circle",
    "Constraint",
    "Ellipse",
    "Implicit",
    "Interval",
    "Plane",
    "Segment",
    "Sphere",
    "Stack",
    "directional_derivatives",
    "interval_function",
    "stack",
]
