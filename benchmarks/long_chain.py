"""A segmented tether's orbit at rest as the chain grows: its first run (an empty cache, compile
included) and a warm one, and the growth exponent of the warm run with the number of bodies.

Run: python benchmarks/long_chain.py [--bodies 21,41,81] [--orbits 1]
Case: the paper's 100 km probe (Table 2, first case) segmented into N - 1 tethers, started at its
equilibrium, one orbit, 4001 outputs (issue 25). Each N runs in a fresh Python process with a fresh
cache folder: "first" is that process's whole wall time up to the end of its first ``tc.simulate``
(import, model, equilibrium, code generation and compilation of every library included); "warm" is a
second ``tc.simulate`` of the same model in the same process. Reported beside each: IDAS's steps,
Jacobian setups and integrator calls, and which form the DAE took (SX expanded up to
``integration.EXPANDED_UP_TO`` coordinates, MX above; the structured Newton matrix from
``newton_matrix.STRUCTURED_FROM``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

CHILD = """
import json, math, sys, time
start = time.perf_counter()
import tethercontrol as tc
from tethercontrol.sim import integration, newton_matrix
bodies, orbits = int(sys.argv[1]), float(sys.argv[2])
system = tc.presets.table2_two_body(1, segments=bodies - 1)
model = tc.Model(system)
duration = orbits * 2.0 * math.pi / system.orbit.mean_motion
first = tc.simulate(model, duration, progress=False)
first_seconds = time.perf_counter() - start
begin = time.perf_counter()
warm = tc.simulate(model, duration, progress=False)
print(json.dumps({
    "first": first_seconds, "warm": time.perf_counter() - begin, "stats": warm.stats, "n_q": model.n_q,
    "form": "SX" if model.n_q <= integration.EXPANDED_UP_TO else "MX",
    "structured": model.n_q >= newton_matrix.STRUCTURED_FROM,
}))
"""


def measure(bodies: int, orbits: float) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        environment = dict(os.environ, TETHERCONTROL_CACHE=cache)
        run = subprocess.run(
            [sys.executable, "-c", CHILD, str(bodies), str(orbits)], capture_output=True, text=True, env=environment
        )
    if run.returncode != 0:
        raise SystemExit(f"{bodies} bodies failed:\n{run.stderr[-2000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bodies", default="21,41,81")
    parser.add_argument("--orbits", type=float, default=1.0)
    args = parser.parse_args()
    rows = {}
    for bodies in (int(b) for b in args.bodies.split(",")):
        begin = time.perf_counter()
        rows[bodies] = row = measure(bodies, args.orbits)
        s = row["stats"]
        print(
            f"{bodies:4d} bodies ({row['n_q']} coordinates, {row['form']}"
            f"{', structured Newton matrix' if row['structured'] else ''}): first {row['first']:6.1f} s, "
            f"warm {row['warm']:6.2f} s (steps {s['steps']}, setups {s['jacobian_evaluations']}, calls {s['integrator_calls']}); "
            f"process {time.perf_counter() - begin:.0f} s",
            flush=True,
        )
    sizes = sorted(rows)
    for small, large in zip(sizes[:-1], sizes[1:], strict=True):
        exponent = math.log(rows[large]["warm"] / rows[small]["warm"]) / math.log(large / small)
        print(f"warm growth {small} -> {large} bodies: N^{exponent:.2f}")


if __name__ == "__main__":
    main()
