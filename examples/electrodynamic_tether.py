"""An electrodynamic tether in the bead truth model: a constant current in the Earth's tilted,
rotating dipole field, as a distributed load (tethercontrol.truth.loads).

A 1000 kg satellite with a 100 kg end mass on 5 km of 2 g/m tether, circular at 700 km altitude,
51.6 deg inclination. A current I flows along the tether from the lower body to the upper; each
element feels the Lorentz force I t x B per unit length (t its unit tangent), with B the dipole

    B(r) = -B0 (R / |r|)^3 (3 (m . r^) r^ - m),   B0 = 3.12e-5 T at the magnetic equator,

m the unit vector towards the magnetic north pole, 11.5 deg from the rotation pole and turning with
the Earth. For a current flowing up on a prograde orbit the force opposes the motion (the tether
brakes the orbit and the current's torque swings it), for a current flowing down it pushes.

Run: python examples/electrodynamic_tether.py [--current 1.0] [--orbits 2] [--beads 4] [--out out/]
Writes electrodynamic_tether.png (librations and the orbit's semi-major axis) and prints the drop of
the semi-major axis against the estimate from the mean along-track Lorentz force.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting
from tethercontrol.system.orbit import EARTH_EQUATORIAL_RADIUS
from tethercontrol.system.perturbations import EARTH_ROTATION_RATE
from tethercontrol.truth import simulate_beads

DIPOLE_FIELD = 3.12e-5  # T at the magnetic equator on the surface
DIPOLE_TILT = math.radians(11.5)


def dipole_axes(pole: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rotation pole k and two axes e1, e2 normal to it (perifocal): the magnetic north pole is at
    cos(tilt) k + sin(tilt) (cos(w t) e1 + sin(w t) e2), w the Earth's rate."""
    k = pole / np.linalg.norm(pole)
    e1 = np.cross(k, [1.0, 0.0, 0.0]) if abs(k[0]) < 0.9 else np.cross(k, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return k, e1, np.cross(k, e1)


def magnetic_north(t, axes, cos=np.cos, sin=np.sin):
    """The unit vector towards the magnetic north pole at time t [s] (numbers, or CasADi with ca.cos)."""
    k, e1, e2 = axes
    angle = EARTH_ROTATION_RATE * t
    return math.cos(DIPOLE_TILT) * k + math.sin(DIPOLE_TILT) * (cos(angle) * e1 + sin(angle) * e2)


def dipole_load(current: float, pole: np.ndarray):
    """The Lorentz force per unit length I t x B [N/m] of a current ``current`` [A] along the tether,
    in the tilted dipole turning about ``pole`` (the rotation axis, perifocal) at the Earth's rate."""
    axes = tuple(ca.DM(axis) for axis in dipole_axes(pole))

    def load(r, v, t, tangent, tether):
        north = magnetic_north(t, axes, ca.cos, ca.sin)
        radius = ca.norm_2(r)
        unit = r / radius
        field = -DIPOLE_FIELD * (EARTH_EQUATORIAL_RADIUS / radius) ** 3 * (3.0 * ca.dot(north, unit) * unit - north)
        return current * ca.cross(tangent, field)

    return load


def semi_major_axis(result, mu: float) -> np.ndarray:
    """a [m] of the centre of mass's osculating orbit (vis-viva)."""
    m = result.chain.masses
    r = np.einsum("n,tnk->tk", m, result.positions) / m.sum()
    v = np.einsum("n,tnk->tk", m, result.velocities) / m.sum()
    return 1.0 / (2.0 / np.linalg.norm(r, axis=1) - np.sum(v * v, axis=1) / mu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--current", type=float, default=1.0, help="A, positive: from the lower body to the upper")
    parser.add_argument("--orbits", type=float, default=2.0)
    parser.add_argument("--beads", type=int, default=4)
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    orbit = tc.Orbit(radius=EARTH_EQUATORIAL_RADIUS + 700e3, inclination=math.radians(51.6))
    system = tc.chain([1000.0, 100.0], [5000.0], 2e-3, 2e5, orbit, name="electrodynamic tether")
    duration = args.orbits * 2.0 * math.pi / orbit.mean_motion
    times = np.linspace(0.0, duration, 801)
    load = dipole_load(args.current, np.array(orbit.pole))
    runs = {
        "no current": simulate_beads(system, duration, beads=args.beads, t_eval=times),
        f"I = {args.current:g} A": simulate_beads(system, duration, beads=args.beads, t_eval=times, load=load),
    }
    axes = {label: semi_major_axis(result, orbit.mu) for label, result in runs.items()}
    drop = {label: a[-1] - a[0] for label, a in axes.items()}
    # On a vertical tether the along-track force is -I l B.n, and a dipole's field normal to the orbit
    # plane is B.n = B0 (R/r)^3 (m . n) everywhere on a circular orbit (n the orbit normal, perifocal z),
    # m turning with the Earth; so da/dt = 2 F / (mass n) with the mean of m . n over the run.
    mass = sum(b.mass for b in system.bodies) + system.tethers[0].density * system.tethers[0].length
    axes_numbers = dipole_axes(np.array(orbit.pole))
    alignment = np.mean([magnetic_north(t, axes_numbers)[2] for t in times])
    field = DIPOLE_FIELD * (EARTH_EQUATORIAL_RADIUS / orbit.a) ** 3 * alignment
    estimate = -2.0 * args.current * system.tethers[0].length * field / (mass * orbit.mean_motion) * duration
    for label, result in runs.items():
        theta = np.degrees(result["theta_1"])
        phi = np.degrees(result["phi_1"])
        print(
            f"{label}: a changes by {drop[label]:+.1f} m over {args.orbits:g} orbits; theta {theta.min():+.3f} .. {theta.max():+.3f} deg, "
            f"phi {phi.min():+.3f} .. {phi.max():+.3f} deg ({result.stats['wall_time']:.2f} s)"
        )
    print(f"the mean-force estimate of the current's drop: {estimate:+.1f} m")
    figure, panels = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for label, result in runs.items():
        panels[0].plot(result.t, np.degrees(result["theta_1"]), lw=0.9, label=label)
        panels[1].plot(result.t, np.degrees(result["phi_1"]), lw=0.9, label=label)
        panels[2].plot(result.t, (axes[label] - axes[label][0]), lw=0.9, label=label)
    for panel, label in zip(panels, ("theta_1 [deg]", "phi_1 [deg]", "a - a(0) [m]"), strict=True):
        panel.set_ylabel(label)
        panel.grid(alpha=0.3)
    panels[0].legend(fontsize=8)
    panels[-1].set_xlabel("t [s]")
    figure.suptitle("Electrodynamic tether: bead model, tilted rotating dipole")
    plotting.save(figure, args.out / "electrodynamic_tether.png")
    print(f"wrote {args.out}/electrodynamic_tether.png")


if __name__ == "__main__":
    main()
