"""Paths by demonstration (paper 002 §III and §IV-A).

* :class:`Path` — an arc-length parameterised B-spline φ(s), s ∈ [0, L], open (s clamped) or
  closed (s wraps): φ, φ′ (unit tangent), φ″ (curvature vector) vectorised in numpy, the same
  spline as a CasADi function for compiled controllers, and a JSON file format.
* :func:`path_from_demonstration` — recorded samples → smoothing B-spline (eq. 28–29, λ mapped
  faithfully, see :mod:`rehabctl.paths.fit`) → arc-length reparameterisation with
  ‖φ′‖ = 1 to a stated tolerance (default 1e-6). The two steps are also available alone
  (:func:`smoothing_fit`, :func:`reparameterize`).
* :func:`figure_eight_demonstration` — a simulated therapist recording of a figure-eight
  (self-intersecting, as the path of Fig. 7) with seeded noise and non-uniform speed.

Example::

    from rehabctl import paths
    demo = paths.figure_eight_demonstration(seed=1)
    path = paths.path_from_demonstration(demo.positions, demo.sample_period, closed=True)
    x, dx, ddx = path.evaluate([0.0, 0.1])
    path.save("figure8.json")
"""

from .demo import Demonstration, figure_eight_demonstration, gerono
from .fit import (
    SmoothingFit,
    lam_from_cutoff,
    path_from_demonstration,
    reparameterize,
    smoothing_fit,
)
from .path import FORMAT, VERSION, Path

__all__ = [
    "FORMAT",
    "VERSION",
    "Demonstration",
    "Path",
    "SmoothingFit",
    "figure_eight_demonstration",
    "gerono",
    "lam_from_cutoff",
    "path_from_demonstration",
    "reparameterize",
    "smoothing_fit",
]
