"""The set types: Zonotope, ConstrainedZonotope, HPolytope."""

from ._base import ConvexSet
from .constrained import ConstrainedZonotope
from .hpolytope import HPolytope
from .zonotope import Zonotope

__all__ = ["ConvexSet", "Zonotope", "ConstrainedZonotope", "HPolytope"]
