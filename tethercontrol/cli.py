"""The ``tethercontrol`` command (README "Command line").

Every subcommand takes an optional system FILE (TOML); without one it uses the built-in TECS (for
``design``: TECS with all three tethers on reels, so that reel tensions are inputs).
Bad input (a system file, a flag, an output path) prints one line on stderr naming the file and the
key, or the flag, and exits with status 2, before any work starts; output paths are checked while
the arguments are parsed. Exit statuses: :data:`EXIT_STATUSES`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from tethercontrol import checks, paths
from tethercontrol.analysis.equilibrium import EquilibriumError, equilibrium
from tethercontrol.analysis.linear import linearize
from tethercontrol.analysis.modal import modal_analysis
from tethercontrol.errors import InputError
from tethercontrol.model import compiled
from tethercontrol.model.coordinates import Coordinates, input_names
from tethercontrol.model.plant import Model
from tethercontrol.sim.result import RESULT_FORMATS
from tethercontrol.system import presets
from tethercontrol.system.definition import SystemDefinitionError, TetheredSystem
from tethercontrol.system.files import ConfigError, load_system

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_SLACK = 3
EXIT_BELOW_SURFACE = 4
EXIT_STATUSES = f"""exit status:
  0  success
  {EXIT_FAILED}  a solver failed (equilibrium Newton, integrator, IPOPT); what was computed is written
  {EXIT_BAD_INPUT}  bad input: system file, flag or output path (one line on stderr naming it)
  {EXIT_SLACK}  simulate stopped early: a tether went slack; the results up to then are written
  {EXIT_BELOW_SURFACE}  simulate stopped early: a body or tether point reached the surface; the results up to then are written"""
STOPPED_EARLY = {"slack": EXIT_SLACK, "below surface": EXIT_BELOW_SURFACE}  # simulate's result.status -> exit status


class _UsageError(Exception):
    """A command-line error found by argparse (printed as one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``error: argument --duration: ...`` instead of usage + message."""

    def error(self, message: str):  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def _flag_type(check: Callable[[object], object], integer: bool = False) -> Callable[[str], object]:
    """argparse type: the text read as a number (an integer if ``integer``), then held to the library's
    own check (``tethercontrol.checks``), so that a flag and the argument it sets accept the same values
    and say so in the same words."""

    def parse(text: str) -> object:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {'an integer' if integer else 'a number'} (got {text!r})") from None
        try:
            return check(value)
        except InputError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None

    return parse


def _integer(minimum: int, maximum: int | None = None) -> Callable[[str], object]:
    return _flag_type(lambda value: checks.integer(value, "value", minimum, maximum), integer=True)


_positive = _flag_type(lambda value: checks.positive_number(value, "value"))
_non_negative = _flag_type(lambda value: checks.non_negative_number(value, "value"))


def _output_file(*suffixes: str) -> Callable[[str], str]:
    """argparse type: a file that can be written (``paths.writable_file``: probed by writing, so procfs,
    sysfs, a path under a file or a name too long are refused for root too) and, if ``suffixes`` are
    given, whose name ends in one of them; checked before any work starts."""

    def check(text: str) -> str:
        try:
            paths.writable_file(text, "path", suffixes)
        except InputError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None
        return text

    return check


def _output_folder(text: str) -> str:
    """argparse type: a folder, created now if needed, in which files can be written."""
    try:
        paths.writable_folder(text, "path")
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None
    return text


def _distinct(names: Sequence[str] | None, flag: str) -> Sequence[str] | None:
    """``names`` unchanged, after refusing a name given twice (it would repeat a column or a row)."""
    checks.distinct(names or (), flag)
    return names


def _reason(exc: Exception) -> str:
    """What a library error says, without the argument it names (the CLI names its flag instead)."""
    return exc.reason if isinstance(exc, InputError) else str(exc).strip('"')


def _figure_file(text: str) -> str:
    """argparse type: an output file in a format matplotlib writes (by its suffix)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return _output_file(*(f".{kind}" for kind in FigureCanvasBase.get_supported_filetypes()))(text)


EXIT_INTERRUPTED = 130  # the shell's code for SIGINT
COMMANDS_WITHOUT_MODELS = ("info", "sweep-report")  # they compile nothing
# floquet on the 21-body flexible chain (200 states) worked 300 s; TECS (30 states) takes seconds.
LARGE_FLOQUET_STATES = 60


def _system(path: str | None) -> TetheredSystem:
    return presets.tecs() if path is None else load_system(path)


def _info(args: argparse.Namespace) -> int:
    system = _system(args.file)
    coordinates = Coordinates(system)  # structural: no model is built, so any size answers at once
    print(f"system: {system.name}  ({system.n_bodies} bodies, {system.n_tethers} tethers, {len(coordinates)} DOF)")
    orbit = system.orbit
    print(f"orbit: a = {orbit.a:.6g} m, e = {orbit.eccentricity:g}, Omega = {orbit.mean_motion:.6e} rad/s")
    for i, body in enumerate(system.bodies, start=1):
        print(f"  body {i:>2}: {body.mass:>12.6g} kg  {body.name}")
    for j, tether in enumerate(system.tethers, start=1):
        m = tether.modes
        print(
            f"  tether {j:>2}: l = {tether.length:.6g} m, rho = {tether.density:.4g} kg/m, EA = {tether.axial_stiffness:.6g} N, "
            f"modes {m.longitudinal}/{m.in_plane}/{m.out_of_plane}, {tether.length_control}, alpha {tether.reel_alpha:g}"
        )
    for crawler in system.crawlers:
        motion = f"driven (input drive_{crawler.body})" if crawler.driven else f"prescribed ({crawler.profile.kind})"  # type: ignore[union-attr]
        print(f"  crawler on body {crawler.body}: tethers {crawler.below} and {crawler.above}, {motion}")
    print("coordinates: " + ", ".join(coordinates.names))
    print("inputs: " + ", ".join(input_names(system)))
    return 0


def _equilibrium(args: argparse.Namespace) -> int:
    system = _system(args.file)
    model = Model(system)
    eq = equilibrium(model)
    rate = system.orbit.mean_motion
    if args.json:
        print(json.dumps(eq.to_dict(), indent=2))
        return 0
    print(f"{system.name}: stationkeeping equilibrium (Omega = {rate:.6e} rad/s, residual {eq.residual:.1e} m/s^2)")
    print(f"{'tether':>6} {'stretch [m]':>14} {'tension s=0 [N]':>16} {'tension s=1 [N]':>16}")
    for j, (stretch, lower, upper) in enumerate(zip(eq.stretch, eq.tension, eq.tension_upper, strict=False), start=1):
        print(f"{j:>6} {stretch:>14.6f} {lower:>16.6f} {upper:>16.6f}")
    for name, value in zip(model.input_names, eq.inputs, strict=False):
        if name.startswith("tension_"):
            print(f"nominal reel {name}: {value:.6f} N")
        elif name.startswith("drive_"):
            print(f"drive force that holds crawler {name.removeprefix('drive_')}: {value:.6f} N")
    print(f"Hamiltonian at equilibrium: {eq.hamiltonian:.9e} J")
    return 0


def _modes(args: argparse.Namespace) -> int:
    _distinct(args.sensitivity, "--sensitivity")
    system = _system(args.file)
    model = Model(system)
    eq = equilibrium(model)
    lin = linearize(model, eq, damped=args.damped)
    modes = modal_analysis(lin)
    sensitivity = _mode_sensitivities(lin, modes, args.sensitivity or [])
    if args.json:
        payload = modes.to_dict()
        if args.sensitivity:
            for row, values in zip(payload["modes"], sensitivity, strict=True):
                row["sensitivity"] = dict(zip(args.sensitivity, values.tolist(), strict=True))
        print(json.dumps(payload, indent=2))
        return 0
    label = f"damped, c = {lin.damping_coefficient:.6g} s" if lin.damping_coefficient else "undamped"
    print(f"{system.name}: eigenvalues / Omega_c at the stationkeeping equilibrium ({label})")
    print(modes)
    if args.sensitivity:
        _print_normalised_sensitivities(model, modes, sensitivity, args.sensitivity)
    return 0


def _mode_sensitivities(lin, modes, paths: Sequence[str]) -> np.ndarray:
    """d(frequency_ratio)/dp per mode (rows) and parameter path (columns)."""
    if not paths:
        return np.zeros((len(modes), 0))
    from tethercontrol.analysis.sensitivity import mode_sensitivity

    try:
        return mode_sensitivity(lin, paths).for_modes(modes, lin.orbital_rate)
    except KeyError as exc:
        raise SystemDefinitionError("--sensitivity", _reason(exc)) from None


def _print_normalised_sensitivities(model: Model, modes, sensitivity: np.ndarray, paths: Sequence[str]) -> None:
    """(p / w) dw/dp: the relative change of each frequency ratio per relative change of p."""
    values = dict(zip(model.parameter_names, model.p, strict=True))
    print("\nnormalised sensitivities (p / w) dw/dp:")
    print(f"{'mode':>4}  " + "  ".join(f"{path:>26}" for path in paths))
    for mode, row in zip(modes, sensitivity, strict=True):
        scaled = [
            values[path] * d / mode.frequency_ratio if mode.frequency_ratio else 0.0 for path, d in zip(paths, row, strict=True)
        ]
        print(f"{mode.index:>4}  " + "  ".join(f"{v:>26.6g}" for v in scaled))


def _floquet(args: argparse.Namespace) -> int:
    from tethercontrol.analysis.floquet import floquet
    from tethercontrol.analysis.periodic import PeriodicOrbitError

    try:
        system = _system(args.file)
        states = 2 * len(Coordinates(system))
        if states > LARGE_FLOQUET_STATES:
            print(
                f"note: {states} states: every corrector step integrates the {states} x {states} sensitivities over "
                "an orbit, which takes minutes on a system of this size",
                file=sys.stderr,
            )
        result = floquet(system, progress=not args.no_progress)
    except PeriodicOrbitError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(json.dumps(result.to_dict(), indent=2) if args.json else result)
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from tethercontrol.analysis import plotting
    from tethercontrol.sim.result import SimulationError
    from tethercontrol.sim.simulator import simulate

    system = _system(args.file)
    duration = args.duration if args.duration is not None else system.simulation_duration
    if duration is None:
        raise SystemDefinitionError("simulation.duration", "not set in the file; pass --duration S")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a stop (slack, surface) is reported below, in one line
            result = simulate(system, duration, progress=not args.no_progress)
    except SimulationError as exc:
        result = exc.result
        print(f"error: {exc}", file=sys.stderr)
        status = EXIT_FAILED
    else:
        status = 0
    if result.status in STOPPED_EARLY:
        print(f"warning: {result.message}; results end there", file=sys.stderr)
        status = STOPPED_EARLY[result.status]
        if result.status == "slack":
            _slack_hint(system, args.file, duration)
    stats = result.stats
    print(
        f"{system.name}: {result.t[-1]:.6g} s simulated in {stats['wall_time']:.2f} s wall "
        f"({stats['steps']} steps, {stats['residual_evaluations']} residual evaluations), status {result.status}"
    )
    if result.hamiltonian is not None:
        drift = np.abs(result.hamiltonian - result.hamiltonian[0]).max()
        print(f"Hamiltonian: H(0) = {result.hamiltonian[0]:.9e} J, max |H - H(0)| = {drift:.3e} J")
    print("min tension along each tether [N]: " + ", ".join(f"{v:.3f}" for v in result.tension_min.min(axis=0)))
    if args.out:
        result.save(args.out)
        print(f"wrote {args.out}")
    if args.plot:
        plotting.save(plotting.stationkeeping_figure(result), args.plot)
        print(f"wrote {args.plot}")
    return status


def _crosscheck(args: argparse.Namespace) -> int:
    from tethercontrol.analysis import plotting
    from tethercontrol.truth.crosscheck import crosscheck

    system = _system(args.file)
    beads = args.beads or [4]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a design run that goes slack: its status is printed
            result = crosscheck(system, beads, args.duration)
    except InputError as exc:
        if exc.field in ("beads", "duration"):
            raise SystemDefinitionError(f"--{exc.field}", exc.reason) from None
        raise
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        _print_crosscheck(result)
    if args.plot:
        plotting.save(result.plot(), args.plot)
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _print_crosscheck(result) -> None:
    """The matched frequency ratios (beads / design - 1 per K) and the histories' largest differences."""
    counts = [table.per_tether for table in result.beads]
    print(f"{result.system.name}: frequency ratios, design model (omega / Omega_c) vs beads (omega / w)")
    head = "".join(f"{'K = ' + str(k):>22}" for k in counts) + (f"{'K -> inf':>14}" if len(counts) > 1 else "")
    print(f"{'kind':<24}{'tether':>6}{'design':>14}{head}")
    for pair in result.pairs:
        cells = "".join(
            f"{'-':>22}" if r is None else f"{r:>12.7f} ({d:+.1e})"
            for r, d in zip(pair["beads"], pair["difference"], strict=True)
        )
        if len(counts) > 1:
            limit = pair["extrapolated_difference"]
            cells += f"{'-':>14}" if limit is None else f"{limit:>+14.2e}"
        print(f"{pair['kind']:<24}{pair['tether']:>6}{pair['design']:>14.7f}{cells}")
    h = result.histories
    if h is None:
        return
    start = ", ".join(f"{k} = {v:g}" for k, v in h.initial.items())
    print(f"\nfrom {start}: {h.t[-1]:.6g} s compared (design {h.design.status}, beads {h.beads.status}, K = {h.per_tether})")
    for name, (value, at) in h.differences.items():
        print(f"  largest |beads - design| of {name}: {value:.3e} at t = {at:.6g} s")
    snaps = h.beads.snap_loads
    if snaps:
        peak = max(snaps, key=lambda snap: snap["peak_tension"])
        print(
            f"beads to {h.beads.t[-1]:.6g} s: {len(snaps)} retightenings, the largest snap load {peak['peak_tension']:.6g} N "
            f"(tether {peak['tether']}, segment {peak['segment']}, t = {peak['peak_at']:.6g} s)"
        )


def _slack_hint(system: TetheredSystem, path: str | None, duration: float) -> None:
    """Where the bead truth model accepts the system: the command that runs it through the slack phase."""
    from tethercontrol.truth.crosscheck import rerun_beads

    k = rerun_beads(system, duration)
    if k is not None:
        print(
            f"note: the bead truth model goes through slack phases: tethercontrol crosscheck {path or ''} "
            f"--beads {k} --duration {duration:g}".replace("  ", " "),
            file=sys.stderr,
        )


def _linearize(args: argparse.Namespace) -> int:
    out = Path(args.out)
    _distinct(args.inputs, "--inputs")
    system = _system(args.file)
    model = Model(system)
    lin = linearize(model, equilibrium(model))
    if args.inputs:
        try:
            lin = lin.select_inputs(args.inputs)
        except KeyError as exc:
            raise SystemDefinitionError("--inputs", _reason(exc)) from None
    lin.save(out)
    print(
        f"wrote {out}: A ({lin.A.shape[0]}x{lin.A.shape[1]}), B, C, D for {len(lin.state_names)} states, "
        f"{len(lin.input_names)} inputs ({', '.join(lin.input_names)}), {len(lin.output_names)} outputs; "
        "names in state_names, input_names, output_names"
    )
    return 0


def _design_inputs(system: TetheredSystem, model: Model) -> list[str]:
    """Every reel tension, and 3-axis thrust on both end bodies (unless held at the centre of mass)."""
    ends = [i for i in (1, system.n_bodies) if not math.isinf(system.bodies[i - 1].mass)]
    return [n for n in model.input_names if n.startswith("tension_")] + [f"thrust_{i}_{axis}" for i in ends for axis in "xyz"]


def _design(args: argparse.Namespace) -> int:
    import warnings
    from pathlib import Path

    from tethercontrol import controllers
    from tethercontrol.analysis import plotting
    from tethercontrol.workflows import CLOSED_LOOP, design_lqr

    if args.tension_ceiling <= args.tension_floor:
        raise SystemDefinitionError(
            "--tension-ceiling", f"must exceed --tension-floor {args.tension_floor:g} (got {args.tension_ceiling:g})"
        )
    try:
        limits = controllers.Limits(
            bounds={"tension": (args.tension_floor, args.tension_ceiling), "thrust": (-args.thrust_limit, args.thrust_limit)}
        )
    except ValueError as exc:
        raise SystemDefinitionError("--tension-floor, --tension-ceiling, --thrust-limit", str(exc)) from None
    _distinct(args.inputs, "--inputs")
    system = presets.tecs_reeled() if args.file is None else load_system(args.file)
    model = Model(system)
    inputs = args.inputs or _design_inputs(system, model)
    duration = args.duration or 2.0 * 2.0 * math.pi / system.orbit.mean_motion
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a run that goes slack is reported below
        try:
            study = design_lqr(
                model,
                inputs,
                limits,
                duration=duration,
                keep_failed=True,
                progress=not args.no_progress,
                t_eval=np.linspace(0.0, duration, 2001),
            )
        except (KeyError, controllers.NotStabilizableError) as exc:
            raise SystemDefinitionError("--inputs", _reason(exc)) from None
    eq, lin, design = study.equilibrium, study.lin, study.design
    print(f"{system.name}: {system.n_bodies} bodies, {model.n_q} DOF, Omega = {lin.orbital_rate:.6e} rad/s")
    print(
        "equilibrium: stretch [m] "
        + ", ".join(f"{v:.4f}" for v in eq.stretch)
        + "; tension [N] "
        + ", ".join(f"{v:.3f}" for v in eq.tension)
    )
    print(f"\nopen-loop modes (reachability for inputs {', '.join(inputs)}):")
    print(design.modes)
    print("\nLQR closed loop:")
    print(design.closed_loop_modes())
    comparison = study.comparison
    runs = study.runs
    print("\n" + comparison.modes_table() + "\n\n" + comparison.figures_table())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plotting.save(comparison.plot(title=f"{system.name}: librations, open loop vs LQR"), out / "librations.png")
    plotting.save(runs[CLOSED_LOOP].plot([[name] for name in design.lin.input_names], "LQR inputs [N]"), out / "inputs.png")
    plotting.save(plotting.tension_figure(runs[CLOSED_LOOP]), out / "tensions.png")
    print(f"wrote {out}/librations.png, inputs.png, tensions.png")
    return 0


def _optimize_deployment(args: argparse.Namespace) -> int:
    from tethercontrol.controllers import Limits
    from tethercontrol.controllers.deployment import DeploymentError, optimal_deployment

    system = _system(args.file)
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
    except DeploymentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        solution, status = exc.last, EXIT_FAILED
    else:
        status = 0
    _write_solution(solution, args.out, "rate", f'profile = {{ kind = "table", file = "{args.out}" }}')
    return status


def _optimize_transfer(args: argparse.Namespace) -> int:
    from tethercontrol.controllers import Limits
    from tethercontrol.controllers.deployment import DeploymentError
    from tethercontrol.controllers.transfer import optimal_transfer

    system = _system(args.file)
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
    except DeploymentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        solution, status = exc.last, EXIT_FAILED
    else:
        status = 0
    hint = f'[[crawlers]] body = {args.crawler} and profile = {{ kind = "table", file = "{args.out}" }}'
    _write_solution(solution, args.out, "s_dot", hint)
    drive = solution.drive
    print(f"drive force {drive.min():.4g} to {drive.max():.4g} N; least tension {solution.tensions.min():.4g} N")
    return status


def _ocp_arguments(parser: argparse.ArgumentParser, out: str, columns: str) -> None:
    """The flags every kinematic OCP command shares (intervals, floor, iterations, output, progress)."""
    from tethercontrol.controllers.deployment import MAX_INTERVALS

    parser.add_argument(
        "--intervals",
        type=_integer(2, MAX_INTERVALS),
        default=28,
        help=f"piecewise-constant acceleration intervals (2..{MAX_INTERVALS}; building costs about a second each)",
    )
    parser.add_argument("--tension-floor", type=_non_negative, help="least tension along the trajectory [N] (default: none)")
    parser.add_argument(
        "--max-iterations",
        type=_integer(1),
        default=300,
        help="IPOPT iteration cap (the last iterate is written)",
    )
    parser.add_argument("--out", type=_output_file(".csv"), default=out, help=f"CSV (replayed as a table law): {columns}")
    parser.add_argument("--no-progress", action="store_true", help="no IPOPT iteration log")


def _write_solution(solution, out: str, rate: str, replay: str) -> None:
    """Write a kinematic OCP's solution (``columns()``) as CSV to ``out`` and say how to replay it."""
    columns = solution.columns()
    np.savetxt(out, np.column_stack(list(columns.values())), delimiter=",", header=",".join(columns), comments="", fmt="%.12g")
    peak = np.abs(columns[rate]).max()
    print(f"{solution.status} after {solution.iterations} iterations ({solution.solve_time:.1f} s); peak rate {peak:.4f} m/s")
    print(f"wrote {out} (replay it with {replay})")


def _located(exc: InputError, path: str | None) -> str:
    """The error with the system file in front, unless it names it already or is not about the file
    (a flag, an environment variable)."""
    if not isinstance(exc, SystemDefinitionError) or isinstance(exc, ConfigError) or exc.field.startswith("--") or path is None:
        return str(exc)
    return f"{path}: {exc}"


# tc.sweep's and read_sweep's arguments, as the sweep commands spell them
SWEEP_FLAGS = {
    "out": "--out",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "resume": "--resume",
    "retry_failed": "--retry-failed",
    "chunk": "--chunk",
    "folder": "DIR",
}


def _flag_error(exc: SystemDefinitionError) -> SystemDefinitionError:
    """A library error naming an argument of tc.sweep or read_sweep, renamed to the flag (a sweep
    file's error, which names the file and the key, passes unchanged)."""
    if isinstance(exc, ConfigError) or exc.field not in SWEEP_FLAGS:
        return exc
    return SystemDefinitionError(SWEEP_FLAGS[exc.field], exc.reason)


def _note(argument: str, text: str) -> None:
    """tc.sweep's notes (the results' size, a capped worker count): one line each on stderr."""
    print(f"note: {SWEEP_FLAGS.get(argument, argument)}: {text}", file=sys.stderr)


def _sweep(args: argparse.Namespace) -> int:
    from tethercontrol.sweeps import sweep
    from tethercontrol.sweeps.store import describe_runs

    resume = args.resume or args.retry_failed  # --retry-failed resumes the sweep
    options = dict(workers=args.workers, scheduler=args.scheduler, resume=resume, chunk=args.chunk)
    try:
        result = sweep(args.file, args.out, progress=not args.no_progress, retry_failed=args.retry_failed, note=_note, **options)
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are in {args.out}; the same command with --resume runs the rest", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemDefinitionError as exc:
        raise _flag_error(exc) from None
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


def _sweep_report(args: argparse.Namespace) -> int:
    from tethercontrol.sweeps import read_sweep

    out = Path(args.out) if args.out else Path(args.dir) / "_report"
    try:
        _check_report_folder(out, Path(args.dir))
        result = read_sweep(args.dir)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemDefinitionError as exc:
        print(f"error: {_flag_error(exc)}", file=sys.stderr)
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


def _add_sweep_commands(sub) -> None:
    p = sub.add_parser("sweep", help="run a sweep file (Monte Carlo or grid) into a Parquet folder; resumable")
    p.add_argument("file", help="sweep file (TOML, docs/sweeps.md)")
    p.add_argument("--out", type=_output_folder, required=True, help="results folder (Parquet dataset)")
    p.add_argument("--workers", type=int, help="local worker processes (default and at most: every CPU)")
    p.add_argument("--scheduler", help="run on this dask.distributed scheduler instead (tcp://host:8786)")
    p.add_argument("--resume", action="store_true", help="run only the runs missing from --out")
    p.add_argument(
        "--retry-failed", action="store_true", help="resume (as --resume), also running again the runs recorded as failed"
    )
    p.add_argument("--chunk", type=int, help="runs per task and per file (default: >= 25 tasks per worker, <= 50 runs)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_sweep)
    p = sub.add_parser("sweep-report", help="figures, limit table and worst cases of a sweep's results")
    p.add_argument("dir", help="results folder of tethercontrol sweep")
    p.add_argument("--out", type=_output_folder, help="folder for the report (default: DIR/_report)")
    p.add_argument("--worst", type=_integer(0), default=5, help="worst cases listed per limit (>= 0)")
    p.set_defaults(handler=_sweep_report)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="tethercontrol",
        description="Control design for N-body tethered satellite systems.",
        epilog=EXIT_STATUSES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, handler: Callable[[argparse.Namespace], int], help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text,
            epilog=EXIT_STATUSES,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.add_argument("file", nargs="?", help="system file (TOML); default: the built-in TECS")
        p.set_defaults(handler=handler)
        return p

    add("info", _info, "summarise a system: bodies, tethers, coordinates, inputs")
    p = add("equilibrium", _equilibrium, "stationkeeping equilibrium: stretches, tensions, Hamiltonian")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p = add("modes", _modes, "eigenvalues, frequency and damping ratios, mode kinds (Eq. 31)")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.add_argument(
        "--damped",
        action="store_true",
        default=None,
        help="include structural damping (default: if the system has a damping ratio)",
    )
    p.add_argument(
        "--sensitivity",
        nargs="+",
        metavar="PATH",
        help="exact d(frequency ratio)/d(parameter) per SI unit for these parameters (e.g. bodies[3].mass orbit.radius)",
    )
    p = add("floquet", _floquet, "periodic solution on the file's (elliptic) orbit and its Floquet multipliers")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr, over the eccentricity)")
    p = add("simulate", _simulate, "nonlinear simulation from the file's [initial] state")
    p.add_argument("--duration", type=_positive, help="simulated time [s] (default: the file's [simulation] duration)")
    p.add_argument(
        "--out",
        type=_output_file(*RESULT_FORMATS),
        help="write the time histories to this file: .csv, .parquet (one column per name) or .json (as to_dict)",
    )
    p.add_argument("--plot", type=_figure_file, help="write a figure (PNG) of librations and tether oscillations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p = add(
        "optimize-deployment",
        _optimize_deployment,
        "optimal length profile for deploying one tether (CasADi/IPOPT, rigid reduced model)",
    )
    p.add_argument("--tether", type=_integer(1), required=True, help="tether number (1-based)")
    p.add_argument("--final-length", type=_positive, required=True, help="final unstretched length [m]")
    p.add_argument("--duration", type=_positive, required=True, help="deployment time [s]")
    _ocp_arguments(p, "profile.csv", "t, length, rate, acceleration, predicted librations and tensions")
    p.add_argument("--free-final-time", action="store_true", help="let the duration shrink to half of --duration")
    p.add_argument(
        "--flexible", action="store_true", help="then re-optimise on the flexible model, warm-started from the reduced optimum"
    )
    p = add(
        "optimize-transfer",
        _optimize_transfer,
        "optimal law s(t) for a crawler's transfer along its tether (CasADi/IPOPT, rigid reduced model)",
    )
    p.add_argument("--crawler", type=_integer(2), required=True, help="the crawling body (1-based)")
    p.add_argument("--distance", type=float, required=True, help="distance to travel [m], towards the body above when positive")
    p.add_argument("--duration", type=_positive, required=True, help="transfer time [s]")
    _ocp_arguments(p, "transfer.csv", "t, s, s_dot, s_ddot, predicted librations, tensions and drive force")
    p = add("crosscheck", _crosscheck, "design model vs bead truth model: frequencies side by side, one scenario's histories")
    p.add_argument(
        "--beads",
        type=_integer(1),
        nargs="+",
        metavar="K",
        help="beads per tether (>= 1; several: the convergence in K, histories with the last; default 4)",
    )
    p.add_argument("--duration", type=_positive, help="simulate the file's [initial] state (or theta_1 = 0.01) for S s in both")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.add_argument("--plot", type=_figure_file, help="write a figure: frequency differences, librations of both models")
    p = add(
        "linearize", _linearize, "Eq. (31) state-space model A, B, C, D with names, for MATLAB/Simulink (.mat) or numpy (.npz)"
    )
    p.add_argument("--inputs", nargs="+", help="keep only these inputs (default: every model input)")
    p.add_argument(
        "--out",
        required=True,
        type=_output_file(".mat", ".npz"),
        help="model file: .mat (MATLAB, names as cell arrays) or .npz (numpy)",
    )
    p = add("design", _design, "LQR design on Eq. (31) and open vs closed loop in the nonlinear model (default: TECS with reels)")
    p.add_argument("--inputs", nargs="+", help="input names (default: every reel tension and 3-axis thrust on the end bodies)")
    p.add_argument("--duration", type=_positive, help="simulated time [s] (default: two orbits)")
    p.add_argument("--out", type=_output_folder, default="tethercontrol-design", help="folder for the plots")
    p.add_argument("--tension-floor", type=_non_negative, default=1.0, help="reel tension floor [N]")
    p.add_argument("--tension-ceiling", type=_positive, default=2000.0, help="reel tension ceiling [N]")
    p.add_argument("--thrust-limit", type=_positive, default=20.0, help="thrust limit per axis [N]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_sweep_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # The command line writes figures to files, never windows: a non-interactive backend, chosen before
    # matplotlib is first imported (importing the package itself leaves the backend alone).
    os.environ["MPLBACKEND"] = "Agg"
    try:
        args = build_parser().parse_args(argv)
    except _UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        if args.command not in COMMANDS_WITHOUT_MODELS and compiled.compiler() is not None:
            compiled.cache_dir()  # a cache that cannot be written is bad input, said before any work
        return args.handler(args)
    except BrokenPipeError:  # stdout closed early (``| head``): stop quietly, as the shell's tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except InputError as exc:
        print(f"error: {_located(exc, args.file)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (EquilibriumError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
