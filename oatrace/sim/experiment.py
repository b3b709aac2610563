"""Experiment configurations: TOML -> frozen, validated dataclasses.

Every field is checked on load; a bad config raises `ConfigError` with one line
naming the file and the field, before anything runs or is written. Every table and every
key is checked too: an unknown one (a typo) is refused with the closest known name, e.g.
``experiments/x.toml: [world]: unknown key 'robot_radus' (did you mean 'robot_radius'?)``
(`check_keys`, `check_tables`, used by every family's ``parse``). The controller name picks
the family (`oatrace.sim.registry.FAMILIES`) that parses its own tables.
"""

from __future__ import annotations

import difflib
import hashlib
import os
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from oatrace.core import ConfigError, FloatArray
from oatrace.sets import Polytope

SpecT = TypeVar("SpecT")


@dataclass(frozen=True)
class ObstacleConfig:
    """A convex polygonal obstacle {p : H p <= g} of one scenario.

    Given either as ``box = [x_lo, x_hi, y_lo, y_hi]`` [m] or as ``H`` (q x 2), ``g`` (q).
    """

    name: str
    scenario: int
    H: FloatArray
    g: FloatArray

    @property
    def polytope(self) -> Polytope:
        return Polytope(H=self.H, g=self.g)


@dataclass(frozen=True)
class ModelConfig:
    """Planar double integrator z = (x, y, vx, vy), u = (ax, ay)."""

    kind: str = "double_integrator"
    """Model name; only ``double_integrator`` for now."""
    dt: float = 0.5
    """Sample time T [s] (zero-order hold)."""
    a_max: float = 0.5
    """Input box |ax|, |ay| <= a_max [m/s^2]."""
    v_max: float = 0.4
    """Speed box |vx|, |vy| <= v_max [m/s]."""
    w_bound: float = 0.005
    """Disturbance bound ||w||_2 <= w_bound (w acts on all four states, m and m/s)."""


@dataclass(frozen=True)
class WorldConfig:
    """Environment box, start and goal, obstacles of every scenario."""

    env_lo: FloatArray
    """Lower corner of the environment box [m], shape (2,)."""
    env_hi: FloatArray
    """Upper corner of the environment box [m], shape (2,)."""
    start: FloatArray
    """Initial state z(0) = (x, y, vx, vy); the position (x, y) [m] alone where the start
    is at rest (the ``sos`` family: its heading comes from the design)."""
    goal: FloatArray
    """Goal z_f = (x, y, 0, 0); (x, y) [m] alone for the ``sos`` family."""
    robot_radius: float
    """Required clearance between the robot centre and every obstacle [m]."""
    obstacles: tuple[ObstacleConfig, ...]
    """Obstacles of all scenarios."""
    scenarios: tuple[int, ...]
    """Scenario ids in use (the first is in force at t = 0)."""


@dataclass(frozen=True)
class SimConfig:
    """Closed-loop simulation settings."""

    duration_s: float = 200.0
    """Maximum simulated time [s]."""
    hold_s: float = 10.0
    """Stop this long after the state entered the terminal set T_0 [s] (0: run to duration)."""
    disturbance: str = "uniform_ball"
    """``uniform_ball`` (w uniform in the ball ||w|| <= w_bound), ``none``."""


@dataclass(frozen=True)
class LtiSpec:
    """What the set-theoretic LTI family reads from ``[model]``, ``[world]``, ``[controller]``."""

    model: ModelConfig
    world: WorldConfig
    controller_params: dict[str, Any]
    robots: tuple[str, ...] = ("robot0",)
    """Robot ids; each starts at ``world.start`` with its own controller."""


@dataclass(frozen=True)
class ExperimentConfig(Generic[SpecT]):
    """One experiment: what to run, on what, for how long; loaded from TOML.

    ``spec`` is what the controller's family parsed from its tables (``[model]``,
    ``[world]``, ``[controller]``, ...; e.g. `LtiSpec`).
    """

    name: str
    description: str
    seed: int
    controller: str
    sim: SimConfig
    spec: SpecT
    source: str = ""
    """The TOML text this config was loaded from (recorded as an attachment)."""

    @property
    def config_hash(self) -> str:
        return hashlib.sha256(self.source.encode()).hexdigest()[:16]

    # Shortcuts to the family's spec (every family so far has a model and a world).
    @property
    def model(self) -> Any:
        spec: Any = self.spec
        return spec.model

    @property
    def world(self) -> Any:
        spec: Any = self.spec
        return spec.world

    @property
    def controller_params(self) -> dict[str, Any]:
        spec: Any = self.spec
        return spec.controller_params


