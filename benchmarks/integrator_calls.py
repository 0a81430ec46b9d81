"""The simulator's integrator calls now, side by side with how it made them before (issue 25).

Run: python benchmarks/integrator_calls.py [--segments 20] [--repeats 3] [--cases rest,libration,tecs]

Now (``sim/simulator.py``, ``sim/integration.py``): without a sampled controller a run is split into
integrator calls of ``chunk`` (400), 800, 1600, ... outputs (``_segment_boundaries``); IDAS solves its
Newton systems with LAPACK's dense LU; from ``newton_matrix.STRUCTURED_FROM`` coordinates on, IDAS's
Jacobian comes from the model's structured blocks (``sim/newton_matrix.py``). Before: every call held
``chunk`` outputs (a 4001-output run made ten calls, each building IDAS's integrator object, 0.1 s
for the 21-body probe's 300 unknowns, and its first Jacobians again), under CasADi's default sparse
LU, with the Jacobian by forward AD (300 directions). "Before" is obtained here by replacing the
boundaries with ``outputs[::chunk]``, dropping the linear-solver option and raising
``STRUCTURED_FROM`` out of reach, in the same process (its DAE is another compiled library).

Cases (warm cache, every run whole ``tc.simulate``, median of ``--repeats``):
* rest: the paper's 100 km probe segmented into ``--segments`` tethers, one orbit at its equilibrium;
* libration: the same from 0.02 rad in every segment's theta, with the steps per period of the
  fastest mode of the Eq. (31) model (what an implicit integrator is not bound to resolve);
* tecs: the README's TECS run, 17,000 s from the preset's initial conditions.
Reported: wall time, integrator calls, steps, Jacobian setups, the ratio, and the largest difference
of the two runs' libration angles [rad]. The integrator's outputs reach numpy through buffers in
both (``Integrator.run``).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.sim import integration, newton_matrix, simulator


def fixed_boundaries(outputs, duration, samples, chunk, breaks=(), unknowns=0):
    """The boundaries of fixed chunks: ``outputs[::chunk]`` (what the simulator did before)."""
    inner = [b for b in breaks if 0.0 < b < duration]
    base = samples if samples.size else outputs[::chunk]
    return np.unique(np.concatenate([base, [duration], inner]))


def timed(model: tc.Model, duration: float, initial, before: bool, repeats: int) -> tuple[float, tc.SimulationResult]:
    """Median wall time [s] of ``repeats`` runs and the last result; ``before``: fixed chunks,
    CasADi's default sparse LU and IDAS's Jacobian by forward AD, as the simulator had them."""
    original, setup, structured = simulator._segment_boundaries, integration.Integrator.__init__, newton_matrix.STRUCTURED_FROM

    def sparse_lu(self, *args, **kwargs):
        setup(self, *args, **kwargs)
        self.options.pop("linear_solver")

    if before:
        simulator._segment_boundaries, integration.Integrator.__init__ = fixed_boundaries, sparse_lu
        newton_matrix.STRUCTURED_FROM = 10**9
    try:
        seconds, result = [], None
        for _ in range(repeats):
            start = time.perf_counter()
            result = tc.simulate(model, duration, initial, progress=False)
            seconds.append(time.perf_counter() - start)
        return statistics.median(seconds), result
    finally:
        simulator._segment_boundaries, integration.Integrator.__init__ = original, setup
        newton_matrix.STRUCTURED_FROM = structured


def compare(label: str, model: tc.Model, duration: float, initial, repeats: int, fastest_period: float | None = None) -> None:
    for before in (True, False):  # compile and warm up both
        timed(model, min(duration, 10.0), initial, before, 1)
    rows = {name: timed(model, duration, initial, name == "before", repeats) for name in ("before", "now")}
    angles = [k for k, name in enumerate(model.state_names) if name.split("_")[0] in ("theta", "phi") and "dot" not in name]
    difference = np.abs(rows["before"][1].state[:, angles] - rows["now"][1].state[:, angles]).max()
    print(f"{label}:")
    for name, (seconds, result) in rows.items():
        s = result.stats
        steps = f"  steps {s['steps']:6d}"
        if fastest_period is not None:
            steps += f" ({s['steps'] / (duration / fastest_period):.3f} a period of the fastest mode)"
        print(
            f"  {name:<9} {seconds:7.2f} s  calls {s['integrator_calls']:3d}{steps}  Jacobian setups {s['jacobian_evaluations']:5d}"
        )
    print(f"  ratio before / now {rows['before'][0] / rows['now'][0]:.2f}; largest libration difference {difference:.1e} rad")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", default="rest,libration,tecs")
    args = parser.parse_args()
    cases = args.cases.split(",")
    if {"rest", "libration"} & set(cases):
        system = tc.presets.table2_two_body(1, segments=args.segments)
        model = tc.Model(system)
        orbit = 2.0 * math.pi / system.orbit.mean_motion
        name = f"{args.segments + 1}-body probe"
        if "rest" in cases:
            compare(f"{name}, one orbit at rest", model, orbit, None, args.repeats)
        if "libration" in cases:
            fastest = 2.0 * math.pi / np.abs(np.linalg.eigvals(tc.linearize(model).A)).max()
            at_rest = tc.equilibrium(model).q
            initial = {f"theta_{j}": at_rest[f"theta_{j}"] + 0.02 for j in range(1, args.segments + 1)}
            compare(f"{name}, one orbit from 0.02 rad", model, orbit, initial, args.repeats, fastest)
    if "tecs" in cases:
        compare("TECS, 17,000 s (the README's run)", tc.Model(tc.presets.tecs()), 17000.0, None, args.repeats)


if __name__ == "__main__":
    main()
