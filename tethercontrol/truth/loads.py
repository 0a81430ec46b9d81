"""Distributed loads on the bead model's tethers: a user's force per unit length, e.g. the Lorentz
force I t x B of a current in the geomagnetic field (the contract: ``model.distributed_load``; r, v
and the force in the bead model's perifocal axes). Each segment feels it at its
midpoint (the mean of its end nodes' r and v) times its stretched length, half on each end node: the
midpoint rule, second order in the segment length.

The right-hand side with a load is built per load (its SX expression) and compiled once per its
serialised form, so one load compiles once across processes (``compiled.py`` keys on it). Its work is
not in the result's ``energy``, which stays the chain's own.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.model.distributed_load import DistributedLoad, digest, load_per_length
from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.dynamics import ChainSymbols, ode_function, thrust_forces

__all__ = ["DistributedLoad", "applied_forces", "check_finite_start", "digest", "load_forces", "loaded_ode"]


def load_forces(sym: ChainSymbols, load: DistributedLoad, segment_tethers: np.ndarray, active: ca.SX | None = None) -> ca.SX:
    """3 x nodes [N]: the load of every segment (module docstring) on its end nodes; ``segment_tethers``
    gives each segment's tether, 1-based; ``active`` (1 x segments, 0 or 1) leaves out a segment
    that is not in the tether (on a reel). InputError naming ``load`` when it is not a callable of
    that form."""
    middle = 0.5 * (sym.absolute[:, 1:] + sym.absolute[:, :-1])
    velocity = 0.5 * (sym.v[:, 1:] + sym.v[:, :-1])
    forces = ca.SX.zeros(3, sym.n_nodes)
    for m, tether in enumerate(int(j) for j in segment_tethers):
        tangent = sym.d[:, m] / sym.length[m]
        per_length = load_per_length(load, middle[:, m], velocity[:, m], sym.t, tangent, tether)
        half = 0.5 * per_length * sym.length[m] * (1.0 if active is None else active[m])
        forces[:, m] += half
        forces[:, m + 1] += half
    return forces


def applied_forces(sym: ChainSymbols, chain: BeadChain, thrust: ca.SX, load: DistributedLoad | None = None) -> ca.SX:
    """3 x nodes [N]: the orbital-frame ``thrust`` of every body (``dynamics.thrust_forces``) on
    ``chain``'s body nodes, and a distributed ``load`` on its segments if given."""
    applied = thrust_forces(sym, tuple(int(k) for k in chain.body_nodes), thrust)
    return applied if load is None else applied + load_forces(sym, load, chain.tether_of_segment + 1)


def check_finite_start(function: ca.Function, x: np.ndarray, p: np.ndarray) -> None:
    """InputError naming ``load`` when the loaded right-hand side ``function`` is not finite at the
    initial state ``x`` under the parameters ``p`` (a load written with math's functions: nan on SX)."""
    if not np.all(np.isfinite(np.array(function(0.0, x, [], p, [])[0]).ravel())):
        raise InputError(
            "load", "is not finite at the initial state: use CasADi's functions (ca.sqrt, ca.sin); math's give nan on SX"
        )


def loaded_ode(chain: BeadChain, load: DistributedLoad) -> tuple[ca.Function, str]:
    """The chain's ``ode(t, x, z, p, u)`` with ``load`` on its tethers (named ``tc_beads_loaded``) and
    the digest of its serialised form (the compiled library's key)."""
    sym = ChainSymbols(chain.n_nodes, chain.air_points)
    function = ode_function("tc_beads_loaded", sym, sym.acceleration(load_forces(sym, load, chain.tether_of_segment + 1)))
    return function, digest(function)
