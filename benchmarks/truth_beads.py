"""One TECS orbit with the bead truth model (tethercontrol.truth) against the assumed-mode model.

Run: python benchmarks/truth_beads.py [--beads 20] [--orbits 1] [--initial fig3|equilibrium]
     [--damping ZETA] [--method adams|bdf] [--cache temp|user]

TECS (presets.tecs: Fig. 3's initial conditions by default) for ``--orbits`` orbits: the bead model
with ``--beads`` beads per tether (CVODES, compiled right-hand side) and ``tc.simulate`` from the
same initial state. Reported: wall time of the bead run cold (generating and compiling its C code,
``--cache temp`` points the cache at a fresh folder) and warm, CVODES steps and right-hand-side
evaluations, the highest axial frequency of the chain, the inertial energy and angular momentum
drift (relative to their values, and the energy drift in J against the energy of the motion relative
to the centre of mass), and the largest difference of theta_j, phi_j [rad] and stretch_j [m] from
the assumed-mode simulation.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.truth import simulate_beads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", type=int, default=20)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--initial", choices=("fig3", "equilibrium"), default="fig3")
    parser.add_argument("--damping", type=float, default=0.0, help="structural damping ratio (0.012: the paper's damped case)")
    parser.add_argument("--method", choices=("adams", "bdf"), default=None, help="default: bdf when damped, else adams")
    parser.add_argument("--cache", choices=("temp", "user"), default="temp")
    args = parser.parse_args()
    if args.cache == "temp":
        os.environ["TETHERCONTROL_CACHE"] = tempfile.mkdtemp(prefix="tc-beads-")
    system = tc.presets.tecs(args.damping, initial="fig3" if args.initial == "fig3" else None)
    duration = args.orbits * 2.0 * math.pi / system.orbit.mean_motion
    times = np.linspace(0.0, duration, 1001)
    model = tc.Model(system)
    design = tc.simulate(model, duration, t_eval=times, progress=False)
    walls = []
    for _ in range(2):  # cold (code generation and compilation included), then warm
        start = time.perf_counter()
        beads = simulate_beads(model, duration, beads=args.beads, t_eval=times, method=args.method)
        walls.append(time.perf_counter() - start)
    chain = beads.chain
    energy = beads["energy"]
    momentum = np.stack([beads[f"angular_momentum_{a}"] for a in "xyz"], axis=1)
    relative = beads.velocities - np.einsum("n,snk->sk", chain.masses, beads.velocities)[:, None, :] / chain.masses.sum()
    internal = 0.5 * np.einsum("n,snk->s", chain.masses, relative**2)
    method = args.method or ("bdf" if args.damping > 0 else "adams")
    print(
        f"TECS, {args.orbits:g} orbit(s) = {duration:.1f} s, {args.beads} beads per tether ({chain.n_nodes} nodes), "
        f"zeta {args.damping:g}, {method}"
    )
    print(
        f"  highest axial frequency {chain.highest_axial_rate():.1f} rad/s ({chain.highest_axial_rate() / system.orbit.mean_motion:.3g} Omega)"
    )
    print(
        f"  wall: cold {walls[0]:.1f} s, warm {walls[1]:.1f} s; steps {beads.stats['steps']}, rhs {beads.stats['residual_evaluations']}"
    )
    drift_e = np.max(np.abs(energy - energy[0]))
    drift_h = np.max(np.linalg.norm(momentum - momentum[0], axis=1)) / np.linalg.norm(momentum[0])
    print(
        f"  energy drift {drift_e / abs(energy[0]):.2e} relative ({drift_e:.3g} J; kinetic energy relative to the centre of mass up to {internal.max():.3g} J)"
    )
    print(f"  angular momentum drift {drift_h:.2e} relative")
    for j in range(1, system.n_tethers + 1):
        difference = {k: np.max(np.abs(beads[f"{k}_{j}"] - design[f"{k}_{j}"])) for k in ("theta", "phi", "stretch")}
        print(
            f"  tether {j}: max |d theta| {difference['theta']:.2e} rad, |d phi| {difference['phi']:.2e} rad, "
            f"|d stretch| {difference['stretch']:.3g} m (static {design[f'stretch_{j}'][0]:.3g} m)"
        )
    print(f"  slack events {len(beads.events)}, snap loads {len(beads.snap_loads)}")


if __name__ == "__main__":
    main()
