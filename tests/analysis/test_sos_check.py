"""The SOS re-checker (`oatrace.analysis.sos`): float and exact, on Gram matrices built
to hold, to fail, and to be undecidable from the data.

Every witness returned by the checker is re-verified here with our own Fraction sums,
never with the checker's helpers.
"""

from __future__ import annotations

import doctest
import itertools
import sys
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from oatrace.analysis.sos import (
    Definiteness,
    GramStatus,
    GramVerdict,
    Polynomial,
    backend,
    check_gram,
    check_gram_exact,
    gram_form,
    gram_form_exact,
    ldl_psd,
    products,
    project_gram,
)

TOL = 1e-9
RATIONALS = ["flint", "fractions"]


def monomials(n_vars: int, degree: int) -> np.ndarray:
    """All exponents of total degree <= degree, (n, n_vars)."""
    rows = [a for a in itertools.product(range(degree + 1), repeat=n_vars) if sum(a) <= degree]
    return np.array(sorted(rows, key=lambda a: (sum(a), a)), dtype=np.int64)


def exact_form(G: list[list[Fraction]] | np.ndarray, v: tuple[Fraction, ...]) -> Fraction:
    """v^T G v in Fractions (float entries read exactly): our own re-verification."""
    rows = [[Fraction(x) for x in row] for row in (G.tolist() if isinstance(G, np.ndarray) else G)]
    return sum((vi * rows[i][j] * vj for i, vi in enumerate(v) for j, vj in enumerate(v)),
               Fraction(0))


def integer_gram(rng: np.random.Generator, n: int, rank: int | None = None) -> np.ndarray:
    L = rng.integers(-3, 4, size=(n, n if rank is None else rank)).astype(float)
    return L @ L.T


# --- the polynomial arithmetic ------------------------------------------------------------


def test_doctests() -> None:
    import oatrace.analysis.sos as sos

    result = doctest.testmod(sos)
    assert result.failed == 0 and result.attempted >= 5


def test_polynomial_arithmetic() -> None:
    x = Polynomial(2, {(1, 0): 1.0})
    y = Polynomial(2, {(0, 1): 1.0})
    sq = (x + y) * (x + y)
    assert sq.terms == {(2, 0): 1.0, (1, 1): 2.0, (0, 2): 1.0}
    assert (sq - sq).terms == {}
    assert sq.scale(2.0).coefficient((1, 1)) == 4.0
    assert sq.coefficient((3, 0)) == 0
    E, c = sq.to_arrays()
    assert Polynomial.from_arrays(E, c) == sq
    # repeated exponent rows are summed
    assert Polynomial.from_arrays([[1, 0], [1, 0]], [1.0, 2.5]).terms == {(1, 0): 3.5}
    with pytest.raises(TypeError, match="mix float and Fraction"):
        _ = x + Polynomial(2, {(0, 1): Fraction(1, 3)})
    with pytest.raises(ValueError, match="exponents"):
        Polynomial(2, {(1,): 1.0})


def test_gram_form_matches_exact_and_partition() -> None:
    rng = np.random.default_rng(1)
    B = monomials(2, 2)
    G = integer_gram(rng, len(B))
    exact = gram_form_exact(B, [[Fraction(x) for x in row] for row in G.tolist()])
    assert gram_form(B, G).to_fractions() == exact
    # each ordered pair (i, j) lies under exactly one monomial
    pairs = products(B)
    flat = sorted(ij for ij_list in pairs.values() for ij in ij_list)
    assert flat == sorted(itertools.product(range(len(B)), repeat=2))
    # (1 + x)^2 as m^T G m with m = (1, x)
    p = gram_form(np.array([[0], [1]]), np.array([[1.0, 1.0], [1.0, 1.0]]))
    assert p.terms == {(0,): 1.0, (1,): 2.0, (2,): 1.0}


# --- holds: G = L L^T ----------------------------------------------------------------------


