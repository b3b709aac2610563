"""The SOS family along a path: mapped sets re-checked from their own numbers, hand-offs
proved in rationals, refusals in one line.

Every mapped set's identity is rebuilt from the mapped numbers (centre, P, s, R, Psi) and the
model's own map (``identity_target`` of test_design, the re-checker's arithmetic), never from
the design's assembly or the base chain."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.sos import Definiteness, GramVerdict, check_gram, check_gram_exact, ldl_psd
from oatrace.controllers.sos import terminal_set
from oatrace.controllers.sos.family import (
    FamilyOptions,
    RigidMotion,
    SosFamily,
    certify_handoff,
    family_along_path,
    map_set,
    s_lemma_matrix,
)
from oatrace.core import DesignError
from oatrace.models import DynamicUnicycle
from tests.controllers.sos.test_design import TOL, _chain, identity_target

# two legs, a left turn of 0.02 rad at (0.15, 0): small enough for one turning copy
PATH = np.array([[0.0, 0.0], [0.15, 0.0], [0.35, 0.004]])
OPTS = FamilyOptions(n_straight=8, n_turn=4, sigma=0.9)


@cache
def _family() -> SosFamily:
    return family_along_path(DynamicUnicycle(), PATH, OPTS)


def _exact(M: np.ndarray) -> list[list[Fraction]]:
    return [[Fraction(float(v)) for v in row] for row in M]


def test_small_family_covers_the_path_and_every_set_certifies() -> None:
    model, fam = DynamicUnicycle(), _family()
    assert fam.complete and fam.stopped == ""
    assert {c.kind for c in fam.copies} == {"straight", "turn"}
    assert fam.metres == pytest.approx(float(np.sum(np.linalg.norm(np.diff(PATH, axis=0),
                                                                   axis=1))))
    assert fam.n_sets == sum(len(c.sets) - 1 for c in fam.copies) > 0
    for c in fam.copies:
        for S in c.sets[1:]:
            (cert,) = S.certificates
            r = check_gram(identity_target(S, model), cert.basis, cert.gram, TOL)
            assert r.verdict is GramVerdict.HOLDS, (c.kind, S.k, r.reason)
            # the mapped T_k is the projection of the mapped E_k: Q = L^T P L, L = [I; K]
            assert S.P is not None and S.K is not None
            L = np.vstack([np.eye(6), S.K])
            np.testing.assert_allclose(L.T @ S.P @ L, S.Q, rtol=1e-7, atol=1e-7)
    # the start rest state, heading along the first leg, lies in the family's last copy
    th = math.atan2(*(PATH[1] - PATH[0])[::-1])
    xi = np.array([*PATH[0], math.sin(th), math.cos(th), 0.0, 0.0])
    S = fam.copies[-1].sets[fam.start_set]
    assert float((xi - S.centre) @ S.Q @ (xi - S.centre)) <= 1.0


def test_handoffs_are_proved_in_rationals_and_a_tampered_one_is_not() -> None:
    fam = _family()
    assert len(fam.handoffs) == len(fam.copies) - 1
    for h in fam.handoffs:
        inner = fam.copies[h.chain].sets[0]
        outer = fam.copies[h.into_chain].sets[-1]  # copies are cut at their hand-off set
        assert outer.k == h.into_set and h.margin > 0 and h.lam >= 0
        M = s_lemma_matrix(h.lam, (inner.centre, inner.Q), (outer.centre, outer.Q))
        assert ldl_psd(_exact(M)).definiteness is Definiteness.PD, h
        # the inner set moved 1 m sideways is not inside: the same lam proves nothing
        far = inner.centre + np.array([1.0, 1.0, 0, 0, 0, 0])
        M = s_lemma_matrix(h.lam, (far, inner.Q), (outer.centre, outer.Q))
        assert ldl_psd(_exact(M)).definiteness is Definiteness.NOT_PSD


def test_a_rotated_set_is_proved_exactly_and_a_wrong_rotation_fails() -> None:
    model = DynamicUnicycle()
    g = RigidMotion(Fraction(3, 5), Fraction(4, 5), 12.5, -3.0)  # a Pythagorean triple
    S = map_set(_chain()[3], g)
    assert S.centre[2] == 0.8 and S.centre[3] == 0.6
    (cert,) = S.certificates
    r = check_gram_exact(identity_target(S, model, exact=True), cert.basis, cert.gram)
    assert r.verdict is GramVerdict.HOLDS, r.reason
    # the same Gram matrix with the centre turned the other way proves nothing
    bad = dataclasses.replace(S, centre=S.centre * np.array([1, 1, -1, 1, 1, 1]))
    assert check_gram(identity_target(bad, model), cert.basis, cert.gram, TOL).verdict is \
        GramVerdict.VIOLATED


def test_rigid_motions_are_exact_and_commute_with_the_euler_map() -> None:
    g = RigidMotion.near(2.0, 1.0, -2.0)
    assert g.cos**2 + g.sin**2 == 1 and abs(g.angle - 2.0) < 1e-5
    with pytest.raises(DesignError, match="cos\\^2"):
        RigidMotion(Fraction(1, 2), Fraction(1, 2))
    F = DynamicUnicycle().vform_euler()
    rng = np.random.default_rng(3)
    w = rng.normal(size=(50, 8))
    M = g.matrix()
    t = np.array([g.tx, g.ty, 0, 0, 0, 0, 0, 0])
    lhs = F(w @ M.T + t)
    rhs = F(w) @ M[:6, :6].T + t[:6]
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_a_handoff_that_does_not_contain_is_refused_in_one_line() -> None:
    big, small = terminal_set((1.0, 1.0, 0.5, 0.5, 0.5, 0.5)), terminal_set()
    lam, m = certify_handoff(small, big, 1e-4)  # the default T_0 lies in the big one
    assert m > 1e-4 and lam > 0
    with pytest.raises(DesignError) as err:
        certify_handoff(big, small, 1e-4)
    assert "\n" not in str(err.value) and "refused" in str(err.value)


def test_bad_paths_are_refused_in_one_line() -> None:
    for path, what in (([[0.0, 0.0]], "N >= 2"), ([[0, 0], [0, 0], [1, 0]], "zero length"),
                       ([[0, 0], [1, 0], [2, -1]], "left turns")):
        with pytest.raises(DesignError) as err:
            family_along_path(DynamicUnicycle(), np.array(path, dtype=float), OPTS)
        assert what in str(err.value) and "\n" not in str(err.value)
