"""Monodromy over one orbit: the variational equations of ``tethercontrol.analysis.flowmap`` against CasADi's
forward-sensitivity integrator, the accuracy of the multipliers against the integrator tolerance,
and the periodic LQR against the circular orbit's constant gain.

Run: python benchmarks/floquet.py [--tecs] [--casadi-timeout 900]

Part 1 (flexible two-body tether, 5 DOF, e = 0.05; with --tecs also TECS, 15 DOF): one orbit with
the full monodromy, side by side in the same run:
  * flowmap: CVODES Adams/functional iteration on [y; S] with the exact residual Jacobian (compiled
    above flowmap.COMPILE_ABOVE instructions), at tolerance 1e-14 (sensitivities 1e-15);
  * casadi: CVODES (BDF/Newton, its default) on the explicit ODE model.state_derivative, with the
    monodromy as the Jacobian of the integrator's output (CasADi's forward sensitivities), at the
    same tolerance; it runs in a subprocess that is stopped after --casadi-timeout seconds.
  Reported: wall time, the ratio, and max ||mu| - 1| (undamped: 0 exactly) of each.
Part 2: max ||mu| - 1| and steps against the tolerance of the flowmap integration.
Part 3 (rigid dumbbell, a = 42,000 km, e = 0.1 and 0.3, thrust on body 2 along Y_c and Z_c, 60 holds per orbit): the
closed-loop multipliers of the periodic gain and of the constant discrete LQR gain designed on the
circular orbit's Eq. (31) model with the same weights and hold, both on the elliptic orbit's
transition matrices; and the periodic design's time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import subprocess
import sys
import time

import casadi as ca
import numpy as np

import tethercontrol as tc
from tethercontrol.analysis.flowmap import FlowMap
from tethercontrol.analysis.periodic import with_eccentricity


def flexible(e: float) -> tc.TetheredSystem:
    return tc.chain([1.0e3, 400.0], [5.0e3], 5.0e-3, 5.0e4, with_eccentricity(tc.Orbit(radius=7.2e6), e), name="flexible")


def tecs(e: float) -> tc.TetheredSystem:
    base = tc.presets.tecs(initial=None)
    return dataclasses.replace(base, orbit=with_eccentricity(base.orbit, e))


SYSTEMS = {"flexible": flexible, "tecs": tecs}


def start_state(name: str) -> np.ndarray:
    """x(0) of the periodic solution at e = 0.05 (undamped: its multipliers lie on the unit circle,
    so their drift off it measures the integration error)."""
    return tc.periodic_orbit(SYSTEMS[name](0.05)).state


def casadi_monodromy(name: str, tolerance: float) -> dict:
    """CasADi's forward sensitivities of the explicit ODE (run in a subprocess by part 1)."""
    model = tc.Model(SYSTEMS[name](0.05))
    n, count = model.system.orbit.mean_motion, model.n_q
    x, tau = ca.MX.sym("x", 2 * count), ca.MX.sym("tau")
    derivative = model.state_derivative(ca.vertcat(x[:count], n * x[count:]), np.zeros(model.n_u), tau / n, 0.0)
    ode = {"x": x, "t": tau, "ode": ca.vertcat(derivative[:count] / n, derivative[count:] / n**2)}
    options = {"abstol": tolerance, "reltol": tolerance, "max_num_steps": 10**7}
    integrator = ca.integrator("casadi_flow", "cvodes", ode, 0.0, 2.0 * math.pi, options)
    x0 = ca.MX.sym("x0", 2 * count)
    jacobian = ca.Function("monodromy", [x0], [ca.jacobian(integrator(x0=x0)["xf"], x0)])
    y0 = start_state(name) * np.concatenate([np.ones(count), np.full(count, 1.0 / n)])
    begin = time.perf_counter()
    monodromy = np.array(jacobian(y0))
    seconds = time.perf_counter() - begin
    return {"seconds": seconds, "drift": float(np.abs(np.abs(np.linalg.eigvals(monodromy)) - 1.0).max())}


