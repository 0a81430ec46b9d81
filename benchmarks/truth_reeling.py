"""A prescribed deployment on the bead truth model beside the assumed-mode model, over bead counts.

Run: python benchmarks/truth_reeling.py [--beads 4,8,16] [--final 3000] [--deployer lower|upper]

The case of tests/test_truth_reeling.py: 5000 kg and 500 kg on 1 km of 5 g/m tether (EA 5 kN),
paid out (or in) to ``--final`` m by Eq. (32) in 3000 s, then 500 s more, from the stationkeeping
equilibrium; 251 outputs. Reported: the design model's wall time, and per bead count the bead
model's wall time (warm: each count is run twice, the first compiles), Verlet steps, births and
absorptions (beads out at the start and end), the largest theta_1 gap to the design model [rad]
and the drift of the chain's angular momentum about the Earth's centre (relative).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.system.profiles import PaperEq32
from tethercontrol.truth import simulate_beads

DURATION = 3500.0


def system(final_length: float, deployer: str) -> tc.TetheredSystem:
    base = tc.chain([5000.0, 500.0], [1000.0], 5e-3, 5e3, tc.Orbit(radius=7000e3))
    profile = PaperEq32(final_length=final_length, duration=3000.0)
    tether = dataclasses.replace(base.tethers[0], length_control="prescribed", profile=profile, deployer=deployer)
    return dataclasses.replace(base, tethers=(tether,))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", default="4,8,16")
    parser.add_argument("--final", type=float, default=3000.0)
    parser.add_argument("--deployer", choices=("lower", "upper"), default="lower")
    args = parser.parse_args()
    reeled = system(args.final, args.deployer)
    times = np.linspace(0.0, DURATION, 251)
    start = time.perf_counter()
    design = tc.simulate(reeled, DURATION, t_eval=times, progress=False)
    print(f"design model: {time.perf_counter() - start:.2f} s, largest |theta_1| {np.max(np.abs(design['theta_1'])):.4f} rad")
    print(f"{'K':>4} {'wall [s]':>9} {'steps':>9} {'beads out':>10} {'theta_1 gap [rad]':>18} {'L drift':>9}")
    for beads in (int(k) for k in args.beads.split(",")):
        simulate_beads(reeled, DURATION, beads, t_eval=times[:3])  # compiles
        start = time.perf_counter()
        run = simulate_beads(reeled, DURATION, beads, t_eval=times)
        wall = time.perf_counter() - start
        momentum = run["angular_momentum_z"]
        out = run["beads_out_1"]
        gap = np.max(np.abs(run["theta_1"] - design["theta_1"]))
        drift = (momentum.max() - momentum.min()) / abs(momentum[0])
        print(
            f"{beads:>4} {wall:>9.2f} {run.stats['steps']:>9} {f'{out[0]:.0f} -> {out[-1]:.0f}':>10} {gap:>18.2e} {drift:>9.2e}"
        )


if __name__ == "__main__":
    main()
