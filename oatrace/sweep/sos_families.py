"""SOS families designed in parallel, cached as one MCAP artefact (issue 11, items 4, 8, 9).

A *family* is one moving-centre chain (``oatrace.controllers.sos.moving``): T_0 (radii
about the goal's rest state, turned to its heading: ``guide.turned_terminal``), then
E_1 ... E_n, set k centred on trim k and designed from T_{k-1} with the spec's map
(``step_map``). Sets of one family are sequential; families are independent. Each set is one
task whose input is the previous set's task, so with Dask (``distributed.LocalCluster``,
processes, one thread each, one BLAS thread per worker) the families run side by side and
the progress callback sees every set as it finishes; the serial engine runs the same
function on the same inputs in this process. The result does not depend on the engine:
set k is a function of (model, T_{k-1}, trim k, options, k) only, solved single-threaded
by Clarabel (equal to float tolerance across engines on one machine; the tests check it,
never bit equality across machines).

Specs take their trims as data (a list of `Trim`) or as a callable ``model -> list[Trim]``
resolved here, in the calling process, before any task is shipped (so a guide's trims,
``guide_trims(model, waypoints, v0, dv, turn_radius)``, plug in as a
``functools.partial``). `guide_spec` makes the experiment's families (`experiment_specs`:
the guide chain of each scenario guide, trim-rotation map); `straight_spec` a straight
Euler chain ending at rest at a guide's last waypoint, as long as the guide (small tests).

Back-off (item 9). Every set is solved with its Gram matrix strictly inside the PSD cone
(``ChainOptions.margin_cap``, the least eigenvalue sought, 1e-5) and Psi_{k-1} shrunk by
``ChainOptions.shrink``; the recorded certificate (``oatrace.trace.sos_chain_messages``)
carries margin_cap, the margin reached, shrink and the checker's tolerance ONE_STEP_TOL.
A set is accepted only if its own float numbers pass the checker's rule with room: every
Gram residual <= ONE_STEP_TOL / 10 and lambda_min - n_basis * residual >= 10 ONE_STEP_TOL
(the checker needs > ONE_STEP_TOL); else the design stops with one line naming the set.
So a design that succeeds on any machine re-checks there (a CI test recomputes one small
family and certifies it with the recording checker).

Cache (item 4). `write_families` writes every family into one MCAP artefact (the format of
``oatrace offline franze2015``: one ``PolynomialSublevelSet`` per set, family = spec
name) with `families_hash` of what made them (model numbers, every spec's radii, options
and trims as exact float hex, package versions, the design modules' source bytes) in the
metadata ``sos.hash`` (and the acceptance factor in ``sos.backoff``);
`load_families` reads it back as `Family` objects, `ensure_families` reuses an artefact
only when its hash matches the specs (else designs anew and says why in one line).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from oatrace.controllers.sos import ChainOptions
from oatrace.controllers.sos.design import SosSet
from oatrace.controllers.sos.guide import TERMINAL_RADII, guide_trims, turned_terminal
from oatrace.controllers.sos.moving import (
    MovingSet,
    Trim,
    design_trim_step,
    ramp_speeds,
    recorded_set,
    trims,
)
from oatrace.core import DesignError, OatraceError
from oatrace.models import DynamicUnicycle
from oatrace.trace import BACKOFF

ENGINES = ("serial", "dask")
MOVING_RADII = TERMINAL_RADII
"""Default T_0 radii (x, y, s, c, v, theta') [m, m, -, -, m/s, rad/s] (``offline --moving``)."""
FAMILY_OPTIONS = ChainOptions(w_extent=0.0)
"""Default chain options of a family (the moving chain's measured settings)."""
SCENARIO_GUIDES: dict[str, tuple[tuple[float, float], ...]] = {
    "scenario1": ((20.0, 5.0), (18.0, 19.0), (5.0, 22.0)),
    "scenario2": ((20.0, 5.0), (7.0, 10.5), (5.0, 22.0)),
}
"""The franze2015 guides [m], start -> goal, one per scenario."""
VERSIONED = ("oatrace", "numpy", "scipy", "cvxpy", "clarabel")
"""Packages whose versions enter `families_hash`."""
HASHED_MODULES = ("oatrace.controllers.sos.design", "oatrace.controllers.sos.moving",
                  "oatrace.controllers.sos.guide",
                  "oatrace.sets.sos", "oatrace.sets.poly", "oatrace.models._dynamic_unicycle",
                  "oatrace.trace._sos", "oatrace.sweep.sos_families")
"""Modules whose source bytes enter `families_hash` (a design change with the same package
version must not reuse an old artefact; a guide's trims enter as numbers)."""

TrimSource = Sequence[Trim] | Callable[[DynamicUnicycle], Sequence[Trim]]
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class FamilySpec:
    """What one family is made of: ``name`` (its artefact family, unique), T_0 ``radii``
    (6,) about trims[0] (a rest state), ``trims`` (trims[0] .. trims[n]: set k centred on
    trims[k]; or a callable model -> trims) and the chain ``options``."""

    name: str
    trims: TrimSource
    radii: tuple[float, ...] = MOVING_RADII
    options: ChainOptions = FAMILY_OPTIONS
    step_map: str = "euler"


@dataclass(frozen=True)
class Family:
    """A designed family: ``sets`` = (T_0, E_1, ..., E_n) (`SosSet`, `MovingSet` for
    k >= 1), the ``options`` it was designed with, the design's wall and CPU time [s]
    (summed over its sets, each in the process that designed it; 0 when loaded from an
    artefact)."""

    name: str
    sets: tuple[SosSet, ...]
    options: ChainOptions
    wall_s: float = 0.0
    cpu_s: float = 0.0

    @property
    def n_sets(self) -> int:
        """n: the sets after T_0."""
        return len(self.sets) - 1


@dataclass(frozen=True)
class _Resolved:
    name: str
    trims: tuple[Trim, ...]
    radii: tuple[float, ...]
    options: ChainOptions = field(default=FAMILY_OPTIONS)
    step_map: str = "euler"


def guide_length(waypoints: npt.ArrayLike) -> float:
    """Length [m] of the polyline through ``waypoints`` (m, 2)."""
    w = np.asarray(waypoints, dtype=np.float64)
    return float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())


