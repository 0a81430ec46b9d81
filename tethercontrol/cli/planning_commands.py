"""The optimal-control commands: ``optimize-deployment`` and ``optimize-transfer`` (CasADi/IPOPT on
the rigid reduced model, optionally refined on the flexible one), their shared flags, and the CSV
table of a solution that ``simulate`` replays as a length law."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from tethercontrol.cli.arguments import EXIT_FAILED, integer_flag, non_negative_flag, output_file, read_system
from tethercontrol.system.validation import SystemDefinitionError


def optimize_deployment_command(args: argparse.Namespace) -> int:
    from tethercontrol.controllers import Limits
    from tethercontrol.controllers.deployment import optimal_deployment
    from tethercontrol.planning.solution import PlanningError

    system = read_system(args.file)
    if not 1 <= args.tether <= system.n_tethers:
        raise SystemDefinitionError("--tether", f"must be in 1..{system.n_tethers} (got {args.tether})")
    if args.final_length == system.tethers[args.tether - 1].length:
        raise SystemDefinitionError("--final-length", f"equals tether {args.tether}'s length; nothing to deploy")
    options = dict(
        final_length=args.final_length,
        duration=args.duration,
        limits=Limits(tension_window=(args.tension_floor, None)),
        intervals=args.intervals,
        free_final_time=args.free_final_time,
        max_iterations=args.max_iterations,
        progress=not args.no_progress,
    )
    reel = [f"tension_{args.tether}"]
    try:
        solution = optimal_deployment(system, reel, **options)
        if args.flexible:  # refine on the flexible model from the reduced optimum
            solution = optimal_deployment(system, reel, flexible=True, warm_start=solution, **options)
    except PlanningError as exc:
        print(f"error: {exc}", file=sys.stderr)
        solution, status = exc.last, EXIT_FAILED
    else:
        status = 0
    _write_solution(solution, args.out, "rate", f'profile = {{ kind = "table", file = "{args.out}" }}')
    return status


def optimize_transfer_command(args: argparse.Namespace) -> int:
    from tethercontrol.controllers import Limits
    from tethercontrol.controllers.transfer import optimal_transfer
    from tethercontrol.planning.solution import PlanningError

    system = read_system(args.file)
    if not 2 <= args.crawler <= system.n_bodies - 1:
        raise SystemDefinitionError(
            "--crawler", f"must be a body with a tether below and above it, 2..{system.n_bodies - 1} (got {args.crawler})"
        )
    below, above = system.tethers[args.crawler - 2].length, system.tethers[args.crawler - 1].length
    if not (-below < args.distance < above and args.distance != 0.0):
        raise SystemDefinitionError(
            "--distance",
            f"must be nonzero and keep body {args.crawler} on its tether, in ({-below:g}, {above:g}) m (got {args.distance:g})",
        )
    options = dict(
        distance=args.distance,
        duration=args.duration,
        limits=Limits(tension_window=(args.tension_floor, None)),
        intervals=args.intervals,
        max_iterations=args.max_iterations,
        progress=not args.no_progress,
    )
    try:
        solution = optimal_transfer(system, [f"drive_{args.crawler}"], **options)
    except PlanningError as exc:
        print(f"error: {exc}", file=sys.stderr)
        solution, status = exc.last, EXIT_FAILED
    else:
        status = 0
    hint = f'[[crawlers]] body = {args.crawler} and profile = {{ kind = "table", file = "{args.out}" }}'
    _write_solution(solution, args.out, "s_dot", hint)
    drive = solution.drive
    print(f"drive force {drive.min():.4g} to {drive.max():.4g} N; least tension {solution.tensions.min():.4g} N")
    return status


def ocp_arguments(parser: argparse.ArgumentParser, out: str, columns: str) -> None:
    """The flags every kinematic OCP command shares (intervals, floor, iterations, output, progress)."""
    from tethercontrol.planning.transcription import MAX_INTERVALS

    parser.add_argument(
        "--intervals",
        type=integer_flag(2, MAX_INTERVALS),
        default=28,
        help=f"piecewise-constant acceleration intervals (2..{MAX_INTERVALS}; building costs about a second each)",
    )
    parser.add_argument("--tension-floor", type=non_negative_flag, help="least tension along the trajectory [N] (default: none)")
    parser.add_argument(
        "--max-iterations",
        type=integer_flag(1),
        default=300,
        help="IPOPT iteration cap (the last iterate is written)",
    )
    parser.add_argument("--out", type=output_file(".csv"), default=out, help=f"CSV (replayed as a table law): {columns}")
    parser.add_argument("--no-progress", action="store_true", help="no IPOPT iteration log")


def _write_solution(solution, out: str, rate: str, replay: str) -> None:
    """Write a kinematic OCP's solution (``columns()``) as CSV to ``out`` and say how to replay it."""
    columns = solution.columns()
    np.savetxt(out, np.column_stack(list(columns.values())), delimiter=",", header=",".join(columns), comments="", fmt="%.12g")
    peak = np.abs(columns[rate]).max()
    print(f"{solution.status} after {solution.iterations} iterations ({solution.solve_time:.1f} s); peak rate {peak:.4f} m/s")
    print(f"wrote {out} (replay it with {replay})")
