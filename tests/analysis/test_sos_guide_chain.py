"""A guide chain designed with the trim-rotation map, recorded and re-certified (issue 11).

The first sets of a short guide chain (oatrace.controllers.sos.guide: braking onto the goal,
then into a 90 deg arc, so the later sets turn and point neither along x nor along y) are
recorded with the artefact's messages: each set names its map ``step_map`` and its caps
frame ``caps_frame`` "heading". The checker rebuilds that map from the recorded model
numbers; a tampered, dropped or unknown map name and a cap broken along the heading (but
not along the axes) are caught.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.certificates import Verdict, exact_mode, sos_limits, sos_one_step
from oatrace.analysis.check import check_recording
from oatrace.cli._offline import chain_artefact
from oatrace.controllers.sos import ChainOptions
from oatrace.controllers.sos.guide import guide_trims, turned_terminal
from oatrace.controllers.sos.moving import design_trim_step
from oatrace.models import DynamicUnicycle
from oatrace.record.reader import recording_from_messages
from oatrace.trace import PolynomialSet
from oatrace.trace._sos import name_codes

SHORT = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.5]])
N_SETS = 12
IS, IC = 2, 3


@cache
def _artefact() -> tuple[dict[str, str], str, tuple[object, ...]]:
    model = DynamicUnicycle()
    path = guide_trims(model, SHORT, 0.25, 0.1, 1.0)
    opts = ChainOptions(w_extent=0.0)
    chain = [turned_terminal((0.1, 0.25, 0.1, 0.1, 0.1, 0.1), path[0].centre)]
    for k in range(1, N_SETS + 1):
        chain.append(design_trim_step(model, chain[-1], path[k], opts, k, "trim_rotation"))
    meta, msgs = chain_artefact(chain, model, opts, 0.25)
    return dict(meta.extra), meta.config_toml, tuple(msgs)


def _rec(msgs: list[object] | None = None):  # type: ignore[no-untyped-def]
    meta, toml, base = _artefact()
    return recording_from_messages(list(base if msgs is None else msgs), meta, toml)


def _data(k: int) -> dict[str, np.ndarray]:
    m = next(m for m in _artefact()[2] if isinstance(m, PolynomialSet) and m.index == k)
    (cd,) = m.certificates
    return dict(cd.data)


def _with(k: int, data: dict[str, np.ndarray]) -> list[object]:
    out = []
    for m in _artefact()[2]:
        if isinstance(m, PolynomialSet) and m.index == k:
            (cd,) = m.certificates
            m = dataclasses.replace(m, certificates=(dataclasses.replace(cd, data=data),))
        out.append(m)
    return out


def _turning() -> int:
    """The last recorded set, turning (theta'_c != 0) at a heading off both axes."""
    d = _data(N_SETS)
    h = math.degrees(math.atan2(d["centre"][IS], d["centre"][IC]))
    assert d["centre"][5] != 0.0 and 10.0 < h < 80.0, h
    return N_SETS


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_recorded_guide_chain_certifies(exact: bool) -> None:
    k = _turning()
    assert "".join(chr(int(x)) for x in _data(k)["step_map"]) == "trim_rotation"
    with exact_mode(exact):
        res = check_recording(_rec())
    got = {c.name: c.verdict for c in res.certificates}
    assert got == dict.fromkeys(
        ("sos_chain_complete", "sos_one_step", "sos_chain_links", "sos_limits"),
        Verdict.HOLDS), [c.reason for c in res.certificates]


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_tampered_or_dropped_map_name_breaks_the_identity(exact: bool) -> None:
    k = _turning()
    d = _data(k)
    euler = {**d, "step_map": name_codes("euler")}
    dropped = {key: v for key, v in d.items() if key != "step_map"}  # read as Euler
    for data in (euler, dropped):
        with exact_mode(exact):
            c = sos_one_step(_rec(_with(k, data)))
        assert c.verdict is Verdict.VIOLATED and c.where == f"set {k}", c.reason


def test_an_unknown_map_or_frame_name_is_inconclusive() -> None:
    k = _turning()
    d = _data(k)
    for key, bad in (("step_map", name_codes("rk4")), ("step_map", np.array([1e9])),
                     ("caps_frame", name_codes("polar"))):
        c = sos_one_step(_rec(_with(k, {**d, key: bad})))
        assert c.verdict is Verdict.INCONCLUSIVE and key in c.reason, c.reason
        assert sos_limits(_rec(_with(k, {**d, key: bad}))).verdict is Verdict.INCONCLUSIVE


def _stretched_along(data: dict[str, np.ndarray], u: np.ndarray, extent: float
                     ) -> dict[str, np.ndarray]:
    """data with E_k stretched along the unit vector u (8,) so that max |u^T d| = extent, the
    orthogonal complement kept: P -> A^{-1} P A^{-1}, A = I + (a - 1) u u^T."""
    P = np.asarray(data["P"])
    a = extent / math.sqrt(float(u @ np.linalg.inv(P) @ u))
    Ainv = np.eye(8) + (1.0 / a - 1.0) * np.outer(u, u)
    return {**data, "P": Ainv @ P @ Ainv}


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_a_cap_broken_along_the_heading_fails_limits(exact: bool) -> None:
    """The c cap (0.1) turned with the heading h is the radial direction (sin h, cos h) of
    (s, c); E_k stretched to 0.12 along it breaks the recorded cap, and 0.098 does not."""
    k = _turning()
    d = _data(k)
    caps = {int(i): b for i, b in d["caps"]}
    assert caps[IC] == pytest.approx(0.1)
    h = math.atan2(d["centre"][IS], d["centre"][IC])
    u = np.zeros(8)
    u[IS], u[IC] = math.sin(h), math.cos(h)
    with exact_mode(exact):
        bad = sos_limits(_rec(_with(k, _stretched_along(d, u, 0.12))))
        ok = sos_limits(_rec(_with(k, _stretched_along(d, u, 0.098))))
    assert bad.verdict is Verdict.VIOLATED and bad.where == f"set {k}", bad.reason
    assert f"cap d{IC}" in bad.reason
    assert ok.verdict is Verdict.HOLDS, ok.reason
