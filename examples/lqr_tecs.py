"""TECS stationkeeping from the Fig. 3 initial conditions: open loop vs LQR on the reel tensions vs
LQR on the tensions plus 3-axis thrusters on both end platforms, in the nonlinear model.

Run: python examples/lqr_tecs.py [--out out/]
Prints the open- and closed-loop modal tables and the key figures; writes lqr_librations.png,
lqr_stretch_tension.png and lqr_effort.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting
from tethercontrol.cases import circular as scenarios
from tethercontrol.controllers.analysis import ClosedLoopComparison


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    tensions = scenarios.SCENARIOS["tecs_lqr_tensions"]()
    full = scenarios.SCENARIOS["tecs_lqr_tensions_thrusters"]()
    duration = full.result.t[-1]
    open_loop = tc.simulate(tc.presets.tecs(), duration, t_eval=full.result.t, progress=False)
    runs = {"open loop (fixed lengths)": open_loop, "LQR: tensions": tensions.result, "LQR: tensions + thrusters": full.result}
    for scenario in (tensions, full):
        design = scenario.controller.design
        print(f"\n{scenario.name}: inputs {', '.join(design.lin.input_names)}")
        if design.unreachable:
            print(
                "  unreachable by these inputs: "
                + ", ".join(f"mode {m.index} ({m.kind}, tether {m.tether})" for m in design.unreachable)
            )
        print(ClosedLoopComparison({}, design.modes, design.closed_loop_modes()).modes_table())
    comparison = ClosedLoopComparison(runs)
    print("\nkey figures (settling: last time |angle| > 10 % of its initial value) [s, N, N^2 s]:")
    print(comparison.figures_table())
    plotting.save(comparison.plot(title="TECS librations: open loop vs LQR"), args.out / "lqr_librations.png")
    plotting.save(
        comparison.plot(["xi_1_1", "xi_2_1", "xi_3_1", "length_1", "length_2", "length_3"], "stretches and lengths"),
        args.out / "lqr_stretch_tension.png",
    )
    effort = ClosedLoopComparison({label: r for label, r in runs.items() if label.startswith("LQR")})
    plotting.save(
        effort.plot(["tension_1", "tension_2", "tension_3", "thrust_1_x", "thrust_1_y", "thrust_4_z"], "control effort [N]"),
        args.out / "lqr_effort.png",
    )
    print(f"\nwrote {args.out}/lqr_*.png; max |thrust| {np.abs(full.result.inputs[:, 3:]).max():.2f} N")


if __name__ == "__main__":
    main()
