"""Set geometry and set conditions shared by the controllers (numpy; solver-free).

- :mod:`oatrace.sets.geometry`: `Ellipsoid`, `Polytope`, planar drawing (`polygon_2d`,
  `ellipse_2d`).
- :mod:`oatrace.sets.guide`: guide paths and where an ellipsoid meets them.
- :mod:`oatrace.sets.conditions`: RPI / one-step / containment / displacement LMIs as numeric
  matrices, for re-checks.
- :mod:`oatrace.sets.poly`: polynomials, monomial bases, Gram coefficient maps, Newton and
  diagonal basis pruning (numpy/scipy).
- :mod:`oatrace.sets.lmi`, :mod:`oatrace.sets.sos`: the LMI conditions and SOS (Gram)
  constraints as cvxpy constraints (the solver adapters; the only modules here importing
  cvxpy, not imported by this package).
"""

from oatrace.sets.geometry import ELLIPSE_POINTS, Ellipsoid, Polytope, ellipse_2d, polygon_2d

__all__ = ["ELLIPSE_POINTS", "Ellipsoid", "Polytope", "ellipse_2d", "polygon_2d"]
