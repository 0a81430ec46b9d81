"""Stability chart of a rigid dumbbell's periodic libration on elliptic orbits.

The periodic solution through the circular-orbit equilibrium is continued in the eccentricity from 0
past its fold and back (tc.periodic_branch); at every point the Floquet multipliers of the in-plane
(pitch) and out-of-plane (roll) blocks are computed. For a 2 x 2 block of a Hamiltonian system the
multipliers are mu, 1/mu, and the block is stable when its stability index |tr M| / 2 < 1.

Run: python examples/floquet_dumbbell.py [--out docs/figures] [--max-step 0.01]
Writes floquet_dumbbell.png and prints the branch (e, amplitude, both indices, max |mu|), the
folds and where each index crosses 1.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting


def dumbbell() -> tc.TetheredSystem:
    orbit = tc.Orbit(radius=4.2e7)  # m: on the branch (e < 0.45) the perigee stays above the Earth
    return tc.chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, orbit, tc.Modes(0, 0, 0), name="rigid dumbbell")


def stability_index(monodromy: np.ndarray, block: list[int]) -> float:
    return float(abs(np.trace(monodromy[np.ix_(block, block)])) / 2.0)


def crossings(e: np.ndarray, index: np.ndarray, floor: float = 1e-8) -> list[float]:
    """Eccentricities where a stability index crosses 1 along the branch (linear interpolation),
    ignoring sign changes within ``floor`` of 1: near e = 0 the roll index exceeds 1 by
    (|mu| - 1)^2 / 2 ~ 24 e^8, below 1e-8 for e < 0.07, where the integration error decides its sign."""
    found = []
    for k in range(len(e) - 1):
        a, b = index[k] - 1.0, index[k + 1] - 1.0
        if a * b < 0.0 and min(abs(a), abs(b)) > floor:
            found.append(float(e[k] + (e[k + 1] - e[k]) * a / (a - b)))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--max-step", type=float, default=0.01, help="largest arclength step of the continuation")
    parser.add_argument("--max-points", type=int, default=800)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    branch = tc.periodic_branch(dumbbell(), max_step=args.max_step, max_points=args.max_points)
    print(f"{len(branch.points)} points in {time.perf_counter() - start:.1f} s; {branch.end}; folds at e = {branch.folds}")
    rows = []
    for k in range(len(branch.points)):
        result = tc.floquet(branch.orbit(k), samples=721)
        monodromy = result.monodromy
        rows.append(
            (
                branch.points[k].eccentricity,
                result.libration_amplitude["theta_1"],
                stability_index(monodromy, [0, 2]),
                stability_index(monodromy, [1, 3]),
                result.max_modulus,
            )
        )
    e, amplitude, pitch, roll, modulus = (np.array(column) for column in zip(*rows, strict=True))
    print(f"{'e':>9} {'max|theta| deg':>15} {'pitch |tr|/2':>13} {'roll |tr|/2':>12} {'max |mu|':>14}")
    for row in rows[:: max(1, len(rows) // 60)]:
        print(f"{row[0]:>9.5f} {np.degrees(row[1]):>15.4f} {row[2]:>13.6f} {row[3]:>12.6f} {row[4]:>14.9f}")
    print("pitch index crosses 1 at e =", [round(v, 4) for v in crossings(e, pitch)])
    print("roll index crosses 1 at e =", [round(v, 4) for v in crossings(e, roll)])

    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    turned = np.cumsum(np.concatenate([[0], np.diff(e) < 0])) > 0  # after the fold
    for ax, values, label in (
        (axes[0], np.degrees(amplitude), "max |theta| over a period [deg]"),
        (axes[1], pitch, "in-plane (pitch) |tr M| / 2"),
        (axes[2], roll - 1.0, "out-of-plane (roll) |tr M| / 2 - 1"),
    ):
        ax.plot(e[~turned], values[~turned], "-", lw=1.2, label="branch from the equilibrium")
        ax.plot(e[turned], values[turned], "--", lw=1.2, label="after the fold")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        for fold in branch.folds:
            ax.axvline(fold, color="k", lw=0.6, ls=":")
    axes[1].axhline(1.0, color="r", lw=0.8)
    axes[1].set_yscale("log")
    axes[2].axhline(0.0, color="r", lw=0.8)
    axes[2].set_yscale("symlog", linthresh=1e-6)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("orbit eccentricity e")
    fig.suptitle("Rigid dumbbell: periodic libration and its Floquet stability (red line: stability boundary)")
    fig.tight_layout()
    plotting.save(fig, args.out / "floquet_dumbbell.png")
    print(f"wrote {args.out}/floquet_dumbbell.png")


if __name__ == "__main__":
    main()
