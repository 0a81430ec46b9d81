"""Dispatching a sweep: chunks of runs to an executor, rows to the results folder as chunks finish.

Engines:

* local (default): ``workers`` spawned processes (each ends with this process), no server, at most one per CPU this
  process may use. Each is a ``concurrent.futures.ProcessPoolExecutor`` of one process, given one task at a time: a
  worker killed (out of memory, a signal, a crash in native code) fails its own task only, and is replaced.
* ``scheduler="tcp://host:8786"``: an existing dask.distributed cluster, through its Client's
  ``concurrent.futures`` executor (``Client.get_executor``); the same code path as the pool (dask
  retries a task whose worker died, then fails that task alone).

Before the runs, one warm-up task compiles the scenario's library on a worker (``runner.warm_up``) for the workers
that share the compile cache and checks that they run this process's code. Runs go out lazily in chunks (``chunk``
runs per task and per file) with a bounded number in flight: a killed sweep loses at most the chunks in flight, a
killed worker its chunk, which ``resume=True`` runs again. The results folder is created only once the workers are
up. The measurements behind the local default, the warm-up and the chunk size: docs/sweeps.md, "Engines, and the
choice of the local default", "One compile per structure" and "Chunk size".
"""

from __future__ import annotations

import itertools
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Container, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from tethercontrol import paths
from tethercontrol.model import compiled
from tethercontrol.model.compiled import _stop_with_parent
from tethercontrol.sweeps.report import SweepResult
from tethercontrol.sweeps.runner import ChunkResult, WorkerReport, run_chunk, warm_up
from tethercontrol.sweeps.spec import SweepSpec, load_sweep
from tethercontrol.sweeps.store import SweepStore, disk_free, human_bytes, results_size
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.version import PACKAGE_VERSION

CHUNKS_PER_WORKER = 25  # tasks per worker at least: the idle tail (about half a task per worker) stays ~2 %
MAX_CHUNK = 50  # runs per task and file at most: bounds what a kill loses
DASK_TASKS_PER_THREAD = 2  # tasks in flight per dask worker thread: the next one waits there while one runs

Note = Callable[[str, str], object]  # note(argument, text): a one-line note about an argument


