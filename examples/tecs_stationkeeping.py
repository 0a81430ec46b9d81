"""Fig. 3: TECS stationkeeping for 17,000 s from the paper's initial conditions, without and with
1.2 % structural damping.

Run: python examples/tecs_stationkeeping.py [--out out/]
Writes fig3a_undamped.png, fig3b_damped.png and tensions; prints the amplitudes that
docs/validation.md compares with the paper's figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting


def amplitudes(result: tc.SimulationResult, names: list[str], window: slice) -> str:
    return ", ".join(f"{n} {np.ptp(result[n][window]) / 2:.4g}" for n in names)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--duration", type=float, default=17000.0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    times = np.linspace(0.0, args.duration, 8501)
    for label, ratio in (("a_undamped", 0.0), ("b_damped", 0.012)):
        system = tc.presets.tecs(ratio)
        result = tc.simulate(system, args.duration, t_eval=times)
        plotting.save(
            plotting.stationkeeping_figure(result, f"Fig. 3{label[0]}: TECS, zeta = {100 * ratio:.1f} %"),
            args.out / f"fig3{label}.png",
        )
        plotting.save(plotting.tension_figure(result), args.out / f"fig3{label}_tension.png")
        first, last = slice(0, 500), slice(-500, None)  # first and last 1,000 s
        print(f"zeta = {ratio}: wall {result.stats['wall_time']:.2f} s, steps {result.stats['steps']}")
        print(
            "  half peak-to-peak, first 1000 s: " + amplitudes(result, ["xi_1_1", "xi_2_1", "xi_3_1", "eta_1_1", "nu_3_1"], first)
        )
        print(
            "  half peak-to-peak, last 1000 s:  " + amplitudes(result, ["xi_1_1", "xi_2_1", "xi_3_1", "eta_1_1", "nu_3_1"], last)
        )
        print(
            "  libration max |deg|: "
            + ", ".join(
                f"{n} {np.degrees(np.abs(result[n]).max()):.3f}"
                for n in ["theta_1", "theta_2", "theta_3", "phi_1", "phi_2", "phi_3"]
            )
        )
        print(f"  min tension [N]: {result.tension_min.min(axis=0).round(2)}")


if __name__ == "__main__":
    main()
