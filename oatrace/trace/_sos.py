"""The SOS one-step chain of seed 000 (Proposition 2 on the v-form) as recorded messages.

Every designed set of a chain (``oatrace.controllers.sos.one_step_chain``) becomes one
`PolynomialSet` on ``/sets/<family>`` whose certificate data carry every number the
checker (``oatrace.analysis.certificates.sos_chain``) needs to rebuild what was proven,
with no access to the design code:

- index 0, T_0 = {xi : (xi - xi_c)^T Q_0 (xi - xi_c) <= 1}: the polynomial e^T Q_0 e in
  the 6 deviations e = xi - xi_c (`STATE_DEVIATIONS`), level 1, one `CertificateData`
  ``sos_terminal`` {centre (6,), Q (6, 6)};
- index k >= 1, E_k = {w : d^T P_k d <= 1}, d = w - (xi_c, tau_c) in the 8 deviations of
  w = (xi, tau) (`DEVIATIONS`), level 1, its Gram certificate (`SosCertificate` ``step``:
  basis exponents over d (N, 8), Gram (N, N)), and one `CertificateData` ``sos_one_step``:

  ========================  ==========================================================
  centre (6,)               xi_c of E_k (the deviation d is taken about (xi_c, tau_c))
  tau_c (2,)                the trim input [N m] of a moving set (absent: a rest set, 0)
  P (8, 8)                  E_k's shape
  K (2, 6), Q (6, 6)        the selector and T_k = L^T P_k L, L = [I; K] (display)
  psi (6, 6), psi_centre    Psi_{k-1}(xi) = (xi - psi_centre)^T psi (xi - psi_centre)
  s (1,), R (8, 8)          successor scale and multiplier shape of the identity
  shrink (1,)               psi = (1 + shrink) Q_{k-1} at design time
  dt, mass, wheel_radius,   the design model's numbers: T [s], m [kg], r [m], I [kg m^2],
  inertia, arm (1,) each    R [m] (``DynamicUnicycle``; a = (tau1 + tau2)/(m r),
                            alpha = R (tau1 - tau2)/(I r))
  tau_max, v_max (1,)       the input and speed limits imposed as LMIs on P_k
  caps (q, 2)               rows [index of w, bound]: |d_i| <= bound imposed on E_k
  margin_cap, margin (1,)   the Gram margin sought and reached by the design
  step_map (n,)             a moving set's map F as character codes: "euler" (the v-form
                            Euler step) or "trim_rotation" (``controllers.sos.guide``);
                            absent: "euler"
  caps_frame (n,)           a moving set's caps frame, "heading" (caps turned with the
                            centre's heading); absent: "axes"
  ========================  ==========================================================

  with ``tolerance`` the design's re-check tolerance (`ONE_STEP_TOL`).

The identity of E_k (``oatrace.controllers.sos.design``):
s (1 - Psi_{k-1}(F(w))) - (1 + d^T R d)(1 - d^T P_k d) = m(d)^T G m(d), G >= 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from oatrace.core import FloatArray
from oatrace.trace._messages import CertificateData, PolynomialSet, SosCertificate

SOS_FAMILY = "sos_chain"
"""Default family (topic ``/sets/sos_chain``) of a recorded chain."""
SOS_CONTROLLER = "sos-offline"
"""Metadata ``controller`` of an offline artefact (its certificate suite)."""
ONE_STEP_KIND = "sos_one_step"
TERMINAL_KIND = "sos_terminal"
ONE_STEP_TOL = 1e-8
"""Re-check tolerance of a chain's identities: the coefficient residual and eigenvalue
slack of the float check (the design's Gram margin is ~1e-5 and Clarabel's residuals
~1e-10, measured on the committed artefact)."""
BACKOFF = 10.0
"""Design acceptance factor (issue 11 item 9): a designed set is kept only when every Gram
certificate has residual <= ONE_STEP_TOL / BACKOFF and room lambda_min - n_basis residual
>= BACKOFF ONE_STEP_TOL, so its re-check (> ONE_STEP_TOL needed) holds on another machine."""


def backoff_problem(S: object, tolerance: float = ONE_STEP_TOL, factor: float = BACKOFF
                    ) -> str:
    """Why set S (its ``k`` and Gram ``certificates``, each with ``basis`` (N, 8),
    ``residual`` and ``min_eig``) fails the acceptance of `BACKOFF`; "" when it passes."""
    for g in getattr(S, "certificates", ()):
        n = int(np.asarray(g.basis).shape[0])
        room = float(g.min_eig) - n * float(g.residual)
        if not (float(g.residual) <= tolerance / factor and room >= factor * tolerance):
            return (f"set {getattr(S, 'k', '?')}: Gram residual {float(g.residual):.3g} (<= "
                    f"{tolerance / factor:.3g} needed) or room lambda_min - n res = {room:.3g} "
                    f"(>= {factor * tolerance:.3g} needed) too small: the re-check could fail "
                    "on another machine")
    return ""


STATE_DEVIATIONS = ("dx", "dy", "dsin_theta", "dcos_theta", "dv", "dthetadot")
DEVIATIONS = (*STATE_DEVIATIONS, "dtau1", "dtau2")
MODEL_FIELDS = (("dt", "dt"), ("mass", "m"), ("wheel_radius", "r"), ("inertia", "I"),
                ("arm", "R"), ("tau_max", "tau_max"), ("v_max", "v_max"))
"""(recorded key, attribute of the model) of the numbers that rebuild the set's map F."""


