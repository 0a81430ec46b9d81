"""A run's per-sample tether outputs in one Function call: the Hamiltonian (Jacobi integral), every
tether's unstretched length and stretch, its strain tension at the 21 points s = 0, 0.05, ..., 1, and
the bodies' positions.

``sample_outputs(model, t, q, qdot)`` evaluates them at every sample at once (SI; samples along axis
0). Long runs (``COMPILED_FROM`` samples or more, where the interpreted expressions cost more than a
compilation) evaluate a C library compiled once per structure and cached on disk (``compiled.py``);
shorter ones the same expressions interpreted (SX). Both give the numbers of the model's own bound
Functions (``hamiltonian``, ``lengths``, ``stretches``, ``tension``, ``body_positions``), which stay
the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.model.compiled import compiled
from tethercontrol.model.plant import TENSION_POINTS, Model

COMPILED_FROM = 2000  # samples: ~1 s of compilation (TECS) against ~0.1 ms a sample interpreted


@dataclass(frozen=True)
class SampleOutputs:
    """``hamiltonian`` [J] (samples,); ``lengths`` and ``stretch`` [m] (samples, tethers);
    ``tension`` [N] (samples, tethers, 21), the strain tension EA (u' + (v'^2 + w'^2) / 2);
    ``positions`` [m] (samples, 3, bodies), orbital frame."""

    hamiltonian: np.ndarray
    lengths: np.ndarray
    stretch: np.ndarray
    tension: np.ndarray
    positions: np.ndarray


def _interpreted(model: Model) -> ca.Function:
    functions, n = model.functions, model.n_q
    q, v, t, p = ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("t"), ca.SX.sym("p", model.p.size)
    values = [
        functions.expanded("hamiltonian")(q, v, t, p),
        functions.expanded("lengths")(q, t, p),
        functions.expanded("stretches")(q),
        ca.vec(functions.expanded("tension")(q, t, p)),
        ca.vec(functions.expanded("body_positions")(q, t, p)),
    ]
    return ca.Function("tc_outputs", [q, v, t, p], [ca.cse(ca.vertcat(*values))], ["q", "qdot", "t", "p"], ["outputs"])


def outputs_function(model: Model, compiled_form: bool) -> ca.Function:
    """The Function (q, qdot, t, p) -> [H; lengths; stretches; vec(tension); vec(positions)] of the
    model's structure,
    compiled (``compiled_form``, where a C compiler is found) or interpreted."""
    functions = model.functions
    interpreted = functions.cached("sample_outputs", lambda: _interpreted(model))
    if not compiled_form:
        return interpreted
    return functions.cached(
        "sample_outputs_compiled", lambda: compiled("tc_outputs", model.structure, lambda: interpreted, derivatives=())
    )


def sample_outputs(
    model: Model, t: np.ndarray, q: np.ndarray, qdot: np.ndarray, compiled_form: bool | None = None
) -> SampleOutputs:
    """The outputs at times ``t`` [s] (samples,) and states ``q``, ``qdot`` (samples x n_q, SI);
    ``compiled_form`` None: compiled from ``COMPILED_FROM`` samples on."""
    t = np.asarray(t, float)
    count, tethers, bodies = len(t), model.system.n_tethers, model.system.n_bodies
    if compiled_form is None:
        compiled_form = count >= COMPILED_FROM
    if count == 0:
        empty = np.zeros((0, tethers))
        return SampleOutputs(np.zeros(0), empty, empty, np.zeros((0, tethers, TENSION_POINTS)), np.zeros((0, 3, bodies)))
    function = outputs_function(model, compiled_form).map(count)
    values = np.array(function(np.asarray(q, float).T, np.asarray(qdot, float).T, t[None, :], ca.DM(model.p))).T
    tension_end = 2 * tethers + tethers * TENSION_POINTS
    lengths, stretch, tension, positions = np.split(values[:, 1:], [tethers, 2 * tethers, tension_end], axis=1)
    # vec() of a matrix is column-major: its row index runs fastest.
    tension = tension.reshape(count, TENSION_POINTS, tethers).transpose(0, 2, 1)
    return SampleOutputs(values[:, 0], lengths, stretch, tension, positions.reshape(count, bodies, 3).transpose(0, 2, 1))
