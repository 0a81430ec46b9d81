"""MPC against saturated LQR under a tight tension window: TECS with reels and 1.2 % structural
damping, one orbit from the Fig. 3 initial conditions, tensions to stay in [350, 410] N.

Run: python examples/mpc_tecs.py [--out out/]
Writes mpc_tensions.png and mpc_librations.png; prints the tension ranges and MPC solve times.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from tethercontrol.analysis import plotting
from tethercontrol.cases import circular as scenarios
from tethercontrol.controllers.analysis import ClosedLoopComparison


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    lqr = scenarios.tecs_window("lqr")
    mpc = scenarios.tecs_window("mpc")
    low, high = scenarios.WINDOW
    for scenario in (lqr, mpc):
        result = scenario.result
        inside = (result.tension_min.min() >= low) and (result.tension.max() <= high)
        print(f"{scenario.name}: tension range {result.tension_min.min():.2f} .. {result.tension.max():.2f} N "
              f"(window {low:g} .. {high:g}: {'held' if inside else 'LEFT'})")  # fmt: skip
    times = np.array(mpc.controller.solve_times) * 1e3
    print(
        f"MPC: {times.size} solves, median {np.median(times):.1f} ms, max {times.max():.1f} ms; largest predicted slack {np.nanmax(mpc.controller.violations):.2e} N"
    )
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for scenario, style in ((lqr, "-"), (mpc, "-")):
        result = scenario.result
        ax.plot(result.t, result.tension.max(axis=(1, 2)), style, lw=0.8, label=f"{scenario.name} max")
        ax.plot(result.t, result.tension_min.min(axis=1), style, lw=0.8, label=f"{scenario.name} min")
    for bound in scenarios.WINDOW:
        ax.axhline(bound, color="k", lw=0.8, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tension over all tethers [N]")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.suptitle("Tension window [350, 410] N: saturated LQR vs MPC")
    fig.tight_layout()
    plotting.save(fig, args.out / "mpc_tensions.png")
    comparison = ClosedLoopComparison({"saturated LQR": lqr.result, "MPC": mpc.result})
    plotting.save(
        comparison.plot(["theta_1", "theta_3", "phi_1", "tension_1", "tension_3"], "MPC vs LQR"), args.out / "mpc_librations.png"
    )
    print(f"wrote {args.out}/mpc_tensions.png, mpc_librations.png")


if __name__ == "__main__":
    main()