@pytest.mark.parametrize("n_vars,degree", [(1, 3), (2, 2), (3, 2)])
def test_integer_LLT_proved(n_vars: int, degree: int) -> None:
    rng = np.random.default_rng(10 * n_vars + degree)
    B = monomials(n_vars, degree)
    G = integer_gram(rng, len(B))
    target = gram_form(B, G)
    f = check_gram(target, B, G, TOL)
    assert f.verdict is GramVerdict.HOLDS and f.status is GramStatus.PD
    assert f.max_residual == 0.0 and f.margin > TOL
    for rational in RATIONALS:
        e = check_gram_exact(target, B, G, rational=rational)
        assert e.verdict is GramVerdict.HOLDS and e.status is GramStatus.PD, e.reason
        assert e.backend == rational and e.projection == 0.0
        assert 0 < e.margin
        # the congruence proof: no pivots, a lower bound on lambda_min
        assert e.pivots == () and e.margin <= np.linalg.eigvalsh(G)[0] * (1 + 1e-9)
        e = check_gram_exact(target, B, G, rational=rational, method="ldl")
        assert e.status is GramStatus.PD and len(e.pivots) == len(B)
        # independent check: the product of the LDL^T pivots is det(G)
        import flint
        det = flint.fmpq_mat(len(B), len(B), [int(x) for x in G.ravel()]).det()
        prod = Fraction(1)
        for d in e.pivots:
            prod *= d
        assert prod == Fraction(int(det.p), int(det.q))


def test_rational_LLT_rounded_gram_projected_and_proved() -> None:
    """G = L L^T with L in (1/7) Z: G is not a float; the recorded G is rounded, the
    target is exact (Fractions), and the exact projection repairs the rounding."""
    rng = np.random.default_rng(3)
    B = monomials(2, 2)
    n = len(B)
    L = [[Fraction(int(rng.integers(-5, 6)), 7) for _ in range(n)] for _ in range(n)]
    Gq = [[sum((L[i][k] * L[j][k] for k in range(n)), Fraction(0)) for j in range(n)]
          for i in range(n)]
    target = gram_form_exact(B, Gq)
    G = np.array([[float(x) for x in row] for row in Gq])
    e = check_gram_exact(target, B, G)
    assert e.status is GramStatus.PD, e.reason
    assert 0 < e.projection < 1e-15 and 0 < e.max_residual < 1e-14
    # the projected matrix matches the target exactly
    assert gram_form_exact(B, project_gram(target, B, G)) == target
    f = check_gram(Polynomial(2, {a: float(c) for a, c in target}), B, G, TOL)
    assert f.status is GramStatus.PD


def test_perturbed_entry_float_within_tol_exact_projected() -> None:
    rng = np.random.default_rng(4)
    B = monomials(2, 2)
    G = integer_gram(rng, len(B))
    target = gram_form(B, G)
    Gp = G.copy()
    Gp[1, 2] += 1e-12  # one entry, not its mirror
    f = check_gram(target, B, Gp, TOL)
    assert f.verdict is GramVerdict.HOLDS
    assert f.max_residual == pytest.approx(1e-12, rel=1e-3)
    e = check_gram_exact(target, B, Gp)
    assert e.status is GramStatus.PD
    # x*y = b_1 + b_2 = b_0 + b_4: 4 ordered pairs share the residual 1e-12
    assert e.projection == pytest.approx(2.5e-13, rel=1e-3)
    # the same perturbation above the tolerance: float violated, exact still proves
    # (the exact mode has no tolerance: the projected G' is a proof by itself)
    Gq = G.copy()
    Gq[1, 2] += 1e-6
    assert check_gram(target, B, Gq, TOL).status is GramStatus.RESIDUAL
    assert check_gram(target, B, Gq, TOL).verdict is GramVerdict.VIOLATED
    assert check_gram_exact(target, B, Gq).status is GramStatus.PD


