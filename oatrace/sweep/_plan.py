"""What a sweep runs: the varied keys, their values, one config per run, stable names.

``--vary KEY=START:STOP[:STEP]`` (STOP excluded, as in ``range``; STEP 1 for integers) or
``--vary KEY=A,B,C`` (the listed values). KEY is a dotted path into the experiment TOML:
``sim.duration_s``, ``schedule.0.t`` (a list element by its index: ``[switching]`` is
implied for ``schedule``), ``world.obstacles.0.box``; ``seed`` is ``experiment.seed``.
Every combination runs (the grid), or ``samples`` seeded random draws within the ranges.
Each run's config is the experiment's tables with its overrides, written back as TOML
(`oatrace.sweep._toml`) and validated by the same loader as ``oatrace run``
(`parse_experiment`): a bad key or value is one `ConfigError` line naming it.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from oatrace.core import ConfigError
from oatrace.sim.experiment import ExperimentConfig, parse_experiment
from oatrace.sweep._toml import dumps

Value = int | float | str | bool | list[Any]

ALIASES = {"seed": "experiment.seed", "schedule": "switching.schedule"}
"""Short keys: ``seed`` -> ``experiment.seed``; ``schedule.*`` -> ``switching.schedule.*``."""


@dataclass(frozen=True)
class Vary:
    """One varied key: its dotted path (as given) and the values it takes, or a range
    [low, high) to draw from (``samples``)."""

    key: str
    values: tuple[Value, ...]
    low: float | None = None
    high: float | None = None
    integer: bool = False

    @property
    def path(self) -> str:
        head, _, rest = self.key.partition(".")
        full = ALIASES.get(head, head)
        return f"{full}.{rest}" if rest else full


def _number(text: str) -> int | float:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"not a number: {text!r}") from None


def parse_vary(spec: str) -> Vary:
    """``KEY=START:STOP[:STEP]`` or ``KEY=A,B,...`` (see the module docstring)."""
    key, eq, rhs = spec.partition("=")
    key = key.strip()
    if not eq or not key or not rhs.strip():
        raise ConfigError(f"--vary {spec!r}: expected KEY=START:STOP[:STEP] or KEY=A,B,...")
    if not re.fullmatch(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*", key):
        raise ConfigError(f"--vary {spec!r}: KEY must be a dotted path like schedule.0.t")
    try:
        if ":" in rhs:
            parts = [_number(p.strip()) for p in rhs.split(":")]
            if len(parts) not in (2, 3):
                raise ConfigError("a range is START:STOP[:STEP]")
            start, stop = parts[0], parts[1]
            integer = all(isinstance(p, int) for p in parts)
            if len(parts) == 2 and not integer:
                raise ConfigError("a range of floats needs a STEP (START:STOP:STEP)")
            step = parts[2] if len(parts) == 3 else 1
            if step <= 0 or stop <= start:
                raise ConfigError("a range needs STOP > START and STEP > 0")
            n = math.ceil((stop - start) / step - 1e-9)
            if integer:
                values: tuple[Value, ...] = tuple(int(start + i * step) for i in range(n))
            else:  # start + i step, rounded to the digits of the inputs (no 50.49999...)
                digits = max(_decimals(p) for p in parts) + 3
                values = tuple(round(start + i * step, digits) for i in range(n))
            return Vary(key, values, float(start), float(stop), integer)
        items = [p.strip() for p in rhs.split(",") if p.strip()]
        vals: list[Value] = []
        for it in items:
            try:
                vals.append(_number(it))
            except ConfigError:
                vals.append({"true": True, "false": False}.get(it, it))
        return Vary(key, tuple(vals))
    except ConfigError as e:
        raise ConfigError(f"--vary {spec!r}: {e}") from None


def _decimals(x: float) -> int:
    s = repr(float(x))
    if "e" in s:
        return max(0, -int(s.split("e")[1]))
    return len(s.split(".")[1]) if "." in s else 0


# --------------------------------------------------------------------------- overrides


def set_path(raw: dict[str, Any], key: str, path: str, value: Any) -> None:
    """Set the dotted ``path`` of the parsed TOML ``raw`` to ``value`` (in place).

    A list element is named by its index; a missing key or table is created (the loader
    then refuses an unknown one by name, with the closest known one); an index out of range
    or a step into a value is a `ConfigError` naming ``key``.
    """
    parts = path.split(".")
    node: Any = raw
    where = "the experiment"
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise ConfigError(f"--vary {key}: {where} has {len(node)} elements, no "
                                  f"element {p!r}")
            if last:
                node[int(p)] = _like(node[int(p)], value)
                return
            node = node[int(p)]
        elif isinstance(node, dict):
            if last:
                node[p] = _like(node.get(p), value)
                return
            if p not in node:  # the loader refuses an unknown table by name
                node[p] = {}
            node = node[p]
        else:
            raise ConfigError(f"--vary {key}: {where} is a value ({node!r}), not a table")
        where = f"[{'.'.join(parts[: i + 1])}]"


def _like(old: Any, value: Any) -> Any:
    """``value`` as the type of the value it replaces (an integer for a float stays a
    float, so the recorded TOML keeps its types); a numpy number as a Python one."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(old, list) and isinstance(value, list) and old and all(
            isinstance(x, float) for x in old):
        return [float(x) if isinstance(x, int) and not isinstance(x, bool) else x
                for x in value]
    return value