def vec(where: str, x: Any, n: int | None = None) -> FloatArray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be a list of numbers, got {x!r}") from None
    if a.ndim != 1 or (n is not None and a.size != n) or not np.all(np.isfinite(a)):
        raise ConfigError(f"{where} must be {n or 'a list of'} finite numbers, got {x!r}")
    return a


def positive(where: str, x: Any, *, allow_zero: bool = False) -> float:
    if not isinstance(x, int | float) or isinstance(x, bool) or not np.isfinite(x):
        raise ConfigError(f"{where} must be a number, got {x!r}")
    if x < 0 or (x == 0 and not allow_zero):
        raise ConfigError(f"{where} must be {'>= 0' if allow_zero else '> 0'}, got {x!r}")
    return float(x)


EXPERIMENT_KEYS = ("name", "description", "controller", "seed")
"""Keys of ``[experiment]``."""
LTI_TABLES = ("model", "world", "controller")
"""Top-level tables read by `parse_lti` (besides ``[experiment]`` and ``[sim]``)."""
LTI_WORLD_KEYS = ("env_lo", "env_hi", "start", "goal", "robot_radius", "scenarios", "obstacles")
"""Keys of ``[world]`` of the set-theoretic families."""
OBSTACLE_KEYS = ("name", "scenario", "box", "H", "g")
"""Keys of one ``[[world.obstacles]]`` polygon."""


def _did_you_mean(bad: str, known: list[str], fmt: str = "{!r}", list_fmt: str = "{}") -> str:
    """`` (did you mean 'x'?)`` for the closest known name(s) (up to 3 within 0.1 of the best
    `difflib` ratio: a swap of two letters may land nearer another key), else
    ``; known: a, b`` (`fmt`, `list_fmt`: how one name is written in each)."""
    close = difflib.get_close_matches(bad, known, n=3, cutoff=0.6)
    if close:
        best = difflib.SequenceMatcher(None, bad, close[0]).ratio()
        near = [c for c in close if difflib.SequenceMatcher(None, bad, c).ratio() >= best - 0.1]
        names = [fmt.format(c) for c in near]
        alts = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
        return f" (did you mean {alts}?)"
    return "; known: " + (", ".join(list_fmt.format(k) for k in sorted(known)) or "none")


def check_keys(where: str, d: Any, known: Iterable[str]) -> dict[str, Any]:
    """Refuse a table `d` (named `where`, e.g. ``"[world]"``) that is not a table or has a
    key not in `known`: one `ConfigError` line naming the table, the key and the closest
    known key (`difflib.get_close_matches`), or listing the known keys. Returns `d`."""
    if not isinstance(d, dict):
        raise ConfigError(f"{where} must be a table, got {d!r}")
    names = list(dict.fromkeys(str(k) for k in known))
    extra = [str(k) for k in d if k not in names]
    if extra:
        more = ""
        if len(extra) > 1:
            more = f" (and {len(extra) - 1} more: {', '.join(map(repr, extra[1:]))})"
        raise ConfigError(
            f"{where}: unknown key {extra[0]!r}{_did_you_mean(extra[0], names)}{more}"
        )
    return d


def check_tables(raw: dict[str, Any], known: Iterable[str]) -> None:
    """Refuse an unknown top-level table (``[experiment]`` and ``[sim]`` are always known):
    ``unknown table [simm] (did you mean [sim]?)``; a key outside any table likewise."""
    names = list(dict.fromkeys(("experiment", "sim", *known)))
    for k, v in raw.items():
        if k not in names:
            what = f"table [{k}]" if isinstance(v, dict | list) else f"top-level key {k!r}"
            raise ConfigError(f"unknown {what}{_did_you_mean(k, names, '[{}]', '[{}]')}")


def table(cls: type, where: str, d: Any) -> Any:
    """The dataclass `cls` from a TOML table; unknown keys are refused (`check_keys`)."""
    check_keys(where, d, [f.name for f in fields(cls)])
    try:
        return cls(**d)
    except TypeError as e:
        raise ConfigError(f"{where}: {e}") from None


