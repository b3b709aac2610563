"""oatrace.sets.poly: canonical form, algebra laws, evaluation, substitution, Gram maps and
basis pruning, against hand computations and random evaluations."""

import doctest

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oatrace.sets import poly
from oatrace.sets.poly import (
    Poly,
    diagonal_prune,
    gram_map,
    gram_residual,
    half_degree_basis,
    index_of,
    monomials,
    newton_prune,
)

N_VARS = 3


def test_doctests():
    result = doctest.testmod(poly)
    assert result.attempted >= 4 and result.failed == 0


@st.composite
def polys(draw, n=N_VARS, max_terms=5, max_deg=3):
    """Small polynomials with integer coefficients (float arithmetic on them is exact)."""
    T = draw(st.integers(0, max_terms))
    E = draw(st.lists(st.lists(st.integers(0, max_deg), min_size=n, max_size=n),
                      min_size=T, max_size=T))
    c = draw(st.lists(st.integers(-5, 5), min_size=T, max_size=T))
    return Poly(np.array(E, dtype=np.int64).reshape(T, n), np.array(c, dtype=float))


def test_canonical_form_merges_sorts_and_drops_zeros():
    p = Poly([[0, 2], [1, 0], [0, 2], [0, 0], [1, 1]], [1.0, 2.0, -1.0, 3.0, 0.0])
    assert p.exponents.tolist() == [[0, 0], [1, 0]]
    assert p.coefficients.tolist() == [3.0, 2.0]
    assert p.n_vars == 2 and p.n_terms == 2 and p.degree == 1
    assert Poly.zero(2).degree == -1 and Poly.zero(2).n_terms == 0
    with pytest.raises(ValueError, match="read-only"):
        p.coefficients[0] = 1.0


