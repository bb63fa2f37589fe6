"""Constraints h(θ) = 0 as CasADi expressions (paper 000 §II-B, eq. 20, 28, §V-C.4).

Every constraint states h(θ; p); J = ∂h/∂θ and the drift term come from automatic
differentiation (:meth:`Constraint.derivatives`), except where a closed form is much cheaper:
the kinematic constraints given ``frame_motion`` functions use geometric Jacobians and the
chains' bias accelerations, and differentiate only the small pose chart. Shapes: :class:`Affine`, :class:`Plane`, :class:`Sphere`, :class:`Circle`,
:class:`Ellipse`; regions: :class:`Interval`, :class:`Box`; paths: :class:`Segment`; any user
expression: :class:`Implicit`; kinematic: :class:`FramePose`, :class:`RelativePose`
(eq. 21–24); several at once: :class:`Stack` (or ``c1 & c2``).
"""

from .base import Constraint, Implicit, Stack, directional_derivatives, stack
from .kinematic import FramePose, RelativePose, motion_from_fk, so3_log, zyx_angles
from .regions import Box, Interval, Segment, interval_function
from .shapes import Affine, Circle, Ellipse, Plane, Sphere

__all__ = [
    "Affine",
    "Box",
    "Circle",
    "Constraint",
    "Ellipse",
    "FramePose",
    "Implicit",
    "Interval",
    "Plane",
    "RelativePose",
    "Segment",
    "Sphere",
    "Stack",
    "directional_derivatives",
    "interval_function",
    "motion_from_fk",
    "so3_log",
    "stack",
    "zyx_angles",
]
