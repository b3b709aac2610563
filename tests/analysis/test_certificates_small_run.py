"""Every certificate on a real closed-loop run of the set-theoretic controller (tests/conftest.py),
and a few tampers of that run that each certificate must catch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    ALL_CERTIFICATES,
    Verdict,
    membership_claims,
    membership_successor,
    obstacle_clearance,
    offline_sets,
    online_feasibility,
    solver_status,
    uub,
)
from oatrace.core import Mode
from oatrace.record.reader import recording_from_messages
from oatrace.trace import ControllerStep, EllipsoidSet, PolytopeSet, State, World


def _rec(meta, msgs):
    return recording_from_messages(msgs, {}, meta.config_toml if meta else None)


def _replace(msgs, pred, **changes):
    out = list(msgs)
    j = next(i for i, m in enumerate(out) if pred(m))
    out[j] = dataclasses.replace(out[j], **changes)
    return out, j


def test_real_run_every_certificate_holds(small_run):
    meta, msgs, _summary = small_run
    rec = _rec(meta, msgs)
    for cert in ALL_CERTIFICATES:
        c = cert(rec)
        assert c.verdict is Verdict.HOLDS, (c.name, c.where, c.reason)


def test_real_run_tampers_are_caught(small_run):
    meta, msgs, _ = small_run
    steps = [m for m in msgs if isinstance(m, ControllerStep)]
    online = next(s for s in steps if s.mode is Mode.ONLINE_QP and s.k >= 2)
    # lie about k
    bad, _ = _replace(msgs, lambda m: m is online, k=online.k + 1, target_k=online.k)
    assert membership_claims(_rec(meta, bad)).verdict is Verdict.VIOLATED
    # break the successor: z(t + dt) far from every set
    nxt = online.t_ns + round(_dt(msgs) * 1e9)
    bad, _ = _replace(msgs, lambda m: isinstance(m, State) and m.t_ns == nxt,
                      z=np.array([0.5, 0.5, 0.0, 0.0]))
    assert membership_successor(_rec(meta, bad)).verdict is Verdict.VIOLATED
    # the status of one online step
    bad, _ = _replace(msgs, lambda m: m is online,
                      stats=dataclasses.replace(online.stats, status=type(online.stats.status)(
                          "error")))
    assert solver_status(_rec(meta, bad)).verdict is Verdict.VIOLATED
    # scale one set's P and W by 1.5
    s = next(m for m in msgs if isinstance(m, EllipsoidSet) and m.index == 5)
    bad, _ = _replace(msgs, lambda m: m is s, P=1.5 * s.P, W=1.5 * s.W)
    assert offline_sets(_rec(meta, bad)).verdict is Verdict.VIOLATED
    # a state moved into the obstacle
    w = next(m for m in msgs if isinstance(m, World))
    ob = w.obstacles[0]
    inside = _interior_point(ob.H, ob.g)
    st = [m for m in msgs if isinstance(m, State)][10]
    bad, _ = _replace(msgs, lambda m: m is st, z=np.array([*inside, 0.0, 0.0]))
    assert obstacle_clearance(_rec(meta, bad)).verdict is Verdict.VIOLATED
    # end the run early (before T_0)
    first0 = next(s.t_ns for s in steps if s.k == 0)
    cut = [m for m in msgs if getattr(m, "t_ns", 0) < first0 - 2_000_000_000]
    assert uub(_rec(meta, cut)).verdict is Verdict.VIOLATED


def _dt(msgs):
    from oatrace.trace import ModelInfo

    return next(m for m in msgs if isinstance(m, ModelInfo)).dt


def _interior_point(H, g):
    from scipy.optimize import linprog

    # Chebyshev centre of {H p <= g}
    nrm = np.linalg.norm(H, axis=1)
    res = linprog([0, 0, -1], A_ub=np.hstack([H, nrm[:, None]]), b_ub=g,
                  bounds=[(None, None)] * 2 + [(0, None)])
    return res.x[:2]


def test_real_run_with_solver_failures_is_flagged(small_cfg):
    pytest.importorskip("cvxpy")
    from oatrace.sim import run_experiment
    from oatrace.trace import MemoryRecorder

    mem = MemoryRecorder()
    with mem:
        run_experiment(small_cfg, mem, fail_at_steps=frozenset({5}))
    c = solver_status(_rec(mem.meta, mem.messages))
    assert c.verdict is Verdict.VIOLATED
    assert c.values["failures"] >= 1 and "t=2.5 s" in c.where


def test_a_set_of_another_kind_makes_offline_sets_inconclusive(small_run):
    """offline_sets checks ellipsoids only: a polytope in a family is unchecked evidence,
    so the certificate that holds on the run alone is INCONCLUSIVE and names the polytope."""
    meta, msgs, _ = small_run
    ells = [m for m in msgs if isinstance(m, EllipsoidSet)]
    fam = ells[0].family
    k = max(s.index for s in ells if s.family == fam) + 1
    box = PolytopeSet(family=fam, index=k, scenario=0, H=np.vstack([np.eye(4), -np.eye(4)]),
                      g=np.ones(8))
    at = msgs.index(ells[-1]) + 1
    mixed = _rec(meta, [*msgs[:at], box, *msgs[at:]])
    c = offline_sets(mixed)
    assert c.verdict is Verdict.INCONCLUSIVE, c.reason
    assert f"T^{fam}_{k} (polytope)" in c.reason
    assert f"{len(ells)} sets checked" in c.reason
    # the certificates relating steps to sets see the ellipsoids only, and then never hold
    for cert in (membership_claims, membership_successor, online_feasibility, uub):
        c = cert(mixed)
        assert c.verdict is Verdict.INCONCLUSIVE, (c.name, c.reason)
        assert c.reason.startswith("1 set(s) of a kind this certificate cannot check: "
                                   f"T^{fam}_{k} (polytope); on the ellipsoids alone holds")
        assert c.values["unchecked_sets"] == 1.0
    # polytopes only: nothing to check, and never a HOLDS
    only = [m for m in msgs if not isinstance(m, EllipsoidSet)]
    c = offline_sets(_rec(meta, [*only, box]))
    assert c.verdict is Verdict.INCONCLUSIVE
    assert c.reason == f"no ellipsoid sets; 1 set(s) of a kind this certificate cannot " \
                       f"check: T^{fam}_{k} (polytope)"