def straight_sets(length: float, v0: float, dv: float, dt: float = 0.5) -> int:
    """The fewest sets n whose centres, spaced T v_k by ``ramp_speeds(n, v0, dv,
    rest_at_start=True)``, span ``length`` [m] (v0, dv [m/s], dt = T [s])."""
    n = max(1, math.ceil(length / (dt * v0)))
    while dt * float(ramp_speeds(n, v0, dv, rest_at_start=True).sum()) < length:
        n += 1
    return n


def straight_spec(name: str, waypoints: Sequence[tuple[float, float]], *, v0: float = 0.25,
                  dv: float = 0.05, n_sets: int | None = None,
                  radii: tuple[float, ...] = MOVING_RADII,
                  options: ChainOptions = FAMILY_OPTIONS,
                  model: DynamicUnicycle | None = None) -> FamilySpec:
    """A straight chain as long as the guide ``waypoints`` (m, 2) [m]: rest at the last
    waypoint, heading along the last segment, speeds ``ramp_speeds(n, v0, dv,
    rest_at_start=True)`` (v0, dv [m/s]); n = `straight_sets` of the guide's length unless
    ``n_sets`` is given. The guide's corners are not followed (``guide_trims`` will)."""
    m = DynamicUnicycle() if model is None else model
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] != 2:
        raise DesignError(f"a guide needs at least two (x, y) waypoints, got shape {w.shape}")
    n = straight_sets(guide_length(w), v0, dv, m.dt) if n_sets is None else n_sets
    goal = (float(w[-1, 0]), float(w[-1, 1]))
    heading = math.atan2(float(w[-1, 1] - w[-2, 1]), float(w[-1, 0] - w[-2, 0]))
    path = trims(m, ramp_speeds(n, v0, dv, rest_at_start=True), goal=goal, heading=heading)
    return FamilySpec(name, tuple(path), radii, options)