@dataclass
class SweepStats:
    """How a sweep ran in this call: ``engine``, ``workers`` (after the cap at the CPU count), ``chunk``
    (runs per task), ``runs`` (run in this call), ``retried`` (of them, failed runs run again),
    ``estimated_bytes`` (the results' estimated size on disk, before the start), ``wall_s``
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
    retried: int = 0
    estimated_bytes: int = 0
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


@dataclass
class _Workers:
    """An executor's ``submit``, described: ``engine`` (for the stats), ``size`` (workers),
    ``capacity`` (tasks in flight at most) and ``argument`` (the sweep argument that chose it)."""

    submit: Callable[..., Future]
    engine: str
    size: int
    capacity: int
    argument: str


def sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    chunk: int | None = None,
    progress: bool = True,
    note: Note | None = None,
) -> SweepResult:
    """Run a sweep (a sweep file or a loaded :class:`SweepSpec`) into the folder ``out``.

    Parameters
    ----------
    workers : local worker processes (default and at most: the CPUs this process may use); ignored
        with ``scheduler``.
    scheduler : address of a dask.distributed scheduler (``"tcp://host:8786"``) to run on instead.
    resume : run only the runs missing from ``out`` (refused if ``out`` holds another sweep);
        without it, a folder that already holds results is refused.
    retry_failed : with ``resume``, also run again the runs recorded as failed (e.g. for a reason of
        the environment since repaired); their old rows are replaced.
    chunk : runs per task and per results file (default: at least 25 tasks per worker, at most 50
        runs each).
    progress : a tqdm bar with the ETA and the failures so far.
    note : called as ``note(argument, text)`` with one-line notes before the runs start: the
        results' estimated size on disk (``out``), workers capped at the CPU count (``workers``).

    Returns
    -------
    SweepResult : every recorded row (``to_dataframe()``), the limits, ``stats`` of this call.

    Bad arguments and folders raise an InputError naming the argument (``workers``, ``chunk``,
    ``scheduler``, ``out``, ``resume``, ``retry_failed``) or ``TETHERCONTROL_CACHE`` (a cache
    folder that cannot be written) before any work starts.
    """
    spec = spec if isinstance(spec, SweepSpec) else load_sweep(spec)
    _check_arguments(workers, scheduler, chunk, resume, retry_failed)
    paths.writable_folder(out, "out")
    if compiled.compiler() is not None:
        compiled.cache_dir()  # a cache that cannot be written fails here, not in every run
    note = note or _ignore
    start, cpu = time.perf_counter(), time.process_time()
    with SweepStore(out) as store:
        done = store.open(spec, resume)
        retried = len(store.failed_runs()) if retry_failed and done else 0
        stats = SweepStats(runs=spec.runs - len(done) + retried, retried=retried)
        if stats.runs:
            with _executor(workers, scheduler, note) as executor:
                store.create(spec)
                if retry_failed:
                    done -= store.forget_failed()
                stats.engine, stats.workers = executor.engine, executor.size
                stats.chunk = chunk or default_chunk(stats.runs, executor.size)
                _note_size(note, spec, stats, out)
                chunks = pending_chunks(spec.runs, done, stats.chunk)
                _run(executor, spec, chunks, store, stats, _recorded_counts(store), len(done), progress, start)
        stats.wall_s = time.perf_counter() - start
        stats.dispatch_cpu_s = time.process_time() - cpu
        return SweepResult(store.read(), store.manifest(), stats)


def _ignore(argument: str, text: str) -> None:
    """The default ``note``: notes are also in the stats (``workers``, ``estimated_bytes``)."""


def _check_arguments(workers: int | None, scheduler: str | None, chunk: int | None, resume: bool, retry_failed: bool) -> None:
    """SystemDefinitionError naming the first bad argument of :func:`sweep`."""
    if chunk is not None and chunk < 1:
        raise SystemDefinitionError("chunk", f"must be >= 1 (got {chunk})")
    if workers is not None and workers < 1:
        raise SystemDefinitionError("workers", f"must be >= 1 (got {workers})")
    if retry_failed and not resume:
        raise SystemDefinitionError("retry_failed", "only with resume (it runs again the failed runs of a sweep resumed)")
    if scheduler is not None:
        _check_address(scheduler)


def _check_address(address: str) -> None:
    """A dask scheduler address: ``protocol://host:port`` with a protocol dask knows."""
    from distributed.comm import parse_address, parse_host_port
    from distributed.comm.registry import backends

    try:
        protocol, location = parse_address(address, strict=True)
        if protocol not in backends:
            raise ValueError(f"unknown protocol {protocol!r}; known: {', '.join(backends)}")
        if protocol in ("tcp", "tls"):
            parse_host_port(location)
    except ValueError as exc:
        raise SystemDefinitionError("scheduler", f"{address!r} is not an address like tcp://host:8786 ({exc})") from None


def default_chunk(runs: int, workers: int) -> int:
    """Runs per task: at least CHUNKS_PER_WORKER tasks per worker, at most MAX_CHUNK runs each."""
    return max(1, min(MAX_CHUNK, math.ceil(runs / (CHUNKS_PER_WORKER * max(workers, 1)))))


def pending_chunks(runs: int, done: Container[int], size: int) -> Iterator[list[int]]:
    """The runs 0..runs-1 not in ``done``, in order, ``size`` at a time, made as they are consumed: a
    sweep of 10^9 runs holds no list of them."""
    pending = (run for run in range(runs) if run not in done)
    while chunk := list(itertools.islice(pending, size)):
        yield chunk


def _note_size(note: Note, spec: SweepSpec, stats: SweepStats, out: str | Path) -> None:
    """Estimate the results' size on disk (into ``stats``) and note it, with the free space there."""
    stats.estimated_bytes = results_size(spec, stats.runs, stats.chunk)
    files = math.ceil(stats.runs / stats.chunk)
    note(
        "out",
        f"{stats.runs} runs will take about {human_bytes(stats.estimated_bytes)} on disk in {files} files "
        f"({human_bytes(disk_free(out))} free there)",
    )


def _recorded_counts(store: SweepStore) -> dict[str, int]:
    """Failed and slack runs recorded so far (the progress bar's counts)."""
    statuses = [status for _, table in store.chunks(["status"]) for status in table.column("status").to_pylist()]
    return {status: statuses.count(status) for status in ("failed", "slack")}


@contextmanager
def _executor(workers: int | None, scheduler: str | None, note: Note) -> Iterator[_Workers]:
    if scheduler is not None:
        with _dask_client(scheduler) as client:
            size = sum(client.nthreads().values())
            submit = client.get_executor(pure=False).submit
            yield _Workers(submit, f"dask scheduler {scheduler}", size, max(1, DASK_TASKS_PER_THREAD * size), "scheduler")
        return
    size = _local_size(workers, note)
    pools = IsolatedWorkers(size)
    try:
        yield _Workers(pools.submit, f"local process pool ({size} workers)", size, size, "workers")
    finally:
        pools.shutdown()


