"""TECS on elliptic orbits: periodic solution, Floquet multipliers, and what the tether vibration does.

For e = 0.01 and 0.05 (same semi-major axis as the paper's circular orbit, perigee at t = 0), the
periodic solution through the stationkeeping equilibrium of the flexible TECS (one mode per
direction, 15 coordinates) and of the same chain with rigid tethers (modes all 0) are computed and
analysed. Each multiplier is printed with its kind, |mu| - 1 and its frequency ratio modulo 1
(arg(mu) / 2 pi), beside the circular orbit's Eq. (31) value modulo 1, and the librations'
amplitudes and the forced stretch and tension variation are compared.

Run: python examples/floquet_tecs.py [--eccentricities 0.01 0.05]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.analysis.periodic import with_eccentricity


def on_orbit(system: tc.TetheredSystem, eccentricity: float) -> tc.TetheredSystem:
    return dataclasses.replace(system, orbit=with_eccentricity(system.orbit, eccentricity))


def rigid(system: tc.TetheredSystem) -> tc.TetheredSystem:
    tethers = tuple(dataclasses.replace(t, modes=tc.Modes(0, 0, 0)) for t in system.tethers)
    return dataclasses.replace(system, tethers=tethers, name=f"{system.name} (rigid tethers)")


def circular_ratios(system: tc.TetheredSystem) -> dict[str, list[float]]:
    """Eq. (31) frequency ratios |Im lambda| / Omega by mode kind, at e = 0."""
    ratios: dict[str, list[float]] = {}
    for mode in tc.modal_analysis(tc.linearize(tc.Model(system))):
        ratios.setdefault(mode.kind, []).append(mode.frequency_ratio)
    return ratios


def report(system: tc.TetheredSystem, eccentricity: float) -> tc.FloquetResult:
    model = tc.Model(on_orbit(system, eccentricity))
    start = time.perf_counter()
    orbit = tc.periodic_orbit(model)
    elapsed = time.perf_counter() - start
    result = tc.floquet(orbit)
    print(f"\n{system.name}, e = {eccentricity}: periodic solution and monodromy in {elapsed:.1f} s "
          f"({len(orbit.branch.points) - 1} continuation steps), residual {orbit.residual:.1e}")  # fmt: skip
    print(f"stable: {result.stable}, max |mu| - 1 = {result.max_modulus - 1.0:.3e}")
    reference = circular_ratios(system)
    print(f"{'kind':<26} {'tether':>6} {'|mu| - 1':>11} {'arg(mu)/2pi':>12}  e = 0 ratios mod 1")
    for m in result.multipliers:
        if m.value.imag < 0:
            continue  # one of each conjugate pair
        ratio = math.atan2(m.value.imag, m.value.real) / (2.0 * math.pi) % 1.0
        known = ", ".join(f"{r:.4f}->{r % 1.0:.4f}" for r in reference.get(m.kind or "", []))
        print(f"{m.kind or '-':<26} {m.tether or 0:>6} {m.modulus - 1.0:>+11.2e} {ratio:>12.6f}  {known}")
    print("libration amplitude [rad]: " + ", ".join(f"{k} {v:.6f}" for k, v in result.libration_amplitude.items()))
    t, states = orbit.trajectory(721)
    if any(tt.modes.longitudinal for tt in model.system.tethers):
        stretch = np.array(model.stretches.map(len(t))(states[:, : model.n_q].T)).T
        tension = np.array(model.tension.map(len(t))(states[:, : model.n_q].T, t)).reshape(model.system.n_tethers, len(t), -1)
        for j in range(model.system.n_tethers):
            print(f"tether {j + 1}: stretch {stretch[:, j].min():.4f} .. {stretch[:, j].max():.4f} m, "
                  f"tension at s = 0 {tension[j, :, 0].min():.3f} .. {tension[j, :, 0].max():.3f} N")  # fmt: skip
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eccentricities", type=float, nargs="+", default=[0.01, 0.05])
    args = parser.parse_args()
    flexible = tc.presets.tecs(initial=None)
    for e in args.eccentricities:
        report(flexible, e)
        report(rigid(flexible), e)


if __name__ == "__main__":
    main()
