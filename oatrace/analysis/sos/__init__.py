"""Re-checking SOS certificates from recorded numbers, in floats and exactly.

A recorded SOS certificate claims ``target(x) = m(x)^T G m(x)`` with ``G`` positive
semidefinite, ``m(x)`` the monomials of its basis (``SosCertificate {basis, gram}`` in
``oatrace.proto``). The family that records it says which ``target`` each certificate
proves; this package checks the claim:

- `Polynomial`, `gram_form`, `products`: a minimal polynomial arithmetic of its own
  (float or `fractions.Fraction` coefficients), sharing nothing with ``oatrace.sets``;
- `check_gram`: float residuals and smallest eigenvalue, with a tolerance;
- `check_gram_exact`: exact rationals (python-flint, or `fractions`), exact projection onto
  the coefficient equations (`project_gram`), then an exact proof: a congruence to a
  diagonally dominant matrix (`pd_by_congruence`, flint), or the exact LDL^T (`ldl_psd`,
  its PD case in C by `ldl_pd_flint`): proved PD / PSD, or a witness ``v^T G' v < 0``.

Verdicts are `GramVerdict` (the values of the checker's ``Verdict``; this package is a leaf
and does not import the certificates that use it). numpy only, plus python-flint (extra
``exact``) when installed; no solver.

    >>> import numpy as np
    >>> B = np.array([[0], [1]])                  # m(x) = (1, x)
    >>> p = Polynomial(1, {(0,): 1.0, (1,): 2.0, (2,): 2.0})  # 1 + 2x + 2x^2
    >>> check_gram(p, B, np.array([[1.0, 1.0], [1.0, 2.0]]), 1e-9).status.value
    'proved positive definite'
    >>> r = check_gram_exact(p, B, np.array([[1.0, 1.0], [1.0, 1.0]]))  # 2x^2 != 1x^2
    >>> r.projection, r.status.value
    (1.0, 'proved positive definite')
"""

from oatrace.analysis.sos._check import (
    GramCheck,
    GramStatus,
    GramVerdict,
    check_gram,
    check_gram_exact,
    project_gram,
)
from oatrace.analysis.sos._ldl import (
    Definiteness,
    LdlResult,
    ldl_pd_flint,
    ldl_psd,
    pd_by_congruence,
    quadratic_form,
)
from oatrace.analysis.sos._poly import (
    Monomial,
    Polynomial,
    constant,
    gram_form,
    gram_form_exact,
    products,
    reach,
)
from oatrace.analysis.sos._rational import BACKENDS, Backend, backend, to_fraction

__all__ = [
    "BACKENDS",
    "Backend",
    "Definiteness",
    "GramCheck",
    "GramStatus",
    "GramVerdict",
    "LdlResult",
    "Monomial",
    "Polynomial",
    "backend",
    "check_gram",
    "check_gram_exact",
    "constant",
    "gram_form",
    "gram_form_exact",
    "ldl_pd_flint",
    "ldl_psd",
    "pd_by_congruence",
    "products",
    "project_gram",
    "quadratic_form",
    "reach",
    "to_fraction",
]