@contextmanager
def _dask_client(address: str):
    """A connected dask Client; SystemDefinitionError naming ``scheduler`` if none answers there."""
    from distributed import Client

    try:
        client = Client(address)
    except (OSError, ValueError) as exc:
        raise SystemDefinitionError("scheduler", f"cannot connect to {address} ({exc})") from None
    with client:
        yield client


def _local_size(workers: int | None, note: Note) -> int:
    """Local worker processes: ``workers``, at most (and by default) the CPUs this process may use."""
    available = len(os.sched_getaffinity(0))
    if workers is not None and workers > available:
        note("workers", f"{workers} capped at the {available} CPUs this process may use")
    return min(workers or available, available)


class IsolatedWorkers:
    """``size`` local worker processes, each in a pool of its own (a ``ProcessPoolExecutor`` of one
    spawned process) and given one task at a time. A killed worker breaks its own pool only: exactly
    its task fails (BrokenProcessPool) and the other workers go on; the next submit to that slot
    replaces the broken pool with a fresh process (``replaced`` counts them)."""

    def __init__(self, size: int):
        self._pools = [_new_pool() for _ in range(size)]
        self._tasks: list[Future | None] = [None] * size
        self.replaced = 0

    def submit(self, fn: Callable, *args) -> Future:
        """Run ``fn(*args)`` on an idle worker; RuntimeError if all ``size`` are busy."""
        slot = next((k for k, task in enumerate(self._tasks) if task is None or task.done()), None)
        if slot is None:
            raise RuntimeError(f"all {len(self._pools)} workers are busy: submit when a task is done")
        try:
            self._tasks[slot] = self._pools[slot].submit(fn, *args)
        except BrokenProcessPool:  # its process died (marked before its task failed): a fresh one
            self._pools[slot].shutdown(wait=False)
            self._pools[slot] = _new_pool()
            self.replaced += 1
            self._tasks[slot] = self._pools[slot].submit(fn, *args)
        return self._tasks[slot]

    def shutdown(self) -> None:
        for pool in self._pools:
            pool.shutdown(wait=False, cancel_futures=True)


def _new_pool() -> ProcessPoolExecutor:
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no state forked from this one
    return ProcessPoolExecutor(1, mp_context=context, initializer=_stop_with_parent)


def _finished(executor: _Workers, spec: SweepSpec, chunks: Iterator[list[int]]) -> Iterator[tuple[list[int], Future]]:
    """Submit ``chunks`` (drawn as needed, at most ``executor.capacity`` in flight) and yield each
    (runs, future) as it finishes."""
    in_flight: dict[Future, list[int]] = {}
    while True:
        for runs in itertools.islice(chunks, executor.capacity - len(in_flight)):
            in_flight[executor.submit(run_chunk, spec, runs)] = runs
        if not in_flight:
            return
        finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
        for future in finished:
            yield in_flight.pop(future), future


def _warm_up(executor: _Workers, spec: SweepSpec) -> WorkerReport:
    """Run the warm-up task on a worker; SystemDefinitionError naming the workers' argument if it
    cannot run or the workers run other code."""
    try:
        warm = executor.submit(warm_up, spec).result()
    except Exception as exc:  # e.g. a cluster without tethercontrol.sweeps installed
        raise SystemDefinitionError(
            executor.argument, f"a worker could not run the warm-up task ({type(exc).__name__}: {exc})"
        ) from None
    if (warm.version, warm.source) != (PACKAGE_VERSION, compiled.source_digest()):
        raise SystemDefinitionError(
            executor.argument,
            f"the workers run other tethercontrol code ({warm.version}, source {warm.source[:12]}) than this process "
            f"({PACKAGE_VERSION}, source {compiled.source_digest()[:12]}): install the same code on every worker",
        )
    return warm


def _run(
    executor: _Workers,
    spec: SweepSpec,
    chunks: Iterator[list[int]],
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

    warm = _warm_up(executor, spec)
    stats.add(warm)
    stats.warm_up_s, stats.ready_s = warm.busy_s, time.perf_counter() - started
    with tqdm(total=spec.runs, initial=done, unit="run", desc=spec.source, disable=not progress, smoothing=0.1) as bar:
        for runs, future in _finished(executor, spec, chunks):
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
