"""``oatrace offline franze2015``: the SOS one-step chain of seed 000 as an MCAP artefact.

The chain (``oatrace.controllers.sos``: T_0, then E_1 ... E_N by Proposition 2 on the
unicycle's v-form, default `ChainOptions`) is designed set by set and written with the
run's recorder and messages (`oatrace.trace.sos_chain_messages`), no samples: metadata
``controller = sos-offline`` (its certificate suite), ``sos.family``, ``sos.sets`` = N,
the design options as the config attachment, and an ``end`` event. ``oatrace check FILE``
re-certifies it (``--exact``: in rational arithmetic).

Serial on purpose: set k is designed from T_{k-1}, so one chain has no parallelism to
hand to the executor seam (``oatrace.sim.parallel``); several chains (other centres or
terminal sets) would be, and are not offered yet.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

N_SETS = 40
"""Default chain length of ``oatrace offline franze2015``."""
EXPERIMENT = "franze2015"


def _toml(n_sets: int, model: Any, options: Any) -> str:
    lines = ["# oatrace offline franze2015: the SOS one-step chain (seed 000, Proposition 2)",
             "[offline]", f'experiment = "{EXPERIMENT}"', f"sets = {n_sets}", "", "[model]"]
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


def chain_artefact(chain: list[Any], model: Any, options: Any) -> tuple[Any, list[Any]]:
    """(RunMeta, messages) of the artefact of a chain (module docstring)."""
    from oatrace.core import to_ns
    from oatrace.trace import SOS_CONTROLLER, SOS_FAMILY, Event, RunMeta, sos_chain_messages

    n = len(chain) - 1
    toml = _toml(n, model, options)
    meta = RunMeta(
        experiment=f"{EXPERIMENT}-sos-chain", seed=0, config_toml=toml,
        config_hash=hashlib.sha256(toml.encode()).hexdigest(),
        description=f"SOS one-step chain of seed 000 on the v-form: T_0 and {n} sets",
        extra={"controller": SOS_CONTROLLER, "sos.family": SOS_FAMILY, "sos.sets": str(n),
               # no samples: an empty grid (the suite's sos_chain_complete counts sets)
               "grid.dt_ns": str(to_ns(model.dt)), "grid.first_step": "0",
               "grid.robots": "", "grid.per_step": ""},
    )
    msgs: list[Any] = list(sos_chain_messages(chain, model, shrink=options.shrink,
                                              caps=options.caps, margin_cap=options.margin_cap))
    msgs.append(Event(0, "info", "end", f"{n} sets designed"))
    return meta, msgs


def write_chain(out: str | os.PathLike[str], chain: list[Any], model: Any, options: Any,
                *, chunk_size: int = 64 * 1024) -> None:
    """Write the chain as an MCAP artefact at ``out`` (module docstring)."""
    from oatrace.record import McapRecorder

    meta, msgs = chain_artefact(chain, model, options)
    with McapRecorder(str(out), chunk_size=chunk_size) as rec:
        rec.open(meta)
        for m in msgs:
            rec.write(m)


def offline_franze2015(out: Path, n_sets: int, console: Any) -> int:
    """Design, write, and say what was written; the number of sets."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("SOS sets"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=console, transient=True,
                  disable=not console.is_terminal) as bar:
        task = bar.add_task("sets", total=n_sets)
        chain, model, opts = design_chain(
            n_sets, on_set=lambda done, total: bar.update(task, completed=done, total=total))
    out.parent.mkdir(parents=True, exist_ok=True)
    write_chain(out, chain, model, opts)
    return len(chain) - 1


__all__ = ["N_SETS", "chain_artefact", "design_chain", "offline_franze2015", "write_chain"]
