"""Integrator restarts that keep their step size, side by side with restarts from IDAS's own first step.

Run: python benchmarks/restart_step.py [--segments 20]
The simulator restarts IDAS at every output chunk (400 outputs by default), controller sample and
length-law breakpoint; where nothing jumps (an output chunk's end) it starts from the step size the previous call ended with
(``sim/simulator.py``, ``Integrator.step``). The alternative, every call ramping up from IDAS's tiny
first step again, is obtained here by forgetting the step before each call. Case: the paper's 100 km
probe segmented into ``--segments`` tethers, one orbit from rest at its equilibrium (nothing moves, so
the step sequence is the integrator's alone), warm cache; whole ``tc.simulate`` wall time, steps and
Jacobian setups, and the trajectories' largest difference.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.sim import integration


def run(model: tc.Model, duration: float, keep_step: bool) -> tuple[float, tc.SimulationResult]:
    original = integration.Integrator.run

    def forgetting(self, *args, **kwargs):
        self.step = None
        return original(self, *args, **kwargs)

    if not keep_step:
        integration.Integrator.run = forgetting
    try:
        start = time.perf_counter()
        result = tc.simulate(model, duration, progress=False)
        return time.perf_counter() - start, result
    finally:
        integration.Integrator.run = original


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=20)
    args = parser.parse_args()
    system = tc.presets.table2_two_body(1, segments=args.segments)
    model = tc.Model(system)
    tc.simulate(model, 10.0, progress=False)  # compile once
    orbit = 2.0 * math.pi / system.orbit.mean_motion
    rows = {label: run(model, orbit, keep) for label, keep in (("step kept", True), ("step forgotten", False))}
    for label, (seconds, result) in rows.items():
        s = result.stats
        print(
            f"{label:<15} {seconds:6.2f} s  steps {s['steps']:5d}  Jacobian setups {s['jacobian_evaluations']:5d}  calls {s['integrator_calls']}"
        )
    kept, forgotten = rows["step kept"], rows["step forgotten"]
    print(
        f"ratio forgotten / kept: {forgotten[0] / kept[0]:.2f}; largest |x| difference {np.abs(kept[1].state - forgotten[1].state).max():.2e}"
    )


if __name__ == "__main__":
    main()