def obstacle(where: str, d: dict[str, Any]) -> ObstacleConfig:
    check_keys(f"[{where}]", d, OBSTACLE_KEYS)
    if "name" not in d:
        raise ConfigError(f"{where} needs a name")
    name = str(d["name"])
    scenario = d.get("scenario", 0)
    if not isinstance(scenario, int) or isinstance(scenario, bool):
        raise ConfigError(f"{where}.scenario must be an integer, got {scenario!r}")
    if "box" in d:
        b = vec(f"{where}.box", d["box"], 4)
        if b[0] >= b[1] or b[2] >= b[3]:
            raise ConfigError(f"{where}.box must be [x_lo, x_hi, y_lo, y_hi] with lo < hi")
        p = Polytope.box(b[[0, 2]], b[[1, 3]])
        return ObstacleConfig(name=name, scenario=scenario, H=p.H, g=p.g)
    if "H" in d and "g" in d:
        H = np.asarray(d["H"], dtype=float)
        g = vec(f"{where}.g", d["g"])
        if H.ndim != 2 or H.shape != (g.size, 2):
            raise ConfigError(f"{where}.H must be (q, 2) with q = len(g)")
        if not np.all(np.isfinite(H)) or np.any(np.linalg.norm(H, axis=1) == 0):
            raise ConfigError(f"{where}.H must be finite with non-zero rows")
        try:
            n_vertices = len(Polytope(H=H, g=g).vertices_2d())
        except (ValueError, IndexError, np.linalg.LinAlgError):
            n_vertices = 0
        if n_vertices < 3:
            raise ConfigError(f"{where}: H p <= g must be a bounded polygon with an interior")
        return ObstacleConfig(name=name, scenario=scenario, H=H, g=g)
    raise ConfigError(f"{where} needs box = [x_lo, x_hi, y_lo, y_hi] or H and g")


