"""The cost of the extended Kalman filter (``tc.controllers.with_ekf``) in the nonlinear loop: TECS
(``tc.presets.tecs()``, 15 coordinates, 30 states) for one orbit with a sampled LQR on the end bodies'
thrusters at 1 Hz, fed by the EKF from noisy readings, against the same LQR fed the true state.

Run: python benchmarks/ekf.py [--orbits 1.0] [--period 1.0] [--tolerance 1e-8] [--repeats 1] [--part transition|loop|both]

Part "transition" (seconds): the EKF's transition matrix over one hold beside its alternatives, from
0.05 rad in theta_1 and phi_1: the flow's sensitivities at the EKF's tolerance (what it uses), the
exponential of the Jacobian at the estimate, and forward differences of the flow (step 1e-6 in the
scaled state); cost (median of 20, differences once) and error against the flow at 1e-12.

Part "loop" (minutes):

Sensors: every body's relative position (5 cm), every tether's tensions at both ends (0.1 N) and
chord angles (1e-4 rad): with the undamped preset every mode must be seen (``with_ekf`` refuses a
set that misses one). Both runs start from the Fig. 3 initial conditions of the preset; the EKF
starts at the equilibrium. Each is run once untimed first (compilation: the simulator's DAE and,
above ``flowmap.COMPILE_ABOVE``, the flow's Jacobians, both cached on disk), then timed (best of
``--repeats``). Reported: wall times and their ratio (the issue's target: at most 3x), the EKF's
share of it (its update calls, timed), the flow's integrator steps per sample, and the largest
libration estimation error over the run's second half.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg

import tethercontrol as tc
from tethercontrol.analysis.flowmap import FlowMap
from tethercontrol.analysis.linear import state_jacobians
from tethercontrol.analysis.sensors import sensor_names
from tethercontrol.cases.circular import END_THRUSTERS
from tethercontrol.controllers.extended_kalman import DEFAULT_TOLERANCE


def sensors(model: tc.Model, period: float) -> list[tc.Sensor]:
    names = sensor_names(model)
    noise = {"position": 0.05, "tension": 0.1, "los": 1e-4}  # m, N, rad
    kind = {name: name.split("_")[0] for name in names}  # positions, tensions, chord angles (no accelerometers)
    return [tc.Sensor(name, noise=noise[kind[name]], sample_period=period) for name in names if kind[name] in noise]


class Timed:
    """Wraps a controller's ``update`` to add up its wall time."""

    def __init__(self, controller):
        self.controller, self.seconds, self.calls = controller, 0.0, 0
        original = controller.update

        def update(t, y):
            begin = time.perf_counter()
            try:
                return original(t, y)
            finally:
                self.seconds += time.perf_counter() - begin
                self.calls += 1

        controller.update = update


def best_run(model, duration, controller, repeats, timer=None):
    """(best wall time [s], its result) of ``repeats`` timed runs after one short untimed one
    (``timer``, if given, is reset after it)."""
    tc.simulate(model, min(duration, 10 * controller.sample_time), controller=controller, progress=False)
    if timer is not None:
        timer.seconds, timer.calls = 0.0, 0
    best, result = np.inf, None
    for _ in range(repeats):
        begin = time.perf_counter()
        result = tc.simulate(model, duration, controller=controller, progress=False, t_eval=np.linspace(0, duration, 201))
        best = min(best, time.perf_counter() - begin)
    return best, result


def median_ms(work, repeats: int = 20) -> tuple[float, object]:
    work()
    times, out = [], None
    for _ in range(repeats):
        begin = time.perf_counter()
        out = work()
        times.append(time.perf_counter() - begin)
    return 1e3 * float(np.median(times)), out


