"""Re-checking SOS certificates from recorded numbers, in floats and exactly.

A recorded SOS certificate claims ``target(x) = m(x)^T G m(x)`` with ``G`` positive
semidefinite, ``m(x)`` the monomials of its basis (``SosCertificate {basis, gram}`` in
``oatrace.proto``). The family that records it says which ``target`` each certificate
proves; this package checks the claim:

- `Polynomial`, `gram_form`, `products`: a minimal polynomial arithmetic of its own
  (float or `fractions.Fraction` coefficients), sharing nothing with ``oatrace.sets``;
- `check_gram`: float residuals and smallest eigenvalue, with a tolerance;
- `check_gram_exact`: exact rationals (python-flint, or `fractions`), exact projection onto
  the coefficient equations, exact LDL^T (`ldl_psd`): proved PD / PSD, or a witness.

numpy only, plus python-flint (extra ``exact``) when installed; no solver.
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
