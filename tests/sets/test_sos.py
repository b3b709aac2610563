"""oatrace.sets.sos: known SOS polynomials are found feasible with Gram matrices that re-check
(PSD, coefficients matched, by numpy alone), known non-SOS ones are infeasible, pruning keeps
feasibility, multipliers and objectives behave as hand computations say."""

import doctest

import numpy as np
import pytest

from oatrace.core import SolveStatus
from oatrace.sets.poly import Poly, gram_map, gram_residual, monomials, newton_prune

cp = pytest.importorskip("cvxpy")
sos = pytest.importorskip("oatrace.sets.sos")

X, Y = Poly.variables(2)
MOTZKIN = X**4 * Y**2 + X**2 * Y**4 - 3 * X**2 * Y**2 + 1
TOL = 1e-7


def test_doctests():
    result = doctest.testmod(sos)
    assert result.attempted >= 2 and result.failed == 0


def _prove(p, **kw):
    prog = sos.SosProgram()
    sc = prog.add_sos(p, name="p", **kw)
    return sc, prog.solve()


def _recheck(p, cert, tol=TOL):
    """The Gram certificate, re-checked with numpy only: PSD up to tol, coefficients of
    p - m^T G m within tol."""
    assert np.linalg.eigvalsh(cert.gram)[0] >= -tol
    assert gram_residual(p, cert.basis, cert.gram) <= tol
    assert cert.residual <= tol


@pytest.mark.parametrize(
    "p",
    [X**4 + 2 * X**2 * Y**2 + Y**4, (X - Y) ** 2 * (X + Y) ** 2 + 1, (X**2 + Y**2 + 1) * MOTZKIN],
    ids=["x4+2x2y2+y4", "(x-y)^2(x+y)^2+1", "(x2+y2+1)*motzkin"],
)
def test_known_sos_are_feasible_and_their_gram_rechecks(p):
    sc, res = _prove(p)
    assert res.status is SolveStatus.OPTIMAL
    cert = res.certificate("p")
    assert cert.basis.tolist() == sc.basis.tolist() and cert.gram.shape == (len(sc.basis),) * 2
    _recheck(p, cert)
    # and a random evaluation agrees: p(x) = m(x)^T G m(x)
    pts = np.random.default_rng(0).normal(size=(50, 2))
    M = np.column_stack([Poly.monomial(b)(pts) for b in cert.basis])
    assert np.allclose(p(pts), np.einsum("ni,ij,nj->n", M, cert.gram, M), atol=1e-6)


def test_random_gram_form_is_found_with_a_strict_margin():
    rng = np.random.default_rng(4)
    B = monomials(3, 2)
    L = rng.normal(size=(len(B), len(B)))
    p = gram_map(B).poly(L @ L.T + 0.5 * np.eye(len(B)))
    prog = sos.SosProgram()
    prog.add_sos(p, name="p")
    res = prog.solve(maximise_margin=True)
    assert res.status is SolveStatus.OPTIMAL
    cert = res.certificate("p")
    _recheck(p, cert)
    # L L^T + 0.5 I is one feasible Gram, so the best margin is at least 0.5
    assert res.margin >= 0.5 - 1e-6 and cert.min_eig >= 0.5 - 1e-6
    # the margin is strictly more than the residual can spoil: lambda_min > N * residual
    assert cert.min_eig > len(cert.basis) * cert.residual


def test_margin_is_capped_and_a_fixed_margin_is_kept():
    p = X**4 + 2 * X**2 * Y**2 + Y**4  # = (x^2 + y^2)^2, basis (x^2, x y, y^2)
    prog = sos.SosProgram()
    prog.add_sos(p, name="p")
    res = prog.solve(maximise_margin=True, margin_cap=0.25)
    assert res.margin == pytest.approx(0.25, abs=1e-6)
    res = prog.solve(margin=0.2)
    assert res.certificate("p").min_eig >= 0.2 - 1e-7
    # (x^2 + y^2)^2 has Gram [[1, 0, a], [0, 2 - 2a, 0], [a, 0, 1]]: lambda_min <= 1
    assert prog.solve(margin=1.1).status is SolveStatus.INFEASIBLE