def test_rank_deficient_float_undecided_exact_psd() -> None:
    rng = np.random.default_rng(5)
    B = monomials(2, 2)
    G = integer_gram(rng, len(B), rank=3)
    target = gram_form(B, G)
    f = check_gram(target, B, G, TOL)
    assert f.verdict is GramVerdict.INCONCLUSIVE and f.status is GramStatus.NEAR_SINGULAR
    for rational in RATIONALS:
        e = check_gram_exact(target, B, G, rational=rational)
        assert e.verdict is GramVerdict.HOLDS and e.status is GramStatus.PSD, e.reason
        assert sum(1 for d in e.pivots if d == 0) == len(B) - 3


# --- violated: a negative eigenvalue -------------------------------------------------------


def test_negative_eigenvalue_violated_with_exact_witness() -> None:
    rng = np.random.default_rng(6)
    B = monomials(2, 2)
    n = len(B)
    G = integer_gram(rng, n)
    w, V = np.linalg.eigh(G)
    G = G - (w[0] + 0.5) * np.outer(V[:, 0], V[:, 0])  # smallest eigenvalue -0.5
    G = 0.5 * (G + G.T)
    target = gram_form(B, G)
    f = check_gram(target, B, G, TOL)
    assert f.verdict is GramVerdict.VIOLATED and f.status is GramStatus.NOT_PSD
    assert f.lambda_min == pytest.approx(-0.5, abs=1e-9)
    assert f.witness is not None and exact_form(G, f.witness) == f.witness_value < 0
    # exact: target recomputed exactly from the recorded floats, so nothing moves
    Gq = [[Fraction(x) for x in row] for row in G.tolist()]
    exact_target = gram_form_exact(B, Gq)
    for rational, method in itertools.product(RATIONALS, ["auto", "ldl"]):
        e = check_gram_exact(exact_target, B, G, rational=rational, method=method)
        assert e.verdict is GramVerdict.VIOLATED and e.status is GramStatus.NOT_PSD
        assert e.projection == 0.0
        assert e.witness is not None and exact_form(Gq, e.witness) == e.witness_value < 0
        assert e.margin < 0


def test_ldl_zero_pivot_cases() -> None:
    F = Fraction
    # zero pivot, nonzero rest of column: indefinite, w = t e_0 + e_1
    r = ldl_psd([[F(0), F(1)], [F(1), F(0)]])
    assert r.definiteness is Definiteness.NOT_PSD and r.witness is not None
    assert exact_form([[F(0), F(1)], [F(1), F(0)]], tuple(r.witness)) == r.value == -1
    # zero pivot after elimination, zero column: PSD
    A = [[F(1), F(1), F(0)], [F(1), F(1), F(0)], [F(0), F(0), F(2)]]
    r = ldl_psd(A)
    assert r.definiteness is Definiteness.PSD and r.pivots == [1, 0, 2]
    # zero pivot after elimination, nonzero column below it: not PSD
    A = [[F(1), F(1), F(1)], [F(1), F(1), F(2)], [F(1), F(2), F(1)]]
    r = ldl_psd(A)
    assert r.definiteness is Definiteness.NOT_PSD and r.witness is not None
    assert exact_form(A, tuple(r.witness)) < 0
    # all zero: PSD
    assert ldl_psd([[F(0)] * 3 for _ in range(3)]).definiteness is Definiteness.PSD


def test_flint_pd_path_agrees_with_python_ldl() -> None:
    """`ldl_pd_flint` (Bareiss in C, leading principal minors) gives the very pivots of
    `ldl_psd`, and declines everything that is not PD."""
    import flint

    from oatrace.analysis.sos._ldl import ldl_pd_flint

    rng = np.random.default_rng(9)
    n = 12
    L = rng.normal(size=(n, n))
    for G, expect in [(L @ L.T + 0.01 * np.eye(n), Definiteness.PD),
                      (integer_gram(rng, n, rank=n - 2), Definiteness.PSD),
                      (L @ L.T - 3 * np.eye(n), Definiteness.NOT_PSD)]:
        G = 0.5 * (G + G.T)
        A = [[flint.fmpq(*x.as_integer_ratio()) for x in row] for row in G.tolist()]
        slow = ldl_psd(A)
        fast = ldl_pd_flint(A)
        assert slow.definiteness is expect
        if expect is Definiteness.PD:
            assert fast is not None and fast.pivots == slow.pivots
        else:
            assert fast is None


