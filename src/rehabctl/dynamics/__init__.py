"""Virtual dynamics of the admittance controller (paper 000, eq. 2–4).

``M(θ) θ̈ + C(θ, θ̇) + G(θ) = u``: the per-DoF mass–damper of eq. (2) and a general rigid-body
form of eq. (3), both given symbolically so that the control laws and integrators can be
generated from them, plus optional hard virtual bounds per coordinate.
"""

from .bounds import VirtualBounds
from .models import MassDamper, RigidBody, VirtualDynamics

__all__ = ["MassDamper", "RigidBody", "VirtualBounds", "VirtualDynamics"]
