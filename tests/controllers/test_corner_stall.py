"""The last fallback of `design`: a stall at a corner of an obstacle family's ring, left by
every saturation_tol fallback, designed again with the new equilibria deeper inside the
saturated sets (shrink x `SHRINK_FALLBACK`, issue 16, generated switching scene 91).

The scene is the corner of generated switching scene 91's family obstacle1_1 on a smaller
obstacle (a shorter ring, the same corner): the ring at 0.8 m around a box, from a goal on
its left side 0.36 m below the top-left corner, up and then right along the top. The stall
itself is a numerical event (on the design that found it, the second one-step set around the
thin RPI set past the corner failed in every solver, and the same goal one ulp lower did not
stall; on today's acceptance rules this scene no longer stalls): so the tests make every
design at the configured shrink stall, and let the fallback design the real scene deeper.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("cvxpy")

from oatrace.analysis.certificates import Verdict, offline_sets
from oatrace.controllers.settheoretic import DesignOptions, Scene, SetTheoreticConfig, cvx, design
from oatrace.controllers.settheoretic.design import Stalled
from oatrace.controllers.settheoretic.families import ring_loop
from oatrace.models import double_integrator
from oatrace.record.reader import recording_from_messages
from oatrace.sets import Polytope
from oatrace.sets.conditions import containment_lmi, one_step_lmi, rpi_lmi
from oatrace.sim.loop import linear_model_info, set_message
from oatrace.trace import Obstacle, SetTheoreticParams, World

# the obstacle families' configuration of the generated switching scenes
CFG = SetTheoreticConfig(lam=0.99, terminal_lam=0.95, saturation_tol=0.1, position_weight=10.0,
                         shrink=0.9, min_segment_sets=4, max_sets=600)  # fmt: skip
MODEL = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
BOX = Polytope.box([6.51, 5.57], [6.61, 5.67])  # top-left corner as scene 91's Ob1_1
GOAL = np.array([5.71, 6.110672167396261, 0.0, 0.0])
ENV_LO, ENV_HI = np.zeros(2), np.array([14.0, 14.0])
SCENE = Scene(goal=GOAL, start=GOAL, obstacles=[BOX], env_lo=ENV_LO, env_hi=ENV_HI,
              robot_radius=0.3, obstacle_names=["box"])  # fmt: skip
RING = DesignOptions(family="ring", path=ring_loop(BOX, 0.8, GOAL[:2]), loop=True)


@pytest.fixture(autouse=True)
def _clarabel_only(monkeypatch):
    """CLARABEL alone: SCS, the fallback solver, fails on the same sets and takes most of the
    time of a stalled design; with it the design below is bit-identical (measured: 120 sets,
    220 s against 5.5 s on a loaded 2-core machine)."""
    monkeypatch.setattr(cvx, "design_solvers", lambda: ("CLARABEL",))


def _checked(d):
    """offline_sets of the checker on a recording of the model, the world and the sets."""
    info = linear_model_info(MODEL, SetTheoreticParams(), radius=0.3)
    world = World(lower=ENV_LO, upper=ENV_HI, obstacles=(Obstacle(scenario=0, name="box",
                  H=BOX.H, g=BOX.g),), scenarios=(0,), robot_radius=0.3, start=GOAL[:2],
                  goal=GOAL[:2])  # fmt: skip
    return offline_sets(recording_from_messages([info, world, *map(set_message, d.sets)], {}, None))


@pytest.fixture
def stalls_at_the_configured_shrink(monkeypatch):
    """Every design at CFG.shrink (the first and its saturation_tol fallbacks) stalls."""
    import importlib

    mod = importlib.import_module("oatrace.controllers.settheoretic.design")
    real = mod._design_once

    def once(model, scene, cfg, options=None, **kw):
        if cfg.shrink == CFG.shrink:
            raise Stalled("family ring stalled at the equilibrium (6.15, 6.47): segment 3's "
                          "sets reach no further along the guide path")
        return real(model, scene, cfg, options, **kw)

    monkeypatch.setattr(mod, "_design_once", once)


def test_a_corner_stall_is_designed_with_the_equilibria_deeper(stalls_at_the_configured_shrink):
    d = design(MODEL, SCENE, CFG, RING)
    assert d.notes == ("saturation_tol 0.1 stalled, and so did saturation_tol 0.3 (stalled), "
                       "1 (stalled); designed with shrink 0.72 (fallback)",)
    assert d.n_segments >= 3
    for s in d.sets:
        for c in s.certificates:
            x = c.data
            if c.kind == "rpi":
                X = rpi_lmi(x["Q"], x["K"], x["lam"][0], x["A"], x["B"], x["G"])
            elif c.kind == "one_step":
                X = one_step_lmi(x["W"], x["lam"][0], x["M"], x["G"], x["Q_prev"])
            else:
                X = containment_lmi(x["c_inner"], x["Q_inner"], x["c_outer"], x["Q_outer"],
                                    x["tau"][0])  # fmt: skip
            assert np.linalg.eigvalsh(0.5 * (X + X.T))[0] >= -c.tolerance, (s.index, c.kind)
    cert = _checked(d)
    assert cert.verdict is Verdict.HOLDS, cert.reason


def test_a_stall_no_fallback_removes_is_refused_in_one_line(stalls_at_the_configured_shrink):
    """With 20 sets the deeper designs cannot close the ring either: the first refusal, with
    every fallback tried, in one line."""
    with pytest.raises(Stalled) as e:
        design(MODEL, SCENE, replace(CFG, max_sets=20), RING)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("family ring stalled at the equilibrium (6.15, 6.47): segment 3's "
                          "sets reach no further along the guide path; ")
    assert msg.endswith("; the fallback designs with saturation_tol 0.3 (stalled), 1 (stalled) "
                        "and with shrink 0.72 (used up max_sets = 20), 0.54 (used up "
                        "max_sets = 20) failed too")