class _Gram(Protocol):
    name: str
    basis: np.ndarray
    gram: np.ndarray


class _Set(Protocol):
    """What a set of ``one_step_chain`` offers (``oatrace.controllers.sos.SosSet``)."""

    k: int
    centre: FloatArray
    Q: FloatArray
    P: FloatArray | None
    K: FloatArray | None
    psi_prev: FloatArray | None
    s: float
    R: FloatArray | None
    margin: float

    @property
    def certificates(self) -> Sequence[_Gram]: ...


def quadratic_terms(M: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """x^T M x as (exponents (n_terms, n), coefficients (n_terms,)): x_i^2 -> M_ii,
    x_i x_j (i < j) -> M_ij + M_ji (exact in floats for a symmetric M: a doubling)."""
    n = M.shape[0]
    rows, coeffs = [], []
    for i in range(n):
        for j in range(i, n):
            e = np.zeros(n, dtype=np.int64)
            e[i] += 1
            e[j] += 1
            rows.append(e)
            coeffs.append(float(M[i, i]) if i == j else float(M[i, j]) + float(M[j, i]))
    return np.array(rows, dtype=np.int64), np.array(coeffs, dtype=np.float64)


def name_codes(name: str) -> FloatArray:
    """A name as the float array of its character codes (certificate data are numbers)."""
    return np.array([float(ord(ch)) for ch in name], dtype=np.float64)


def _one(x: float) -> FloatArray:
    return np.array([float(x)])


def sos_chain_messages(chain: Sequence[_Set], model: object, *, shrink: float,
                       caps: Sequence[tuple[int, float]], margin_cap: float,
                       family: str = SOS_FAMILY, tolerance: float = ONE_STEP_TOL,
                       ) -> list[PolynomialSet]:
    """The sets of a one-step chain [T_0, E_1, ..., E_n] as `PolynomialSet` messages.

    chain: ``one_step_chain``'s output (set k at position k). model: the design model
    (``DynamicUnicycle``: ``dt, m, r, I, R, tau_max, v_max``). shrink, caps, margin_cap:
    the ``ChainOptions`` the chain was designed with. A set with a trim input ``tau_c`` (2,)
    [N m] (``MovingSet``) records it as ``tau_c``; a rest set records none (read as 0).
    Raises ValueError when a set lacks
    what its record needs (P, K, psi_prev, R or its Gram certificate).
    """
    out: list[PolynomialSet] = []
    physics = {key: _one(getattr(model, attr)) for key, attr in MODEL_FIELDS}
    caps_a = np.array([[float(i), float(b)] for i, b in caps], dtype=np.float64).reshape(-1, 2)
    for pos, S in enumerate(chain):
        if S.k != pos:
            raise ValueError(f"set at position {pos} has index {S.k}")
        centre = np.asarray(S.centre, dtype=np.float64)
        if S.k == 0:
            E, c = quadratic_terms(np.asarray(S.Q, dtype=np.float64))
            out.append(PolynomialSet(
                family=family, index=0, scenario=0, variables=STATE_DEVIATIONS, exponents=E,
                coefficients=c, level=1.0, certificates=(CertificateData(
                    TERMINAL_KIND, {"centre": centre, "Q": np.asarray(S.Q, np.float64)},
                    tolerance),)))
            continue
        if S.P is None or S.K is None or S.psi_prev is None or S.R is None:
            raise ValueError(f"set {S.k} has no P, K, psi or R to record")
        grams = tuple(SosCertificate(g.name, np.asarray(g.basis, dtype=np.int64),
                                     np.asarray(g.gram, dtype=np.float64))
                      for g in S.certificates)
        if not grams:
            raise ValueError(f"set {S.k} has no Gram certificate to record")
        E, c = quadratic_terms(np.asarray(S.P, dtype=np.float64))
        data = {
            "centre": centre, "P": np.asarray(S.P, np.float64), "K": np.asarray(S.K, np.float64),
            "Q": np.asarray(S.Q, np.float64), "psi": np.asarray(S.psi_prev, np.float64),
            "psi_centre": np.asarray(chain[pos - 1].centre, np.float64), "s": _one(S.s),
            "R": np.asarray(S.R, np.float64), "shrink": _one(shrink), **physics,
            "caps": caps_a, "margin_cap": _one(margin_cap), "margin": _one(S.margin),
        }
        tau_c = getattr(S, "tau_c", None)  # a moving centre's trim input; a rest set has none
        if tau_c is not None:
            data["tau_c"] = np.asarray(tau_c, np.float64)
            # a moving set: its map and its caps turned with the centre's heading, both
            # recorded as names (character codes); a rest set records neither (Euler, axes)
            data["step_map"] = name_codes(str(getattr(S, "step_map", "euler")))
            data["caps_frame"] = name_codes("heading")
        out.append(PolynomialSet(
            family=family, index=S.k, scenario=0, variables=DEVIATIONS, exponents=E,
            coefficients=c, level=1.0, sos=grams,
            certificates=(CertificateData(ONE_STEP_KIND, data, tolerance),)))
    return out


__all__ = [
    "BACKOFF",
    "DEVIATIONS",
    "MODEL_FIELDS",
    "ONE_STEP_KIND",
    "ONE_STEP_TOL",
    "SOS_CONTROLLER",
    "SOS_FAMILY",
    "STATE_DEVIATIONS",
    "TERMINAL_KIND",
    "backoff_problem",
    "name_codes",
    "quadratic_terms",
    "sos_chain_messages",
]
