"""Control laws built symbolically: VCAC (paper 000 eq. 12) and its transversal laws."""

from .transversal import LinearTransversal, NonlinearTransversal
from .vcac import LawTerms, VirtualConstraintController

__all__ = ["LawTerms", "LinearTransversal", "NonlinearTransversal", "VirtualConstraintController"]
