"""The commands that analyse a system without simulating it: ``info``, ``equilibrium``, ``modes``
(with ``--sensitivity``), ``floquet``, ``linearize`` (with ``--sensors``) and ``observability``. Each
takes the parsed arguments, prints or writes its result and returns the exit status."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tethercontrol.analysis.equilibrium import equilibrium
from tethercontrol.analysis.linear import linearize
from tethercontrol.analysis.modal import modal_analysis
from tethercontrol.analysis.observation import observability
from tethercontrol.analysis.sensors import with_sensors
from tethercontrol.cli.arguments import EXIT_FAILED, chosen_sensors, distinct, read_system, reason
from tethercontrol.model.coordinates import Coordinates
from tethercontrol.model.plant import Model
from tethercontrol.system.inputs import input_names
from tethercontrol.system.validation import SystemDefinitionError

# floquet on the 21-body flexible chain (200 states) worked 300 s; TECS (30 states) takes seconds.
LARGE_FLOQUET_STATES = 60


def info_command(args: argparse.Namespace) -> int:
    system = read_system(args.file)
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
    for sensor in system.sensors:
        period = "continuous" if sensor.sample_period is None else f"{sensor.sample_period:g} s"
        noise = (
            f"noise {sensor.noise:g} {sensor.unit}"
            if sensor.noise_density is None
            else f"noise density {sensor.noise_density:g} {sensor.unit}/sqrt(Hz)"
        )
        extra = f", bias walk {sensor.bias_walk:g} {sensor.unit}/sqrt(s)" if sensor.bias_walk else ""
        extra += f", quantization {sensor.quantization:g} {sensor.unit}" if sensor.quantization else ""
        print(
            f"  sensor {sensor.name}: {noise}, bias {sensor.bias:g} {sensor.unit}{extra}, sample time {period}, latency {sensor.latency:g} s"
        )
    for a in system.actuators:
        print(f"  actuator on {a.input}: bandwidth {a.bandwidth:g} rad/s" + "".join(f", {text}" for text in a.limits()))
    if system.truth_beads:
        print("truth model: beads per tether " + ", ".join(str(k) for k in system.truth_beads))
    if system.perturbations.any:
        print("perturbations: " + perturbations_line(system))
    print("coordinates: " + ", ".join(coordinates.names))
    print("inputs: " + ", ".join(input_names(system)))
    return 0


def perturbations_line(system) -> str:
    """J2, the atmosphere and who feels drag, in one line for ``info``."""
    perturbations, orbit = system.perturbations, system.orbit
    parts = [f"J2 = {perturbations.j2:g}, i = {orbit.inclination:g} rad"] if perturbations.j2 else []
    air = perturbations.atmosphere
    if air is not None:
        turning = f"turning at {air.rotation_rate:g} rad/s" if air.rotating else "still"
        if air.is_table:
            origin = f" ({air.source})" if air.source else ""
            density = f"air from a table of {len(air.altitudes)} points{origin}, {air.altitudes[0]:g} to {air.altitudes[-1]:g} m"
        else:
            density = f"air {air.density:g} kg/m^3 at {air.altitude:g} m, scale height {air.scale_height:g} m"
        parts.append(f"{density}, {turning}")
        dragged = [f"body {i}" for i, b in enumerate(system.bodies, start=1) if b.drag_area > 0.0]
        dragged += [f"tether {j}" for j, t in enumerate(system.tethers, start=1) if t.diameter > 0.0]
        parts.append("drag on " + (", ".join(dragged) or "nothing"))
    return "; ".join(parts)


def equilibrium_command(args: argparse.Namespace) -> int:
    system = read_system(args.file)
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


def modes_command(args: argparse.Namespace) -> int:
    distinct(args.sensitivity, "--sensitivity")
    system = read_system(args.file)
    model = Model(system)
    eq = equilibrium(model)
    lin = linearize(model, eq, damped=args.damped)
    modes = modal_analysis(lin, lowest=args.lowest)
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
        raise SystemDefinitionError("--sensitivity", reason(exc)) from None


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


def floquet_command(args: argparse.Namespace) -> int:
    from tethercontrol.analysis.floquet import floquet
    from tethercontrol.analysis.periodic_results import PeriodicOrbitError

    try:
        system = read_system(args.file)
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


def linearize_command(args: argparse.Namespace) -> int:
    out = Path(args.out)
    distinct(args.inputs, "--inputs")
    system = read_system(args.file)
    sensors = None if args.sensors is None else chosen_sensors(args.sensors, system)
    model = Model(system)
    lin = linearize(model, equilibrium(model))
    if args.inputs:
        try:
            lin = lin.select_inputs(args.inputs)
        except KeyError as exc:
            raise SystemDefinitionError("--inputs", reason(exc)) from None
    if sensors is not None:
        lin = with_sensors(lin, sensors)
    lin.save(out)
    outputs = "" if sensors is None else f" ({', '.join(lin.output_names)})"
    print(
        f"wrote {out}: A ({lin.A.shape[0]}x{lin.A.shape[1]}), B, C, D for {len(lin.state_names)} states, "
        f"{len(lin.input_names)} inputs ({', '.join(lin.input_names)}), {len(lin.output_names)} outputs{outputs}; "
        "names in state_names, input_names, output_names"
    )
    return 0


def observability_command(args: argparse.Namespace) -> int:
    system = read_system(args.file)
    sensors = chosen_sensors(args.sensors, system)
    model = Model(system)
    result = observability(linearize(model, equilibrium(model)), sensors, horizon=args.horizon)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    print(
        f"{system.name}: which modes {', '.join(result.sensor_names)} see (PBH: |C v| / |v| per mode; gramian: "
        f"output energy over {result.horizon:.6g} s from unit amplitude; docs/sensors.md)"
    )
    print(result)
    unseen = [f"mode {m.index} ({m.kind}, tether {m.tether})" for m in result.unseen]
    print("not seen by any sensor: " + "; ".join(unseen) if unseen else "every mode is seen")
    return 0
