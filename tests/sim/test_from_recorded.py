"""A design restored from a recording (``oatrace reproduce``) is made of its ellipsoids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oatrace.core import OatraceError
from oatrace.trace import PolytopeSet

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["lti-single", "franze2015-lti"])
def test_a_recorded_set_of_another_kind_is_refused(name):
    from oatrace.record import load
    from oatrace.sim import parse_experiment, prepare_from_recorded

    rec = load(str(ROOT / "recordings" / f"{name}.mcap"))
    cfg = parse_experiment(rec.config_toml, origin=name)
    family, recorded = next(iter(rec.sets.items()))
    box = PolytopeSet(family=family, index=len(recorded), scenario=recorded[0].scenario,
                      H=np.vstack([np.eye(4), -np.eye(4)]), g=np.ones(8))
    sets = {**rec.sets, family: (*recorded, box)}
    with pytest.raises(OatraceError, match=rf"{family}\[{len(recorded)}\] is a PolytopeSet: "
                                           "a set-theoretic design is made of ellipsoids"):
        prepare_from_recorded(cfg, sets, rec.models)