def test_congruence_proof_and_its_fallback() -> None:
    """`pd_by_congruence` proves well-conditioned PD matrices with a valid lower bound on
    lambda_min, declines PSD / indefinite / badly conditioned ones; the exact check then
    falls back to the LDL^T, which still proves the Hilbert matrix PD exactly."""
    import flint

    from oatrace.analysis.sos import pd_by_congruence

    rng = np.random.default_rng(11)
    n = 15
    L = rng.normal(size=(n, n))
    G = L @ L.T / n + 0.05 * np.eye(n)
    G = 0.5 * (G + G.T)
    A = [[flint.fmpq(*x.as_integer_ratio()) for x in row] for row in G.tolist()]
    bound = pd_by_congruence(A)
    lam = np.linalg.eigvalsh(G)[0]
    assert bound is not None and 0 < bound <= lam * (1 + 1e-9)
    assert bound > lam / 100  # not a vacuous bound either
    # the same proof in Python integers (the fractions backend): the same bound, exactly
    assert pd_by_congruence([[Fraction(x) for x in row] for row in G.tolist()]) == bound
    assert pd_by_congruence([[flint.fmpq(x) for x in row]
                             for row in integer_gram(rng, 6, rank=4).astype(int).tolist()]) is None
    A[0][0] = -A[0][0]
    assert pd_by_congruence(A) is None
    # Hilbert matrix, n = 14: PD, condition number ~1e19, beyond float Cholesky
    H = flint.fmpq_mat.hilbert(14, 14)
    Hq = [[H[i, j] for j in range(14)] for i in range(14)]
    assert pd_by_congruence(Hq) is None
    assert ldl_psd(Hq).definiteness is Definiteness.PD
    B = monomials(1, 13)  # 1, x, ..., x^13: the Hankel structure of the Hilbert matrix
    Hf = np.array([[float(x) for x in row] for row in Hq])
    target = gram_form_exact(B, [[Fraction(int(x.p), int(x.q)) for x in row] for row in Hq])
    e = check_gram_exact(target, B, Hf)
    assert e.status is GramStatus.PD and len(e.pivots) == 14, e.reason


# --- the Motzkin polynomial: nonnegative, not SOS ------------------------------------------

MOTZKIN = Polynomial(2, {(4, 2): 1.0, (2, 4): 1.0, (2, 2): -3.0, (0, 0): 1.0})


def test_motzkin_newton_basis_forces_negative_diagonal() -> None:
    """On its Newton basis {1, xy, x^2 y, x y^2}, x^2 y^2 is reached only by xy * xy, so
    every Gram matrix satisfying the coefficient equations has G[xy, xy] = -3."""
    B = np.array([[0, 0], [1, 1], [2, 1], [1, 2]])
    assert products(B)[(2, 2)] == [(1, 1)]
    rng = np.random.default_rng(7)
    for _ in range(5):
        G = integer_gram(rng, 4) + rng.normal(size=(4, 4))
        assert project_gram(MOTZKIN, B, G)[1][1] == -3
        for method in ["auto", "ldl"]:
            e = check_gram_exact(MOTZKIN, B, G, method=method)
            assert e.status is GramStatus.NOT_PSD and e.witness is not None
            assert exact_form(project_gram(MOTZKIN, B, G), e.witness) == e.witness_value < 0
        assert check_gram(MOTZKIN, B, G, TOL).verdict is GramVerdict.VIOLATED


