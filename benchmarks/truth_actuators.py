"""Actuators on the bead truth model: a command schedule through no actuators, rate-limited lags
and acceleration-limited (second-order) elements, side by side in one run.

Run: python benchmarks/truth_actuators.py [--beads 4] [--repeats 3]

The case of tests/test_truth_actuators.py: the soft dumbbell (1000 and 500 kg on 2 km of 1 g/m, EA
1 kN, R = 7000 km) from theta_1 = 0.03, phi_1 = 0.01, a 1200 s schedule on thrust_2_y and
thrust_2_z held every 10 s, outputs every 5 s. Reported per set: the best wall time of the bead run
(warm), its ratio to the run without actuators, the integrator calls (the cuts where a clip
engages or lets go add some) and the time ``ActuatorLaws.plan`` takes per held interval, timed on
its own for the commands the run received.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.truth.actuator_law import ActuatorLaws

SETS = {
    "none": (),
    "lags": (tc.Actuator("thrust_2_y", 0.2, rate_limit=0.05, latency=5.0), tc.Actuator("thrust_2_z", 0.2, impulse_bit=1e-3)),
    "second order": (
        tc.Actuator("thrust_2_y", 0.2, rate_limit=0.05, acceleration_limit=0.004, latency=5.0),
        tc.Actuator("thrust_2_z", 0.2, acceleration_limit=1e-4, impulse_bit=1e-3),
    ),
}


class Schedule(tc.SampledController):
    """Commands of time alone (as tests/test_truth_actuators.py's)."""

    input_names = ("thrust_2_y", "thrust_2_z")
    sample_time = 10.0

    def compute(self, t, x):
        return np.array([0.4 * math.sin(2.0 * math.pi * t / 700.0) + (0.3 if t >= 400.0 else 0.0), 0.02 * math.cos(t / 90.0)])


def plan_cost(run, actuators, names) -> float:
    """Seconds per held interval of ``ActuatorLaws.plan`` over the commands ``run`` received."""
    if not actuators:
        return 0.0
    lags = ActuatorLaws(actuators, names, np.zeros(len(names)))
    commands = np.zeros((len(run.t), len(names)))
    for a in actuators:
        commands[:, names.index(a.input)] = run[f"command_{a.input}"]
    start = time.perf_counter()
    for t_a, t_b, command in zip(run.t[:-1], run.t[1:], commands[:-1], strict=True):
        lags.plan(float(t_a), float(t_b), command)
        lags.advance(float(t_b))
    return (time.perf_counter() - start) / (len(run.t) - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    system = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, tc.Orbit(radius=7000e3))
    times = np.linspace(0.0, 1200.0, 241)
    options = {"initial": {"theta_1": 0.03, "phi_1": 0.01}, "controller": Schedule(), "t_eval": times}
    print(f"{'actuators':>13} {'wall [s]':>9} {'ratio':>6} {'calls':>6} {'plan [ms/interval]':>19}")
    base = None
    for label, actuators in SETS.items():
        tc.simulate(system, 1200.0, truth="beads", beads=args.beads, actuators=actuators, **options)  # compiles
        walls = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            run = tc.simulate(system, 1200.0, truth="beads", beads=args.beads, actuators=actuators, **options)
            walls.append(time.perf_counter() - start)
        wall = min(walls)
        base = base or wall
        cost = plan_cost(run, actuators, run.input_names)
        print(f"{label:>13} {wall:9.2f} {wall / base:6.2f} {run.stats['integrator_calls']:6d} {1e3 * cost:19.2f}")


if __name__ == "__main__":
    main()