@pytest.mark.parametrize("prune", [True, False], ids=["pruned", "full basis"])
def test_motzkin_is_not_sos(prune):
    assert MOTZKIN(np.random.default_rng(1).normal(size=(1000, 2))).min() >= 0  # nonnegative
    _, res = _prove(MOTZKIN, prune=prune)
    assert res.status is SolveStatus.INFEASIBLE
    assert res.certificates == ()


def test_negative_somewhere_is_infeasible():
    _, res = _prove(X**2 - 2 * X * Y + Y**2 - 0.01)  # (x - y)^2 - 0.01 < 0 at x = y
    assert res.status is SolveStatus.INFEASIBLE


def test_newton_pruning_keeps_feasible_and_shrinks_the_basis():
    p = (X**2 + Y**2 + 1) * MOTZKIN
    full = monomials(2, 4)
    pruned = newton_prune(p, full)
    assert len(full) == 15 and len(pruned) == 9
    for basis, prune in ((full, False), (pruned, False)):
        sc, res = _prove(p, basis=basis, prune=prune)
        assert len(sc.basis) == len(basis)
        assert res.status is SolveStatus.OPTIMAL
        _recheck(p, res.certificate("p"))


def test_an_odd_top_degree_cannot_match():
    _, res = _prove(X**3 + X**2 + 1, basis=monomials(2, 1), prune=False)
    assert res.status is SolveStatus.INFEASIBLE


def test_polynomial_lower_bound_by_hand():
    # max g s.t. x^4 - 3 x^2 + 1 - g is SOS: univariate, so g* = min = 1 - 9/4 = -5/4
    g = cp.Variable()
    prog = sos.SosProgram()
    prog.add_sos(sos.PolyExpr.from_poly(X**4 - 3 * X**2 + 1) - g, name="p_minus_g")
    res = prog.solve(g, maximize=True)
    assert res.status is SolveStatus.OPTIMAL
    assert res.stats.objective == pytest.approx(-1.25, abs=1e-6)
    _recheck(X**4 - 3 * X**2 + 1 - float(g.value), res.certificate("p_minus_g"), tol=1e-6)
    # second phase: margin maximised with the objective kept within its slack
    res2 = prog.solve(g, maximize=True, maximise_margin=True, objective_slack=1e-2)
    assert res2.status is SolveStatus.OPTIMAL
    assert -1.25 - 1e-2 * 1.25 - 1e-6 <= float(g.value) <= -1.25 + 1e-6
    assert res2.margin > 1e-4  # slack in the objective buys a strictly feasible Gram


def test_s_procedure_with_an_sos_multiplier():
    # on the disc 1 - x^2 - y^2 >= 0: 2 - x - y >= 0, certified by
    # 2 - x - y - sigma (1 - x^2 - y^2) SOS with sigma SOS of degree 2
    prog = sos.SosProgram()
    sigma = prog.add_multiplier(2, 2, name="sigma")
    disc = 1 - X**2 - Y**2
    prog.add_sos(2 - X - Y - sigma * disc, name="claim")
    res = prog.solve()
    assert res.status is SolveStatus.OPTIMAL
    s = res.certificate("sigma")
    assert s.basis.tolist() == monomials(2, 1).tolist() and s.min_eig >= -TOL
    assert s.poly.allclose(gram_map(s.basis).poly(s.gram), atol=1e-12)
    _recheck(2 - X - Y - s.poly * disc, res.certificate("claim"))
    # 1.3 - x - y is negative at (1, 1)/sqrt(2) inside the disc: no certificate
    prog = sos.SosProgram()
    sigma = prog.add_multiplier(2, 2, name="sigma")
    prog.add_sos(1.3 - X - Y - sigma * disc, name="claim")
    assert prog.solve().status is SolveStatus.INFEASIBLE


def test_equality_multiplier_on_the_circle():
    # x + y <= sqrt(2) on x^2 + y^2 = 1: sqrt(2) - x - y + zeta (x^2 + y^2 - 1) SOS, zeta free;
    # by hand zeta = 1/sqrt(2) gives (x - 1/sqrt(2))^2 / sqrt(2) + (y - 1/sqrt(2))^2 / sqrt(2)
    statuses = []
    for bound in (np.sqrt(2) + 1e-9, 1.4):
        zeta = sos.poly_variable(2, 0, name="zeta")
        prog = sos.SosProgram()
        prog.add_sos(bound - X - Y + zeta * (X**2 + Y**2 - 1), name="claim")
        statuses.append(prog.solve().status)
        if bound > 1.41:
            assert float(zeta.coefficients.value[0]) == pytest.approx(1 / np.sqrt(2), abs=1e-4)
    assert statuses == [SolveStatus.OPTIMAL, SolveStatus.INFEASIBLE]


