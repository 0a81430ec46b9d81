"""Sweep engine figures: TECS closed-loop runs of one orbit (examples/sweeps/tecs_lqr.toml: the README's
LQR on reel tensions and end thrusters under mass, EA, damping and initial-libration dispersions).

Run: python benchmarks/sweep.py [--runs 200] [--skip-dask] [--skip-race]

Rows, all on this machine, in one process, the compile cache warmed first (one library, shared):

* the same runs as a plain loop of design + ``tc.simulate`` in this process (no pool, no files), the
  obvious alternative: the ratio to the 1-worker sweep is the sweep's own cost;
* ``tc.sweep`` on the local process pool with 1 and 2 workers (the default engine): speed-up, the
  overhead (worker-seconds not spent inside runs -- pool start, warm-up, dispatch, Parquet writes,
  the idle tail -- over the time inside runs) and peak memory per worker;
* the same on a dask ``LocalCluster`` of 2 worker processes (the alternative local engine);
* per-task cost with no work in the task (pool and LocalCluster) and per-file cost of the Parquet
  writes: the figures that decide the chunk size (docs/sweeps.md);
* the first compile with two workers and an empty cache: both compiling (no warm-up, the atomic
  rename of compiled.py keeps it correct) against the warm-up on one worker.

Wall clock and CPU time are both printed: on a shared machine (load average printed) wall time is
inflated by other work, CPU time much less so.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from concurrent.futures import wait
from pathlib import Path

import tethercontrol as tc
from tethercontrol.sweeps import runner
from tethercontrol.sweeps.store import SweepStore

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "examples" / "sweeps" / "tecs_lqr.toml"
NOOP_TASKS = 200
WARM = f"""
import tethercontrol as tc
from tethercontrol.model import compiled
from tethercontrol.sweeps import runner
runner.warm_up(tc.load_sweep({str(SWEEP)!r}))
print(compiled.compilations["compiled"])
"""


def plain_loop(spec: tc.sweeps.SweepSpec) -> tuple[float, float]:
    """(wall, CPU) [s] of the runs as a loop of LQR design + tc.simulate in this process."""
    from tethercontrol.controllers import lqr
    from tethercontrol.sweeps.scenarios import lqr_limits

    limits = lqr_limits(spec.options)
    warnings.simplefilter("ignore", RuntimeWarning)  # slack runs: counted by the sweep rows, not printed
    wall, cpu = time.perf_counter(), time.process_time()
    for run in range(spec.runs):
        try:
            model = tc.Model(spec.run_system(spec.values(run)))
            controller = lqr(tc.linearize(model), spec.options["inputs"], limits=limits)
            tc.simulate(model, spec.duration, controller=controller, rtol=spec.rtol, atol=spec.atol, progress=False)
        except Exception:  # noqa: BLE001, S112 (a failed run costs what it cost, as in the sweep)
            continue
    return time.perf_counter() - wall, time.process_time() - cpu


def sweep_row(label: str, spec, **engine) -> dict:
    with tempfile.TemporaryDirectory() as out:
        result = tc.sweep(spec, out, progress=False, **engine)
    stats = result.stats
    in_runs = stats.run_s
    return {
        "label": label,
        "wall": stats.wall_s,
        "cpu": stats.cpu_s + stats.dispatch_cpu_s + stats.warm_up_s,
        "in_runs": in_runs,
        "ready": stats.ready_s,
        "overhead": (stats.wall_s * stats.workers - in_runs) / in_runs,
        "steady": ((stats.wall_s - stats.ready_s) * stats.workers - in_runs) / in_runs,
        "memory": max(stats.peak_memory_mib.values()),
        "workers": stats.workers,
        "statuses": result.status_counts(),
    }


def engine_task_cost(spec, workers: int) -> float:
    """Wall time per task [ms] of empty chunks through the local engine's own dispatch: a process
    per worker, one task in flight on each (a killed worker then loses its own task only)."""
    from tethercontrol.sweeps.engine import IsolatedWorkers, _finished, _Workers

    pools = IsolatedWorkers(workers)
    executor = _Workers(pools.submit, "local", workers, workers, "workers")
    try:
        for _ in _finished(executor, spec, iter([[]] * 2 * workers)):  # workers started
            pass
        start = time.perf_counter()
        for _ in _finished(executor, spec, iter([[]] * NOOP_TASKS)):
            pass
        return 1e3 * (time.perf_counter() - start) / NOOP_TASKS
    finally:
        pools.shutdown()


def noop_task_cost(spec, executor, workers: int) -> float:
    """Wall time per task [ms] of empty chunks (the spec shipped, a report back), ``workers`` busy."""
    wait([executor.submit(runner.run_chunk, spec, []) for _ in range(2 * workers)])  # workers started
    start = time.perf_counter()
    wait([executor.submit(runner.run_chunk, spec, []) for _ in range(NOOP_TASKS)])
    return 1e3 * (time.perf_counter() - start) / NOOP_TASKS


def parquet_costs(spec, row: dict) -> tuple[float, float]:
    """Milliseconds per file written by SweepStore: 1-row files, 50-row files."""
    costs = []
    with tempfile.TemporaryDirectory() as out:
        store = SweepStore(out)
        store.open(dataclasses.replace(spec, runs=10_000), resume=False)
        for size, count in ((1, 100), (50, 20)):
            start = time.perf_counter()
            for k in range(count):
                first = 1000 * size + k * size
                store.write([dict(row, run=first + i) for i in range(size)])
            costs.append(1e3 * (time.perf_counter() - start) / count)
        store.close()
    return costs[0], costs[1]


def compile_race() -> dict[str, tuple[float, list[str]]]:
    """Empty caches: two processes compiling at once (no warm-up), and one then the other (warm-up)."""
    figures = {}
    for label, concurrent in (("two workers, no warm-up", True), ("warm-up, then a second worker", False)):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, TETHERCONTROL_CACHE=cache)
            start = time.perf_counter()
            counts = []
            if concurrent:
                processes = [
                    subprocess.Popen([sys.executable, "-c", WARM], env=env, stdout=subprocess.PIPE, text=True) for _ in range(2)
                ]
                counts = [p.communicate()[0].strip() for p in processes]
            else:
                for _ in range(2):
                    counts.append(
                        subprocess.run([sys.executable, "-c", WARM], env=env, capture_output=True, text=True).stdout.strip()
                    )
            figures[label] = (time.perf_counter() - start, counts)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--skip-race", action="store_true")
    args = parser.parse_args()
    spec = dataclasses.replace(tc.load_sweep(SWEEP), runs=args.runs)
    print(f"{args.runs} runs of {SWEEP.name} ({spec.scenario.name}, {spec.duration:g} s); load average {os.getloadavg()}")
    subprocess.run([sys.executable, "-c", WARM], check=True, capture_output=True)  # the library in the cache

    rows = [sweep_row("sweep, local pool, 1 worker", spec, workers=1), sweep_row("sweep, local pool, 2 workers", spec, workers=2)]
    if not args.skip_dask:
        from distributed import LocalCluster

        start = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            cluster_start = time.perf_counter() - start
            rows.append(sweep_row("sweep, dask LocalCluster, 2 workers", spec, scheduler=cluster.scheduler_address))
            with cluster.get_client() as client:
                dask_task = noop_task_cost(spec, client.get_executor(pure=False), 2)
    loop_wall, loop_cpu = plain_loop(spec)

    print(
        f"\n{'':38} {'wall [s]':>9} {'CPU [s]':>8} {'in runs':>8} {'ready':>6} {'overhead':>9} {'steady':>7} {'peak/worker':>12}"
    )
    print(f"{'plain loop of tc.simulate':38} {loop_wall:>9.1f} {loop_cpu:>8.1f}")
    for row in rows:
        print(
            f"{row['label']:38} {row['wall']:>9.1f} {row['cpu']:>8.1f} {row['in_runs']:>8.1f} {row['ready']:>6.1f} "
            f"{100 * row['overhead']:>8.1f}% {100 * row['steady']:>6.1f}% {row['memory']:>9.0f} MiB"
        )
    print(
        "(CPU: workers' tasks, warm-up and the dispatching process; in runs: the runs' elapsed_s summed; ready: start"
        " to warm-up done; overhead: worker-seconds outside runs / in runs; steady: the same after ready)"
    )
    one, two = rows[0], rows[1]
    print(f"\nspeed-up, 2 workers over 1 (local pool): {one['wall'] / two['wall']:.2f}x wall (goal >= 1.8x)")
    print(f"plain loop / 1-worker sweep: {loop_wall / one['wall']:.2f} (wall), {loop_cpu / max(one['cpu'], 1e-9):.2f} (CPU)")
    print(f"statuses: {two['statuses']}; per run: {two['in_runs'] / args.runs:.2f} s in a run (2 workers)")
    peak_parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak memory of this (dispatching) process: {peak_parent:.0f} MiB")

    pool_task = engine_task_cost(spec, 2)
    with tempfile.TemporaryDirectory() as out:
        row = tc.sweep(dataclasses.replace(spec, runs=1), out, workers=1, progress=False).to_dataframe().iloc[0].to_dict()
    one_row, fifty_rows = parquet_costs(spec, row)
    print("\nper-task and per-file costs (chunk size):")
    print(
        f"  empty task, local pool: {pool_task:.2f} ms" + ("" if args.skip_dask else f"; dask LocalCluster: {dask_task:.2f} ms")
    )
    print(f"  Parquet file: {one_row:.2f} ms for 1 row, {fifty_rows:.2f} ms for 50 rows")
    if not args.skip_dask:
        print(f"  LocalCluster start (2 workers): {cluster_start:.1f} s")
    per_run = two["in_runs"] / args.runs
    for chunk in (1, 10, 50):
        cost = (dask_task if not args.skip_dask else pool_task) + (one_row if chunk == 1 else fifty_rows)
        print(
            f"  chunk {chunk:>2}: {cost / chunk:.2f} ms per run = {100 * cost / chunk / (1e3 * per_run):.3f} % of a {per_run:.2f} s run"
        )

    if not args.skip_race:
        print("\nfirst compile, 2 workers, empty cache (libraries compiled by each process):")
        for label, (seconds, counts) in compile_race().items():
            print(f"  {label:32} {seconds:>6.1f} s  compiled {counts}")
    print(f"\nload average at the end {os.getloadavg()} (2 CPUs here: above 2, other work competes)")


if __name__ == "__main__":
    main()