@settings(max_examples=25, deadline=None, database=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_motzkin_full_basis_never_proved(seed: int) -> None:
    """On all 10 monomials of degree <= 3 (x^3, y^3, ... are pruned by nothing): the
    Motzkin polynomial is not SOS, so no projected Gram matrix is PSD."""
    rng = np.random.default_rng(seed)
    B = monomials(2, 3)
    G = integer_gram(rng, len(B)) * rng.uniform(0.01, 10)
    e = check_gram_exact(MOTZKIN, B, G)
    assert e.verdict is GramVerdict.VIOLATED and e.status is GramStatus.NOT_PSD
    assert e.witness is not None
    assert exact_form(project_gram(MOTZKIN, B, G), e.witness) < 0
    assert check_gram(MOTZKIN, B, G, TOL).verdict is not GramVerdict.HOLDS


# --- unreachable monomials, bad data -------------------------------------------------------


def test_target_monomial_outside_reach() -> None:
    B = monomials(2, 1)  # 1, x, y: reach is degree <= 2
    G = np.eye(3)
    target = gram_form(B, G) + Polynomial(2, {(3, 0): 0.5})
    f = check_gram(target, B, G, TOL)
    assert f.verdict is GramVerdict.VIOLATED and f.status is GramStatus.UNREACHABLE
    assert f.unreachable == ((3, 0),)
    e = check_gram_exact(target, B, G)
    assert e.verdict is GramVerdict.VIOLATED and e.status is GramStatus.UNREACHABLE
    assert e.unreachable == ((3, 0),) and e.margin == -0.5
    # x*y is reachable (x * y) though m^T G m has no x*y term: a residual, not unreachable
    with_xy = gram_form(B, G) + Polynomial(2, {(1, 1): 0.5})
    assert check_gram(with_xy, B, G, TOL).status is GramStatus.RESIDUAL
    e = check_gram_exact(with_xy, B, G, method="ldl")  # G' = I + 1/4 at (x,y), (y,x)
    assert e.status is GramStatus.PD and e.pivots == (1, 1, Fraction(15, 16))
    # a coefficient below tol outside the reach: float absorbs it in the residual, the
    # exact mode does not (a target with noise outside the basis is not exactly SOS on it)
    noisy = gram_form(B, G) + Polynomial(2, {(3, 0): 1e-15})
    assert check_gram(noisy, B, G, TOL).status is GramStatus.PD
    assert check_gram_exact(noisy, B, G).status is GramStatus.UNREACHABLE


@pytest.mark.parametrize("where", ["target", "gram"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_is_inconclusive(where: str, bad: float) -> None:
    B = monomials(2, 1)
    G = np.eye(3)
    target = gram_form(B, G)
    if where == "target":
        target = target + Polynomial(2, {(1, 1): bad})
    else:
        G = G.copy()
        G[0, 2] = bad
    for r in (check_gram(target, B, G, TOL), check_gram_exact(target, B, G),
              check_gram_exact(target, B, G, rational="fractions")):
        assert r.verdict is GramVerdict.INCONCLUSIVE and r.status is GramStatus.NONFINITE
        assert not r.holds


@pytest.mark.parametrize("basis,gram,match", [
    (np.zeros((3, 3), dtype=int), np.eye(3), "variables"),
    (monomials(2, 1), np.eye(4), "does not match"),
    (monomials(2, 1) * 0.5, np.eye(3), "integers"),
    (-monomials(2, 1), np.eye(3), "integers >= 0"),
    (np.zeros((0, 2), dtype=int), np.zeros((0, 0)), "n_basis >= 1"),
])
def test_malformed_is_inconclusive(basis: np.ndarray, gram: np.ndarray, match: str) -> None:
    target = Polynomial(2, {(0, 0): 1.0})
    for r in (check_gram(target, basis, gram, TOL), check_gram_exact(target, basis, gram)):
        assert r.verdict is GramVerdict.INCONCLUSIVE and r.status is GramStatus.MALFORMED
        assert match in r.reason
    with pytest.raises(ValueError, match="tol"):
        check_gram(target, monomials(2, 1), np.eye(3), -1.0)


# --- random sizes ---------------------------------------------------------------------------


@settings(max_examples=40, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(n_vars=st.integers(1, 3), degree=st.integers(1, 2), seed=st.integers(0, 2**32 - 1),
       defect=st.integers(0, 3), negative=st.booleans())
def test_random_sizes(n_vars: int, degree: int, seed: int, defect: int, negative: bool) -> None:
    rng = np.random.default_rng(seed)
    B = monomials(n_vars, degree)
    keep = np.sort(rng.choice(len(B), size=max(1, len(B) - int(rng.integers(0, 2))),
                              replace=False))
    B = B[keep]
    n = len(B)
    rank = max(1, n - defect)
    G = integer_gram(rng, n, rank=rank)
    if negative:
        i = int(rng.integers(0, n))
        G[i, i] -= float(np.abs(G).sum() + 1)  # e_i^T G e_i < 0
    target = gram_form(B, G)
    flint_r, frac_r = [check_gram_exact(target, B, G, rational=r, method="ldl")
                       for r in RATIONALS]
    assert flint_r.status is frac_r.status and flint_r.pivots == frac_r.pivots
    assert check_gram_exact(target, B, G).status is flint_r.status
    assert flint_r.witness == frac_r.witness
    f = check_gram(target, B, G, TOL)
    if negative:
        assert flint_r.status is GramStatus.NOT_PSD
        assert flint_r.witness is not None and exact_form(G, flint_r.witness) < 0
        assert f.status is GramStatus.NOT_PSD
    else:
        full = np.linalg.matrix_rank(G) == n
        assert flint_r.status is (GramStatus.PD if full else GramStatus.PSD)
        assert f.verdict is not GramVerdict.VIOLATED
        assert (f.verdict is GramVerdict.HOLDS) <= full


# --- the fractions fallback -----------------------------------------------------------------


def test_fractions_fallback_same_verdicts(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(8)
    B = monomials(2, 2)
    G_pd = integer_gram(rng, len(B))
    G_psd = integer_gram(rng, len(B), rank=2)
    G_neg = G_pd.copy()
    G_neg[2, 2] = -1.0
    cases = [(gram_form(B, G), B, G) for G in (G_pd, G_psd, G_neg)]
    cases.append((MOTZKIN, np.array([[0, 0], [1, 1], [2, 1], [1, 2]]), np.eye(4)))
    cases.append((gram_form(B, G_pd) + Polynomial(2, {(5, 0): 1.0}), B, G_pd))
    with_flint = [check_gram_exact(*c) for c in cases]
    flint_ldl = [check_gram_exact(*c, method="ldl") for c in cases]
    assert {r.backend for r in with_flint} == {"flint"}
    monkeypatch.setitem(sys.modules, "flint", None)  # import flint now raises ImportError
    assert backend().name == "fractions"
    with pytest.raises(ImportError, match="python-flint"):
        backend("flint")
    without = [check_gram_exact(*c) for c in cases]
    without_ldl = [check_gram_exact(*c, method="ldl") for c in cases]
    assert {r.backend for r in without} == {"fractions"}
    assert [r.status for r in without] == [r.status for r in with_flint] == [
        GramStatus.PD, GramStatus.PSD, GramStatus.NOT_PSD, GramStatus.NOT_PSD,
        GramStatus.UNREACHABLE]
    assert [r.status for r in flint_ldl] == [r.status for r in with_flint]
    assert [r.status for r in without_ldl] == [r.status for r in with_flint]
    assert [r.margin for r in without] == [r.margin for r in with_flint]
    for a, b in zip(flint_ldl, without_ldl, strict=True):
        assert a.pivots == b.pivots and a.witness == b.witness
        assert a.witness_value == b.witness_value
