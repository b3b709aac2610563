"""The SOS chain's certificates, recomputed on this machine (issue 11 items 7 and 9).

One small family (T_0 and 4 sets) is designed here, recorded with the artefact's own
messages and certified, float and exact; it is never compared bit for bit with the
committed artefact. Each certificate is then shown to fail on a recording that violates
it: a tampered Gram entry, P, multiplier s or R, a moved psi centre, a loosened limit, a
dropped certificate (inconclusive) and a dropped set.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    Verdict,
    exact_mode,
    sos_chain_complete,
    sos_chain_links,
    sos_limits,
    sos_one_step,
)
from oatrace.analysis.check import check_recording
from oatrace.cli._offline import chain_artefact, design_chain
from oatrace.record.reader import recording_from_messages
from oatrace.trace import PolynomialSet

N_SETS = 4


@cache
def _artefact() -> tuple[dict[str, str], str, tuple[object, ...]]:
    chain, model, opts = design_chain(N_SETS)
    meta, msgs = chain_artefact(chain, model, opts)
    return dict(meta.extra), meta.config_toml, tuple(msgs)


def _rec(msgs=None):
    meta, toml, base = _artefact()
    return recording_from_messages(list(base if msgs is None else msgs), meta, toml)


def _replace_data(k: int, **changes: np.ndarray) -> list[object]:
    """The artefact with set k's sos_one_step data changed."""
    out = []
    for m in _artefact()[2]:
        if isinstance(m, PolynomialSet) and m.index == k:
            (cd,) = m.certificates
            cd = dataclasses.replace(cd, data={**cd.data, **changes})
            m = dataclasses.replace(m, certificates=(cd,))
        out.append(m)
    return out


def _set(k: int) -> PolynomialSet:
    return next(m for m in _artefact()[2] if isinstance(m, PolynomialSet) and m.index == k)


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_family_recomputed_here_certifies(exact: bool) -> None:
    with exact_mode(exact):
        res = check_recording(_rec())
    got = {c.name: c.verdict for c in res.certificates}
    assert got == dict.fromkeys(
        ("sos_chain_complete", "sos_one_step", "sos_chain_links", "sos_limits"),
        Verdict.HOLDS), [c.reason for c in res.certificates]
    one = next(c for c in res.certificates if c.name == "sos_one_step")
    assert one.values["sets"] == N_SETS and one.values["exact"] == float(exact)
    assert one.evidence is not None and len(one.evidence) == N_SETS


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_tampered_gram_entry_is_violated(exact: bool) -> None:
    S = _set(2)
    (g,) = S.sos
    G = g.gram.copy()
    G[0, 0] -= 1e-3  # the constant coefficient no longer matches
    bad = dataclasses.replace(S, sos=(dataclasses.replace(g, gram=G),))
    msgs = [bad if m is S else m for m in _artefact()[2]]
    with exact_mode(exact):
        c = sos_one_step(_rec(msgs))
    assert c.verdict is Verdict.VIOLATED and c.where == "set 2", c.reason


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_gram_matrix_that_matches_but_is_not_psd_is_violated(exact: bool) -> None:
    """Shift weight between two entries of one monomial: the coefficients still match,
    the matrix is no longer PSD (both modes find the witness)."""
    S = _set(3)
    (g,) = S.sos
    B = g.basis
    pairs: dict[tuple[int, ...], list[tuple[int, int]]] = {}
    for i in range(len(B)):
        for j in range(i + 1, len(B)):
            pairs.setdefault(tuple(B[i] + B[j]), []).append((i, j))
    (i, j), (p, q) = next(v[:2] for v in pairs.values() if len(v) >= 2)
    G = g.gram.copy()
    t = 10.0 * float(np.abs(G).max())
    G[i, j] += t
    G[j, i] += t
    G[p, q] -= t
    G[q, p] -= t
    bad = dataclasses.replace(S, sos=(dataclasses.replace(g, gram=G),))
    msgs = [bad if m is S else m for m in _artefact()[2]]
    with exact_mode(exact):
        c = sos_one_step(_rec(msgs))
    assert c.verdict is Verdict.VIOLATED, c.reason
    assert "not positive semidefinite" in c.evidence.set_index("k").loc[3, "status"]


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
@pytest.mark.parametrize("what", ["P", "s", "R"])
def test_a_tampered_p_or_multiplier_is_violated(exact: bool, what: str) -> None:
    (cd,) = _set(2).certificates
    d = cd.data
    if what == "P":
        P = d["P"].copy()
        P[0, 0] *= 1.01
        # the recorded shape polynomial follows P, so only the identity can refuse it
        msgs = _replace_data(2, P=P)
        S = next(m for m in msgs if isinstance(m, PolynomialSet) and m.index == 2)
        from oatrace.trace._sos import quadratic_terms

        E, coef = quadratic_terms(P)
        msgs = [dataclasses.replace(m, exponents=E, coefficients=coef) if m is S else m
                for m in msgs]
    elif what == "s":
        msgs = _replace_data(2, s=d["s"] * 1.01)
    else:
        R = d["R"].copy()
        R[2, 2] *= 0.5
        msgs = _replace_data(2, R=R)
    with exact_mode(exact):
        c = sos_one_step(_rec(msgs))
    assert c.verdict is Verdict.VIOLATED and c.where == "set 2", c.reason


