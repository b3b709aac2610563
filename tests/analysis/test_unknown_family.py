"""A recording whose controller family is missing or has no suite is an error, never
checked (or drawn) with another family's certificates."""

from __future__ import annotations

import pytest

from oatrace.analysis.certificates import SUITES, UnknownFamilyError, family_of, suite_for
from oatrace.analysis.check import check_recording, error_line, exit_code
from oatrace.core import RecordingError
from tests.analysis import _scene as S


@pytest.fixture(scope="module")
def base():
    return S.run(steps=20)


@pytest.mark.parametrize(("meta", "needle"), [
    ({"controller": "nope"}, "unknown controller family 'nope'"),
    ({}, "no controller family (metadata 'controller' missing)"),
])
def test_unknown_family_is_a_problem_not_the_lti_suite(base, meta, needle):
    rec = S.rec(base, meta=meta)
    with pytest.raises(UnknownFamilyError, match="known: .*settheoretic-lti"):
        suite_for(rec)
    res = check_recording(rec, path="runs/x.mcap")
    assert res.certificates == ()
    assert len(res.problems) == 1 and needle in res.problems[0]
    assert exit_code([res]) == 2
    assert needle in (error_line([res]) or "")


def test_every_listed_family_has_its_suite(base):
    for name in SUITES:
        assert family_of(S.rec(base, meta={"controller": name})) == name


def test_unknown_family_has_no_figures(base):
    pytest.importorskip("matplotlib")
    from oatrace.analysis.certificates._suites import OFFLINE_SUITES
    from oatrace.analysis.report import FIGURES, build_figures

    assert set(FIGURES) == set(SUITES) - OFFLINE_SUITES  # an offline artefact: no run to draw
    with pytest.raises(RecordingError, match="unknown controller family 'nope'"):
        build_figures(S.rec(base, meta={"controller": "nope"}))
