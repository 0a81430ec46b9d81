"""Dispatching a sweep: chunks of runs to an executor, rows to the results folder as chunks finish.

Engines (docs/sweeps.md has the measurements behind the choice):

* local (default): a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes (spawned,
  each ends with this process), no server. Measured against a dask ``LocalCluster`` of the same size
  in benchmarks/sweep.py: the same run time, a faster start and no scheduler or nanny processes.
* ``scheduler="tcp://host:8786"``: an existing dask.distributed cluster, through its Client's
  ``concurrent.futures`` executor (``Client.get_executor``); the same code path as the pool.

Before the runs, one warm-up task compiles the scenario's library on a worker (``runner.warm_up``), so
that workers sharing the compile cache (``TETHERCONTROL_CACHE``) load it instead of compiling it each;
it also checks that the workers run this process's code. Runs go out in chunks (``chunk`` runs per
task and per file): a killed sweep loses at most the chunks in flight, which ``resume=True`` runs again.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__, compiled
from ..compiled import _stop_with_parent
from ..system import SystemDefinitionError
from .report import SweepResult
from .runner import ChunkResult, WorkerReport, run_chunk, warm_up
from .spec import SweepSpec, load_sweep
from .store import SweepStore

CHUNKS_PER_WORKER = 25  # tasks per worker at least: the idle tail (about half a task per worker) stays ~2 %
MAX_CHUNK = 50  # runs per task and file at most: bounds what a kill loses


@dataclass
class SweepStats:
    """How a sweep ran in this call: ``engine``, ``workers``, ``chunk`` (runs per task), ``wall_s``
    (from start to the last file written), ``ready_s`` (from start to the end of the warm-up:
    workers started, library compiled or loaded), ``warm_up_s`` (the warm-up task alone),
    ``dispatch_cpu_s`` (CPU time of this, the dispatching, process), ``run_s`` (sum of the runs' elapsed_s),
    ``cpu_s`` (CPU time of the workers' tasks, warm-up excluded),
    ``compilations`` (libraries generated and compiled by all workers), ``peak_memory_mib`` per
    worker, and ``lost`` (runs of tasks that failed as a whole, e.g. a worker killed: not recorded,
    run again by a resume) with the reason."""

    engine: str = ""
    workers: int = 0
    chunk: int = 0
    runs: int = 0
    wall_s: float = 0.0
    ready_s: float = 0.0
    warm_up_s: float = 0.0
    dispatch_cpu_s: float = 0.0
    run_s: float = 0.0
    cpu_s: float = 0.0
    compilations: dict[str, int] = field(default_factory=lambda: {"generated": 0, "compiled": 0})
    peak_memory_mib: dict[str, float] = field(default_factory=dict)
    lost: list[int] = field(default_factory=list)
    lost_reason: str = ""

    def add(self, report: WorkerReport) -> None:
        for key, count in report.compilations.items():
            self.compilations[key] = self.compilations.get(key, 0) + count
        self.peak_memory_mib[report.worker] = max(report.peak_memory_mib, self.peak_memory_mib.get(report.worker, 0.0))


def sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    chunk: int | None = None,
    progress: bool = True,
) -> SweepResult:
    """Run a sweep (a sweep file or a loaded :class:`SweepSpec`) into the folder ``out``.

    Parameters
    ----------
    workers : local worker processes (default: the CPUs this process may use); ignored with
        ``scheduler``.
    scheduler : address of a dask.distributed scheduler (``"tcp://host:8786"``) to run on instead.
    resume : run only the runs missing from ``out`` (refused if ``out`` holds another sweep);
        without it, a folder that already holds results is refused.
    chunk : runs per task and per results file (default: at least 25 tasks per worker, at most 50
        runs each).
    progress : a tqdm bar with the ETA and the failures so far.

    Returns
    -------
    SweepResult : every recorded row (``to_dataframe()``), the limits, ``stats`` of this call.
    """
    spec = spec if isinstance(spec, SweepSpec) else load_sweep(spec)
    if chunk is not None and chunk < 1:
        raise SystemDefinitionError("--chunk", f"must be >= 1 (got {chunk})")
    if workers is not None and workers < 1:
        raise SystemDefinitionError("--workers", f"must be >= 1 (got {workers})")
    start, cpu = time.perf_counter(), time.process_time()
    with SweepStore(out) as store:
        done = store.open(spec, resume)
        pending = [run for run in range(spec.runs) if run not in done]
        stats = SweepStats(runs=len(pending))
        if pending:
            with _executor(workers, scheduler) as (executor, engine, size):
                stats.engine, stats.workers = engine, size
                stats.chunk = chunk or max(1, min(MAX_CHUNK, math.ceil(len(pending) / (CHUNKS_PER_WORKER * size))))
                chunks = [pending[k : k + stats.chunk] for k in range(0, len(pending), stats.chunk)]
                recorded = store.read()["status"].value_counts() if done else {}
                counts = {status: int(recorded.get(status, 0)) for status in ("failed", "slack")}
                _run(executor, spec, chunks, store, stats, counts, len(done), progress, start)
        stats.wall_s = time.perf_counter() - start
        stats.dispatch_cpu_s = time.process_time() - cpu
        return SweepResult(store.read(), store.manifest(), stats)


@contextmanager
def _executor(workers: int | None, scheduler: str | None) -> Iterator[tuple[Executor, str, int]]:
    if scheduler is not None:
        from distributed import Client

        try:
            client = Client(scheduler)
        except OSError as exc:
            raise SystemDefinitionError("--scheduler", f"cannot connect to {scheduler} ({exc})") from None
        with client:
            yield client.get_executor(pure=False), f"dask scheduler {scheduler}", sum(client.nthreads().values())
        return
    size = workers or len(os.sched_getaffinity(0))
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no state forked from this one
    pool = ProcessPoolExecutor(size, mp_context=context, initializer=_stop_with_parent)
    try:
        yield pool, f"local process pool ({size} workers)", size
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _run(
    executor: Executor,
    spec: SweepSpec,
    chunks: Sequence[list[int]],
    store: SweepStore,
    stats: SweepStats,
    counts: dict[str, int],
    done: int,
    progress: bool,
    started: float,
) -> None:
    """Warm up, then run ``chunks`` and write each as it finishes; ``counts``: failed and slack runs
    so far (updated), ``done``: runs recorded before, ``started``: the sweep's start (perf_counter)."""
    from tqdm.auto import tqdm

    try:
        warm = executor.submit(warm_up, spec).result()
    except Exception as exc:  # e.g. a cluster without tethercontrol.sweeps installed
        raise SystemDefinitionError("workers", f"a worker could not run the warm-up task ({type(exc).__name__}: {exc})") from None
    if (warm.version, warm.source) != (__version__, compiled.source_digest()):
        raise SystemDefinitionError(
            "--scheduler",
            f"the workers run other tethercontrol code ({warm.version}, source {warm.source[:12]}) than this process "
            f"({__version__}, source {compiled.source_digest()[:12]}): install the same code on every worker",
        )
    stats.add(warm)
    stats.warm_up_s, stats.ready_s = warm.busy_s, time.perf_counter() - started
    futures = {executor.submit(run_chunk, spec, runs): runs for runs in chunks}
    with tqdm(total=spec.runs, initial=done, unit="run", desc=spec.source, disable=not progress, smoothing=0.1) as bar:
        for future in as_completed(futures):
            runs = futures.pop(future)
            try:
                outcome: ChunkResult = future.result()
            except Exception as exc:  # noqa: BLE001 (the task as a whole: a lost worker; its runs stay missing)
                stats.lost += runs
                stats.lost_reason = f"{type(exc).__name__}: {exc}"
                continue
            store.write(outcome.rows)
            stats.add(outcome.report)
            stats.cpu_s += outcome.report.cpu_s
            for row in outcome.rows:
                stats.run_s += row["elapsed_s"]
                if row["status"] in counts:
                    counts[row["status"]] += 1
            bar.update(len(outcome.rows))
            bar.set_postfix(counts, refresh=False)
