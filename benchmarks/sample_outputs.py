"""A run's per-sample outputs in one compiled call, side by side with the routes it replaces.

Run: python benchmarks/sample_outputs.py [--duration 17000] [--repeats 5]
Case: the README's run, TECS for 17,000 s from the Fig. 3 initial conditions (4,001 outputs), warm
cache. Three ways to evaluate the Hamiltonian, lengths, stretches, strain tensions and body positions
at every output:

* ``per quantity``: one interpreted (MX) map per quantity, as the result was built before
  ``model/sample_outputs.py`` (``model.hamiltonian.map(n)``, ``model.lengths.map(n)``, ...);
* ``one call, interpreted``: the same expressions in one SX Function (the route below
  ``COMPILED_FROM`` samples);
* ``one call, compiled``: that Function compiled to C once per structure (the route from
  ``COMPILED_FROM`` on).

Then the whole ``tc.simulate`` with the compiled route and with it switched off (the threshold
raised), where the result and the two guards (slack tension, surface) evaluate interpreted. Medians
of ``--repeats``; ratios against the compiled route.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.model.sample_outputs import sample_outputs
from tethercontrol.sim import recording


def per_quantity(model: tc.Model, t: np.ndarray, q: np.ndarray, v: np.ndarray) -> list[np.ndarray]:
    count = len(t)
    return [
        np.array(model.hamiltonian.map(count)(q.T, v.T, t)),
        np.array(model.lengths.map(count)(q.T, t)),
        np.array(model.stretches.map(count)(q.T)),
        np.array(model.tension.map(count)(q.T, t)),
        np.array(model.body_positions.map(count)(q.T, t)),
    ]


def median_time(work, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def simulate_time(model: tc.Model, duration: float, compiled_from: int, repeats: int) -> float:
    saved = recording.COMPILED_FROM
    recording.COMPILED_FROM = compiled_from
    try:
        return median_time(lambda: tc.simulate(model, duration, progress=False), repeats)
    finally:
        recording.COMPILED_FROM = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=17000.0, help="simulated time [s] (default 17000)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats, median reported (default 5)")
    args = parser.parse_args()

    model = tc.Model(tc.presets.tecs())
    run = tc.simulate(model, args.duration, progress=False)  # warm: compiled libraries built or loaded
    t, q, v = run.t, run.q, run.qdot
    sample_outputs(model, t, q, v, compiled_form=True)
    sample_outputs(model, t, q, v, compiled_form=False)
    print(f"TECS, {args.duration:g} s, {len(t)} outputs; medians of {args.repeats}")

    routes = {
        "per quantity (before)": lambda: per_quantity(model, t, q, v),
        "one call, interpreted": lambda: sample_outputs(model, t, q, v, compiled_form=False),
        "one call, compiled": lambda: sample_outputs(model, t, q, v, compiled_form=True),
    }
    timed = {name: median_time(work, args.repeats) for name, work in routes.items()}
    fastest = timed["one call, compiled"]
    for name, seconds in timed.items():
        print(f"  outputs, {name:24s} {seconds * 1e3:8.1f} ms  ({seconds / fastest:5.1f}x the compiled call)")

    interpreted = simulate_time(model, args.duration, 10**9, args.repeats)
    compiled = simulate_time(model, args.duration, recording.COMPILED_FROM, args.repeats)
    print(f"  tc.simulate, outputs interpreted       {interpreted:8.3f} s")
    print(
        f"  tc.simulate, outputs compiled          {compiled:8.3f} s  (ratio interpreted / compiled {interpreted / compiled:.2f})"
    )


if __name__ == "__main__":
    main()
