"""The design's fallbacks before a refusal, and the max_sets refusal in the scene's terms
(issue 16)."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("cvxpy")

from oatrace.controllers.settheoretic import SetTheoreticConfig, design
from oatrace.controllers.settheoretic.design import _Designer
from oatrace.core import DesignError
from oatrace.sets import Ellipsoid
from oatrace.sets.conditions import containment_lmi, one_step_lmi, rpi_lmi
from tests.controllers._box_scene import CFG, MODEL, SCENE


def _recheck(D):
    for s in D.sets:
        for c in s.certificates:
            d = c.data
            if c.kind == "rpi":
                X = rpi_lmi(d["Q"], d["K"], d["lam"][0], d["A"], d["B"], d["G"])
            elif c.kind == "one_step":
                X = one_step_lmi(d["W"], d["lam"][0], d["M"], d["G"], d["Q_prev"])
            else:
                X = containment_lmi(d["c_inner"], d["Q_inner"], d["c_outer"], d["Q_outer"],
                                    d["tau"][0])  # fmt: skip
            assert np.linalg.eigvalsh(0.5 * (X + X.T))[0] >= -c.tolerance, (s.index, c.kind)


def test_a_one_step_set_that_cannot_be_designed_ends_its_segment_early(monkeypatch,
                                                                       box_free_design):
    """The first one-step set T_K that follows another one-step set is refused (forced): the
    segment ends at T_{K-1}, the next equilibrium is chosen inside it (T_K is its RPI set);
    the design still reaches the start and every certificate re-checks."""
    free = box_free_design
    K = next(s.index for s, p in zip(free.sets[1:], free.sets, strict=False)
             if not s.local_gain and not p.local_gain)
    assert K - 1 not in free.ended_early
    real = _Designer.solve_one_step

    def refuse_k(self, problem, Q_prev, h_rows, r, um, c, hs, k, **kw):
        if k == K:
            raise DesignError(f"one-step set T_{K} refused (forced)")
        return real(self, problem, Q_prev, h_rows, r, um, c, hs, k, **kw)

    monkeypatch.setattr(_Designer, "solve_one_step", refuse_k)
    D = design(MODEL, SCENE, CFG)
    assert K - 1 in D.ended_early
    assert [i for i in D.ended_early if i < K - 1] == [i for i in free.ended_early if i < K - 1]
    assert D.sets[K].local_gain and K in D.ir  # the next equilibrium's RPI set
    assert not np.allclose(D.sets[K].center, D.sets[K - 1].center)
    assert Ellipsoid(D.sets[-1].center, D.sets[-1].P).level(SCENE.start) <= 1.0
    _recheck(D)


def test_a_one_step_failure_right_after_an_equilibrium_is_still_refused(monkeypatch):
    """With no set of the segment designed there is nothing to end the segment at."""
    def refuse(self, problem, Q_prev, h_rows, r, um, c, hs, k, **kw):
        raise DesignError("one-step set T_1 refused (forced)")

    monkeypatch.setattr(_Designer, "solve_one_step", refuse)
    with pytest.raises(DesignError, match="forced"):
        design(MODEL, SCENE, CFG)


def test_max_sets_is_refused_with_the_path_length_and_the_covered_part(box_free_design):
    cfg = SetTheoreticConfig(lam=0.99, terminal_lam=0.95, saturation_tol=1e-2,
                             position_weight=10.0, shrink=0.8, max_sets=6)
    with pytest.raises(DesignError) as e:
        design(MODEL, SCENE, cfg)
    msg = str(e.value)
    m = re.fullmatch(r"family scenario0: the design used its 6 sets \(max_sets\) before "
                     r"reaching the start: the guide path is ([0-9.]+) m, the sets cover "
                     r"([0-9.]+) m of it from the goal \(raise max_sets, or a larger "
                     r"saturation_tol for fewer sets per segment\); the fallback designs with "
                     r"saturation_tol 0.03 \(used up max_sets = 6\), 0.1 \(used up max_sets = 6\) "
                     r"failed too", msg)
    assert m, msg
    total, covered = float(m[1]), float(m[2])
    assert 0 < covered < total
    full = box_free_design
    assert total == pytest.approx(float(np.sum(np.linalg.norm(np.diff(full.guide_path, axis=0),
                                                              axis=1))), abs=0.06)


def test_a_new_equilibrium_whose_first_one_step_set_fails_is_placed_deeper(monkeypatch,
                                                                           box_free_design):
    """The first one-step set around the first new equilibrium T_J is refused once (forced):
    T_J is designed again deeper inside the saturated set (the next RHO_LEVELS level), the
    design still reaches the start, and every certificate re-checks."""
    free = box_free_design
    J = next(j for j in free.ir[1:] if j not in free.backed_off)
    real = _Designer.solve_one_step
    refused: list[int] = []

    def refuse_once(self, problem, Q_prev, h_rows, r, um, c, hs, k, **kw):
        if k == J + 1 and len(refused) < 2:  # the full-margin and the low-margin attempt
            refused.append(k)
            raise DesignError(f"one-step set T_{k} refused (forced)")
        return real(self, problem, Q_prev, h_rows, r, um, c, hs, k, **kw)

    monkeypatch.setattr(_Designer, "solve_one_step", refuse_once)
    D = design(MODEL, SCENE, CFG)
    assert refused == [J + 1, J + 1] and J in D.backed_off and J in D.ir
    assert [b for b in D.backed_off if b < J] == [b for b in free.backed_off if b < J]
    sat = Ellipsoid(D.sets[J - 1].center, D.sets[J - 1].P)
    assert sat.level(D.sets[J].center) < sat.level(free.sets[J].center)  # deeper inside
    assert Ellipsoid(D.sets[-1].center, D.sets[-1].P).level(SCENE.start) <= 1.0
    _recheck(D)


def test_a_solve_the_checker_would_pass_by_rounding_only_is_not_accepted():
    """Acceptance keeps a whole design_tol inside the checker's tolerance: a one-step set
    whose LMI re-checks at lambda_min in [-tol, 0) (holds for the checker on this machine,
    by less than the rounding of another) is rejected like an inaccurate solve."""
    from oatrace.controllers.settheoretic.design import ACCEPT_LMI, _recheck_one_step

    A = np.array([[1.0, 0.5], [0.0, 1.0]])
    B = np.array([[0.125], [0.5]])
    M, G = np.hstack([A, B]), 0.01 * np.eye(2)
    W = np.diag([0.2, 0.1, 0.05])
    hs = np.array([[1.0, 0.0, 10.0], [-1.0, 0.0, 10.0]])
    tol = 1e-7

    def lmin(t):
        return float(np.linalg.eigvalsh(one_step_lmi(W, 0.9, M, G, t * np.eye(2)))[0])

    lo, hi = 0.0, 10.0  # lambda_min grows with the successor's size t: bisect its zero
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lmin(mid) < 0 else (lo, mid)
    t_in = hi + 5e-7
    t_edge = lo - 1e-8
    assert lmin(t_in) > 0 and -tol <= lmin(t_edge) < ACCEPT_LMI
    args = (M, G)
    rest = (np.ones(1), np.zeros(2), hs, None, tol, 2, 3)
    assert _recheck_one_step(W, 0.9, *args, t_in * np.eye(2), *rest) is None
    err = _recheck_one_step(W, 0.9, *args, t_edge * np.eye(2), *rest)
    assert err is not None and "fails re-check" in str(err)


def _first_set_data():
    """The RPI pair T_0 of generated switching scene 12's family switch2_1 (the first set
    around which no solve passed the acceptance), its rows, model and input room."""
    from pathlib import Path

    z = np.load(Path(__file__).resolve().parents[1] / "data" / "first_set_scene12.npz",
                allow_pickle=False)
    return {k: z[k] for k in z.files}


def test_a_first_set_that_misses_nesting_by_a_little_is_pulled_toward_its_rpi_set():
    from oatrace.controllers.settheoretic import cvx
    from oatrace.controllers.settheoretic.design import (
        ACCEPT_LMI,
        NEST_ACCEPT,
        _recheck_one_step,
        pull_to_rpi,
    )

    d = _first_set_data()
    Q, W_rpi, M, G, um, c, hs = d["P"], d["W"], d["M"], d["G"], d["um"], d["c"], d["hs"]
    lam, tol, n = float(d["lam"][0]), 1e-7, d["P"].shape[0]
    disp = (d["disp_E"], float(d["disp_eps"]))
    h_rows, r = hs[:, :-1], hs[:, -1] - hs[:, :-1] @ c
    prob = cvx.OneStepProblem(M[:, :n], M[:, n:], G, lam, um, len(h_rows), True, margin=1e-5,
                              position_index=(0, 1), position_weight=10.0, disp=disp)
    W, _ = prob.solve(Q, h_rows, r, lam)
    # whatever this machine's solve gave, make it miss the nesting by 5e-8 (scene 12's
    # solve missed it by 5.7e-8): the acceptance refuses it, the checker would not
    scale = max(1.0, float(np.max(np.abs(W[:n, :n]))))
    shift = np.linalg.eigvalsh(W[:n, :n] - Q)[0] + 5e-8 * scale
    W[:n, :n] -= shift * np.eye(n)

    def nest(X):
        return np.linalg.eigvalsh(X[:n, :n] - Q)[0] / max(1.0, float(np.max(np.abs(X[:n, :n]))))

    assert -tol <= nest(W) < -NEST_ACCEPT * tol
    assert np.linalg.eigvalsh(one_step_lmi(W, lam, M, G, Q))[0] >= ACCEPT_LMI
    Wp = pull_to_rpi(W, lam, W_rpi, Q, M, G, tol)
    assert Wp is not None
    assert nest(Wp) >= -NEST_ACCEPT * tol
    assert np.linalg.eigvalsh(one_step_lmi(Wp, lam, M, G, Q))[0] >= ACCEPT_LMI
    assert _recheck_one_step(Wp, lam, M, G, Q, um, c, hs, disp, tol, n, 1) is None
    assert np.linalg.slogdet(Wp[:n, :n])[1] > np.linalg.slogdet(Q)[1]  # still grows
    # an RPI pair that is not invariant (its T_0 shrunk) gives no point to pull toward
    assert pull_to_rpi(W, lam, 0.5 * W_rpi, 0.5 * Q, M, G, tol) is None