def test_bad_input_is_one_clear_error():
    with pytest.raises(ValueError, match="non-negative"):
        Poly([[-1, 0]], [1.0])
    with pytest.raises(ValueError, match="coefficients"):
        Poly([[1, 0]], [1.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        Poly([[1, 0]], [np.nan])
    with pytest.raises(ValueError, match="variables"):
        Poly.variables(2)[0] + Poly.variables(3)[0]
    with pytest.raises(ValueError, match="points"):
        Poly.variables(2)[0](np.zeros((4, 3)))
    with pytest.raises(ValueError, match="power"):
        Poly.variables(2)[0] ** -1


def test_hand_computed_products_and_powers():
    x, y = Poly.variables(2)
    # (x + 2y)(x - y) = x^2 + x y - 2 y^2
    p = (x + 2 * y) * (x - y)
    assert p.exponents.tolist() == [[2, 0], [1, 1], [0, 2]]
    assert p.coefficients.tolist() == [1.0, 1.0, -2.0]
    # (x + 1)^3 = x^3 + 3x^2 + 3x + 1
    q = (x + 1) ** 3
    assert [q.coefficient(e) for e in ([0, 0], [1, 0], [2, 0], [3, 0])] == [1, 3, 3, 1]
    assert q.coefficient([0, 1]) == 0.0
    # (x - y)^2 (x + y)^2 = x^4 - 2 x^2 y^2 + y^4
    r = (x - y) ** 2 * (x + y) ** 2
    assert r == Poly([[4, 0], [2, 2], [0, 4]], [1.0, -2.0, 1.0])
    assert (r / 2).coefficients.tolist() == [0.5, -1.0, 0.5]
    assert (1 - x).coefficients.tolist() == [1.0, -1.0]
    assert (x**2 * y).degree_in([1]) == 1 and (x**2 * y).degree_in(0) == 2


def test_derivative_by_hand():
    x, y = Poly.variables(2)
    p = 3 * x**2 * y + y**3 - 2 * x + 5
    assert p.diff(0) == 6 * x * y - 2
    assert p.diff(1) == 3 * x**2 + 3 * y**2


@settings(max_examples=60, deadline=None)
@given(polys(), polys(), polys())
def test_ring_laws(p, q, r):
    assert p + q == q + p
    assert p * q == q * p
    assert (p + q) + r == p + (q + r)
    assert (p * q) * r == p * (q * r)
    assert p * (q + r) == p * q + p * r
    assert p - p == Poly.zero(N_VARS)
    assert p * 1 == p and p * 0 == Poly.zero(N_VARS)
    assert p**2 == p * p and p**0 == Poly.constant(1.0, N_VARS)


@settings(max_examples=60, deadline=None)
@given(polys(), polys(), st.integers(0, 2**32 - 1))
def test_evaluation_is_a_ring_homomorphism(p, q, seed):
    X = np.random.default_rng(seed).uniform(-1.5, 1.5, size=(7, N_VARS))
    assert np.allclose((p * q)(X), p(X) * q(X))
    assert np.allclose((p - 2 * q)(X), p(X) - 2 * q(X))
    assert np.allclose((p**3)(X), p(X) ** 3)


@settings(max_examples=40, deadline=None)
@given(polys(max_terms=4, max_deg=2), polys(n=2, max_terms=3, max_deg=2),
       polys(n=2, max_terms=3, max_deg=2), polys(n=2, max_terms=3, max_deg=2),
       st.integers(0, 2**32 - 1))
def test_composition_evaluates_as_substitution(p, f0, f1, f2, seed):
    Z = np.random.default_rng(seed).uniform(-1.2, 1.2, size=(5, 2))
    F = np.column_stack([f0(Z), f1(Z), f2(Z)])
    assert np.allclose(p.compose([f0, f1, f2])(Z), p(F), rtol=1e-9, atol=1e-9)


def test_composition_by_hand_and_a_constant_substitute():
    x, y = Poly.variables(2)
    z, w = Poly.variables(2)
    # p(x, y) = x y + y^2 at x = z + w, y = z w:  z^2 w + z w^2 + z^2 w^2
    p = x * y + y**2
    assert p.compose([z + w, z * w]) == z**2 * w + z * w**2 + z**2 * w**2
    assert p.compose([2.0, z]) == 2 * z + z**2
    with pytest.raises(ValueError, match="substitutes"):
        p.compose([z])


def test_one_point_evaluation_and_a_hand_value():
    x, y = Poly.variables(2)
    p = x**4 * y**2 + x**2 * y**4 - 3 * x**2 * y**2 + 1  # Motzkin: 0 at |x| = |y| = 1
    assert p(np.array([1.0, -1.0])) == 0.0
    assert np.allclose(p(np.array([[0.0, 0.0], [2.0, 1.0]])), [1.0, 16 + 4 - 12 + 1])


def test_monomial_bases():
    assert monomials(2, 2).tolist() == [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    assert len(monomials(6, 3)) == 84  # C(6 + 3, 3)
    assert len(monomials(4, 4, min_degree=2)) == 70 - 5  # C(8, 4) minus degrees 0, 1
    assert monomials(3, 2, variables=[0, 2]).tolist() == [
        [0, 0, 0], [1, 0, 0], [0, 0, 1], [2, 0, 0], [1, 0, 1], [0, 0, 2]]


def test_gram_map_by_hand():
    # m = (1, x, y): m^T G m = G00 + 2 G01 x + 2 G02 y + G11 x^2 + 2 G12 x y + G22 y^2
    gm = gram_map(monomials(2, 1))
    assert gm.monomials.tolist() == [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    assert gm.index.tolist() == [[0, 1, 2], [1, 3, 4], [2, 4, 5]]
    G = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 5.0], [3.0, 5.0, 6.0]])
    assert gm.coefficients(G).tolist() == [1.0, 4.0, 6.0, 4.0, 10.0, 6.0]
    A = gm.matrix()
    assert A.shape == (6, 9)
    assert np.allclose(A @ G.ravel(order="F"), gm.coefficients(G))


def test_gram_map_matches_the_sum_of_products():
    rng = np.random.default_rng(0)
    B = monomials(3, 2)
    L = rng.normal(size=(len(B), len(B)))
    G = L @ L.T
    m = [Poly.monomial(b) for b in B]
    direct = Poly.zero(3)
    for i in range(len(B)):
        for j in range(len(B)):
            direct = direct + G[i, j] * m[i] * m[j]
    assert gram_map(B).poly(G).allclose(direct, atol=1e-12)
    assert gram_residual(direct, B, G) < 1e-12
    X = rng.normal(size=(20, 3))
    M = np.column_stack([mi(X) for mi in m])
    assert np.allclose(direct(X), np.einsum("ni,ij,nj->n", M, G, M))
    # the residual sees a perturbed coefficient
    assert gram_residual(direct + 1e-3 * Poly.variables(3)[0], B, G) == pytest.approx(1e-3)


def test_index_of():
    table = np.array([[0, 0], [1, 0], [0, 1]])
    assert index_of(np.array([[0, 1], [2, 2], [0, 0]]), table).tolist() == [2, -1, 0]


def test_newton_prune_motzkin_by_hand():
    x, y = Poly.variables(2)
    motzkin = x**4 * y**2 + x**2 * y**4 - 3 * x**2 * y**2 + 1
    full = half_degree_basis(motzkin)
    assert len(full) == 10  # all monomials of degree <= 3
    # half the Newton polytope conv{0, (4,2), (2,4), (2,2)}/2: 1, x y, x^2 y, x y^2
    assert newton_prune(motzkin, full).tolist() == [[0, 0], [1, 1], [2, 1], [1, 2]]


def test_newton_prune_keeps_what_an_sos_decomposition_uses():
    rng = np.random.default_rng(1)
    B = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1], [2, 0, 1]])
    L = rng.normal(size=(4, 4))
    p = gram_map(B).poly(L @ L.T)
    kept = newton_prune(p, monomials(3, 3))
    assert len(monomials(3, 3)) == 20 and len(kept) < 20
    assert np.all(index_of(B, kept) >= 0)
    assert diagonal_prune(p, kept).shape[0] <= kept.shape[0]


