"""Sensors of their own period and latency in the sampled filters (``with_estimator``, ``with_ekf``): the
numbers of docs/sensors.md, "Sensor rates and latency".

Run: python benchmarks/sensor_rates.py [--duration 1500] [--seed 0]

Plant: the rigid reeled dumbbell of tests/test_lqg.py (``presets.retrieval_two_body`` without tether
modes: theta, phi, length), the sampled LQR on tension_1, thrust_2_y, thrust_2_z every 5 s. Sensors:
los_theta_1 and los_phi_1 (1e-4 rad), reel_length_1 (0.1 m).

1. The periodic filter's a-priori standard deviations at the phase-0 samples, sqrt(diag P[0]), for
   every sensor every 5 s; the reel length every 25 s; and that with the angles 1 and the length 2
   samples late.
2. The nonlinear loop from theta = phi = 0.05 rad (the EKF; the filter starts at the operating point)
   and from 0.02 and 0.005 rad (the linear filter), readings 0, 1 or 2 samples late or the reel length every
   25 s: rms estimation errors after 100 s, the filter modelling the latency and one built without it
   that is handed the same late readings; the run's wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import tethercontrol as tc

PERIOD = 5.0  # s
INPUTS = ["tension_1", "thrust_2_y", "thrust_2_z"]


def sensors(delay: int = 0, slow: int = 1) -> list:
    """The three sensors, each ``delay`` samples late, the reel length every ``slow`` samples."""
    return [
        tc.Sensor("los_theta_1", noise=1e-4, sample_period=PERIOD, latency=delay * PERIOD),
        tc.Sensor("los_phi_1", noise=1e-4, sample_period=PERIOD, latency=delay * PERIOD),
        tc.Sensor("reel_length_1", noise=0.1, sample_period=slow * PERIOD, latency=delay * PERIOD),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=1500.0)
    parser.add_argument("--seed", type=int, default=0)
    options = parser.parse_args()
    base = tc.presets.retrieval_two_body()
    system = dataclasses.replace(base, tethers=(dataclasses.replace(base.tethers[0], modes=tc.Modes(0, 0, 0)),))
    model = tc.Model(system)
    lin = tc.linearize(model)
    feedback = tc.controllers.lqr(lin, INPUTS, sample_time=PERIOD)

    print("1. sqrt(diag P[0]) of theta_1 [rad], phi_1 [rad], length_1 [m]:")
    late = sensors(1, 5)
    late[2] = dataclasses.replace(late[2], latency=2 * PERIOD)
    for name, chosen in (("every 5 s", sensors()), ("length every 25 s", sensors(slow=5)), ("and late 1, 1, 2", late)):
        design = tc.controllers.with_estimator(feedback, lin, chosen).design
        n = design.A_d.shape[0]
        sigma = np.sqrt(np.diag(design.P[:n, :n]))[:3]
        rho = np.abs(np.linalg.eigvals(design.error_matrix())).max()
        print(
            f"   {name:18s} {sigma[0]:.3g} {sigma[1]:.3g} {sigma[2]:.3g}  (hyper-period {design.filter.hyper_period}, error radius {rho:.4f})"
        )

    print(
        f"2. rms estimation error after 100 s (seed {options.seed}, {options.duration:g} s): theta_1, phi_1 [rad], length_1 [m]"
    )
    times = np.linspace(0.0, options.duration, int(options.duration / 15.0) + 1)[:-1]
    for wrap, start in (
        (tc.controllers.with_ekf, 0.05),
        (tc.controllers.with_estimator, 0.02),
        (tc.controllers.with_estimator, 0.005),
    ):
        for label, given, plain in (
            ("no latency", sensors(), sensors()),
            ("1 sample late", sensors(1), sensors()),
            ("2 samples late", sensors(2), sensors()),
            ("length every 25 s", sensors(slow=5), None),
        ):
            for aware in (True, False) if plain is not None and given[0].latency else (True,):
                controller = wrap(feedback, lin, given if aware else plain)
                controller.sensors = tuple(given)  # the simulator delivers the late readings either way
                clock = time.perf_counter()
                result = tc.simulate(
                    model, options.duration, {"theta_1": start, "phi_1": start}, controller=controller,
                    t_eval=times, progress=False, seed=options.seed,
                )  # fmt: skip
                wall = time.perf_counter() - clock
                kept = result.t >= 100.0
                how = "modelled" if aware else "ignored "
                head = f"   {wrap.__name__:14s} from {start:g} rad, {label:18s} {how}:"
                if not kept.any():
                    print(f"{head} {result.status}: {result.message}")
                    continue
                rms = [np.sqrt(np.mean(result[f"estimation_error_{k}"][kept] ** 2)) for k in ("theta_1", "phi_1", "length_1")]
                print(f"{head} {rms[0]:.3g} {rms[1]:.3g} {rms[2]:.3g}  ({result.status}, {wall:.1f} s)")


if __name__ == "__main__":
    main()
