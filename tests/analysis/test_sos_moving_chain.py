"""The SOS chain with MOVING centres, recorded and re-certified (issue 11 items 4 and 7).

A small moving chain (T_0 and 6 sets on a straight line braking onto the goal, cruise
0.25 m/s: sets 1-2 brake, tau_c != 0) is designed here, recorded with the artefact's
messages (each set with its trim input tau_c) and certified float and exact. Then each
change of the checker is shown to fail on a recording that violates it: a tampered or
dropped tau_c breaks `sos_one_step`; a set whose centre speed (or trim torque) plus its
extent breaks the limit fails `sos_limits`, although the old rest-centred test (the
extent alone against the limit, about 0) passes it, i.e. that test was unsound here.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    Verdict,
    exact_mode,
    sos_chain_links,
    sos_limits,
    sos_one_step,
)
from oatrace.analysis.check import check_recording
from oatrace.cli._offline import chain_artefact, design_chain, design_moving_chain
from oatrace.record.reader import recording_from_messages
from oatrace.trace import ONE_STEP_KIND, PolynomialSet

N_SETS, V0 = 6, 0.25
IV, IT1 = 4, 6
MODES = pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])


@cache
def _artefact() -> tuple[dict[str, str], str, tuple[object, ...]]:
    chain, model, opts = design_moving_chain(N_SETS, V0)
    meta, msgs = chain_artefact(chain, model, opts, V0)
    return dict(meta.extra), meta.config_toml, tuple(msgs)


def _rec(msgs: list[object] | None = None):  # type: ignore[no-untyped-def]
    meta, toml, base = _artefact()
    return recording_from_messages(list(base if msgs is None else msgs), meta, toml)


def _set(k: int) -> PolynomialSet:
    return next(m for m in _artefact()[2] if isinstance(m, PolynomialSet) and m.index == k)


def _data(k: int) -> dict[str, np.ndarray]:
    (cd,) = _set(k).certificates
    return dict(cd.data)


def _with(k: int, data: dict[str, np.ndarray]) -> list[object]:
    """The artefact with set k's sos_one_step data replaced by ``data``."""
    out = []
    for m in _artefact()[2]:
        if isinstance(m, PolynomialSet) and m.index == k:
            (cd,) = m.certificates
            m = dataclasses.replace(m, certificates=(dataclasses.replace(cd, data=data),))
        out.append(m)
    return out


def _old_rest_limits(data: dict[str, np.ndarray]) -> bool:
    """The limit test as it was before moving centres: (P^{-1})_ii <= lim^2 about 0."""
    W = np.linalg.inv(data["P"])
    tau_max, v_max = float(data["tau_max"][0]), float(data["v_max"][0])
    return bool(W[IT1, IT1] <= tau_max**2 and W[IT1 + 1, IT1 + 1] <= tau_max**2
                and W[IV, IV] <= v_max**2)


def _stretched(data: dict[str, np.ndarray], i: int, half_width: float) -> dict[str, np.ndarray]:
    """data with P's row and column i scaled so that max |d_i| on E_k is ``half_width``
    (P -> D P D, D = diag(1, .., a, .., 1): (P^{-1})_ii / a^2, the other diagonals kept)."""
    P = np.asarray(data["P"])
    a = math.sqrt(float(np.linalg.inv(P)[i, i])) / half_width
    D = np.eye(P.shape[0])
    D[i, i] = a
    return {**data, "P": D @ P @ D}


@MODES
def test_a_moving_chain_recorded_here_certifies(exact: bool) -> None:
    with exact_mode(exact):
        res = check_recording(_rec())
    got = {c.name: c.verdict for c in res.certificates}
    assert got == dict.fromkeys(
        ("sos_chain_complete", "sos_one_step", "sos_chain_links", "sos_limits"),
        Verdict.HOLDS), [c.reason for c in res.certificates]
    assert _artefact()[0]["sos.centres"] == "moving"
    v = [float(_data(k)["centre"][IV]) for k in range(1, N_SETS + 1)]
    assert v == pytest.approx([0.2, 0.25, 0.25, 0.25, 0.25, 0.25])  # moving centres
    assert np.abs(_data(1)["tau_c"]).max() > 0.05  # a braking set: tau_c != 0
    assert np.all(_data(N_SETS)["tau_c"] == 0.0)  # a cruise set


