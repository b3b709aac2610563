import numpy as np
import pytest

from oatrace.core import DesignError
from oatrace.sets import Polytope
from oatrace.sets.guide import advance_on_path, furthest_on_path, guide_path, path_length


def test_guide_path_goes_around_the_obstacle():
    box = Polytope.box([3.0, 3.0], [5.0, 5.0])
    path = guide_path(np.array([1.0, 1.0]), np.array([7.0, 7.0]), [box], np.zeros(2),
                      8 * np.ones(2), clearance=0.3, margin=0.1)  # fmt: skip
    assert np.allclose(path[0], [1, 1]) and np.allclose(path[-1], [7, 7]) and len(path) == 3
    blocker = box.inflate(0.3)
    assert not any(blocker.blocks_segment(a, b) for a, b in zip(path[:-1], path[1:], strict=True))
    assert path_length(path) > np.hypot(6, 6)
    with pytest.raises(DesignError, match="guide path"):
        wall = Polytope.box([3.0, -1.0], [5.0, 9.0])
        guide_path(np.array([1.0, 1.0]), np.array([7.0, 7.0]), [wall], np.zeros(2),
                   8 * np.ones(2), clearance=0.3, margin=0.1)  # fmt: skip


def test_points_on_path_inside_a_disc():
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])  # goal first
    p, s = furthest_on_path(path, np.zeros(2), np.eye(2), 2.0)
    assert np.allclose(p, [2.0, 0.0]) and s == pytest.approx(2.0)
    # a disc around (4, 2) of radius 1 meets only the second segment, 1 m to 3 m along it
    p, s = furthest_on_path(path, np.array([4.0, 2.0]), np.eye(2), 1.0)
    assert np.allclose(p, [4.0, 3.0]) and s == pytest.approx(7.0)
    p, s = advance_on_path(path, 0.0, np.zeros(2), np.eye(2), 2.0, step=0.5)
    assert np.allclose(p, [2.0, 0.0]) and s == pytest.approx(2.0)
    with pytest.raises(DesignError):
        advance_on_path(path, 0.0, np.array([4.0, 2.0]), np.eye(2), 1.0)
    with pytest.raises(DesignError):
        furthest_on_path(path, np.array([9.0, 9.0]), np.eye(2), 1.0)
