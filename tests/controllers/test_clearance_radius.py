"""The clearance radius keeps the straight path between two samples clear, not only them."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from oatrace.controllers.settheoretic.design import clearance_radius, step_length
from oatrace.models import double_integrator


def _segment_distance(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> float:
    d = b - a
    dd = float(d @ d)
    t = 0.0 if dd < 1e-30 else float(np.clip((q - a) @ d / dd, 0.0, 1.0))
    return float(np.linalg.norm(a + t * d - q))


def test_step_length_of_the_double_integrator() -> None:
    # p+ - p = T (v + v+)/2 with |v|, |v+| <= v_max per axis (v+ loosened by w): sqrt(2) T v_max
    m = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
    L = step_length(m)
    assert abs(L - (np.sqrt(2) * 0.25 * (0.4 + 0.4 + 0.005) + 0.005)) < 1e-9
    # no admissible step moves further: random speeds and accelerations with v, v+ in the box
    rng = np.random.default_rng(0)
    v = rng.uniform(-0.4, 0.4, (20000, 2))
    a = rng.uniform(-0.5, 0.5, (20000, 2))
    ok = np.all(np.abs(v + 0.5 * a) <= 0.4, axis=1)
    dp = 0.5 * v[ok] + 0.125 * a[ok]
    assert np.linalg.norm(dp, axis=1).max() <= L and np.linalg.norm(dp, axis=1).max() > 0.27
    r_c = clearance_radius(m, 0.3)
    assert abs(r_c - np.hypot(0.3, L / 2)) < 1e-12 and r_c > 0.3


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.05, 1.0),
    st.floats(0.01, 0.8),
    st.floats(0.0, 1.0),
    st.floats(0.0, 2 * np.pi),
    st.floats(0.0, 2 * np.pi),
    st.floats(0.0, 1.0),
)
def test_segment_between_clear_samples_keeps_the_radius(
    r: float, L: float, extra: float, alpha: float, beta: float, frac: float
) -> None:
    """Samples at >= r_c from a point q (the worst obstacle: a set's nearest point acts as
    one), joined by a segment of length <= L, keep the segment >= r from q."""
    r_c = float(np.hypot(r, L / 2))
    a = (r_c + extra) * np.array([np.cos(alpha), np.sin(alpha)])
    b = a + frac * L * np.array([np.cos(beta), np.sin(beta)])
    assume(np.linalg.norm(b) >= r_c)
    assert _segment_distance(a, b, np.zeros(2)) >= r - 1e-9


def test_the_bound_is_tight() -> None:
    """The symmetric chord of length L at r_c comes exactly to r; without the allowance
    (samples at r) it cuts in by r - sqrt(r^2 - L^2/4)."""
    r, L = 0.3, 0.29
    for ends, expect in ((np.hypot(r, L / 2), r), (r, np.sqrt(r**2 - L**2 / 4))):
        h = np.sqrt(ends**2 - L**2 / 4)
        a, b = np.array([-L / 2, h]), np.array([L / 2, h])
        assert abs(_segment_distance(a, b, np.zeros(2)) - expect) < 1e-12
    assert r - np.sqrt(r**2 - L**2 / 4) > 0.03
