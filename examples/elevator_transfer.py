"""TECS's elevator transfer: body 3 from 1 km above the station to 1 km below the upper platform
(8 km in 5,600 s), then one orbit at rest, every run in the full flexible model:

(a) constant speed with smooth start and stop (560 s half-cosine ramps), from the equilibrium;
(b) the optimal law s(t) (CasADi/IPOPT on the rigid reduced model; residual libration at arrival),
    from the equilibrium;
(c) transfer_lqr (the drive force and the reel of tether 1) holding the librations on (a), from
    0.02 rad in-plane librations of every tether, beside (a) open loop from the same start;
(d) (a) again in the bead truth model (K = 4, 4, 14 beads per tether: tether 3 shrinks to 1 km),
    its largest libration gap to (a) during the transfer and after it (docs/truth-model.md,
    "Crawlers").

Run: python examples/elevator_transfer.py [--out out/]
Writes elevator_transfer.png (librations, s, drive force, tensions), coriolis_tilt.png (the chain's
tilt during (a) against the quasi-static estimate -I'/(3 Omega I)) and prints the residual librations.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting
from tethercontrol.cases.circular import SCENARIOS, TRANSFER_BODY, TRANSFER_LAW, optimal_tecs_transfer, transfer_replay
from tethercontrol.sim.tilt import chain_tilt, quasi_static_tilt

PANELS = ["theta_1", "theta_2", "theta_3", "crawler_3", "drive_3", "tension_below_3"]


def residual(run: tc.SimulationResult) -> float:
    """The largest |theta_j|, |phi_j| [rad] over the last half orbit."""
    late = run.t >= run.t[-1] - np.pi / run.system.orbit.mean_motion
    return max(float(np.abs(run[f"{a}_{j}"][late]).max()) for a in ("theta", "phi") for j in (1, 2, 3))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    solution = optimal_tecs_transfer()
    print(f"OCP: {solution.status}, {solution.iterations} iterations, {solution.solve_time:.1f} s")
    runs = {
        "(a) constant speed": transfer_replay(TRANSFER_LAW),
        "(b) optimal": transfer_replay(solution.profile()),
        "(a) from 0.02 rad": SCENARIOS["tecs_transfer_open_loop"]().result,
        "(c) LQR from 0.02 rad": SCENARIOS["tecs_transfer_lqr"]().result,
    }
    nominal = runs["(a) constant speed"]
    beads = tc.simulate(nominal.system, nominal.t[-1], t_eval=nominal.t, truth="beads", beads=(4, 4, 14))
    during = nominal.t <= TRANSFER_LAW.duration
    gaps = {
        when: max(float(np.abs(beads[f"theta_{j}"] - nominal[f"theta_{j}"])[part].max()) for j in (1, 2, 3))
        for when, part in (("during", during), ("after", ~during))
    }
    print(
        f"(d) (a) on the beads: librations within {gaps['during']:.2e} rad of (a) during the transfer, "
        f"{gaps['after']:.2e} rad after it (the final 1 km tether's libration frequency differs by 7e-4)"
    )
    runs["(d) (a) on the beads"] = beads
    for label, run in runs.items():
        drive = run[f"drive_{TRANSFER_BODY}"]
        print(
            f"{label:24s} residual libration {np.degrees(residual(run)):.4f} deg; drive {drive.min():.1f} to "
            f"{drive.max():.1f} N; least tension {run.tension_min.min():.1f} N"
        )
    comparison = tc.controllers.ClosedLoopComparison(runs)
    plotting.save(comparison.plot(PANELS, "TECS elevator transfer, 8 km in 5,600 s"), args.out / "elevator_transfer.png")

    tilt, inertia = chain_tilt(nominal)
    estimate = quasi_static_tilt(nominal.t, inertia, nominal.system.orbit.mean_motion)
    cruise = (nominal.t >= TRANSFER_LAW.ramp) & (nominal.t <= TRANSFER_LAW.duration - TRANSFER_LAW.ramp)
    print(
        f"Coriolis tilt while cruising: chain {np.degrees(tilt[cruise].mean()):.3f} deg on average, "
        f"quasi-static -I'/(3 Omega I) {np.degrees(estimate[cruise].mean()):.3f} deg"
    )
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(nominal.t, np.degrees(tilt), lw=0.9, label="chain tilt (principal axis of the bodies)")
    ax.plot(nominal.t, np.degrees(estimate), lw=0.9, ls="--", label="quasi-static -I'/(3 Omega I)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tilt [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Coriolis tilt of TECS during the constant-speed transfer")
    fig.tight_layout()
    plotting.save(fig, args.out / "coriolis_tilt.png")
    print(f"wrote {args.out}/elevator_transfer.png and {args.out}/coriolis_tilt.png")


if __name__ == "__main__":
    main()