def transition(model: tc.Model, lin, period: float, tolerance: float) -> None:
    u = np.array(lin.equilibrium.inputs, float)
    x = lin.state.copy()
    x[[model.coordinate_names.index("theta_1"), model.coordinate_names.index("phi_1")]] += 0.05
    reference_flow = FlowMap(model, u, 0.0, 1e-12)
    _, s, _ = reference_flow.sensitivities(reference_flow.to_scaled(x), span=reference_flow.rate * period, held=u)
    reference = reference_flow.sensitivity_to_si(s)
    flow = FlowMap(model, u, 0.0, tolerance)
    y, span = flow.to_scaled(x), flow.rate * period

    def sensitivities():
        return flow.sensitivity_to_si(flow.sensitivities(y, span=span, held=u)[1])

    def local():
        return scipy.linalg.expm(np.array(state_jacobians(model, x, u, 0.0, 0.0)[0]) * period)

    def differences():
        base = flow.states(y, np.array([span]))[-1]
        columns = [(flow.states(y + 1e-6 * e, np.array([span]))[-1] - base) / 1e-6 for e in np.eye(y.size)]
        return flow.sensitivity_to_si(np.array(columns).T)

    print(f"Transition matrix over {period:g} s from 0.05 rad (TECS, {x.size} states): cost, error against the flow at 1e-12")
    for label, work, repeats in (
        (f"flow sensitivities, tolerance {tolerance:g}", sensitivities, 20),
        ("expm(A(x) T), A the Jacobian at x", local, 20),
        ("forward differences of the flow", differences, 1),
    ):
        ms, phi = median_ms(work, repeats)
        print(f"  {label:42s} {ms:8.2f} ms  {np.abs(phi - reference).max() / np.abs(reference).max():.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orbits", type=float, default=1.0, help="simulated orbits (default 1)")
    parser.add_argument("--period", type=float, default=1.0, help="sample period [s] (default 1)")
    parser.add_argument("--tolerance", type=float, default=None, help="the EKF flow's tolerance (default with_ekf's)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--part", choices=("transition", "loop", "both"), default="both")
    args = parser.parse_args()

    model = tc.Model(tc.presets.tecs())
    lin = tc.linearize(model)
    if args.part != "loop":
        transition(model, lin, args.period, args.tolerance or DEFAULT_TOLERANCE)
    if args.part == "transition":
        return
    duration = args.orbits * 2.0 * np.pi / lin.orbital_rate
    state_feedback = tc.controllers.lqr(lin, END_THRUSTERS, sample_time=args.period)
    options = {} if args.tolerance is None else {"tolerance": args.tolerance}
    begin = time.perf_counter()
    ekf = tc.controllers.with_ekf(state_feedback, lin, sensors(model, args.period), **options)
    built = time.perf_counter() - begin
    print(f"TECS, {args.orbits:g} orbit ({duration:.0f} s), LQR on {len(END_THRUSTERS)} thrusters every {args.period:g} s")
    print(f"  with_ekf built in {built:.2f} s ({len(ekf.sensors)} sensors, tolerance {ekf.design.tolerance:g})")

    full, full_result = best_run(model, duration, state_feedback, args.repeats)
    print(f"  full state:  {full:8.2f} s ({full_result.status})")
    timer = Timed(ekf)
    estimated, result = best_run(model, duration, ekf, args.repeats, timer)
    print(f"  through EKF: {estimated:8.2f} s ({result.status}); ratio {estimated / full:.2f}x (target <= 3x)")
    print(
        f"  EKF updates in the timed runs: {timer.seconds / args.repeats:.2f} s a run, "
        f"{1e3 * timer.seconds / timer.calls:.2f} ms each of {timer.calls // args.repeats}; "
        f"flow steps in the last sample: {ekf._flow.last_steps}"
    )
    half = result.t >= 0.5 * duration
    angles = [name for name in lin.state_names if name.split("_")[0] in ("theta", "phi") and not name.endswith("_dot")]
    error = max(np.abs(result[f"estimation_error_{name}"][half]).max() for name in angles)
    peak = max(np.abs(result[name]).max() for name in angles)
    print(f"  largest libration estimation error over the second half: {error:.2e} rad (largest libration {peak:.2e} rad)")


if __name__ == "__main__":
    main()