def test_a_rest_chain_records_no_trim_input() -> None:
    chain, model, opts = design_chain(1)
    _, msgs = chain_artefact(chain, model, opts)
    (cd,) = next(m for m in msgs if isinstance(m, PolynomialSet) and m.index == 1).certificates
    assert cd.kind == ONE_STEP_KIND and "tau_c" not in cd.data


@MODES
def test_a_tampered_or_dropped_trim_input_breaks_the_identity(exact: bool) -> None:
    d = _data(1)
    tampered = {**d, "tau_c": d["tau_c"] + np.array([1e-3, 0.0])}
    dropped = {k: v for k, v in d.items() if k != "tau_c"}  # read as a rest centre, tau_c = 0
    for data in (tampered, dropped):
        with exact_mode(exact):
            c = sos_one_step(_rec(_with(1, data)))
        assert c.verdict is Verdict.VIOLATED, c.reason
        assert c.where == "set 1"


def test_a_malformed_trim_input_is_inconclusive() -> None:
    d = _data(1)
    for bad in (np.zeros(3), np.array([np.nan, 0.0])):
        c = sos_one_step(_rec(_with(1, {**d, "tau_c": bad})))
        assert c.verdict is Verdict.INCONCLUSIVE and "tau_c" in c.reason, c.reason


@MODES
def test_centre_speed_plus_extent_beyond_v_max_fails_limits(exact: bool) -> None:
    """A cruise set (v_c = 0.25 m/s) stretched to max |d_v| = 0.2 m/s on E_k: its speeds
    reach 0.45 > v_max = 0.4, yet the old test (0.2 <= 0.4 about 0) passed it."""
    d = _data(N_SETS)
    assert float(d["centre"][IV]) == pytest.approx(V0)
    bad = _stretched(d, IV, 0.2)
    assert _old_rest_limits(bad)  # the rest-centred test was unsound for this set
    with exact_mode(exact):
        c = sos_limits(_rec(_with(N_SETS, bad)))
        ok = sos_limits(_rec(_with(N_SETS, _stretched(d, IV, 0.14))))  # 0.39 <= 0.4
    assert c.verdict is Verdict.VIOLATED and c.where == f"set {N_SETS}", c.reason
    assert "tightest v" in c.reason and "less the centre's |v_c|" in c.reason
    assert ok.verdict is Verdict.HOLDS, ok.reason


@MODES
def test_trim_torque_plus_extent_beyond_tau_max_fails_limits(exact: bool) -> None:
    """The braking set 1 (tau_c = (-0.1, -0.1) N m) stretched to max |d_tau1| = 0.4 N m:
    torques reach 0.5 > tau_max = 0.45, the old test (0.4 <= 0.45) passed it."""
    d = _data(1)
    assert d["tau_c"] == pytest.approx([-0.1, -0.1])
    bad = _stretched(d, IT1, 0.4)
    assert _old_rest_limits(bad)
    with exact_mode(exact):
        c = sos_limits(_rec(_with(1, bad)))
    assert c.verdict is Verdict.VIOLATED and c.where == "set 1", c.reason
    assert "tightest tau1" in c.reason


def test_a_centre_beyond_the_limit_is_violated() -> None:
    d = _data(N_SETS)
    centre = d["centre"].copy()
    centre[IV] = 0.41
    c = sos_limits(_rec(_with(N_SETS, {**d, "centre": centre})))
    assert c.verdict is Verdict.VIOLATED and "centre itself" in c.reason, c.reason


def test_psi_centred_on_the_previous_moving_centre() -> None:
    """Psi_{k-1} is recorded about set k-1's (moving) centre; a psi centre moved by one
    Euler step's travel breaks the link and the identity."""
    d = _data(3)
    moved = d["psi_centre"].copy()
    moved[0] += 0.5 * V0 * 0.5
    msgs = _with(3, {**d, "psi_centre": moved})
    assert sos_chain_links(_rec(msgs)).verdict is Verdict.VIOLATED
    assert sos_one_step(_rec(msgs)).verdict is Verdict.VIOLATED
