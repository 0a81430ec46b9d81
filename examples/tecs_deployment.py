"""Figs. 4-5: TECS with tether 2 deployed from 1 km to 10 km in 5,600 s by Eq. (32), then
stationkeeping, from the paper's second set of initial conditions.

Run: python examples/tecs_deployment.py [--out out/] [--orbits 18]
Writes fig4_deployment.png (length, rate, Hamiltonian, librations over 18 orbits) and
fig5_vibration.png (stretches and tether 2's transverse oscillation over 2.5 orbits).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--orbits", type=float, default=18.0, help="length of the libration run [orbits]")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    system = tc.presets.tecs_deployment()
    model = tc.Model(system)
    period = 2 * math.pi / system.orbit.mean_motion
    duration = args.orbits * period
    long_run = tc.simulate(model, duration, t_eval=np.linspace(0.0, duration, 20001))
    plotting.save(
        plotting.deployment_figure(long_run, 2, "Fig. 4: TECS deployment of tether 2 (Eq. 32)"), args.out / "fig4_deployment.png"
    )
    short = 2.5 * period
    vib = tc.simulate(model, short, t_eval=np.linspace(0.0, short, 14001))
    plotting.save(
        plotting.vibration_figure(vib, 2, "Fig. 5: longitudinal and transverse oscillations"), args.out / "fig5_vibration.png"
    )

    during = long_run.t <= 5600.0
    after = long_run.t > 5600.0
    h = long_run.hamiltonian
    print(f"wall {long_run.stats['wall_time']:.2f} s for {args.orbits:g} orbits ({long_run.stats['steps']} steps)")
    print(f"peak deployment rate {np.gradient(long_run.lengths[:, 1], long_run.t).max():.4f} m/s (Eq. 32: {2 * 9000 / 5600:.4f})")
    print(
        f"Hamiltonian: change during deployment {h[during][-1] - h[0]:.4e} J, max |H - H(5600 s)| after {np.abs(h[after] - h[during][-1]).max():.3e} J"
    )
    for name in ("theta_1", "theta_2", "theta_3"):
        series = np.degrees(long_run[name])
        print(f"{name}: max |deg| during deployment {np.abs(series[during]).max():.3f}, after {np.abs(series[after]).max():.3f}")
    print(
        f"min tension [N]: {long_run.tension_min.min(axis=0).round(2)}; station mass at the end {float(model.masses(long_run.q[-1], long_run.t[-1])[1]):.1f} kg"
    )


if __name__ == "__main__":
    main()