# --------------------------------------------------------------------------- runs


@dataclass(frozen=True)
class RunJob:
    """One run of a sweep: its name (file stem), its parameters (key -> value, in the order
    of the ``--vary`` options; a start draw adds ``start`` and ``start.z``) and its config
    TOML (validated)."""

    name: str
    params: dict[str, Any]
    config_toml: str

    @property
    def config_hash(self) -> str:
        """As `ExperimentConfig.config_hash` of the run's config."""
        return hashlib.sha256(self.config_toml.encode()).hexdigest()[:16]


_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list | tuple):
        return "_".join(_fmt(x) for x in v)
    return str(v)


def run_name(params: Mapping[str, Any]) -> str:
    """``schedule.0.t=77.0__seed=3``: the parameters as a stable, filesystem-safe stem
    (characters outside ``A-Za-z0-9._=+-`` become ``_``; one longer than 180 characters is
    cut and ends with a hash of the whole)."""
    name = "__".join(f"{k}={_fmt(v)}" for k, v in params.items() if k != "start.z")
    name = _UNSAFE.sub("_", name) or "run"
    if len(name) > 180:
        name = name[:160] + "~" + hashlib.sha256(name.encode()).hexdigest()[:12]
    return name


def combinations(varies: Sequence[Vary], samples: int | None, seed: int
                 ) -> list[dict[str, Value]]:
    """Every combination of the values (the grid, in the order of ``varies``), or
    ``samples`` seeded draws: uniform in [low, high) of a range (an integer range: uniform
    integers), uniform among the listed values otherwise."""
    if samples is None:
        return [dict(zip([v.key for v in varies], combo, strict=True))
                for combo in itertools.product(*(v.values for v in varies))]
    rng = np.random.default_rng(seed)
    out: list[dict[str, Value]] = []
    for _ in range(samples):
        d: dict[str, Value] = {}
        for v in varies:
            if v.low is None or v.high is None:
                d[v.key] = v.values[int(rng.integers(len(v.values)))]
            elif v.integer:
                d[v.key] = int(rng.integers(int(v.low), int(v.high)))
            else:
                d[v.key] = round(float(rng.uniform(v.low, v.high)), 6)
        out.append(d)
    return out


def make_job(base: ExperimentConfig[Any], params: Mapping[str, Any],
             overrides: Mapping[str, tuple[str, Any]]) -> RunJob:
    """The run of ``base`` with ``overrides`` (dotted path -> (the key as given, value));
    its config is validated now (`parse_experiment`: one `ConfigError` line naming the run).
    """
    raw = copy.deepcopy(tomllib.loads(base.source))
    for path, (key, value) in overrides.items():
        set_path(raw, key, path, value)
    name = run_name(params)
    shown = ", ".join(f"{k} = {_fmt(v)}" for k, v in params.items() if k != "start.z")
    text = dumps(raw, header=f"oatrace sweep of experiment {base.name!r}: {shown}\n"
                             "(written from the parsed tables: comments are not kept)")
    try:
        parse_experiment(text, origin=f"run {name}")
    except ConfigError as e:
        raise ConfigError(str(e)) from None
    return RunJob(name=name, params=dict(params), config_toml=text)


__all__ = ["ALIASES", "RunJob", "Vary", "combinations", "make_job", "parse_vary",
           "run_name", "set_path"]
