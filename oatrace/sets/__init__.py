"""Set geometry and set conditions shared by the controllers (numpy; solver-free).

- :mod:`oatrace.sets.geometry`: `Ellipsoid`, `Polytope`, planar drawing (`polygon_2d`,
  `ellipse_2d`).
- :mod:`oatrace.sets.guide`: guide paths and where an ellipsoid meets them.
- :mod:`oatrace.sets.conditions`: RPI / one-step / containment / displacement LMIs as numeric
  matrices, for re-checks.
- :mod:`oatrace.sets.lmi`: the same conditions as cvxpy constraints (the solver adapter; the
  only module here importing cvxpy, not imported by this package).
"""

from oatrace.sets.geometry import ELLIPSE_POINTS, Ellipsoid, Polytope, ellipse_2d, polygon_2d

__all__ = ["ELLIPSE_POINTS", "Ellipsoid", "Polytope", "ellipse_2d", "polygon_2d"]
