"""The three copies of an SOS set's one-step map agree (issue 11 review).

The design (``oatrace.controllers.sos.guide.step_map_eval``), the chain checker's polynomial
map (``sos_chain.step_polys``, what the identity is rebuilt with) and the loop checker's
numeric successor (``sos_loop._design_step``, the design-model level it reports) are written
separately on purpose (analysis shares nothing with the producer), so they are compared here
on random points, for both recorded maps and a turning trim. Also: the names the dynamic
unicycle records have units in the report's axis labels.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from oatrace.analysis import _figstyle as fs
from oatrace.analysis.certificates.sos_chain import step_polys
from oatrace.analysis.certificates.sos_loop import _design_step, _Set
from oatrace.controllers.sos.guide import step_map_eval
from oatrace.controllers.sos.moving import MovingSet
from oatrace.models import DynamicUnicycle
from oatrace.models._dynamic_unicycle import INPUTS, RECAST_STATE


def _eval(p, d: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    return sum(float(c) * float(np.prod(d ** np.asarray(a))) for a, c in p)


@pytest.mark.parametrize("step_map", ["euler", "trim_rotation"])
@pytest.mark.parametrize("yaw_rate", [0.0, 0.31, -0.17])
def test_design_chain_and_loop_maps_agree(step_map: str, yaw_rate: float) -> None:
    model = DynamicUnicycle()
    rng = np.random.default_rng(11)
    h = 0.7
    centre = np.array([1.2, -0.4, np.sin(h), np.cos(h), 0.21, yaw_rate])
    tau_c = np.array([0.05, -0.02])
    phys = {"dt": model.dt, "mass": model.m, "wheel_radius": model.r, "inertia": model.I,
            "arm": model.R, "v_max": model.v_max, "tau_max": model.tau_max}
    data = {"centre": centre, "tau_c": tau_c, "step_map": step_map,
            **{k: np.array([v]) for k, v in phys.items()}}
    polys = step_polys(data, exact=False)
    polys_q = step_polys(data, exact=True)
    assert all(isinstance(c, Fraction) for p in polys_q for _, c in p)
    loop_set = _Set(1, centre, np.eye(6), np.eye(8), tau_c, phys, step_map)
    design_set = MovingSet(k=1, centre=centre, Q=np.eye(6), tau_c=tau_c, step_map=step_map)
    for _ in range(20):
        d = rng.normal(scale=0.3, size=8)
        xi, tau = centre + d[:6], tau_c + d[6:]
        chain = np.array([_eval(p, d) for p in polys])
        chain_q = np.array([_eval(p, d) for p in polys_q])
        loop = _design_step(xi, tau, loop_set)
        design = step_map_eval(model, design_set, xi, tau)
        np.testing.assert_allclose(chain, loop, rtol=0, atol=1e-12)
        np.testing.assert_allclose(chain_q, loop, rtol=0, atol=1e-12)
        np.testing.assert_allclose(design, loop, rtol=0, atol=1e-12)
    if step_map == "trim_rotation" and yaw_rate:
        # at the trim the map turns the heading by exactly phi = T theta'_c (Euler does not)
        nxt = _design_step(centre, tau_c, loop_set)
        assert np.isclose(np.arctan2(nxt[2], nxt[3]), h + model.dt * yaw_rate, atol=1e-12)
        assert np.isclose(np.hypot(nxt[2], nxt[3]), 1.0, atol=1e-12)


def test_an_unknown_map_gives_no_successor() -> None:
    phys = {"dt": 0.5, "mass": 5.0, "wheel_radius": 0.1, "inertia": 0.5, "arm": 0.3,
            "v_max": 0.4, "tau_max": 0.45}
    S = _Set(1, np.zeros(6), np.eye(6), np.eye(8), np.zeros(2), phys, "?")
    assert np.isnan(_design_step(np.zeros(6), np.zeros(2), S)).all()


@pytest.mark.parametrize("name", [*RECAST_STATE, *INPUTS])
def test_recorded_unicycle_names_have_units(name: str) -> None:
    assert not fs.quantity(name).endswith("[a.u.]"), name
    assert fs.quantity("tau1") == r"$\tau_1$ [N m]"
