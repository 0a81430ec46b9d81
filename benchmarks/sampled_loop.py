"""A sampled loop's cost per sample: the DAE's library with IDAS's Jacobian blocks (``jacF``), side by
side with the library without them, in one process (issue 25).

Run: python benchmarks/sampled_loop.py [--duration 600] [--period 1.0] [--repeats 3]

A sampled controller restarts IDAS at every sample, and every restart builds an integrator object.
Without a ``jacF`` in the DAE's library, CasADi makes IDAS's Jacobian by colouring the forward
derivative of the DAE at each set-up (``SundialsInterface::init``), and evaluates it by forward
directions; with it (``sim/jacobian_blocks.py``, outside the structured route) it loads the
library's blocks, one forward derivative per column. "Before" is ``integration.JACOBIAN_BLOCKS``
False (the DAE is then another compiled library, compiled once here, untimed).

Case: TECS (``tc.presets.tecs()``, 15 coordinates) under a sampled LQR on the end bodies'
thrusters every ``--period`` s, from 0.02 rad in theta_1 and phi_1, for ``--duration`` s, outputs at
the samples (warm cache, whole ``tc.simulate``, median of ``--repeats``). Reported: wall time, cost
per sample, IDAS's steps and Jacobian set-ups, the ratio, and the largest state difference.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.cases.circular import END_THRUSTERS
from tethercontrol.sim import integration


def timed(model, controller, duration: float, period: float, blocks: bool, repeats: int) -> tuple[float, tc.SimulationResult]:
    """Median wall time [s] of ``repeats`` runs and the last result, with or without ``jacF``."""
    integration.JACOBIAN_BLOCKS = blocks
    try:
        initial, times = {"theta_1": 0.02, "phi_1": 0.02}, np.arange(0.0, duration + 0.5 * period, period)
        tc.simulate(model, 10.0 * period, initial, controller=controller, progress=False)  # compile, untimed
        seconds = []
        for _ in range(repeats):
            start = time.perf_counter()
            result = tc.simulate(model, duration, initial, controller=controller, t_eval=times, progress=False)
            seconds.append(time.perf_counter() - start)
        return statistics.median(seconds), result
    finally:
        integration.JACOBIAN_BLOCKS = True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--period", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    model = tc.Model(tc.presets.tecs())
    controller = tc.controllers.lqr(tc.linearize(model), list(END_THRUSTERS), sample_time=args.period)
    samples = args.duration / args.period
    rows = {}
    for label, blocks in (("without jacF", False), ("with jacF", True)):
        seconds, result = timed(model, controller, args.duration, args.period, blocks, args.repeats)
        rows[label] = (seconds, result)
        s = result.stats
        print(
            f"{label:<13} {seconds:6.2f} s  {1e3 * seconds / samples:6.2f} ms a sample  steps {s['steps']:6d}  "
            f"Jacobian set-ups {s['jacobian_evaluations']:6d}"
        )
    (before, old), (now, new) = rows["without jacF"], rows["with jacF"]
    gap = np.abs(old.state - new.state).max() / np.abs(old.state).max()
    print(f"ratio without / with: {before / now:.2f}; largest state difference {gap:.1e} of the largest state")


if __name__ == "__main__":
    main()