def test_polyexpr_algebra_matches_poly_algebra():
    rng = np.random.default_rng(2)
    a = sos.poly_variable(2, 2, name="a")
    b = sos.poly_variable(2, 1, name="b")
    av, bv = rng.normal(size=6), rng.normal(size=3)
    a.coefficients.value, b.coefficients.value = av, bv
    pa, pb = a.value(), b.value()
    q = (X - 2 * Y) ** 2 + 3
    assert (a + b).value().allclose(pa + pb, atol=1e-12)
    assert (a - b * q + 2.5).value().allclose(pa - pb * q + 2.5, atol=1e-12)
    assert (q * a - 3 * b).value().allclose(q * pa - 3 * pb, atol=1e-12)
    assert (1 - a).value().allclose(1 - pa, atol=1e-12)
    with pytest.raises(TypeError, match="not affine"):
        a * b
    with pytest.raises(ValueError, match="no value"):
        sos.poly_variable(2, 1).value()


def test_matching_is_one_sparse_equation():
    sc = sos.sos_constraint((X**2 + Y**2 + 1) * MOTZKIN, name="p")
    assert sc.matching is not None
    assert len(sc.constraints) == 2 and sc.constraints[0] is sc.matching
    assert sc.matching.expr.shape == (gram_map(sc.basis).monomials.shape[0],)


def test_errors_are_clear():
    with pytest.raises(ValueError, match="even"):
        sos.sos_multiplier(2, 3)
    with pytest.raises(ValueError, match="no terms"):
        sos.sos_constraint(Poly.zero(2))
    prog = sos.SosProgram()
    prog.add_sos(X**2 + 1, name="p")
    with pytest.raises(ValueError, match="already exists"):
        prog.add_sos(Y**2 + 1, name="p")


def test_the_recheck_rejects_a_tampered_certificate():
    p = X**4 + 2 * X**2 * Y**2 + Y**4
    _, res = _prove(p)
    cert = res.certificate("p")
    _recheck(p, cert)
    G = cert.gram.copy()
    G[0, 1] += 1e-4
    G[1, 0] += 1e-4
    assert gram_residual(p, cert.basis, G) == pytest.approx(2e-4, rel=1e-3)
    # shifting the Gram along the coefficient-preserving direction keeps the residual, and
    # can break PSD: [[1, 0, a], [0, 2 - 2a, 0], [a, 0, 1]] with a = 1.5
    a = 1.5
    bad = np.array([[1, 0, a], [0, 2 - 2 * a, 0], [a, 0, 1]])
    assert gram_residual(p, cert.basis, bad) < 1e-12
    assert np.linalg.eigvalsh(bad)[0] < -0.4


def test_quadratic_form_and_compose_of_expressions_match_numeric_ones():
    from oatrace.sets.poly import quadratic_form as qf

    rng = np.random.default_rng(6)
    P = cp.Variable((2, 2), symmetric=True)
    Pv = rng.normal(size=(2, 2))
    P.value = Pv + Pv.T
    c = np.array([1.0, -2.0])
    e = sos.quadratic_form(P, 2, center=c)
    assert e.value().allclose(qf(P.value, 2, center=c), atol=1e-12)
    F = [X + Y**2, 0.5 * X * Y]
    assert e.compose(F).value().allclose(qf(P.value, 2, center=c).compose(F), atol=1e-12)
    s = cp.Variable()
    s.value = 1.5
    assert sos.scaled(MOTZKIN, s).value().allclose(1.5 * MOTZKIN, atol=1e-12)
    with pytest.raises(TypeError, match="not affine"):
        e * s


