import doctest

import numpy as np

from oatrace.record import _geometry
from oatrace.record._geometry import ellipse_2d, polygon_2d


def test_doctests():
    assert doctest.testmod(_geometry).failed == 0


def test_box_clip_and_loop_points():
    # a half-plane x <= 2 clipped to the box [0, 4]^2 is the rectangle [0, 2] x [0, 4]
    v = polygon_2d(np.array([[1.0, 0.0]]), np.array([2.0]), np.zeros(2), 4 * np.ones(2))
    assert sorted(map(tuple, np.round(v, 12))) == [(0, 0), (0, 4), (2, 0), (2, 4)]
    loop = ellipse_2d(np.zeros(2), np.eye(2), n=8, closed=False)
    strip = ellipse_2d(np.zeros(2), np.eye(2), n=8)
    assert not np.allclose(loop[0], loop[-1]) and np.allclose(strip[0], strip[-1])
    assert ellipse_2d(np.zeros(2), np.zeros((2, 2))) is None