def test_diagonal_prune_by_hand():
    # p = x^2 y^2 + 1: basis (1, x, y, x y). x^2 and y^2 are absent from p and produced by
    # no off-diagonal product of (1, x, y, x y) (1 * x^2 is not there), so x, y go.
    x, y = Poly.variables(2)
    p = x**2 * y**2 + 1
    B = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    assert diagonal_prune(p, B).tolist() == [[0, 0], [1, 1]]
    # with x^2 in the basis, x^2 = 1 * x^2 is an off-diagonal product, so x stays
    B2 = np.array([[0, 0], [1, 0], [2, 0]])
    assert diagonal_prune(p, B2).tolist() == [[0, 0]]  # x^4 absent: x^2 goes, then x
    assert diagonal_prune(p + x**4, B2).tolist() == [[0, 0], [1, 0], [2, 0]]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 19), min_size=1, max_size=8, unique=True), st.integers(0, 2**32 - 1))
def test_pruning_keeps_every_monomial_of_a_positive_definite_gram_form(rows, seed):
    # p = m_B^T G m_B with G > 0: the vertices of conv(2B) cannot cancel, so N(p) = conv(2B)
    # and pruning the full basis must keep all of B
    full = monomials(3, 3)
    B = full[sorted(rows)]
    L = np.random.default_rng(seed).normal(size=(len(B), len(B)))
    p = gram_map(B).poly(L @ L.T + np.eye(len(B)))
    kept = diagonal_prune(p, newton_prune(p, full))
    assert np.all(index_of(B, kept) >= 0)
    assert len(kept) <= len(full)


def test_quadratic_form_with_a_center_evaluates():
    from oatrace.sets.poly import quadratic_form

    rng = np.random.default_rng(5)
    P = rng.normal(size=(2, 2))
    c = np.array([0.5, -1.0])
    q = quadratic_form(P, 3, variables=[0, 2], center=c)
    X = rng.normal(size=(10, 3))
    D = X[:, [0, 2]] - c
    assert np.allclose(q(X), np.einsum("ni,ij,nj->n", D, P, D))
    assert q.degree_in(1) == 0 and q.degree == 2


def test_compose_map_is_the_linear_map_of_substitution():
    from oatrace.sets.poly import compose_map

    x, y = Poly.variables(2)
    p = 2 * x**2 * y - y + 3
    U, M = compose_map(p.exponents, [x + y, x * y])
    assert M.shape == (U.shape[0], p.n_terms)
    assert Poly(U, M @ p.coefficients) == p.compose([x + y, x * y])
