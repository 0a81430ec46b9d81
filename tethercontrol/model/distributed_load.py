"""The distributed-load contract shared by both models: a user's force per unit length on the
tethers, e.g. the Lorentz force I t x B of a current in the geomagnetic field (docs/truth-model.md,
"Distributed loads").

A load is a callable ``load(r, v, t, tangent, tether)`` of CasADi SX expressions: the inertial
position r [m] (from the Earth's centre, in perifocal axes: x towards perigee, z the orbit normal)
and velocity v [m/s] of a point of the tether, the time t [s], the tether's unit tangent there (from
body j towards body j + 1) and the tether's number j (1-based, a Python int); it returns the force
per unit (stretched) length [N/m] on the tether there, a 3-vector in the same axes, written with
CasADi's operations (``ca.cross``, ``ca.dot``, arithmetic, ``ca.sin`` ...; numpy's functions do not
take SX). The bead model applies it segment by segment (``truth.loads``), the assumed-mode model as
a generalised force through its tether points (``model.perturbation_forces``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable

import casadi as ca

from tethercontrol.errors import InputError

DistributedLoad = Callable[[ca.SX, ca.SX, ca.SX, ca.SX, int], ca.SX]


def load_per_length(load: DistributedLoad, r: ca.SX, v: ca.SX, t: ca.SX, tangent: ca.SX, tether: int) -> ca.SX:
    """The column ``load(r, v, t, tangent, tether)`` [N/m] (module docstring); InputError naming
    ``load`` when it is not a callable of that form."""
    if not callable(load):
        raise InputError("load", f"must be a callable load(r, v, t, tangent, tether) -> N/m (got {load!r:.80})")
    try:
        value = ca.SX(load(r, v, t, tangent, tether))
    except Exception as exc:  # a user's callable: say what went wrong, naming the argument
        raise InputError(
            "load", f"failed on CasADi SX arguments ({type(exc).__name__}: {exc}); use CasADi's operations"
        ) from None
    if value.shape not in ((3, 1), (1, 3)):
        raise InputError("load", f"must return a 3-vector of force per unit length (got shape {value.shape})")
    return ca.vec(value)


def digest(function: ca.Function) -> str:
    """The key of a loaded Function's compiled library: a digest of its serialised form."""
    return hashlib.sha256(function.serialize().encode()).hexdigest()[:24]
