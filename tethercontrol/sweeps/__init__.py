"""Sweeps and Monte Carlo: many runs of one scenario over dispersed parameters and initial states.

``tc.sweep("mc.toml", "out/")`` runs a sweep file (``spec.py``: format and reproducible draws) on a
local process pool or a dask.distributed cluster (``engine.py``), writes one Parquet row per run as
runs finish and resumes after a crash (``store.py``), and returns a :class:`SweepResult` (``report.py``:
limits, worst cases, figures). A run is a registered scenario (``scenarios.py``) reduced to metrics
(``metrics.py``) by a worker (``runner.py``). docs/sweeps.md is the user's guide.
"""

from tethercontrol.sweeps.engine import SweepStats, sweep
from tethercontrol.sweeps.report import SweepResult, read_sweep
from tethercontrol.sweeps.runner import rerun
from tethercontrol.sweeps.scenarios import SCENARIOS, Scenario, register_scenario
from tethercontrol.sweeps.spec import Dispersion, Limit, SweepSpec, load_sweep, loads_sweep

__all__ = [
    "SCENARIOS",
    "Dispersion",
    "Limit",
    "Scenario",
    "SweepResult",
    "SweepSpec",
    "SweepStats",
    "load_sweep",
    "loads_sweep",
    "read_sweep",
    "register_scenario",
    "rerun",
    "sweep",
]
