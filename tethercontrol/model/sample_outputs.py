"""A run's per-sample tether outputs in one Function call: the Hamiltonian (Jacobi integral), every
tether's unstretched length and stretch, its strain tension at the 21 points s = 0, 0.05, ..., 1, and
the bodies' positions.

``sample_outputs(model, t, q, qdot)`` evaluates them at every sample at once (SI; samples along axis
0). Long runs (``COMPILED_FROM`` samples or more, where the interpreted expressions cost more than a
compilation) evaluate a C library compiled once per structure and cached on disk (``compiled.py``),
in one C loop over the samples called through ctypes; shorter ones the same expressions interpreted
(SX, mapped over the samples). Both give the numbers of the model's own bound
Functions (``hamiltonian``, ``lengths``, ``stretches``, ``tension``, ``body_positions``), which stay
the reference.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from tethercontrol.model.compiled import compiled_library
from tethercontrol.model.plant import TENSION_POINTS, Model

COMPILED_FROM = 2000  # samples: ~0.3 s of compilation (TECS) against ~30 us a sample interpreted
# Compiled without optimisation: on the 21-body probe -O1 takes 15.5 s to compile and evaluates 4,001
# samples in 99 ms, -O0 1.4 s and 147 ms (interpreted: 1.1 s); docs/decisions.md.
OPTIMISATION = "-O0"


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


# One call over every sample, appended to the generated code: numpy's buffers go in and out as they
# are (CasADi's conversion of a 100 x 4,001 matrix alone takes ~50 ms each way).
SAMPLES_LOOP = """
#include <stdlib.h>
CASADI_SYMBOL_EXPORT int tc_outputs_samples(const casadi_real* q, const casadi_real* v, const casadi_real* t,
                                            const casadi_real* p, casadi_real* out, casadi_int count) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, k, n_q = %(n_q)d, n_out = %(n_out)d;
  int flag = tc_outputs_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 4 ? sz_arg : 4));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 1 ? sz_res : 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  if (!arg || !res || !iw || !w) flag = 1;
  for (k = 0; k < count && !flag; ++k) {
    arg[0] = q + k * n_q; arg[1] = v + k * n_q; arg[2] = t + k; arg[3] = p;
    res[0] = out + k * n_out;
    flag = tc_outputs(arg, res, iw, w, 0);
  }
  free(arg); free(res); free(iw); free(w);
  return flag;
}
"""


class _CompiledLoop:
    """``tc_outputs_samples`` of a compiled library: (t, q, qdot, p) -> samples x outputs."""

    def __init__(self, library: Path, n_out: int):
        self._library = ctypes.CDLL(str(library))  # kept: the function lives as long as the library
        self._loop = self._library.tc_outputs_samples
        self._loop.restype = ctypes.c_int
        self._loop.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_longlong]
        self.n_out = n_out

    def __call__(self, t: np.ndarray, q: np.ndarray, qdot: np.ndarray, p: np.ndarray) -> np.ndarray:
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (q, qdot, t, p)]
        out = np.empty((len(t), self.n_out))
        if self._loop(*(a.ctypes.data for a in arrays), out.ctypes.data, len(t)) != 0:
            raise RuntimeError("tc_outputs_samples failed (the compiled sample outputs)")
        return out


def outputs_function(model: Model, compiled_form: bool) -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """(t, q, qdot, p) -> samples x [H, lengths, stretches, vec(tension), vec(positions)] of the model's
    structure: compiled (``compiled_form``, where a C compiler is found) or interpreted."""
    functions = model.functions
    interpreted = functions.cached("sample_outputs", lambda: _interpreted(model))
    if compiled_form:
        loop = functions.cached("sample_outputs_compiled", lambda: _compiled_loop(model, interpreted))
        if loop is not None:
            return loop

    def evaluate(t, q, qdot, p):
        return np.array(interpreted.map(len(t))(q.T, qdot.T, t[None, :], ca.DM(p))).T

    return evaluate


def _compiled_loop(model: Model, function: ca.Function) -> _CompiledLoop | None:
    n_out = function.size1_out(0)
    source = SAMPLES_LOOP % {"n_q": model.n_q, "n_out": n_out}
    library = compiled_library("tc_outputs", model.structure, lambda: function, appended=source, optimisation=OPTIMISATION)
    return None if library is None else _CompiledLoop(library, n_out)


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
    values = outputs_function(model, compiled_form)(t, np.asarray(q, float), np.asarray(qdot, float), np.asarray(model.p, float))
    tension_end = 2 * tethers + tethers * TENSION_POINTS
    lengths, stretch, tension, positions = np.split(values[:, 1:], [tethers, 2 * tethers, tension_end], axis=1)
    # vec() of a matrix is column-major: its row index runs fastest.
    tension = tension.reshape(count, TENSION_POINTS, tethers).transpose(0, 2, 1)
    return SampleOutputs(values[:, 0], lengths, stretch, tension, positions.reshape(count, bodies, 3).transpose(0, 2, 1))
