from pathlib import Path

import pytest

from oatrace.core import ConfigError
from oatrace.sim import list_experiments, load_experiment, parse_experiment

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "tests" / "data" / "small.toml").read_text()


def test_every_experiment_loads():
    names = list_experiments(ROOT / "experiments")
    assert "lti-single" in names
    for n in names:
        cfg = load_experiment(n, search=ROOT / "experiments")
        assert cfg.name == n and cfg.source


def test_good_config_values():
    cfg = parse_experiment(GOOD)
    assert cfg.model.dt == 0.5 and cfg.world.obstacles[0].name == "box"
    assert cfg.world.obstacles[0].polytope.contains([4.0, 4.0])
    assert len(cfg.config_hash) == 16


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda s: s.replace("[model]", "[model"), "malformed TOML"),
        (
            lambda s: s.replace("beta = 0.01", "beta = 0.01\nR_u = [[1.0, 2.0], [2.0, 1.0]]"),
            "positive definite",
        ),
        (lambda s: s.replace("start = [6.5, 1.5", "start = [4.0, 4.0"), "inside obstacle"),
        (lambda s: s.replace("dt = 0.5", "dt = -0.5"), "model.dt"),
        (
            lambda s: s.replace("box = [3.0, 5.0, 3.0, 5.0]", "box = [5.0, 3.0, 3.0, 5.0]"),
            "lo < hi",
        ),
        (lambda s: s.replace("duration_s = 200.0", "duration_s = 200.0\nspeed = 3"), "unknown key"),
        (lambda s: s.replace('controller = "settheoretic-lti"', 'controller = "nope"'), "unknown"),
        (lambda s: s.replace("start = [6.5, 1.5", "start = [60.5, 1.5"), "outside the environment"),
        (lambda s: s.replace("start = [6.5, 1.5, 0.0, 0.0]", "start = [6.5, 1.5, 0.9, 0.0]"),
         "exceeds v_max"),
        (lambda s: s.replace("seed = 1", "seed = true"), "non-negative integer"),
        (lambda s: s.replace("scenario = 0", "scenario = 0.7"), "must be an integer"),
        (lambda s: s + '\n[[world.obstacles]]\nname = "box"\nscenario = 0\nbox = [6, 7, 6, 7]\n',
         "unique"),
        (lambda s: s.replace("box = [3.0, 5.0, 3.0, 5.0]",
                             'H = [[1.0, 0.0], [nan, 1.0], [-1.0, 0.0]]\ng = [5.0, 5.0, -3.0]'),
         "finite"),
        (lambda s: s.replace("box = [3.0, 5.0, 3.0, 5.0]",
                             "H = [[1.0, 0.0], [0.0, 1.0]]\ng = [5.0, 5.0]"),
         "bounded polygon"),
        (lambda s: s.replace("[world]", "[world]\nscenarios = [5]"), "does not list"),
    ],
)
def test_bad_configs_give_one_clear_line(edit, needle):
    with pytest.raises(ConfigError) as e:
        parse_experiment(edit(GOOD), origin="bad.toml")
    msg = str(e.value)
    assert needle in msg and "\n" not in msg and msg.startswith("bad.toml")


def test_unknown_experiment(tmp_path):
    with pytest.raises(ConfigError, match="unknown experiment 'nope'.*known: .*lti-single"):
        load_experiment("nope", search=ROOT / "experiments")