def parse_experiment(text: str, *, origin: str = "<string>") -> ExperimentConfig[Any]:
    """Parse and validate an experiment TOML text. Raises ConfigError (one line)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{origin}: malformed TOML: {e}") from None
    try:
        return _build(raw, text, origin)
    except ConfigError as e:
        msg = str(e)
        raise ConfigError(msg if msg.startswith(origin) else f"{origin}: {msg}") from None
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{origin}: {e}") from None


def _build(raw: dict[str, Any], text: str, origin: str) -> ExperimentConfig[Any]:
    from oatrace.sim.registry import FAMILIES

    exp = raw.get("experiment")
    if not isinstance(exp, dict) or "name" not in exp:
        near = difflib.get_close_matches("experiment", [str(k) for k in raw], n=1)
        hint = f" (found [{near[0]}]: did you mean [experiment]?)" if near else ""
        raise ConfigError(f"missing [experiment] table with a name{hint}")
    check_keys("[experiment]", exp, EXPERIMENT_KEYS)
    controller = exp.get("controller", "settheoretic-lti")
    if controller not in FAMILIES:
        raise ConfigError(
            f"experiment.controller {controller!r} unknown; known: {tuple(FAMILIES)}"
        )
    seed = exp.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"experiment.seed must be a non-negative integer, got {seed!r}")
    sim = table(SimConfig, "[sim]", raw.get("sim", {}))
    positive("sim.duration_s", sim.duration_s)
    positive("sim.hold_s", sim.hold_s, allow_zero=True)
    if sim.disturbance not in ("uniform_ball", "none"):
        raise ConfigError(f"sim.disturbance must be uniform_ball or none, got {sim.disturbance!r}")
    spec = FAMILIES[controller].parse(raw, origin)
    return ExperimentConfig(
        name=str(exp["name"]),
        description=str(exp.get("description", "")),
        seed=seed,
        controller=controller,
        sim=sim,
        spec=spec,
        source=text,
    )


def parse_lti(raw: dict[str, Any], tables: Iterable[str] = ()) -> LtiSpec:
    """``[model]`` (double integrator), ``[world]`` (box, polygons), ``[controller]``
    (`SetTheoreticConfig`); any other top-level table than these, ``[experiment]``,
    ``[sim]`` and `tables` (those the caller reads) is refused."""
    from oatrace.controllers.settheoretic.config import SetTheoreticConfig

    check_tables(raw, (*LTI_TABLES, *tables))
    model = table(ModelConfig, "[model]", raw.get("model", {}))
    if model.kind != "double_integrator":
        raise ConfigError(f"model.kind {model.kind!r} unknown; known: ('double_integrator',)")
    for f in ("dt", "a_max", "v_max"):
        positive(f"model.{f}", getattr(model, f))
    positive("model.w_bound", model.w_bound, allow_zero=True)

    w = raw.get("world")
    if not isinstance(w, dict):
        raise ConfigError("missing [world] table")
    check_keys("[world]", w, LTI_WORLD_KEYS)
    lo, hi = vec("world.env_lo", w.get("env_lo"), 2), vec("world.env_hi", w.get("env_hi"), 2)
    if np.any(lo >= hi):
        raise ConfigError("world.env_lo must be below world.env_hi")
    if not isinstance(w.get("obstacles", []), list):
        raise ConfigError("world.obstacles must be an array of tables [[world.obstacles]]")
    start, goal = vec("world.start", w.get("start"), 4), vec("world.goal", w.get("goal"), 4)
    radius = positive("world.robot_radius", w.get("robot_radius", 0.0), allow_zero=True)
    obstacles = tuple(
        obstacle(f"world.obstacles[{i}]", o) for i, o in enumerate(w.get("obstacles", []))
    )
    scenarios = tuple(sorted({o.scenario for o in obstacles})) or (0,)
    if "scenarios" in w:
        scenarios = tuple(int(s) for s in w["scenarios"])
    unknown = sorted({o.scenario for o in obstacles} - set(scenarios))
    if unknown:
        raise ConfigError(f"world.scenarios {list(scenarios)} does not list obstacle scenario(s) "
                          f"{unknown}")
    if obstacles and not any(o.scenario == scenarios[0] for o in obstacles):
        raise ConfigError(f"scenario {scenarios[0]} (in force at t = 0) has no obstacles")
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        raise ConfigError(f"obstacle names must be unique, got {names}")
    if np.any(np.abs(start[2:]) > model.v_max):
        raise ConfigError(f"world.start velocity {start[2:].tolist()} exceeds v_max {model.v_max}")
    for name, z in (("start", start), ("goal", goal)):
        p = z[:2]
        if np.any(p < lo + radius) or np.any(p > hi - radius):
            raise ConfigError(f"world.{name} {p.tolist()} is outside the environment box")
        for o in obstacles:
            if o.polytope.contains(p, margin=radius):
                raise ConfigError(
                    f"world.{name} {p.tolist()} is inside obstacle {o.name!r} "
                    f"(scenario {o.scenario}) inflated by robot_radius {radius}"
                )
    if np.any(np.abs(goal[2:]) > 0):
        raise ConfigError("world.goal must be at rest (zero velocity)")
    world = WorldConfig(
        env_lo=lo,
        env_hi=hi,
        start=start,
        goal=goal,
        robot_radius=radius,
        obstacles=obstacles,
        scenarios=scenarios,
    )
    ctrl = check_keys("[controller]", raw.get("controller", {}),
                      [f.name for f in fields(SetTheoreticConfig)])
    if "R_u" in ctrl:
        R = np.asarray(ctrl["R_u"], dtype=float)
        if R.shape != (2, 2) or not np.allclose(R, R.T):
            raise ConfigError("controller.R_u must be a symmetric 2x2 matrix")
        if np.linalg.eigvalsh(R).min() <= 0:
            raise ConfigError(
                f"controller.R_u must be positive definite; eigenvalues {np.linalg.eigvalsh(R)}"
            )
    SetTheoreticConfig.from_dict(ctrl)  # every value checked now, one line before any design
    return LtiSpec(model=model, world=world, controller_params=dict(ctrl))


def experiments_dir(search: Path | None = None) -> Path:
    """The folder of named experiments: `search` if given, else the environment variable
    ``OATRACE_EXPERIMENTS`` if set (non-empty), else ``./experiments``."""
    if search is not None:
        return Path(search)
    env = os.environ.get("OATRACE_EXPERIMENTS", "")
    return Path(env) if env else Path("experiments")


def load_experiment(name_or_path: str, *, search: Path | None = None) -> ExperimentConfig[Any]:
    """Load ``<folder>/<name>.toml`` (or a path to a TOML file) and validate it.

    The folder is `search` if given, else ``$OATRACE_EXPERIMENTS`` if that environment
    variable is set, else ``./experiments`` (`experiments_dir`). An unknown name is one
    `ConfigError` line naming the folder searched and the experiments it holds.
    """
    p = Path(name_or_path)
    if p.suffix == ".toml":
        if not p.is_file():
            raise ConfigError(f"unknown experiment {name_or_path!r}: no file {p.absolute()}")
    else:
        d = experiments_dir(search)
        p = d / f"{name_or_path}.toml"
        if not p.is_file():
            missing = "" if d.is_dir() else " (no such folder)"
            known = ", ".join(list_experiments(d)) or "none"
            raise ConfigError(f"unknown experiment {name_or_path!r}: no {p.name} in "
                              f"{d.absolute()}{missing}; known: {known}")
    return parse_experiment(p.read_text(encoding="utf-8"), origin=str(p))


def list_experiments(search: Path | None = None) -> list[str]:
    """Names of the experiments in `experiments_dir(search)` (``$OATRACE_EXPERIMENTS`` or
    ``./experiments`` when `search` is None); empty if the folder does not exist."""
    d = experiments_dir(search)
    return sorted(f.stem for f in d.glob("*.toml")) if d.is_dir() else []


def describe(path: Path) -> str:
    """The one-line description of an experiment file, without validating it."""
    try:
        return str(tomllib.loads(path.read_text())["experiment"].get("description", ""))
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError):
        return "(unreadable)"