def test_a_shape_that_is_not_the_certified_p_is_violated() -> None:
    S = _set(1)
    coef = S.coefficients.copy()
    coef[0] *= 0.5  # the recorded ellipsoid is larger than the certified one
    msgs = [dataclasses.replace(S, coefficients=coef) if m is S else m
            for m in _artefact()[2]]
    c = sos_one_step(_rec(msgs))
    assert c.verdict is Verdict.VIOLATED and "not d^T P d" in c.reason


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_psi_outside_the_previous_set_breaks_the_link(exact: bool) -> None:
    (cd,) = _set(3).certificates
    psi = cd.data["psi"] * (1 - 1e-4)  # {Psi <= 1} now pokes out of T_2
    with exact_mode(exact):
        c = sos_chain_links(_rec(_replace_data(3, psi=psi)))
    assert c.verdict is Verdict.VIOLATED and c.where == "set 3", c.reason
    centre = cd.data["psi_centre"].copy()
    centre[0] += 1e-3
    c = sos_chain_links(_rec(_replace_data(3, psi_centre=centre)))
    assert c.verdict is Verdict.VIOLATED and "centred elsewhere" in c.reason


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_limit_the_set_exceeds_is_violated(exact: bool) -> None:
    (cd,) = _set(4).certificates
    P = cd.data["P"]
    W = np.linalg.inv(P)
    v_reach = float(np.sqrt(W[4, 4]))
    with exact_mode(exact):
        c = sos_limits(_rec(_replace_data(4, v_max=np.array([0.9 * v_reach]))))
    assert c.verdict is Verdict.VIOLATED and c.where == "set 4", c.reason


def test_a_dropped_certificate_is_inconclusive_never_holds() -> None:
    S = _set(2)
    msgs = [dataclasses.replace(S, certificates=()) if m is S else m for m in _artefact()[2]]
    rec = _rec(msgs)
    for fn in (sos_one_step, sos_limits, sos_chain_links):
        assert fn(rec).verdict is Verdict.INCONCLUSIVE, fn.__name__
    msgs = [dataclasses.replace(S, sos=()) if m is S else m for m in _artefact()[2]]
    assert sos_one_step(_rec(msgs)).verdict is Verdict.INCONCLUSIVE
    (cd,) = S.certificates
    data = {k: v for k, v in cd.data.items() if k != "inertia"}
    msgs = [dataclasses.replace(S, certificates=(dataclasses.replace(cd, data=data),))
            if m is S else m for m in _artefact()[2]]
    c = sos_one_step(_rec(msgs))
    assert c.verdict is Verdict.INCONCLUSIVE and "lacks inertia" in c.reason


def test_a_dropped_set_is_violated_and_no_chain_is_inconclusive() -> None:
    msgs = [m for m in _artefact()[2] if not (isinstance(m, PolynomialSet) and m.index == 3)]
    rec = _rec(msgs)
    assert sos_chain_complete(rec).verdict is Verdict.VIOLATED
    assert sos_chain_links(rec).verdict is Verdict.INCONCLUSIVE  # set 4 has no T_3
    empty = _rec([m for m in _artefact()[2] if not isinstance(m, PolynomialSet)])
    for fn in (sos_one_step, sos_limits, sos_chain_links, sos_chain_complete):
        assert fn(empty).verdict is not Verdict.HOLDS, fn.__name__


def test_a_terminal_shape_that_is_not_its_q_breaks_the_first_link() -> None:
    T0 = _set(0)
    coef = T0.coefficients.copy()
    coef[0] *= 0.5  # T_0 drawn larger than the Q_0 the first identity was proved against
    msgs = [dataclasses.replace(T0, coefficients=coef) if m is T0 else m
            for m in _artefact()[2]]
    c = sos_chain_links(_rec(msgs))
    assert c.verdict is Verdict.VIOLATED and c.where == "set 1" and "T_0" in c.reason
