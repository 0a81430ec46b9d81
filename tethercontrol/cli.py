"""The ``tethercontrol`` command (README "Command line").

Every subcommand takes an optional system FILE (TOML); without one it uses the built-in TECS (for
``design``: TECS with all three tethers on reels, so that reel tensions are inputs).
A bad system file prints one line on stderr naming the file and the key, and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence

import numpy as np

from . import presets
from .config import load_system
from .equilibrium import EquilibriumError, equilibrium
from .linear import linearize
from .modal import modal_analysis
from .model import Model
from .system import SystemDefinitionError, TetheredSystem

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


def _system(path: str | None) -> TetheredSystem:
    return presets.tecs() if path is None else load_system(path)


def _info(args: argparse.Namespace) -> int:
    system = _system(args.file)
    model = Model(system)
    print(f"system: {system.name}  ({system.n_bodies} bodies, {system.n_tethers} tethers, {model.n_q} DOF)")
    orbit = system.orbit
    print(f"orbit: a = {orbit.a:.6g} m, e = {orbit.eccentricity:g}, Omega = {orbit.mean_motion:.6e} rad/s")
    for i, body in enumerate(system.bodies, start=1):
        print(f"  body {i:>2}: {body.mass:>12.6g} kg  {body.name}")
    for j, tether in enumerate(system.tethers, start=1):
        m = tether.modes
        print(
            f"  tether {j:>2}: l = {tether.length:.6g} m, rho = {tether.density:.4g} kg/m, EA = {tether.axial_stiffness:.6g} N, "
            f"modes {m.longitudinal}/{m.in_plane}/{m.out_of_plane}, {tether.length_control}"
        )
    print("coordinates: " + ", ".join(model.names))
    print("inputs: " + ", ".join(model.input_names))
    return 0


def _equilibrium(args: argparse.Namespace) -> int:
    system = _system(args.file)
    model = Model(system)
    eq = equilibrium(model)
    hamiltonian = float(model.hamiltonian(eq.vector, np.zeros(model.n_q), 0.0))
    rate = system.orbit.mean_motion
    if args.json:
        payload = {
            "system": system.name,
            "orbital_rate": rate,
            "q": eq.q,
            "stretch": eq.stretch.tolist(),
            "tension": eq.tension.tolist(),
            "hamiltonian": hamiltonian,
        }
        print(json.dumps(payload, indent=2))
        return 0
    print(f"{system.name}: stationkeeping equilibrium (Omega = {rate:.6e} rad/s, residual {eq.residual:.1e} m/s^2)")
    print(f"{'tether':>6} {'stretch [m]':>14} {'tension s=0 [N]':>16} {'tension s=1 [N]':>16}")
    for j, (stretch, lower, upper) in enumerate(zip(eq.stretch, eq.tension, eq.tension_upper, strict=False), start=1):
        print(f"{j:>6} {stretch:>14.6f} {lower:>16.6f} {upper:>16.6f}")
    for name, value in zip(model.input_names, eq.inputs, strict=False):
        if name.startswith("tension_"):
            print(f"nominal reel {name}: {value:.6f} N")
    print(f"Hamiltonian at equilibrium: {hamiltonian:.9e} J")
    return 0


def _modes(args: argparse.Namespace) -> int:
    system = _system(args.file)
    model = Model(system)
    eq = equilibrium(model)
    lin = linearize(model, eq, damped=args.damped)
    modes = modal_analysis(lin)
    if args.json:
        payload = {
            "system": system.name,
            "orbital_rate": lin.orbital_rate,
            "equilibrium": {"stretch": eq.stretch.tolist(), "tension": eq.tension.tolist()},
            "modes": [m.as_dict() for m in modes],
        }
        print(json.dumps(payload, indent=2))
        return 0
    label = f"damped, c = {lin.damping_coefficient:.6g} s" if lin.damping_coefficient else "undamped"
    print(f"{system.name}: eigenvalues / Omega_c at the stationkeeping equilibrium ({label})")
    print(modes)
    return 0


def _floquet(args: argparse.Namespace) -> int:
    from .floquet import floquet
    from .periodic import PeriodicOrbitError

    try:
        result = floquet(_system(args.file))
    except PeriodicOrbitError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(json.dumps(result.to_dict(), indent=2) if args.json else result)
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from . import plotting
    from .simulate import SimulationError, simulate

    system = _system(args.file)
    duration = args.duration if args.duration is not None else system.simulation_duration
    if duration is None:
        raise SystemDefinitionError("simulation.duration", "not set in the file; pass --duration S")
    if duration <= 0:
        raise SystemDefinitionError("--duration", f"must be positive (got {duration})")
    try:
        result = simulate(system, duration, progress=not args.no_progress)
    except SimulationError as exc:
        result = exc.result
        print(f"error: {exc}", file=sys.stderr)
        status = EXIT_FAILED
    else:
        status = 0
    if result.status == "slack":
        print(f"warning: {result.message}; results end there", file=sys.stderr)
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
        result.to_csv(args.out)
        print(f"wrote {args.out}")
    if args.plot:
        plotting.save(plotting.stationkeeping_figure(result), args.plot)
        print(f"wrote {args.plot}")
    return status


def _design(args: argparse.Namespace) -> int:
    import math
    import warnings
    from pathlib import Path

    from tethercontrol.controllers.analysis import closed_loop_table, comparison_figure
    from tethercontrol.controllers.lqr import NotStabilizableError, Saturation, design_lqr
    from tethercontrol.controllers.scenarios import key_figures

    from . import plotting
    from .simulate import SimulationError, simulate

    system = presets.tecs_reeled() if args.file is None else load_system(args.file)
    model = Model(system)
    eq = equilibrium(model)
    lin = linearize(model, eq)
    print(f"{system.name}: {system.n_bodies} bodies, {model.n_q} DOF, Omega = {lin.orbital_rate:.6e} rad/s")
    print(
        "equilibrium: stretch [m] "
        + ", ".join(f"{v:.4f}" for v in eq.stretch)
        + "; tension [N] "
        + ", ".join(f"{v:.3f}" for v in eq.tension)
    )
    inputs = args.inputs or [n for n in model.input_names if n.startswith("tension_")] + [
        f"thrust_{i}_{axis}" for i in (1, system.n_bodies) for axis in "xyz" if not math.isinf(system.bodies[i - 1].mass)
    ]
    saturation = Saturation(
        tension_floor=args.tension_floor, tension_ceiling=args.tension_ceiling, thrust_limit=args.thrust_limit
    )
    try:
        design = design_lqr(lin, inputs, saturation=saturation)
    except (KeyError, NotStabilizableError) as exc:
        raise SystemDefinitionError("--inputs", str(exc).strip('"')) from None
    print(f"\nopen-loop modes (reachability for inputs {', '.join(inputs)}):")
    print(modal_analysis(design.lin))
    print("\nLQR closed loop:")
    print(design.closed_loop_modes())
    print("\n" + closed_loop_table(modal_analysis(design.lin), design.closed_loop_modes()))
    duration = args.duration or 2.0 * 2.0 * math.pi / lin.orbital_rate
    times = np.linspace(0.0, duration, 2001)
    runs = {}
    for label, controller in (("open loop", None), ("LQR", design.controller())):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # an open loop that goes slack is reported below
            try:
                runs[label] = simulate(model, duration, controller=controller, t_eval=times, progress=not args.no_progress)
            except SimulationError as exc:  # e.g. the unstable open loop of free reels: keep what was computed
                runs[label] = exc.result
    print()
    for label, result in runs.items():
        note = f" ({result.message})" if result.status != "completed" else ""
        if label == "open loop" and result.status != "completed" and model.tension_tethers:
            note += " [reels held at constant nominal tension are unstable: see the 'length' modes above]"
        print(f"{label}: {result.status}{note}; " + ", ".join(f"{k} {v:.5g}" for k, v in key_figures(result).items()))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    angles = [f"{kind}_{j}" for kind in ("theta", "phi") for j in range(1, system.n_tethers + 1)]
    plotting.save(comparison_figure(runs, angles, f"{system.name}: librations, open loop vs LQR"), out / "librations.png")
    plotting.save(comparison_figure({"LQR": runs["LQR"]}, list(design.lin.input_names), "LQR inputs [N]"), out / "inputs.png")
    plotting.save(plotting.tension_figure(runs["LQR"]), out / "tensions.png")
    print(f"wrote {out}/librations.png, inputs.png, tensions.png")
    return 0


def _optimize_deployment(args: argparse.Namespace) -> int:
    from tethercontrol.controllers.deployment import DeploymentError, optimize_deployment

    system = _system(args.file)
    options = dict(
        intervals=args.intervals,
        tension_floor=args.tension_floor,
        free_final_time=args.free_final_time,
        max_iterations=args.max_iterations,
        progress=not args.no_progress,
    )
    try:
        solution = optimize_deployment(system, args.tether, args.final_length, args.duration, **options)
        if args.flexible:  # refine on the flexible model from the reduced optimum
            solution = optimize_deployment(
                system, args.tether, args.final_length, args.duration, flexible=True, warm_start=solution, **options
            )
    except DeploymentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        solution, status = exc.last, EXIT_FAILED
    else:
        status = 0
    columns = [solution.times, solution.length, solution.rate, np.append(solution.acceleration, 0.0)]
    header = "t,length,rate,acceleration"
    for name in solution.state_names:
        if name.split("_")[0] in ("theta", "phi"):
            columns.append(solution.predicted(name))
            header += f",predicted_{name}"
    for name, column in zip(solution.tension_names, solution.knot_tensions().T, strict=True):
        columns.append(column)
        header += f",predicted_{name}"
    np.savetxt(args.out, np.column_stack(columns), delimiter=",", header=header, comments="", fmt="%.12g")
    print(
        f"{solution.status} after {solution.iterations} iterations ({solution.solve_time:.1f} s); peak rate {np.abs(solution.rate).max():.4f} m/s"
    )
    print(f'wrote {args.out} (replay it with profile = {{ kind = "table", file = "{args.out}" }})')
    return status


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tethercontrol", description="Control design for N-body tethered satellite systems.")
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, handler: Callable[[argparse.Namespace], int], help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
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
    p = add("floquet", _floquet, "periodic solution on the file's (elliptic) orbit and its Floquet multipliers")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p = add("simulate", _simulate, "nonlinear simulation from the file's [initial] state")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the file's [simulation] duration)")
    p.add_argument("--out", help="write the time histories to this CSV file")
    p.add_argument("--plot", help="write a figure (PNG) of librations and tether oscillations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p = add(
        "optimize-deployment",
        _optimize_deployment,
        "optimal length profile for deploying one tether (CasADi/IPOPT, rigid reduced model)",
    )
    p.add_argument("--tether", type=int, required=True, help="tether number (1-based)")
    p.add_argument("--final-length", type=float, required=True, help="final unstretched length [m]")
    p.add_argument("--duration", type=float, required=True, help="deployment time [s]")
    p.add_argument("--intervals", type=int, default=28, help="piecewise-constant acceleration intervals")
    p.add_argument("--tension-floor", type=float, help="least reel tension along the trajectory [N] (default: none)")
    p.add_argument("--free-final-time", action="store_true", help="let the duration shrink to half of --duration")
    p.add_argument("--max-iterations", type=int, default=300, help="IPOPT iteration cap (the last iterate is written)")
    p.add_argument(
        "--flexible", action="store_true", help="then re-optimise on the flexible model, warm-started from the reduced optimum"
    )
    p.add_argument("--out", default="profile.csv", help="CSV: t, length, rate, acceleration, predicted librations and tensions")
    p.add_argument("--no-progress", action="store_true", help="no IPOPT iteration log")
    p = add("design", _design, "LQR design on Eq. (31) and open vs closed loop in the nonlinear model (default: TECS with reels)")
    p.add_argument("--inputs", nargs="+", help="input names (default: every reel tension and 3-axis thrust on the end bodies)")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: two orbits)")
    p.add_argument("--out", default="tethercontrol-design", help="folder for the plots")
    p.add_argument("--tension-floor", type=float, default=1.0, help="reel tension floor [N]")
    p.add_argument("--tension-ceiling", type=float, default=2000.0, help="reel tension ceiling [N]")
    p.add_argument("--thrust-limit", type=float, default=20.0, help="thrust limit per axis [N]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # The command line writes figures to files, never windows: a non-interactive backend, chosen before
    # matplotlib is first imported (importing the package itself leaves the backend alone).
    os.environ["MPLBACKEND"] = "Agg"
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except SystemDefinitionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (EquilibriumError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