def flowmap_monodromy(name: str, tolerance: float) -> dict:
    model = tc.Model(SYSTEMS[name](0.05))
    flow = FlowMap(model, np.zeros(model.n_u), 0.0, tolerance)
    y0 = flow.to_scaled(start_state(name))
    flow.sensitivities(y0, directions=np.zeros((len(y0), 1)))  # compile (if it does) outside the timing
    begin = time.perf_counter()
    _, monodromy, _ = flow.sensitivities(y0)
    seconds = time.perf_counter() - begin
    steps = flow.last_steps
    drift = float(np.abs(np.abs(np.linalg.eigvals(monodromy)) - 1.0).max())
    return {"seconds": seconds, "drift": drift, "steps": int(steps)}


def part1(names: list[str], timeout: float) -> None:
    print("Part 1: one orbit with the monodromy (tolerance 1e-14) from the periodic solution at e = 0.05")
    for name in names:
        ours = flowmap_monodromy(name, 1e-14)
        command = [sys.executable, __file__, "--casadi-only", name]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=True)
            theirs = json.loads(done.stdout.strip().splitlines()[-1])
            ratio = f"{theirs['seconds'] / ours['seconds']:.1f}x"
            text = f"casadi fsens {theirs['seconds']:.1f} s (max ||mu|-1| {theirs['drift']:.1e})"
        except subprocess.TimeoutExpired:
            ratio = f"> {timeout / ours['seconds']:.0f}x"
            text = f"casadi fsens did not finish in {timeout:.0f} s"
        print(
            f"  {name}: flowmap {ours['seconds']:.1f} s (max ||mu|-1| {ours['drift']:.1e}, {ours['steps']} steps); {text}; ratio {ratio}"
        )


def part2(names: list[str]) -> None:
    print("Part 2: multiplier drift off the unit circle against the flowmap tolerance (sensitivities 10x tighter)")
    for name in names:
        for tolerance in (1e-12, 1e-13, 1e-14):
            r = flowmap_monodromy(name, tolerance)
            print(f"  {name}: tolerance {tolerance:.0e}: {r['seconds']:.1f} s, {r['steps']} steps, max ||mu|-1| {r['drift']:.1e}")


def part3() -> None:
    print("Part 3: periodic vs constant gain, rigid dumbbell, thrust_2_y/z, 60 holds per orbit (input weight x1, x1e4)")
    inputs = ["thrust_2_y", "thrust_2_z"]
    radius = 4.2e7  # m (semi-major axis): the perigee stays above the Earth up to e = 0.84
    for e in (0.1, 0.3):
        system = tc.chain(
            [1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, tc.Orbit(semi_major_axis=radius, eccentricity=e), tc.Modes(0, 0, 0)
        )
        orbit = tc.periodic_orbit(system)
        circular = tc.linearize(tc.Model(dataclasses.replace(system, orbit=tc.Orbit(radius=radius))))
        print(f"  e = {e}: open loop max |mu| {np.abs(np.linalg.eigvals(orbit.monodromy)).max():.6f}")
        for factor in (1.0, 1.0e4):
            weights = dict.fromkeys(inputs, factor)  # R = factor / (1 N)^2
            begin = time.perf_counter()
            design = tc.controllers.periodic_lqr(orbit, inputs, weights=weights, samples=60).design
            seconds = time.perf_counter() - begin
            constant = tc.controllers.lqr(circular, inputs, weights=weights, sample_time=design.sample_time).design
            product = np.eye(4)
            for a, b in zip(design.transitions, design.input_transitions, strict=True):
                product = (a - b @ constant.K) @ product
            print(f"    R x{factor:g}: periodic gain max |mu| {np.abs(design.multipliers).max():.3e} "
                  f"({seconds:.2f} s); constant gain {np.abs(np.linalg.eigvals(product)).max():.3e}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tecs", action="store_true", help="also TECS (minutes)")
    parser.add_argument("--casadi-timeout", type=float, default=900.0)
    parser.add_argument("--casadi-only", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.casadi_only:
        print(json.dumps(casadi_monodromy(args.casadi_only, 1e-14)))
        return
    names = ["flexible", "tecs"] if args.tecs else ["flexible"]
    part1(names, args.casadi_timeout)
    part2(names)
    part3()


if __name__ == "__main__":
    main()
