"""The ``tethercontrol`` command (README "Command line").

Every subcommand takes an optional system FILE (TOML); without one it uses the built-in TECS (for
``design``: TECS with all three tethers on reels, so that reel tensions are inputs).
Bad input (a system file, a flag, an output path) prints one line on stderr naming the file and the
key, or the flag, and exits with status 2, before any work starts; output paths are checked while
the arguments are parsed. Exit statuses: :data:`EXIT_STATUSES`.

The parser and ``main`` are here; the commands are in ``analysis_commands`` (info, equilibrium,
modes, floquet, linearize, observability), ``simulation_commands`` (simulate, crosscheck, design),
``planning_commands`` (optimize-deployment, optimize-transfer) and ``sweep_commands`` (sweep,
sweep-report); ``arguments`` holds the flag types, the exit statuses and the library-to-flag names.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable, Sequence

from tethercontrol.analysis.equilibrium import EquilibriumError
from tethercontrol.cli.analysis_commands import (
    equilibrium_command,
    floquet_command,
    info_command,
    linearize_command,
    modes_command,
    observability_command,
)
from tethercontrol.cli.arguments import (
    EXIT_BAD_INPUT,
    EXIT_BELOW_SURFACE,
    EXIT_FAILED,
    EXIT_SLACK,
    EXIT_STATUSES,
    Parser,
    UsageError,
    actuator_flag,
    figure_file,
    integer_flag,
    located,
    non_negative_flag,
    output_file,
    output_folder,
    positive_flag,
)
from tethercontrol.cli.planning_commands import ocp_arguments, optimize_deployment_command, optimize_transfer_command
from tethercontrol.cli.simulation_commands import crosscheck_command, design_command, simulate_command
from tethercontrol.cli.sweep_commands import add_sweep_commands
from tethercontrol.errors import InputError
from tethercontrol.model import compiled
from tethercontrol.sim.result import RESULT_FORMATS

__all__ = ["EXIT_BAD_INPUT", "EXIT_BELOW_SURFACE", "EXIT_FAILED", "EXIT_SLACK", "EXIT_STATUSES", "build_parser", "main"]

COMMANDS_WITHOUT_MODELS = ("info", "sweep-report")  # they compile nothing


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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
        p.add_argument("file", nargs="?", help="system file (TOML) or preset name (e.g. tecs-reeled); default: the built-in TECS")
        p.set_defaults(handler=handler)
        return p

    add("info", info_command, "summarise a system: bodies, tethers, sensors, coordinates, inputs")
    p = add("equilibrium", equilibrium_command, "stationkeeping equilibrium: stretches, tensions, Hamiltonian")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p = add("modes", modes_command, "eigenvalues, frequency and damping ratios, mode kinds (Eq. 31)")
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
    p.add_argument(
        "--lowest", type=integer_flag(1), metavar="K", help="only the K modes nearest zero (sparse solver, for large chains)"
    )
    p = add("floquet", floquet_command, "periodic solution on the file's (elliptic) orbit and its Floquet multipliers")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr, over the eccentricity)")
    p = add("simulate", simulate_command, "nonlinear simulation from the file's [initial] state")
    p.add_argument("--duration", type=positive_flag, help="simulated time [s] (default: the file's [simulation] duration)")
    p.add_argument(
        "--out",
        type=output_file(*RESULT_FORMATS),
        help="write the time histories to this file: .csv, .parquet (one column per name) or .json (as to_dict)",
    )
    p.add_argument("--plot", type=figure_file, help="write a figure (PNG) of librations and tether oscillations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--beads",
        type=integer_flag(1),
        metavar="K",
        help="run the bead truth model (K beads per tether, >= 1) instead of the design model",
    )
    p = add(
        "optimize-deployment",
        optimize_deployment_command,
        "optimal length profile for deploying one tether (CasADi/IPOPT, rigid reduced model)",
    )
    p.add_argument("--tether", type=integer_flag(1), required=True, help="tether number (1-based)")
    p.add_argument("--final-length", type=positive_flag, required=True, help="final unstretched length [m]")
    p.add_argument("--duration", type=positive_flag, required=True, help="deployment time [s]")
    ocp_arguments(p, "profile.csv", "t, length, rate, acceleration, predicted librations and tensions")
    p.add_argument("--free-final-time", action="store_true", help="let the duration shrink to half of --duration")
    p.add_argument(
        "--flexible", action="store_true", help="then re-optimise on the flexible model, warm-started from the reduced optimum"
    )
    p = add(
        "optimize-transfer",
        optimize_transfer_command,
        "optimal law s(t) for a crawler's transfer along its tether (CasADi/IPOPT, rigid reduced model)",
    )
    p.add_argument("--crawler", type=integer_flag(2), required=True, help="the crawling body (1-based)")
    p.add_argument("--distance", type=float, required=True, help="distance to travel [m], towards the body above when positive")
    p.add_argument("--duration", type=positive_flag, required=True, help="transfer time [s]")
    ocp_arguments(p, "transfer.csv", "t, s, s_dot, s_ddot, predicted librations, tensions and drive force")
    p = add(
        "crosscheck", crosscheck_command, "design model vs bead truth model: frequencies side by side, one scenario's histories"
    )
    p.add_argument(
        "--beads",
        type=integer_flag(1),
        nargs="+",
        metavar="K",
        help="beads per tether (>= 1; several: the convergence in K, histories with the last; default: the file's [truth] beads, else 4)",
    )
    p.add_argument(
        "--duration", type=positive_flag, help="simulate the file's [initial] state (or theta_1 = 0.01) for S s in both"
    )
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.add_argument("--plot", type=figure_file, help="write a figure: frequency differences, librations of both models")
    p = add(
        "linearize",
        linearize_command,
        "Eq. (31) state-space model A, B, C, D with names, for MATLAB/Simulink (.mat) or numpy (.npz)",
    )
    p.add_argument("--inputs", nargs="+", help="keep only these inputs (default: every model input)")
    p.add_argument(
        "--out",
        required=True,
        type=output_file(".mat", ".npz"),
        help="model file: .mat (MATLAB, names as cell arrays) or .npz (numpy)",
    )
    p.add_argument(
        "--sensors",
        nargs="*",
        metavar="NAME",
        help="outputs: C and D of these sensors (e.g. tension_1_lower reel_length_1), or with no name the file's [[sensors]] "
        "(default: the full state, C = I)",
    )
    p = add(
        "observability",
        observability_command,
        "which modes a sensor set sees: the PBH measure |C v| / |v| and the Gramian output energy of every mode, its kind, the modes no sensor sees",
    )
    p.add_argument("--sensors", nargs="*", metavar="NAME", help="sensor names (default, or with no name: the file's [[sensors]])")
    p.add_argument("--horizon", type=positive_flag, help="horizon of the Gramian measure [s] (default: one orbit)")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p = add(
        "design",
        design_command,
        "LQR design on Eq. (31) and open vs closed loop in the nonlinear model (default: TECS with reels)",
    )
    p.add_argument("--inputs", nargs="+", help="input names (default: every reel tension and 3-axis thrust on the end bodies)")
    p.add_argument("--duration", type=positive_flag, help="simulated time [s] (default: two orbits)")
    p.add_argument("--out", type=output_folder, default="tethercontrol-design", help="folder for the plots")
    p.add_argument("--tension-floor", type=non_negative_flag, default=1.0, help="reel tension floor [N]")
    p.add_argument("--tension-ceiling", type=positive_flag, default=2000.0, help="reel tension ceiling [N]")
    p.add_argument("--thrust-limit", type=positive_flag, default=20.0, help="thrust limit per axis [N]")
    p.add_argument(
        "--actuator",
        type=actuator_flag,
        action="append",
        default=[],
        metavar="INPUT=BANDWIDTH[,KEY=VALUE...]",
        help="an input's actuator: its lag bandwidth [rad/s] and any of an [[actuators]] table's keys, e.g. "
        "tension_1=10,rate_limit=50 (repeatable): the design is checked against it and its run integrates it "
        "(default: the file's [[actuators]])",
    )
    p.add_argument(
        "--actuator-states",
        action="store_true",
        help="design on the model with the actuators' states (their forces fed back) instead of checking the design against them",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_sweep_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # The command line writes figures to files, never windows: a non-interactive backend, chosen before
    # matplotlib is first imported (importing the package itself leaves the backend alone).
    os.environ["MPLBACKEND"] = "Agg"
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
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
        print(f"error: {located(exc, args.file)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (EquilibriumError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