def guide_spec(name: str, waypoints: Sequence[tuple[float, float]], *, v0: float = 0.25,
               dv: float = 0.05, turn_radius: float = 4.0, n_sets: int | None = None,
               radii: tuple[float, ...] = MOVING_RADII, options: ChainOptions = FAMILY_OPTIONS,
               model: DynamicUnicycle | None = None) -> FamilySpec:
    """The guide chain of ``waypoints`` (m, 2) [m] (start first): `guide_trims` (v0, dv
    [m/s], corner arcs of ``turn_radius`` [m]) with the trim-rotation map, as the
    ``franze2015`` experiment designs it; ``n_sets``: only the first n sets from the goal."""
    m = DynamicUnicycle() if model is None else model
    path = guide_trims(m, waypoints, v0, dv, turn_radius)
    return FamilySpec(name, tuple(path if n_sets is None else path[:n_sets + 1]), radii,
                      options, "trim_rotation")


def experiment_specs(n_sets: int | None = None, v0: float = 0.25, dv: float = 0.05,
                     guides: Mapping[str, Any] | None = None, turn_radius: float = 4.0,
                     radii: tuple[float, ...] = MOVING_RADII,
                     model: DynamicUnicycle | None = None) -> list[FamilySpec]:
    """The franze2015 families: one guide chain per guide (name -> waypoints (m, 2) [m],
    default `SCENARIO_GUIDES` as ``sos_<name>``; ``oatrace offline --families`` passes the
    experiment's ``[[families.guide]]``), ~210-240 sets each at v0 = 0.25, dv = 0.05 m/s,
    corner arcs of 4 m; ``n_sets`` to shorten them."""
    named = ({f"sos_{n}": wp for n, wp in SCENARIO_GUIDES.items()} if guides is None
             else dict(guides))
    return [guide_spec(name, wp, v0=v0, dv=dv, turn_radius=turn_radius, n_sets=n_sets,
                       radii=radii, model=model) for name, wp in named.items()]


