"""The sweep commands: ``sweep`` (run a sweep file on a local pool or a dask cluster, resumable) and
``sweep-report`` (limits, worst runs and figures of a sweep folder). Library errors that name a
``tc.sweep`` argument are told with its flag."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tethercontrol.cli.arguments import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    SWEEP_FLAGS,
    integer_flag,
    note,
    output_folder,
)
from tethercontrol.system.files import ConfigError
from tethercontrol.system.validation import SystemDefinitionError

# tc.sweep's and read_sweep's arguments, as the sweep commands spell them


def flag_error(exc: SystemDefinitionError) -> SystemDefinitionError:
    """A library error naming an argument of tc.sweep or read_sweep, renamed to the flag (a sweep
    file's error, which names the file and the key, passes unchanged)."""
    if isinstance(exc, ConfigError) or exc.field not in SWEEP_FLAGS:
        return exc
    return SystemDefinitionError(SWEEP_FLAGS[exc.field], exc.reason)


def sweep_command(args: argparse.Namespace) -> int:
    from tethercontrol.sweeps import sweep
    from tethercontrol.sweeps.store import describe_runs

    resume = args.resume or args.retry_failed  # --retry-failed resumes the sweep
    options = dict(workers=args.workers, scheduler=args.scheduler, resume=resume, chunk=args.chunk)
    try:
        result = sweep(args.file, args.out, progress=not args.no_progress, retry_failed=args.retry_failed, note=note, **options)
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are in {args.out}; the same command with --resume runs the rest", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemDefinitionError as exc:
        raise flag_error(exc) from None
    stats = result.stats
    counts = ", ".join(f"{k} {v}" for k, v in result.status_counts().items())
    print(f"{args.file}: {len(result)} of {result.runs} runs recorded ({counts})")
    if stats.runs:
        retried = f" ({stats.retried} failed runs again)" if stats.retried else ""
        print(
            f"this call: {stats.runs} runs{retried} on {stats.engine}, {stats.chunk} per task, {stats.wall_s:.1f} s wall, "
            f"{stats.run_s:.1f} s in runs, {stats.compilations['compiled']} libraries compiled"
        )
    for limit, row in result.limit_table().iterrows():
        print(f"  {limit}: {int(row['passed'])} of {int(row['runs'])} runs ({100 * row['fraction']:.1f} %)")
    print(f"wrote {args.out} (pandas.read_parquet); figures and worst cases: tethercontrol sweep-report {args.out}")
    if result.missing_count:
        lost = f"{describe_runs(stats.lost)} lost, {stats.lost_reason}" if stats.lost else "not run"
        print(
            f"error: {result.missing_count} runs not recorded ({lost}); the same command with --resume runs them",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return 0


def sweep_report_command(args: argparse.Namespace) -> int:
    from tethercontrol.sweeps import read_sweep

    out = Path(args.out) if args.out else Path(args.dir) / "_report"
    try:
        _check_report_folder(out, Path(args.dir))
        result = read_sweep(args.dir)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemDefinitionError as exc:
        print(f"error: {flag_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not len(result):
        print(
            f"error: {args.dir}: no runs recorded yet (of {result.runs}): nothing to report; "
            f"tethercontrol sweep SWEEP.toml --out {args.dir} --resume runs them",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    written = result.write_report(out)
    print(f"{args.dir}: {result!r}")
    print(result.limit_table().to_string())
    print("\nworst cases (smallest margin to each limit):")
    print(result.worst_cases(args.worst).to_string(index=False))
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _check_report_folder(out: Path, results: Path) -> None:
    """Refuse a report folder inside the results folder under a name the results' reader would read
    (one not beginning with _ or .)."""
    try:
        inside = out.resolve().relative_to(results.resolve())
    except ValueError:
        return
    if inside.parts and not inside.parts[0].startswith(("_", ".")):
        raise SystemDefinitionError(
            "--out", f"{out} is inside {results}, where it would be read as results: name it _{inside.parts[0]} instead"
        )


def add_sweep_commands(sub) -> None:
    p = sub.add_parser("sweep", help="run a sweep file (Monte Carlo or grid) into a Parquet folder; resumable")
    p.add_argument("file", help="sweep file (TOML, docs/sweeps.md)")
    p.add_argument("--out", type=output_folder, required=True, help="results folder (Parquet dataset)")
    p.add_argument("--workers", type=int, help="local worker processes (default and at most: every CPU)")
    p.add_argument("--scheduler", help="run on this dask.distributed scheduler instead (tcp://host:8786)")
    p.add_argument("--resume", action="store_true", help="run only the runs missing from --out")
    p.add_argument(
        "--retry-failed", action="store_true", help="resume (as --resume), also running again the runs recorded as failed"
    )
    p.add_argument("--chunk", type=int, help="runs per task and per file (default: >= 25 tasks per worker, <= 50 runs)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=sweep_command)
    p = sub.add_parser("sweep-report", help="figures, limit table and worst cases of a sweep's results")
    p.add_argument("dir", help="results folder of tethercontrol sweep")
    p.add_argument("--out", type=output_folder, help="folder for the report (default: DIR/_report)")
    p.add_argument("--worst", type=integer_flag(0), default=5, help="worst cases listed per limit (>= 0)")
    p.set_defaults(handler=sweep_report_command)
