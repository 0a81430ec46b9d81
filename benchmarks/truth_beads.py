"""One TECS orbit with the bead truth model (tethercontrol.truth): Verlet against CVODES, and both against the assumed-mode model.

Run: python benchmarks/truth_beads.py [--beads 20] [--orbits 1] [--initial fig3|equilibrium]
     [--damping ZETA] [--methods verlet verlet-casadi adams bdf] [--cache temp|user]

TECS (presets.tecs: Fig. 3's initial conditions by default) for ``--orbits`` orbits: the bead model
with ``--beads`` beads per tether, by each of ``--methods`` in the same run (default: verlet and
adams undamped, bdf damped), and ``tc.simulate`` from the same initial state. ``verlet`` integrates
the unperturbed chain through the hand-written C kernel (``truth/chain_kernel.py``);
``verlet-casadi`` takes the route before it, the same steps through CasADi's generated code of the
right-hand side (and its interpreted tensions and energy). Reported per method:
wall time cold (generating and compiling its C code, ``--cache temp`` points the cache at a fresh
folder) and warm, steps and right-hand-side evaluations, the steps against the fewest the stability
limit allows (duration omega_max / 2, h = 2 / omega_max), the inertial energy and angular momentum
drift, and the largest difference of theta_j, phi_j [rad] and stretch_j [m] from the assumed-mode
simulation; then the warm wall-time ratio and the largest differences between the methods.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.truth import integration as bead_integration
from tethercontrol.truth import simulate as bead_simulation
from tethercontrol.truth import simulate_beads


def run_beads(model, duration, beads, times, method):
    if method != "verlet-casadi":
        return simulate_beads(model, duration, beads=beads, t_eval=times, method=method)
    kernel = bead_simulation.chain_kernel
    for module in (bead_simulation, bead_integration):  # the kernel off: CasADi's code, as before it
        module.chain_kernel = lambda nodes: None
    try:
        return simulate_beads(model, duration, beads=beads, t_eval=times, method="verlet")
    finally:
        for module in (bead_simulation, bead_integration):
            module.chain_kernel = kernel


def report(system, chain, beads, design, walls: list[float], method: str, duration: float) -> None:
    energy = beads["energy"]
    momentum = np.stack([beads[f"angular_momentum_{a}"] for a in "xyz"], axis=1)
    relative = beads.velocities - np.einsum("n,snk->sk", chain.masses, beads.velocities)[:, None, :] / chain.masses.sum()
    internal = 0.5 * np.einsum("n,snk->s", chain.masses, relative**2)
    fewest = duration * chain.highest_axial_rate() / 2.0
    print(
        f"  {method}: wall cold {walls[0]:.2f} s, warm {walls[1]:.2f} s; steps {beads.stats['steps']} "
        f"({beads.stats['steps'] / fewest:.2f} x the stability limit's {fewest:.0f}), rhs {beads.stats['residual_evaluations']}"
    )
    drift_e = np.max(np.abs(energy - energy[0]))
    drift_h = np.max(np.linalg.norm(momentum - momentum[0], axis=1)) / np.linalg.norm(momentum[0])
    print(
        f"    energy drift {drift_e / abs(energy[0]):.2e} relative ({drift_e:.3g} J; kinetic energy relative to the centre of mass up to {internal.max():.3g} J)"
    )
    print(f"    angular momentum drift {drift_h:.2e} relative")
    for j in range(1, system.n_tethers + 1):
        difference = {k: np.max(np.abs(beads[f"{k}_{j}"] - design[f"{k}_{j}"])) for k in ("theta", "phi", "stretch")}
        print(
            f"    tether {j} vs the design model: max |d theta| {difference['theta']:.2e} rad, |d phi| {difference['phi']:.2e} rad, "
            f"|d stretch| {difference['stretch']:.3g} m (static {design[f'stretch_{j}'][0]:.3g} m)"
        )
    print(f"    slack events {len(beads.events)}, snap loads {len(beads.snap_loads)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", type=int, default=20)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--initial", choices=("fig3", "equilibrium"), default="fig3")
    parser.add_argument("--damping", type=float, default=0.0, help="structural damping ratio (0.012: the paper's damped case)")
    parser.add_argument("--methods", nargs="+", choices=("verlet", "verlet-casadi", "adams", "bdf"), default=None)
    parser.add_argument("--cache", choices=("temp", "user"), default="temp")
    args = parser.parse_args()
    if args.cache == "temp":
        os.environ["TETHERCONTROL_CACHE"] = tempfile.mkdtemp(prefix="tc-beads-")
    system = tc.presets.tecs(args.damping, initial="fig3" if args.initial == "fig3" else None)
    duration = args.orbits * 2.0 * math.pi / system.orbit.mean_motion
    times = np.linspace(0.0, duration, 1001)
    model = tc.Model(system)
    design = tc.simulate(model, duration, t_eval=times, progress=False)
    methods = args.methods or (["bdf"] if args.damping > 0 else ["verlet", "adams"])
    runs, warm = {}, {}
    for method in methods:
        walls = []
        for _ in range(2):  # cold (code generation and compilation included), then warm
            start = time.perf_counter()
            runs[method] = run_beads(model, duration, args.beads, times, method)
            walls.append(time.perf_counter() - start)
        warm[method] = walls
    chain = runs[methods[0]].chain
    print(
        f"TECS, {args.orbits:g} orbit(s) = {duration:.1f} s, {args.beads} beads per tether ({chain.n_nodes} nodes), zeta {args.damping:g}"
    )
    rate = chain.highest_axial_rate()
    print(f"  highest axial frequency {rate:.1f} rad/s ({rate / system.orbit.mean_motion:.3g} Omega)")
    for method in methods:
        report(system, chain, runs[method], design, warm[method], method, duration)
    first = methods[0]
    for other in methods[1:]:
        a, b = runs[first], runs[other]
        print(
            f"  {other} / {first} warm wall time: {warm[other][1] / warm[first][1]:.1f}; largest |{first} - {other}|: "
            f"librations {np.max(np.abs(a.q - b.q)):.2e} rad, stretch {np.max(np.abs(a.stretch - b.stretch)):.2e} m"
        )


if __name__ == "__main__":
    main()