def _resolve(specs: Sequence[FamilySpec], model: DynamicUnicycle) -> list[_Resolved]:
    out: list[_Resolved] = []
    for sp in specs:
        path = tuple(sp.trims(model) if callable(sp.trims) else sp.trims)
        if len(path) < 2:
            raise DesignError(f"family {sp.name}: needs trims[0] (T_0's centre) and at least "
                              "one set's trim")
        if float(path[0].centre[4]) != 0.0 or float(path[0].centre[5]) != 0.0:
            raise DesignError(f"family {sp.name}: trims[0] must be a rest state (T_0's centre)")
        out.append(_Resolved(sp.name, path, tuple(float(r) for r in sp.radii), sp.options,
                             sp.step_map))
    names = [r.name for r in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise DesignError(f"family names must be unique, repeated: {', '.join(dup)}")
    if any(not n or "," in n for n in names):
        raise DesignError("a family name must be non-empty and without commas")
    return out


# --------------------------------------------------------------------------- the tasks

_BLAS_LIMITED = False


def _one_blas_thread_once() -> None:
    global _BLAS_LIMITED
    if not _BLAS_LIMITED:
        from oatrace.sim.parallel import _one_blas_thread

        _one_blas_thread()
        _BLAS_LIMITED = True


def accept(S: SosSet, name: str) -> None:
    """The back-off (module docstring): raise DesignError (one line) unless every Gram
    certificate of set S passes the checker's float rule with a factor `BACKOFF` of room
    (``oatrace.trace.backoff_problem``)."""
    from oatrace.trace import backoff_problem

    why = backoff_problem(S)
    if why:
        raise DesignError(f"family {name}, {why}")


@dataclass(frozen=True)
class _Done:
    """A task's result: the set and the CPU time [s] of its process spent on it, or the
    one-line DesignError that stopped its family (returned, not raised: passed on by the
    family's later tasks, and no worker logs a traceback)."""

    set: MovingSet | None
    cpu_s: float = 0.0
    error: str = ""


def _design_set(model: DynamicUnicycle, prev: SosSet | _Done, trim: Trim,
                options: ChainOptions, k: int, name: str, step_map: str = "euler") -> _Done:
    """One task: E_k of family ``name`` from T_{k-1} = prev, accepted with the back-off."""
    if isinstance(prev, _Done):
        if prev.set is None:
            return prev
        prev = prev.set
    _one_blas_thread_once()
    c0 = time.process_time()
    try:
        S = design_trim_step(model, prev, trim, options, k, step_map)
        accept(S, name)
    except DesignError as e:
        msg = str(e)
        return _Done(None, error=msg if msg.startswith("family ") else f"family {name}, {msg}")
    return _Done(S, time.process_time() - c0)


def _family(f: _Resolved, t0: SosSet, done: Sequence[_Done]) -> Family:
    sets = (t0, *(d.set for d in done if d.set is not None))
    return Family(f.name, sets, f.options, sum(s.wall_s for s in sets),
                  sum(d.cpu_s for d in done))


def _serial(model: DynamicUnicycle, fams: list[_Resolved],
            progress: Progress | None) -> list[Family]:
    out = []
    for f in fams:
        t0 = turned_terminal(f.radii, f.trims[0].centre)
        done: list[_Done] = []
        for k, trim in enumerate(f.trims[1:], start=1):
            done.append(_design_set(model, done[-1] if done else t0, trim, f.options, k,
                                    f.name, f.step_map))
            if done[-1].error:
                raise DesignError(done[-1].error)
            if progress is not None:
                progress(f.name, k, len(f.trims) - 1)
        out.append(_family(f, t0, done))
    return out


def _dask(model: DynamicUnicycle, fams: list[_Resolved], workers: int,
          scheduler: str | None, progress: Progress | None) -> list[Family]:
    from distributed import as_completed

    from oatrace.sweep._engines import DaskEngine

    eng = DaskEngine(workers, scheduler)
    try:
        client = eng.client
        model_f = client.scatter(model, broadcast=True, hash=False)
        futs: dict[Any, tuple[int, int]] = {}
        chains: list[list[Any]] = []
        for i, f in enumerate(fams):
            prev: Any = turned_terminal(f.radii, f.trims[0].centre)
            chain = [prev]
            for k, trim in enumerate(f.trims[1:], start=1):
                prev = client.submit(_design_set, model_f, prev, trim, f.options, k, f.name,
                                     f.step_map, pure=False)
                futs[prev] = (i, k)
                chain.append(prev)
            chains.append(chain)
        done = [0] * len(fams)
        for fut in as_completed(list(futs)):
            i, _ = futs[fut]
            exc = fut.exception()
            if exc is not None:
                raise OatraceError(f"family {fams[i].name}: a worker failed: "
                                   f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
            res = fut.result()
            if res.error:
                raise DesignError(res.error)
            done[i] += 1
            if progress is not None:
                progress(fams[i].name, done[i], len(fams[i].trims) - 1)
        return [_family(f, chain[0], client.gather(chain[1:]))
                for f, chain in zip(fams, chains, strict=True)]
    finally:
        eng.close()


def design_families(specs: Sequence[FamilySpec], *, workers: int = 2, engine: str | None = None,
                    progress: Progress | None = None, model: DynamicUnicycle | None = None,
                    scheduler: str | None = None) -> list[Family]:
    """Design every family of ``specs`` (in their order; module docstring).

    engine: "dask" (``workers`` local processes, one thread each, or the cluster at
    ``scheduler``), "serial", or None: dask when ``distributed`` is installed and
    workers > 1, else serial. progress(family name, sets done, sets in it) after every set.
    model: the design model (default ``DynamicUnicycle()``). Raises DesignError (one line)
    on the first set a solver refuses or the back-off rejects; OatraceError for an unknown
    engine or dask requested without ``distributed``.
    """
    from oatrace.sweep._engines import dask_available

    m = DynamicUnicycle() if model is None else model
    fams = _resolve(specs, m)
    if engine is None:
        engine = "dask" if dask_available() and (workers > 1 or scheduler) else "serial"
    if engine not in ENGINES:
        raise OatraceError(f"engine {engine!r} unknown; known: {', '.join(ENGINES)}")
    if engine == "serial":
        return _serial(m, fams, progress)
    if workers < 1:
        raise OatraceError(f"workers must be >= 1, got {workers}")
    return _dask(m, fams, workers, scheduler, progress)


# --------------------------------------------------------------------------- hash, artefact


def _hexes(a: Any) -> list[str]:
    return [float(x).hex() for x in np.asarray(a, dtype=np.float64).ravel()]


def _versions() -> dict[str, str]:
    out = {}
    for p in VERSIONED:
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = "absent"
    return out


def _sources() -> dict[str, str]:
    import importlib.util

    out = {}
    for name in HASHED_MODULES:
        spec = importlib.util.find_spec(name)
        origin = spec.origin if spec is not None else None
        out[name] = (hashlib.sha256(Path(origin).read_bytes()).hexdigest()
                     if origin and Path(origin).is_file() else "absent")
    return out


def families_hash(specs: Sequence[FamilySpec], model: DynamicUnicycle | None = None) -> str:
    """sha256 (hex) of what makes the families: the model's numbers, every spec's name,
    radii, options and trims (exact float hex) in order, the versions of `VERSIONED` and the
    source bytes of `HASHED_MODULES`."""
    m = DynamicUnicycle() if model is None else model
    doc = {
        "model": {k: float(getattr(m, k)).hex() for k in
                  ("dt", "tau_max", "v_max", "m", "r", "I", "R", "k_v", "k_w")},
        "families": [{"name": f.name, "radii": _hexes(f.radii),
                      "options": json.dumps(dataclasses.asdict(f.options), sort_keys=True),
                      "step_map": f.step_map,
                      "trims": [[_hexes(t.centre), _hexes(t.tau)] for t in f.trims]}
                     for f in _resolve(specs, m)],
        "backoff": float(BACKOFF).hex(),
        "versions": _versions(),
        "sources": _sources(),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _toml(families: Sequence[Family], model: DynamicUnicycle, digest: str) -> str:
    lines = ["# oatrace offline franze2015 --families: SOS families (seed 000, Proposition 2)",
             "[offline]", 'experiment = "franze2015"', f'hash = "{digest}"',
             f"families = {[f.name for f in families]!r}".replace("'", '"'), "", "[model]"]
    lines += [f"{k} = {getattr(model, k)!r}"
              for k in ("dt", "tau_max", "v_max", "m", "r", "I", "R")]
    for f in families:
        lines += ["", f'[family."{f.name}"]', f"sets = {f.n_sets}"]
        for fld in dataclasses.fields(f.options):
            v = getattr(f.options, fld.name)
            if isinstance(v, tuple):
                v = [list(x) if isinstance(x, tuple) else x for x in v]
            lines.append(f"{fld.name} = " + (str(v).lower() if isinstance(v, bool) else repr(v)))
    return "\n".join(lines) + "\n"


def families_artefact(families: Sequence[Family], digest: str,
                      model: DynamicUnicycle | None = None) -> tuple[Any, list[Any]]:
    """(RunMeta, messages) of the artefact: per family its sets as
    ``oatrace.trace.sos_chain_messages(family=name)``; metadata ``controller = sos-offline``,
    ``sos.families`` (names, comma-separated), ``sos.sets.<name>`` = n, ``sos.sets`` (all
    sets after the T_0s), ``sos.centres = moving``, ``sos.hash``, ``sos.backoff``; one ``end``
    event."""
    from oatrace.core import to_ns
    from oatrace.trace import SOS_CONTROLLER, Event, RunMeta, sos_chain_messages

    m = DynamicUnicycle() if model is None else model
    toml = _toml(families, m, digest)
    extra = {"controller": SOS_CONTROLLER, "sos.families": ",".join(f.name for f in families),
             "sos.sets": str(sum(f.n_sets for f in families)), "sos.centres": "moving",
             "sos.hash": digest, "sos.backoff": repr(BACKOFF),
             "grid.dt_ns": str(to_ns(m.dt)), "grid.first_step": "0",
             "grid.robots": "", "grid.per_step": ""}
    extra |= {f"sos.sets.{f.name}": str(f.n_sets) for f in families}
    meta = RunMeta(experiment="franze2015-sos-families", seed=0, config_toml=toml,
                   config_hash=hashlib.sha256(toml.encode()).hexdigest(),
                   description=f"{len(families)} SOS families (moving centres): "
                   + ", ".join(f"{f.name} T_0 and {f.n_sets} sets" for f in families),
                   extra=extra)
    msgs: list[Any] = []
    for f in families:
        chain: list[Any] = list(f.sets)
        msgs += sos_chain_messages(chain, m, shrink=f.options.shrink,
                                   caps=f.options.caps, margin_cap=f.options.margin_cap,
                                   family=f.name)
    msgs.append(Event(0, "info", "end", f"{len(families)} families designed"))
    return meta, msgs


def write_families(out: str | os.PathLike[str], families: Sequence[Family], digest: str,
                   model: DynamicUnicycle | None = None) -> None:
    """Write the families as one MCAP artefact at ``out`` (`families_artefact`)."""
    from oatrace.record import McapRecorder

    meta, msgs = families_artefact(families, digest, model)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    with McapRecorder(str(out), chunk_size=64 * 1024) as rec:
        rec.open(meta)
        for msg in msgs:
            rec.write(msg)


def load_families(path: str | os.PathLike[str],
                  options: dict[str, ChainOptions] | None = None) -> tuple[str, list[Family]]:
    """(recorded hash, families) of an artefact of `write_families`. options: name -> the
    options to attach (default `FAMILY_OPTIONS`; the sets themselves are the recorded ones).
    Raises OatraceError (one line) for a file that is not a whole families artefact
    (unreadable, cut short, a family or set missing)."""
    from oatrace.core import RecordingError
    from oatrace.record import load
    from oatrace.trace import PolynomialSet

    p = os.fspath(path)
    try:
        rec = load(p)
    except (RecordingError, OSError, ValueError) as e:
        raise OatraceError(f"{p}: not a readable SOS families artefact ({e})".splitlines()[0]) \
            from None
    why = ""
    if rec.truncated_at_s is not None or rec.problems:
        first = str(rec.problems[0]) if rec.problems else "cut short"
        why = f"corrupted or truncated ({first})"
    names = [n for n in rec.meta.get("sos.families", "").split(",") if n]
    digest = rec.meta.get("sos.hash", "")
    if not why and (not names or not digest):
        why = "no sos.families / sos.hash metadata (not written by --families)"
    fams: list[Family] = []
    for n in names if not why else ():
        try:
            count = int(rec.meta[f"sos.sets.{n}"])
        except (KeyError, ValueError):
            why = f"family {n} declares no set count"
            break
        msgs = sorted(rec.sets.get(n, ()), key=lambda s: s.index)
        if [s.index for s in msgs] != list(range(count + 1)):
            why = f"family {n}: {len(msgs)} of {count + 1} sets recorded"
            break
        opts = (options or {}).get(n, FAMILY_OPTIONS)
        try:
            sets = tuple(recorded_set(s.index, s.certificates[0].data,
                                      [(g.name, g.basis, g.gram) for g in s.sos])
                         for s in msgs if isinstance(s, PolynomialSet))
            fams.append(Family(n, sets, opts))
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
            why = f"family {n}: a set's data is malformed ({type(e).__name__}: {e})"
            break
    if why:
        raise OatraceError(f"{p}: {why}".splitlines()[0])
    return digest, fams


def ensure_families(path: str | os.PathLike[str], specs: Sequence[FamilySpec], *,
                    say: Callable[[str], None] = print, redesign: bool = False,
                    **design: Any) -> tuple[list[Family], bool]:
    """(families, reused): the artefact at ``path`` when its hash equals
    `families_hash` (specs), else the families designed (``design``: `design_families`'
    keywords) and written there, with one line to ``say`` why. A corrupted artefact raises
    OatraceError (one line) unless ``redesign``."""
    digest = families_hash(specs, design.get("model"))
    p = Path(path)
    if p.exists() and not redesign:
        have, fams = load_families(p, {s.name: s.options for s in specs})
        if have == digest and [f.name for f in fams] == [s.name for s in specs]:
            say(f"reusing {p}: its hash {digest[:12]} matches the families' inputs")
            return fams, True
        say(f"{p} was made from other inputs (hash {have[:12]}, now {digest[:12]}): "
            "designing the families again")
    fams = design_families(specs, **design)
    write_families(p, fams, digest, design.get("model"))
    return fams, False


__all__ = [
    "BACKOFF",
    "ENGINES",
    "FAMILY_OPTIONS",
    "MOVING_RADII",
    "SCENARIO_GUIDES",
    "Family",
    "FamilySpec",
    "accept",
    "design_families",
    "ensure_families",
    "experiment_specs",
    "families_artefact",
    "families_hash",
    "guide_length",
    "load_families",
    "straight_sets",
    "straight_spec",
    "write_families",
]