def test_lyapunov_function_of_a_linear_map_by_sos():
    # V(x) = x^T P x, P >= I, V(x) - V(A x) - |x|^2 SOS  <=>  P - A^T P A >= I (exact: both
    # sides are quadratic forms, and a quadratic form is SOS iff its matrix is PSD)
    A = np.array([[0.9, 0.4], [-0.2, 0.7]])
    P = cp.Variable((2, 2), symmetric=True)
    V = sos.quadratic_form(P, 2)
    prog = sos.SosProgram()
    prog.add_sos(V - V.compose([0.9 * X + 0.4 * Y, -0.2 * X + 0.7 * Y]) - X**2 - Y**2,
                 name="decrease")
    prog.add_sos(V - X**2 - Y**2, name="positive")
    res = prog.solve(cp.trace(P))
    assert res.status is SolveStatus.OPTIMAL
    Pv = P.value
    assert np.linalg.eigvalsh(Pv - A.T @ Pv @ A)[0] >= 1 - 1e-6
    assert np.linalg.eigvalsh(Pv)[0] >= 1 - 1e-6
    # the same with a map that is not contractive (spectral radius 1.1) is infeasible
    V = sos.quadratic_form(P, 2)
    prog = sos.SosProgram()
    prog.add_sos(V - V.compose([1.1 * X, 0.5 * Y]) - X**2 - Y**2, name="decrease")
    prog.add_sos(V - X**2 - Y**2, name="positive")
    assert prog.solve(cp.trace(P)).status is SolveStatus.INFEASIBLE


def test_ellipsoid_in_a_polynomial_sublevel_set_jointly_linear():
    # the probe's form (SPEC 4.1): s (1 - q) - (1 + rho |xi|^2)(1 - xi^T P xi) SOS, linear in
    # (s, P) with rho fixed. q = x^4 + y^4: max of q on the circle of radius r is r^4, so the
    # largest disc {p |xi|^2 <= 1} inside {q <= 1} has p = 1, certified by s = 1 (the
    # remainder is 2 x^2 y^2); p < 1 is not contained, so no certificate exists.
    q = X**4 + Y**4
    s, p = cp.Variable(), cp.Variable()
    prog = sos.SosProgram()
    ball = sos.quadratic_form(p * np.eye(2), 2)
    prog.add_sos(sos.scaled(1 - q, s) - (1 - ball) * (1 + X**2 + Y**2), name="contain")
    res = prog.solve(p)
    assert res.status is SolveStatus.OPTIMAL
    assert float(p.value) == pytest.approx(1.0, abs=1e-5)
    prog.add_constraints([p <= 0.99])
    assert prog.solve(p).status is SolveStatus.INFEASIBLE


def test_a_solver_failure_is_a_status_not_a_traceback():
    prog = sos.SosProgram()
    prog.add_sos(X**2 + 1, name="p")
    res = prog.solve(solver="NO_SUCH_SOLVER")
    assert res.status is SolveStatus.ERROR and res.certificates == ()
    assert "NO_SUCH_SOLVER" in res.message and "\n" not in res.message


def test_pruning_is_exact_for_an_optimum():
    # max g s.t. p - g SOS: the same optimum over the full degree-3 basis (10 monomials) and
    # over half the Newton polytope conv{0, x, y, x y, x^2 y, x y^2} (6)
    p = X**4 * Y**2 + X**2 * Y**4 + X**2 + Y**2 - X * Y + 1
    opts, sizes = [], []
    for prune in (False, True):
        g = cp.Variable()
        prog = sos.SosProgram()
        sc = prog.add_sos(sos.PolyExpr.from_poly(p) - g, monomials(2, 3), name="p", prune=prune)
        res = prog.solve(g, maximize=True)
        assert res.status is SolveStatus.OPTIMAL
        opts.append(float(g.value))
        sizes.append(len(sc.basis))
    assert sizes == [10, 6]
    assert opts[0] == pytest.approx(opts[1], abs=1e-6)
    # by hand: p - 1 = (x^2 y)^2 + (x y^2)^2 + (x - y/2)^2 + 3 y^2 / 4 is SOS and p(0) = 1
    assert opts[0] == pytest.approx(1.0, abs=1e-6)
    pts = np.random.default_rng(0).uniform(-1.5, 1.5, size=(20000, 2))
    assert opts[0] <= p(pts).min() + 1e-7
