"""What a worker does: run a chunk of a sweep's runs and return one row per run.

A run never raises: whatever goes wrong (a drawn value the system rejects, an LQR design that cannot
stabilise, an integrator failure) becomes the row's ``status`` ("ok", "slack" or "failed") and
``message``; a failed simulation keeps the metrics of its partial result. The functions here run in
worker processes (a local pool or dask workers): they take the whole :class:`SweepSpec` and the run
numbers, and need nothing else from the process that dispatched them.
"""

from __future__ import annotations

import dataclasses
import math
import os
import resource
import socket
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

from tethercontrol.model import compiled
from tethercontrol.sim.result import SimulationError, SimulationResult
from tethercontrol.sweeps.metrics import metrics
from tethercontrol.sweeps.spec import SweepSpec
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.version import PACKAGE_VERSION

# Warm-up length, as a fraction of the sweep's duration: enough to build and compile the DAE, which
# does not depend on the duration.
WARM_UP_FRACTION = 1e-3


@dataclass
class WorkerReport:
    """What a worker process did for one task: where (``worker`` = host:pid), its peak resident
    memory so far [MiB], libraries it generated and compiled, the task's wall and CPU time [s]
    (``busy_s``, ``cpu_s``: on a shared machine they differ), and its code (``version``, ``source``:
    the SHA-256 that keys compiled libraries) so that a cluster running other code is caught."""

    worker: str
    peak_memory_mib: float
    compilations: dict[str, int]
    busy_s: float
    cpu_s: float
    version: str = PACKAGE_VERSION
    source: str = field(default_factory=compiled.source_digest)


@dataclass
class ChunkResult:
    rows: list[dict]
    report: WorkerReport


def run_one(spec: SweepSpec, run: int) -> dict:
    """Run number ``run`` (0-based) of ``spec``: a row with run, seed, status, message, the
    dispersed values, the metrics (NaN where unknown) and elapsed_s [s]."""
    start = time.perf_counter()
    values = spec.values(run)
    row: dict = {"run": run, "seed": spec.run_seed(run), "status": "ok", "message": "", **values}
    row.update(dict.fromkeys(spec.metrics, math.nan))
    result: SimulationResult | None = None
    try:
        result = _scenario_run(spec.run_system(values), spec, spec.run_seed(run))
        if result.status != "completed":
            row["status"], row["message"] = result.status, result.message
    except SimulationError as exc:
        result = exc.result
        row["status"], row["message"] = "failed", str(exc)
    except Exception as exc:  # noqa: BLE001 (any error of one run is that run's result)
        row["status"], row["message"] = "failed", f"{type(exc).__name__}: {exc}"
    if result is not None:
        try:
            row.update(metrics(result, spec.scenario.controlled))
        except Exception as exc:  # noqa: BLE001
            row["status"], row["message"] = "failed", f"metrics: {type(exc).__name__}: {exc}"
    row["elapsed_s"] = time.perf_counter() - start
    return row


def rerun(spec: SweepSpec, run: int) -> SimulationResult:
    """The whole SimulationResult of run ``run`` (the sweep keeps its metrics only), recomputed from
    the master seed and ``run``: equal to what the sweep's worker computed. Errors propagate."""
    return _scenario_run(spec.run_system(spec.values(run)), spec, spec.run_seed(run))


def _scenario_run(system: TetheredSystem, spec: SweepSpec, seed: int) -> SimulationResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a slack tether is the result's status
        if spec.scenario.seeded:
            return spec.scenario.run(system, spec, seed=seed)
        return spec.scenario.run(system, spec)


def run_chunk(spec: SweepSpec, runs: Sequence[int]) -> ChunkResult:
    """The rows of ``runs``, in order, and what this worker did."""
    before = _clocks()
    rows = [run_one(spec, run) for run in runs]
    return ChunkResult(rows, _report(before))


def warm_up(spec: SweepSpec) -> WorkerReport:
    """Run the scenario briefly on the nominal system, so that its library is compiled (once, here)
    before the workers start: the others then load it from the shared cache. A warm-up that fails
    is not an error of the sweep (the runs report their own failures)."""
    before = _clocks()
    try:
        short = _shortened(spec)
        _scenario_run(short.system, short, short.run_seed(0))
    except Exception:  # noqa: BLE001, S110 (see the docstring)
        pass
    return _report(before)


def _shortened(spec: SweepSpec) -> SweepSpec:
    return dataclasses.replace(spec, duration=spec.duration * WARM_UP_FRACTION)


def _clocks() -> tuple[float, float, dict[str, int]]:
    return time.perf_counter(), time.process_time(), dict(compiled.compilations)


def _report(before: tuple[float, float, dict[str, int]]) -> WorkerReport:
    wall, cpu, compilations = before
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB
    done = {k: compiled.compilations[k] - compilations.get(k, 0) for k in compiled.compilations}
    return WorkerReport(
        f"{socket.gethostname()}:{os.getpid()}", peak, done, time.perf_counter() - wall, time.process_time() - cpu
    )
