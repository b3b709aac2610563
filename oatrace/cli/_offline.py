"""``oatrace offline franze2015``: the SOS one-step chain of seed 000 as an MCAP artefact.

The chain (``oatrace.controllers.sos``: T_0, then E_1 ... E_N by Proposition 2 on the
unicycle's v-form, default `ChainOptions`) is designed set by set and written with the
run's recorder and messages (`oatrace.trace.sos_chain_messages`), no samples: metadata
``controller = sos-offline`` (its certificate suite), ``sos.family``, ``sos.sets`` = N,
the design options as the config attachment, and an ``end`` event. ``oatrace check FILE``
re-certifies it (``--exact``: in rational arithmetic).

``--moving`` (:func:`design_moving_chain`): the chain with MOVING centres
(``oatrace.controllers.sos.moving``) along a straight line at heading 0 braking onto the
goal's rest state at the origin: set k centred on the trim (xi_c(k), tau_c(k)) of
``trims(model, ramp_speeds(N, v0, MOVING_DV))``, T_0 with radii ``MOVING_RADII``,
``ChainOptions(w_extent=0)`` (the measured settings of ``benchmarks/bench_sos_moving.py``);
each set records its tau_c, metadata ``sos.centres = moving`` and ``sos.v0``.

One chain is serial: set k is designed from T_{k-1}. ``--families``
(:func:`offline_families`): the experiment's families (``oatrace.sweep.sos_families``:
the guide chain of each scenario guide, trim-rotation map), designed side by side on
``--workers`` Dask processes (serial without ``distributed`` or with one worker), with a
progress bar per family, written as one artefact carrying the hash of their inputs; an
existing ``--out`` whose hash matches is reused, one whose hash differs is designed again
(one line says so), a corrupted one is one error line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from oatrace.controllers.sos.guide import TERMINAL_RADII

N_SETS = 40
"""Default chain length of ``oatrace offline franze2015``."""
EXPERIMENT = "franze2015"
MOVING_RADII = TERMINAL_RADII
"""T_0 radii (x, y, s, c, v, theta') of the moving chain (a c radius of 0.03 collapses it)."""
MOVING_DV = 0.2
"""Speed change per braking set [m/s] of the moving chain."""


def _toml(n_sets: int, model: Any, options: Any, v0: float | None = None) -> str:
    lines = ["# oatrace offline franze2015: the SOS one-step chain (seed 000, Proposition 2)",
             "[offline]", f'experiment = "{EXPERIMENT}"', f"sets = {n_sets}"]
    if v0 is not None:
        lines += ['centres = "moving"', f"v0 = {v0!r}", f"dv = {MOVING_DV!r}",
                  f"radii = {list(MOVING_RADII)!r}"]
    lines += ["", "[model]"]
    for key in ("dt", "tau_max", "v_max", "m", "r", "I", "R"):
        lines.append(f"{key} = {getattr(model, key)!r}")
    lines += ["", "[chain]"]
    for fld in dataclasses.fields(options):
        v = getattr(options, fld.name)
        if isinstance(v, tuple):
            v = [list(x) if isinstance(x, tuple) else x for x in v]
        lines.append(f"{fld.name} = " + (str(v).lower() if isinstance(v, bool) else repr(v)))
    return "\n".join(lines) + "\n"


def design_chain(n_sets: int, *, on_set: Callable[[int, int], None] | None = None,
                 ) -> tuple[list[Any], Any, Any]:
    """(chain, model, options): T_0 and E_1 ... E_N with the default model and options.

    on_set(done, total) is called after each set. Raises DesignError (one line) on the
    first set the solver refuses.
    """
    from oatrace.controllers.sos import ChainOptions, terminal_set
    from oatrace.controllers.sos.design import design_step
    from oatrace.models import DynamicUnicycle

    model, opts = DynamicUnicycle(), ChainOptions()
    chain = [terminal_set()]
    for k in range(1, n_sets + 1):  # one_step_chain's loop, with a progress callback
        chain.append(design_step(model, chain[-1], opts, k))
        if on_set is not None:
            on_set(k, n_sets)
    return chain, model, opts


def design_moving_chain(n_sets: int, v0: float, *,
                        on_set: Callable[[int, int], None] | None = None,
                        ) -> tuple[list[Any], Any, Any]:
    """(chain, model, options): T_0 and E_1 ... E_N centred on the trims of a straight line
    (module docstring), cruise speed v0 [m/s]. on_set(done, total) after each set. Raises
    DesignError (one line) on a trim beyond the limits or the first set the solver refuses.
    """
    from oatrace.controllers.sos import ChainOptions, terminal_set
    from oatrace.controllers.sos.moving import design_trim_step, ramp_speeds, trims
    from oatrace.models import DynamicUnicycle

    model, opts = DynamicUnicycle(), ChainOptions(w_extent=0.0)
    path = trims(model, ramp_speeds(n_sets, v0, MOVING_DV))
    chain = [terminal_set(MOVING_RADII)]
    for k, trim in enumerate(path[1:], start=1):  # moving_chain's loop, with a progress callback
        chain.append(design_trim_step(model, chain[-1], trim, opts, k))
        if on_set is not None:
            on_set(k, n_sets)
    return chain, model, opts


def chain_artefact(chain: list[Any], model: Any, options: Any,
                   v0: float | None = None) -> tuple[Any, list[Any]]:
    """(RunMeta, messages) of the artefact of a chain (module docstring); v0 [m/s]: a
    moving chain's cruise speed (None: a rest chain)."""
    from oatrace.core import to_ns
    from oatrace.trace import SOS_CONTROLLER, SOS_FAMILY, Event, RunMeta, sos_chain_messages

    n = len(chain) - 1
    toml = _toml(n, model, options, v0)
    extra = {"controller": SOS_CONTROLLER, "sos.family": SOS_FAMILY, "sos.sets": str(n),
             # no samples: an empty grid (the suite's sos_chain_complete counts sets)
             "grid.dt_ns": str(to_ns(model.dt)), "grid.first_step": "0",
             "grid.robots": "", "grid.per_step": ""}
    what = "SOS one-step chain of seed 000 on the v-form"
    if v0 is not None:
        extra |= {"sos.centres": "moving", "sos.v0": repr(v0)}
        what += f", moving centres on a straight line at {v0} m/s"
    meta = RunMeta(
        experiment=f"{EXPERIMENT}-sos-{'moving' if v0 is not None else 'chain'}", seed=0,
        config_toml=toml, config_hash=hashlib.sha256(toml.encode()).hexdigest(),
        description=f"{what}: T_0 and {n} sets", extra=extra,
    )
    msgs: list[Any] = list(sos_chain_messages(chain, model, shrink=options.shrink,
                                              caps=options.caps, margin_cap=options.margin_cap))
    msgs.append(Event(0, "info", "end", f"{n} sets designed"))
    return meta, msgs


def write_chain(out: str | os.PathLike[str], chain: list[Any], model: Any, options: Any,
                *, chunk_size: int = 64 * 1024, v0: float | None = None) -> None:
    """Write the chain as an MCAP artefact at ``out`` (module docstring; v0 as
    :func:`chain_artefact`)."""
    from oatrace.record import McapRecorder

    meta, msgs = chain_artefact(chain, model, options, v0)
    with McapRecorder(str(out), chunk_size=chunk_size) as rec:
        rec.open(meta)
        for m in msgs:
            rec.write(m)


def offline_franze2015(out: Path, n_sets: int, console: Any, v0: float | None = None) -> int:
    """Design, write, and say what was written; the number of sets. v0 [m/s]: the moving
    chain at that cruise speed (None: the rest chain)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("SOS sets"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=console, transient=True,
                  disable=not console.is_terminal) as bar:
        task = bar.add_task("sets", total=n_sets)
        def on_set(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        if v0 is None:
            chain, model, opts = design_chain(n_sets, on_set=on_set)
        else:
            chain, model, opts = design_moving_chain(n_sets, v0, on_set=on_set)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_chain(out, chain, model, opts, v0=v0)
    return len(chain) - 1


def run_specs(spec: Any, n_sets: int | None = None) -> list[Any]:
    """The families artefact's specs of an ``sos`` experiment (`SosSpec`): one guide chain
    per ``[[families.guide]]``, with its speeds, arcs and T_0 radii."""
    from oatrace.sweep.sos_families import experiment_specs

    f = spec.families
    return experiment_specs(n_sets, f.v0, f.dv, {g.name: g.waypoints for g in f.guides},
                            f.turn_radius, f.radii, spec.model)


def prepared_from_families(cfg: Any, path: Path, console: Any) -> Any:
    """The `Prepared` of an ``sos`` run whose families come from the artefact ``path``
    (`ensure_families`: reused when its hash matches the experiment's guides, else designed
    on ``[families] workers`` processes and written there)."""
    from oatrace.sim._sos import SOS, design
    from oatrace.sim.family import Prepared
    from oatrace.sweep.sos_families import ensure_families

    fams, _ = ensure_families(path, run_specs(cfg.spec),
                              say=lambda t: console.print(t, highlight=False),
                              workers=cfg.spec.families.workers, model=cfg.spec.model)
    return Prepared(cfg=cfg, design=design(cfg, {f.name: f.sets for f in fams},
                                           sum(f.wall_s for f in fams)), family=SOS)


def offline_families(out: Path, console: Any, *, workers: int, n_sets: int | None = None,
                     redesign: bool = False) -> tuple[list[Any], bool]:
    """(families, reused) of ``--families`` (module docstring): n_sets shortens every family
    (None: the guides' lengths); redesign: ignore an existing artefact. Lines go to
    ``console``; raises DesignError / OatraceError (one line)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from oatrace.core import DesignError, OatraceError
    from oatrace.sim import load_experiment
    from oatrace.sweep.sos_families import ensure_families

    spec = load_experiment("franze2015").spec
    specs = run_specs(spec, n_sets)  # the run's own guides
    with Progress(TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                  console=console, transient=True, disable=not console.is_terminal) as bar:
        tasks = {s.name: bar.add_task(s.name, total=None) for s in specs}

        def progress(name: str, done: int, total: int) -> None:
            bar.update(tasks[name], completed=done, total=total)

        try:
            return ensure_families(out, specs, say=lambda t: console.print(t, highlight=False),
                                   redesign=redesign, workers=workers, progress=progress,
                                   model=spec.model)
        except OatraceError as e:
            if isinstance(e, DesignError) or not out.exists() or redesign:
                raise
            raise OatraceError(f"{e} (--redesign designs it again)") from None


__all__ = ["MOVING_DV", "MOVING_RADII", "N_SETS", "chain_artefact", "design_chain",
           "design_moving_chain", "offline_families", "offline_franze2015",
           "prepared_from_families", "run_specs", "write_chain"]
