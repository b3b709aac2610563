"""Ellipsoids, polytopes, containment."""

from oatrace.sets._sets import Ellipsoid, Polytope

__all__ = ["Ellipsoid", "Polytope"]
