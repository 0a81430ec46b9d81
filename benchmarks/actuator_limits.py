"""The numbers of docs/sensors.md, "Acceleration limits, latencies and impulse bits", printed.

Run: PYTHONPATH=. python benchmarks/actuator_limits.py   (about 10 s)
Cases as in tests/test_actuator_limits.py: the rigid dumbbell of tests/test_floquet.py (1000 kg and
200 kg on 5 km, orbit radius 4.2e7 m), and the retrieval system's rigid 20 km tether for the
linear check. Printed: the step through an acceleration (and rate) limit against its closed form,
the Pade latency at which the retrieval LQR's check turns unstable, the sampled LQR with a latency of
three samples against the discrete delayed loop (at two amplitudes), and the impulse bit's running
impulse error and firing counts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

import tethercontrol as tc
from tethercontrol.system.actuator_declarations import RATE_LOOP

SEMI_MAJOR_AXIS = 4.2e7  # m, as tests/test_floquet.py


def dumbbell() -> tc.Model:
    orbit = tc.Orbit(radius=SEMI_MAJOR_AXIS)
    return tc.Model(tc.chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, orbit, tc.Modes(0, 0, 0), name="dumbbell"))


class Held(tc.SampledController):
    """``values(t)`` [N] on ``inputs`` every ``sample_time`` s, each issued value kept."""

    def __init__(self, inputs, values, sample_time):
        self.input_names, self.values, self.sample_time, self.issued = tuple(inputs), values, sample_time, []

    def compute(self, t, x):
        u = np.atleast_1d(np.asarray(self.values(t, x), float))
        self.issued.append(u.copy())
        return u


def step(model: tc.Model) -> None:
    acceleration, rate, omega = 1e-5, 1e-3, 0.02
    k, times = RATE_LOOP * omega, np.linspace(0.0, 400.0, 401)
    command = Held(["thrust_2_y"], lambda t, x: 0.5, 1e4)
    actuator = tc.Actuator("thrust_2_y", omega, rate_limit=rate, acceleration_limit=acceleration)
    run = tc.simulate(model, 400.0, None, command, t_eval=times, progress=False, actuators=[actuator])
    t1 = (rate - acceleration / k) / acceleration
    after = np.clip(run.t - t1, 0.0, None)
    ramp = acceleration * t1**2 / 2 + rate * after - acceleration / k**2 * -np.expm1(-k * after)
    closed = np.where(run.t <= t1, acceleration * run.t**2 / 2, ramp)
    print(
        f"step, A = 1e-5 N/s^2, R = 1e-3 N/s: parabola-then-ramp closed form to {np.abs(run['thrust_2_y'] - closed).max():.2g} N"
    )
    free = tc.Actuator("thrust_2_y", omega, acceleration_limit=1.0)
    run = tc.simulate(
        model, 400.0, None, Held(["thrust_2_y"], lambda t, x: 0.5, 1e4), t_eval=times, progress=False, actuators=[free]
    )
    F, G = np.array([[0.0, 1.0], [-k * omega, -k]]), np.array([0.0, k * omega])
    linear = [np.linalg.solve(F, (scipy.linalg.expm(F * t) - np.eye(2)) @ G * 0.5)[0] for t in times]
    print(f"step, A never reached: the second-order element's response to {np.abs(run['thrust_2_y'] - linear).max():.2g} N")


def pade_threshold() -> None:
    base = tc.presets.retrieval_two_body()
    system = dataclasses.replace(base, tethers=(dataclasses.replace(base.tethers[0], modes=tc.Modes(0, 0, 0)),))
    lin = tc.linearize(tc.Model(system))
    design = tc.controllers.lqr(lin, ["tension_1", "thrust_2_y", "thrust_2_z"]).design
    fastest = float(np.abs(np.linalg.eigvals(design.lin.A - design.lin.B @ design.K)).max())
    low, high = 0.0, 2.0
    for _ in range(40):
        middle = (low + high) / 2
        check = design.actuator_check([tc.Actuator("tension_1", 100.0 * fastest, latency=middle / fastest)])
        low, high = (middle, high) if check.stable else (low, middle)
    print(f"retrieval LQR (fastest pole {fastest:.3g} 1/s): unstable from |lambda| L = {low:.3f} (L = {low / fastest:.3g} s)")


def latency(model: tc.Model) -> None:
    lin = tc.linearize(model)
    inputs, period, stages, omega, duration = ["thrust_2_y", "thrust_2_z"], 500.0, 3, 0.05, 40000.0
    lqr = tc.controllers.lqr(lin, inputs, sample_time=period, weights=dict.fromkeys(inputs, 1e8))
    n, columns, lag = lin.A.shape[0], [lin.input_names.index(name) for name in inputs], np.diag([omega, omega])
    block = np.block([[lin.A, lin.B[:, columns], np.zeros((n, 2))], [np.zeros((2, n)), -lag, lag], [np.zeros((2, n + 4))]])
    transition = scipy.linalg.expm(block * period)
    phi, gamma = transition[: n + 2, : n + 2], transition[: n + 2, n + 2 :]
    samples = np.arange(0.0, duration, period)
    for amplitude in (1.0, 0.1):
        start = {"theta_1": amplitude * 1e-3, "phi_1": amplitude * 5e-4}
        options = {"t_eval": np.arange(0.0, duration + 1.0, period / 5), "progress": False, "rtol": 1e-10, "atol": 1e-12}
        runs = {}
        for delay in (stages * period, 0.0):
            controller = Held(inputs, lambda t, x: lqr.compute(t, x), period)
            actuators = [tc.Actuator(name, omega, latency=delay) for name in inputs]
            runs[delay] = tc.simulate(model, duration, start, controller, actuators=actuators, **options)
        z, queue, predicted = np.concatenate([runs[0.0].state[0] - lin.state, np.zeros(2)]), [np.zeros(2)] * stages, []
        for _ in samples:
            predicted.append(z[:n].copy())
            command = -lqr.design.K @ z[:n]
            z = phi @ z + gamma @ queue[-1]
            queue = [command, *queue[:-1]]
        predicted = np.array(predicted)
        delayed, direct = (runs[d].state[np.isin(runs[d].t, samples)] - lin.state for d in (stages * period, 0.0))
        peaks = np.abs(predicted[:, :2]).max(axis=0)
        error = np.abs(delayed[:, :2] - predicted[:, :2]).max(axis=0) / peaks
        effect = np.abs(delayed[:, :2] - direct[:, :2]).max(axis=0) / peaks
        print(
            f"latency 3 T, start x{amplitude:g}: theta, phi off the discrete delayed loop by {error[0]:.2g}, {error[1]:.2g} "
            f"of their peaks; the latency's own effect {effect[0]:.2g}, {effect[1]:.2g}"
        )


def impulse_bit(model: tc.Model) -> None:
    bit, period = 0.01, 10.0
    times = np.arange(0.0, 1000.0, period) + period / 2
    actuator = tc.Actuator("thrust_2_y", 10.0, impulse_bit=bit)
    controller = Held(["thrust_2_y"], lambda t, x: 3.7e-3 * np.sin(t / 50.0), period)
    run = tc.simulate(model, 1000.0, None, controller, t_eval=times, progress=False, actuators=[actuator])
    given = run["command_thrust_2_y"][1:] * period
    commanded = np.concatenate(controller.issued) * period
    pulses = np.round(given / bit)
    error = np.abs(np.cumsum(given) - np.cumsum(commanded)).max() / bit
    print(
        f"impulse bit: running impulse within {error:.3f} b; {np.count_nonzero(pulses)} of 100 periods fire, up to {np.abs(pulses).max():g} bits"
    )
    steady = Held(["thrust_2_y"], lambda t, x: 0.3 * bit / period, period)
    run = tc.simulate(model, 1000.0, None, steady, t_eval=times, progress=False, actuators=[actuator])
    print(
        f"impulse bit: a steady 0.3 b / T fires {np.round(run['command_thrust_2_y'][1:] * period / bit).sum():g} bits in 100 periods"
    )


if __name__ == "__main__":
    model = dumbbell()
    step(model)
    pade_threshold()
    latency(model)
    impulse_bit(model)
