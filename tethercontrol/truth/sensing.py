"""What the design model's sensors read on the bead model: each one computed from the bead state by
the design model's definition (``analysis.sensors``), so that a MeasuredController closed around
the beads is given the truth model's own outputs, not the design model's view of them.

The state is the bead model's x = [r; v] (inertial node positions [m] and velocities [m/s],
node-major, ``truth.dynamics``); the frame is the orbital frame of the nodes' centre of mass
(``frames.orbital_frame``):

* ``tension_j_lower`` / ``tension_j_upper`` [N]: the tension of tether j's segment at body j /
  body j + 1, EA (e + c e') where taut, else 0 (``dynamics``: a segment's tension is uniform along
  it, so the end's is that of a piece l / (K + 1) long);
* ``position_i_x|y|z`` [m]: body i's node relative to the nodes' centre of mass;
* ``relative_i_k_x|y|z`` [m]: body i's node relative to body k's;
* ``los_theta_j`` / ``los_phi_j`` [rad]: atan2(d_y, d_x) and atan2(d_z, |(d_x, d_y)|) of the chord
  d from body j's node to body j + 1's;
* ``specific_force_i_x|y|z`` [m/s^2]: what an accelerometer on body i reads, its node's acceleration
  less gravity (and J2): every other force on the node (its segments' pulls, thrust, drag, a
  distributed load's share) over the node's mass, in orbital components; on a reeled chain its
  acceleration from the chain's right-hand side (the mass in transit's momentum included) less
  gravity and J2.

On a reeled chain (``reeled_run``) the tensions are those of the segments now at the ends (a tension
reel's is its input), ``reel_length_j`` / ``reel_rate_j`` read the reel's unstretched length
[m] and its rate [m/s], and a crawler's odometer ``crawler_i`` [m] the length its tether below has
grown by, l_(i-1) - l_(i-1)(0); on a fixed tether a reel sensor has no counterpart.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.model.distributed_load import DistributedLoad
from tethercontrol.system.sensor_declarations import Sensor, parse_sensor_name
from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.dynamics import ChainSymbols, chain_functions
from tethercontrol.truth.frames import centre_of_mass, orbital_frame
from tethercontrol.truth.loads import applied_forces

BEAD_KINDS = ("tension", "position", "relative", "los_theta", "los_phi", "specific_force")
REEL_KINDS = ("reel_length", "reel_rate")


class Sensed(Protocol):
    """What a reeled chain tells the sensors at a state (``reeled_plant.ReeledPlant``: its ``reeled``
    chain, :meth:`sensed` and the accelerometers' :meth:`felt`)."""

    reeled: object

    def sensed(self, x: np.ndarray, u: np.ndarray, t: float) -> dict: ...

    def felt(self, x: np.ndarray, u: np.ndarray, t: float) -> np.ndarray: ...


def bead_outputs(
    chain: BeadChain,
    sensors: Sequence[Sensor],
    damping: float,
    field: str = "controller.sensors",
    reeled: Sensed | None = None,
    input_names: Sequence[str] = (),
    load: DistributedLoad | None = None,
) -> Callable:
    """``output(x, u, t)`` -> the ``sensors``' exact values on ``chain``'s bead state x (module
    docstring), one per sensor, SI; ``damping`` is the segments' Rayleigh coefficient c [s]. A
    reeled chain (``reeled``) gives its node masses, segment tensions, end segments and reel lengths
    and rates at each state, and its reels' sensors read those (``reel_length_j`` the unstretched
    length, ``reel_rate_j`` its rate). An accelerometer feels the thrusts among u (the forces acting,
    named by ``input_names``; u None: no thrust) and the distributed ``load`` if given.

    Raises
    ------
    InputError
        ``field[k]``: a sensor the bead model cannot read (a reel's on a chain without that reel, an
        crawler's odometer where no crawler is).
    """
    reeled_tethers = set() if reeled is None else {reel.tether for reel in reeled.reeled.reels}
    crawling = {c.body for c in chain.system.crawlers} if reeled is not None else set()
    plan = []
    for k, sensor in enumerate(sensors):
        kind, number, rest = parse_sensor_name(sensor.name)  # type: ignore[misc]
        known = (
            kind in BEAD_KINDS
            or (kind in REEL_KINDS and number - 1 in reeled_tethers)
            or (kind == "crawler" and number in crawling)
        )
        if not known:
            why = f"tether {number} has no reel there" if kind in REEL_KINDS else "it is read on the design model only"
            raise InputError(f"{field}[{k}]", f"{sensor.name!r} has no counterpart on the bead model ({why})")
        plan.append((kind, number - 1, rest))
    nodes, bodies = chain.n_nodes, chain.body_nodes
    fixed_ends = {}  # (tether, end) -> its segment
    for j in range(chain.system.n_tethers):
        segments = chain.tether_segments(j)
        fixed_ends[j, "lower"], fixed_ends[j, "upper"] = int(segments[0]), int(segments[-1])
    tension = chain_functions(nodes)["tension"] if reeled is None and any(kind == "tension" for kind, _, _ in plan) else None
    parameters = chain.parameters(damping)
    felt = None
    if any(kind == "specific_force" for kind, _, _ in plan):
        felt = reeled.felt if reeled is not None else _felt(chain, damping, input_names, load)

    def output(x, u, t) -> np.ndarray:
        x = np.asarray(x, float)
        r, v = x[: 3 * nodes].reshape(nodes, 3), x[3 * nodes :].reshape(nodes, 3)
        now = reeled.sensed(x, u, t) if reeled is not None else {"masses": chain.masses, "ends": fixed_ends}
        position, velocity = centre_of_mass(now["masses"], r, v)
        frame, _ = orbital_frame(position, velocity)
        placed = (r[bodies] - position) @ frame  # bodies x 3, orbital components
        if "tensions" in now:  # the reeled chain's own
            segments = now["tensions"]
        else:
            segments = np.array(tension(x, parameters)).ravel() if tension is not None else None
        if felt is not None:
            specific = felt(x, u, t) @ frame  # bodies x 3, orbital components
        y = np.empty(len(plan))
        for k, (kind, index, rest) in enumerate(plan):
            if kind == "tension":
                y[k] = segments[now["ends"][index, rest]]
            elif kind in REEL_KINDS:
                y[k] = now["lengths" if kind == "reel_length" else "rates"][index]
            elif kind == "crawler":  # body index + 1's tether below is index - 1 (0-based)
                y[k] = now["lengths"][index - 1] - chain.system.tethers[index - 1].length
            elif kind == "specific_force":
                y[k] = specific[index, "xyz".index(rest)]
            elif kind == "position":
                y[k] = placed[index, "xyz".index(rest)]
            elif kind == "relative":
                other, axis = rest.split("_")
                y[k] = placed[index, "xyz".index(axis)] - placed[int(other) - 1, "xyz".index(axis)]
            else:
                d = placed[index + 1] - placed[index]
                y[k] = np.arctan2(d[1], d[0]) if kind == "los_theta" else np.arctan2(d[2], np.hypot(d[0], d[1]))
        return y

    return output


def _felt(chain: BeadChain, damping: float, input_names: Sequence[str], load: DistributedLoad | None) -> Callable:
    """``felt(x, u, t)`` -> bodies x 3: every force on each body's node but gravity (and J2), over
    the node's mass [m/s^2], inertial components, the segments' Rayleigh coefficient ``damping`` [s];
    the thrusts are u's ``thrust_i_x|y|z`` (orbital
    frame, ``input_names`` order; u None: none), ``load`` a distributed load on the segments."""
    body_nodes = tuple(int(k) for k in chain.body_nodes)
    sym = ChainSymbols(chain.n_nodes, chain.air_points)
    thrust = ca.SX.sym("thrust", 3 * len(body_nodes))
    applied = applied_forces(sym, chain, thrust, load)
    nodes = list(body_nodes)
    specific = sym.forces(applied)[:, nodes] / ca.repmat(sym.masses[nodes], 3, 1)
    function = ca.Function("tc_beads_felt", [sym.t, sym.x, sym.p, thrust], [specific.T])
    parameters = chain.parameters(damping, perturbed=bool(chain.air_points))
    rows = [
        list(input_names).index(f"thrust_{i}_{a}") if f"thrust_{i}_{a}" in input_names else None
        for i in range(1, len(body_nodes) + 1)
        for a in "xyz"
    ]

    def felt(x, u, t) -> np.ndarray:
        given = np.zeros(len(rows)) if u is None else np.array([0.0 if r is None else u[r] for r in rows])
        return np.array(function(t, x, parameters, given))

    return felt
