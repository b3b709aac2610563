"""The plan of a sweep: --vary ranges and lists, run names, config overrides through the
loader, the TOML writer, start draws inside / outside the design's union of ellipsoids."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from oatrace.core import ConfigError
from oatrace.sim import load_experiment
from oatrace.sweep import combinations, make_job, parse_vary, run_name
from oatrace.sweep._plan import set_path
from oatrace.sweep._toml import dumps

ROOT = Path(__file__).resolve().parents[2]


def test_ranges_exclude_stop_and_keep_decimal_values():
    v = parse_vary("schedule.0.t=50:100:0.5")
    assert v.path == "switching.schedule.0.t"
    assert len(v.values) == 100 and v.values[0] == 50.0 and v.values[-1] == 99.5
    assert 77.0 in v.values and 77.1 not in v.values
    assert parse_vary("seed=0:4").values == (0, 1, 2, 3)
    assert parse_vary("seed=0:4").path == "experiment.seed"
    assert parse_vary("sim.hold_s=1,2.5").values == (1, 2.5)
    assert parse_vary("x=0.1:0.4:0.1").values == (0.1, 0.2, 0.3)


@pytest.mark.parametrize("spec", ["seed", "seed=", "seed=4:0", "t=0.0:1.0", "a..b=1",
                                  "seed=0:1:2:3", "seed=x:3"])
def test_bad_vary_is_one_config_error(spec):
    with pytest.raises(ConfigError, match="--vary"):
        parse_vary(spec)


def test_grid_and_seeded_samples():
    a, b = parse_vary("seed=0:3"), parse_vary("sim.hold_s=1.0,2.0")
    grid = combinations([a, b], None, 0)
    assert len(grid) == 6 and grid[0] == {"seed": 0, "sim.hold_s": 1.0}
    t = parse_vary("schedule.0.t=50:100:0.5")
    s1, s2 = combinations([t, a], 5, 7), combinations([t, a], 5, 7)
    assert s1 == s2 and s1 != combinations([t, a], 5, 8)
    assert all(50.0 <= d["schedule.0.t"] < 100.0 and d["seed"] in (0, 1, 2) for d in s1)


def test_names_are_stable_and_filesystem_safe():
    assert run_name({"schedule.0.t": 77.0, "seed": 3}) == "schedule.0.t=77.0__seed=3"
    assert run_name({"world.start": [1.5, -2.0]}) == "world.start=1.5_-2.0"
    assert run_name({"name": "a/b c"}) == "name=a_b_c"
    long = run_name({f"k{i}": 1.0 for i in range(40)})
    assert len(long) <= 180 and long == run_name({f"k{i}": 1.0 for i in range(40)})


@pytest.mark.parametrize("toml", sorted((ROOT / "experiments").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_toml_writer_round_trips_every_experiment(toml):
    raw = tomllib.loads(toml.read_text())
    assert tomllib.loads(dumps(raw, header="x\ny")) == raw


def test_override_a_list_element_goes_through_the_loader():
    base = load_experiment(str(ROOT / "experiments" / "franze2015-lti.toml"))
    job = make_job(base, {"schedule.0.t": 77.0},
                   {"switching.schedule.0.t": ("schedule.0.t", 77.0)})
    raw = tomllib.loads(job.config_toml)
    assert raw["switching"]["schedule"][0] == {"t": 77.0, "scenario": 2}
    assert raw["switching"]["schedule"][1] == {"t": 150.0, "scenario": 1}
    # the loader still validates: a first change after the second is refused by name
    with pytest.raises(ConfigError, match=r"switching.schedule\[1\].t must increase"):
        make_job(base, {"t": 160.0}, {"switching.schedule.0.t": ("t", 160.0)})
    raw = tomllib.loads(base.source)
    with pytest.raises(ConfigError, match="has 2 elements, no element '5'"):
        set_path(raw, "schedule.5.t", "switching.schedule.5.t", 1.0)


def test_inside_and_outside_starts(small_prep):
    from oatrace.sweep import StartDraws, draw_starts, region

    prep = small_prep
    reg = region(prep)
    assert len(reg.centers) == len(prep.design.sets)
    inside = draw_starts(reg, StartDraws("inside", 40), 3)
    assert np.array_equal(inside, draw_starts(reg, StartDraws("inside", 40), 3))
    # levels recomputed from the design's own sets, not the sampler's
    def min_level(z):
        return min(float((z - s.center) @ np.linalg.solve(s.P, z - s.center))
                   for s in prep.design.sets)
    assert all(min_level(z) <= 1.0 + 1e-9 for z in inside)
    outside = draw_starts(reg, StartDraws("outside", 20), 3)
    assert all(min_level(z) > 1.0 for z in outside)
    # spread over the union: not all in one set's neighbourhood
    assert np.ptp(inside[:, 0]) > 1.0 and np.ptp(inside[:, 1]) > 1.0


def test_every_family_gets_a_start_region_through_its_hooks():
    """VPC (no offline sets): the documented box around the configured start; switching
    (the committed reference's design, loaded as --design-from does): the union of the
    initial scenario's families, with the guides following the drawn start."""
    from oatrace.record import load
    from oatrace.sim import prepare, prepare_from_recorded
    from oatrace.sweep import StartDraws, plan_sweep
    from oatrace.sweep._starts import INSIDE_BOX

    vpc = load_experiment(str(ROOT / "experiments" / "vpc2020-omega1.toml"))
    plan = plan_sweep(vpc, [], [], prep=prepare(vpc), design="none",
                      starts=StartDraws("inside", 4), sample_seed=1)
    z0 = np.asarray(vpc.world.start)
    for j in plan.jobs:
        z = np.asarray(tomllib.loads(j.config_toml)["world"]["start"])
        assert np.all(np.abs(z[:2] - z0[:2]) <= INSIDE_BOX[0])
        assert np.all(np.abs(z[2:] - z0[2:]) <= INSIDE_BOX[1])
        assert j.params["start.z"] == z.tolist()

    rec = load(str(ROOT / "recordings" / "franze2015-lti.mcap"))
    sw = load_experiment(str(ROOT / "experiments" / "franze2015-lti.toml"))
    prep = prepare_from_recorded(sw, rec.sets, rec.models)
    plan = plan_sweep(sw, [], [], prep=prep, design="recorded",
                      starts=StartDraws("inside", 3), sample_seed=2)
    first = {f.name for f in rec.models["robot0"].params.switching.families
             if f.scenario == sw.world.scenarios[0]}
    sets = [s for f in first for s in rec.sets[f]]
    for j in plan.jobs:
        raw = tomllib.loads(j.config_toml)
        z = np.asarray(raw["world"]["start"])
        assert raw["families"]["guides"]["1"][0] == z[:2].tolist()
        levels = [float((z - s.center) @ np.linalg.solve(s.P, z - s.center)) for s in sets]
        assert min(levels) <= 1.0 + 1e-9


@pytest.mark.parametrize("name", ["defoort-five-robots", "li2005-manipulator"])
def test_vary_start_without_a_world_start_is_one_line(name):
    """defoort (five robots) and li2005 (a platform and an arm) have no world.start to draw:
    the sweep refuses in one line instead of a traceback."""
    from typer.testing import CliRunner

    from oatrace.cli import app

    r = CliRunner().invoke(app, ["sweep", name, "--vary-start", "inside:2", "--out",
                                 "/nonexistent/never-written"])
    assert r.exit_code == 2, r.output
    assert "--vary-start draws one robot's world.start" in r.output and "Traceback" not in r.output
