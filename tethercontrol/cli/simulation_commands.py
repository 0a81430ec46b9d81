"""The commands that simulate: ``simulate`` (the file's initial state in the full model),
``crosscheck`` (design model against the bead truth model) and ``design`` (``workflows.design_lqr``:
LQR on Eq. (31), open against closed loop). Each returns the exit status; a run that stops early is
written up to where it stopped and returns its status (slack 3, below surface 4)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from tethercontrol.cli.arguments import EXIT_FAILED, STOPPED_EARLY, distinct, read_system, reason
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.system import presets
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.validation import SystemDefinitionError


def simulate_command(args: argparse.Namespace) -> int:
    from tethercontrol.analysis import plotting
    from tethercontrol.dispatch import simulate
    from tethercontrol.sim.result import SimulationError

    system = read_system(args.file)
    duration = args.duration if args.duration is not None else system.simulation_duration
    if duration is None:
        raise SystemDefinitionError("simulation.duration", "not set in the file; pass --duration S")
    truth = {"truth": "beads", "beads": args.beads} if args.beads else {}
    if system.perturbations.any and not truth:
        print(
            "note: the design model applies the file's [perturbations] on its prescribed orbit (what they do to the "
            "orbit itself is left out); --beads K runs the bead truth model, whose orbit they perturb",
            file=sys.stderr,
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a stop (slack, surface) is reported below, in one line
            result = simulate(system, duration, progress=not args.no_progress, **truth)
    except InputError as exc:
        if exc.field == "beads":
            raise SystemDefinitionError("--beads", exc.reason) from None
        raise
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
    for snap in getattr(result, "snap_loads", []):
        print(
            f"snap load: tether {snap['tether']} segment {snap['segment']} slack at {snap['slack_at']:.6g} s, "
            f"taut at {snap['taut_at']:.6g} s, peak {snap['peak_tension']:.6g} N at {snap['peak_at']:.6g} s"
        )
    if args.out:
        result.save(args.out)
        print(f"wrote {args.out}")
    if args.plot:
        plotting.save(plotting.stationkeeping_figure(result), args.plot)
        print(f"wrote {args.plot}")
    return status


DEFAULT_CROSSCHECK_BEADS = 4  # beads per tether when neither --beads nor the file's [truth] beads (one count) say


def crosscheck_command(args: argparse.Namespace) -> int:
    from tethercontrol.analysis import plotting
    from tethercontrol.truth.crosscheck import crosscheck

    system = read_system(args.file)
    declared = set(system.truth_beads)
    beads = args.beads or ([declared.pop()] if len(declared) == 1 else [DEFAULT_CROSSCHECK_BEADS])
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
    head = "".join(f"{'K = ' + str(k):>23}" for k in counts) + (f"{'K -> inf':>14}" if len(counts) > 1 else "")
    print(f"{'kind':<24}{'tether':>6}{'design':>14}{head}")
    for pair in result.pairs:
        cells = "".join(
            f"{'-':>23}" if r is None else f" {r:>12.7f} ({d:+.1e})"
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
    from tethercontrol.truth.reeling import has_reels

    k = rerun_beads(system, duration)
    if k is not None and has_reels(system):
        print(
            f"note: the bead truth model goes through slack phases: tethercontrol simulate {path or ''} --beads {k} "
            f"--duration {duration:g}".replace("  ", " "),
            file=sys.stderr,
        )
    elif k is not None:
        print(
            f"note: the bead truth model goes through slack phases: tethercontrol crosscheck {path or ''} "
            f"--beads {k} --duration {duration:g}\n(both models), or the beads alone: tethercontrol simulate {path or ''} "
            f"--beads {k} --duration {duration:g}".replace("  ", " "),
            file=sys.stderr,
        )


def _design_inputs(system: TetheredSystem, model: Model) -> list[str]:
    """Every reel tension, and 3-axis thrust on both end bodies (unless held at the centre of mass)."""
    ends = [i for i in (1, system.n_bodies) if not math.isinf(system.bodies[i - 1].mass)]
    return [n for n in model.input_names if n.startswith("tension_")] + [f"thrust_{i}_{axis}" for i in ends for axis in "xyz"]


def _print_actuated_loop(design, orbital_rate: float) -> None:
    """The poles of a design on actuator states (lambda / Omega_c, damping ratio), by |Im lambda|."""
    poles = np.linalg.eigvals(design.closed_loop_matrix)
    poles = sorted(poles[poles.imag >= 0.0], key=lambda p: (abs(p.imag), p.real))
    actuated = ", ".join(f"{a.input} {a.bandwidth:g} rad/s" for a in design.actuators)
    print(f"\nLQR closed loop on the actuator states ({actuated}): {len(poles)} poles, largest real part "
          f"{max(p.real for p in poles) / orbital_rate:.4g} Omega")  # fmt: skip
    print(f"{'Re/Omega':>14} {'Im/Omega':>14} {'zeta':>9}")
    for p in poles:
        print(f"{p.real / orbital_rate:>14.6g} {p.imag / orbital_rate:>14.6g} {-p.real / abs(p) if abs(p) else 0.0:>9.4f}")


def design_command(args: argparse.Namespace) -> int:
    import warnings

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
    distinct(args.inputs, "--inputs")
    system = presets.tecs_reeled() if args.file is None else presets.resolve_system(args.file, field="file")
    model = Model(system)
    inputs = args.inputs or _design_inputs(system, model)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the actuator check is printed below
            # none given: the file's actuators
            study = design_lqr(model, inputs, limits, actuators=args.actuator or None, actuator_states=args.actuator_states)
    except (KeyError, controllers.NotStabilizableError) as exc:
        raise SystemDefinitionError("--inputs", reason(exc)) from None
    except InputError as exc:
        if exc.field.startswith("actuators") and args.actuator:
            raise SystemDefinitionError("--actuator", exc.reason) from None
        if exc.field == "actuator_states":
            raise SystemDefinitionError("--actuator-states", exc.reason + " (give --actuator INPUT=BANDWIDTH)") from None
        raise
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
    if design.actuated is None:
        print("\nLQR closed loop:")
        print(design.closed_loop_modes())
    else:
        _print_actuated_loop(design, lin.orbital_rate)
    if study.actuator_check is not None:
        print(
            "\nactuators (the LQR run integrates their lags): "
            + ", ".join(
                f"{a.input} {a.bandwidth:g} rad/s" + (f" ({', '.join(a.limits())})" if a.limits() else "")
                for a in study.actuator_check.actuators
            )
        )
        print(study.actuator_check.summary())
    duration = args.duration or 2.0 * 2.0 * math.pi / lin.orbital_rate
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a run that goes slack is reported below
        times = np.linspace(0.0, duration, 2001)
        study = study.run(duration, keep_failed=True, progress=not args.no_progress, t_eval=times)
    comparison = study.comparison
    runs = study.runs
    print(("\n" + comparison.modes_table() if comparison.mode_pairs() else "") + "\n\n" + comparison.figures_table())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plotting.save(comparison.plot(title=f"{system.name}: librations, open loop vs LQR"), out / "librations.png")
    plotting.save(runs[CLOSED_LOOP].plot([[name] for name in design.lin.input_names], "LQR inputs [N]"), out / "inputs.png")
    plotting.save(plotting.tension_figure(runs[CLOSED_LOOP]), out / "tensions.png")
    print(f"wrote {out}/librations.png, inputs.png, tensions.png")
    return 0
