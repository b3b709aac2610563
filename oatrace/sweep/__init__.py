"""Sweeps: one offline design, many runs (``oatrace sweep``), and checks of many
recordings with one summary (``oatrace check DIR --engine ...``).

Layer: between ``analysis`` and ``cli`` (it runs ``sim``, writes and reads ``record``,
checks with ``analysis``). Engines (`_engines`): serial, a process pool, Dask (optional,
the ``distributed`` extra). The figures (`_figures`) are the only module that imports
matplotlib.
"""

from oatrace.sweep._engines import (
    ENGINES,
    DaskEngine,
    Engine,
    ProcessEngine,
    SerialEngine,
    TaskResult,
    dask_available,
    make_engine,
)
from oatrace.sweep._plan import RunJob, Vary, combinations, make_job, parse_vary, run_name
from oatrace.sweep._starts import StartDraws, draw_starts, parse_starts, region
from oatrace.sweep._summary import check_many, summary_tables, sweep_params, write_summary
from oatrace.sweep._sweep import (
    MANIFEST,
    Faults,
    SweepPlan,
    SweepResult,
    check_varies,
    plan_sweep,
    prepare_design,
    run_sweep,
)

__all__ = [
    "ENGINES",
    "MANIFEST",
    "DaskEngine",
    "Engine",
    "Faults",
    "ProcessEngine",
    "RunJob",
    "SerialEngine",
    "StartDraws",
    "SweepPlan",
    "SweepResult",
    "TaskResult",
    "Vary",
    "check_many",
    "check_varies",
    "combinations",
    "dask_available",
    "draw_starts",
    "make_engine",
    "make_job",
    "parse_starts",
    "parse_vary",
    "plan_sweep",
    "prepare_design",
    "region",
    "run_name",
    "run_sweep",
    "summary_tables",
    "sweep_params",
    "write_summary",
]
